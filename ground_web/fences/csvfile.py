"""CSV of boundary points, one vertex per row, as GPS loggers and spreadsheets write them.

Delimiter: ``;``, tab, ``,`` or spaces (``;`` files may use decimal commas). A first row that is
not numbers is a header naming the columns: lat/latitude/y and lon/lng/long/longitude/x, in either
order, other columns ignored. Without a header the first two columns are used; which one is the
latitude is decided from their ranges and said in a warning.
"""

from __future__ import annotations

import csv
import re

from .model import FenceError, RawPolygon, RawRing
from .parsed import Parsed

__all__ = ["parse_csv"]

# Words naming a column, best first: "lat" beats "y" when a file has both.
_LAT_NAMES = {"lat": 0, "latitude": 0, "y": 1}
_LON_NAMES = {"lon": 0, "lng": 0, "long": 0, "longitude": 0, "x": 1}
_NUMBER = re.compile(
    r"^\s*[-+]?(\d+([.,]\d*)?|[.,]\d+)([eE][-+]?\d+)?\s*$|^\s*[-+]?(nan|inf)\s*$", re.I
)


def _decode(data: bytes) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        return data.decode("cp1252", errors="replace")  # spreadsheets on Windows


def _delimiter(lines: list[str]) -> str | None:
    sample = lines[:5]
    for candidate in (";", "\t", ","):
        if all(candidate in line for line in sample):
            return candidate
    return None  # whitespace-separated


def _pick_column(header: list[str], names: dict[str, int]) -> int | None:
    """Index of the column whose header words ("GPS Latitude", "lat_deg") name it best."""
    best: tuple[int, int] | None = None
    for index, cell in enumerate(header):
        ranks = [names[w] for w in re.findall(r"[a-z]+", cell.lower()) if w in names]
        if ranks and (best is None or min(ranks) < best[0]):
            best = (min(ranks), index)
    return None if best is None else best[1]


def _number(text: str, decimal_comma: bool, where: str) -> float:
    value = text.strip().strip('"')
    if decimal_comma:
        value = value.replace(",", ".")
    if not _NUMBER.match(value) or "," in value:
        raise FenceError(f"{where}: expected a number, got {text.strip()!r}")
    return float(value)


Rows = list[tuple[int, list[str]]]  # (line number, cells)


def _read_rows(data: bytes) -> tuple[Rows, bool]:
    """Non-empty, non-comment rows split into cells, and whether decimals use commas."""
    text = _decode(data)
    lines = [
        (n, line)
        for n, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise FenceError("CSV: the file holds no rows")
    delimiter = _delimiter([line for _, line in lines])
    if delimiter is None:
        rows = [(n, line.split()) for n, line in lines]
    else:
        # One reader per line: an unclosed quote must not swallow the lines after it.
        rows = [(n, next(csv.reader([line], delimiter=delimiter), [])) for n, line in lines]
    decimal_comma = delimiter != "," and any("," in cell for _, row in rows[1:3] for cell in row)
    return rows, decimal_comma


def _header_columns(line: int, header: list[str]) -> tuple[int, int]:
    lat_col, lon_col = _pick_column(header, _LAT_NAMES), _pick_column(header, _LON_NAMES)
    if lat_col is None or lon_col is None or lat_col == lon_col:
        raise FenceError(
            f"CSV line {line}: the header {header!r} names no latitude and longitude "
            "columns (use lat/latitude/y and lon/lng/longitude/x)"
        )
    return lat_col, lon_col


def _guess_columns(rows: Rows, decimal_comma: bool) -> tuple[int, int, str]:
    """Latitude and longitude columns of a header-less file, from their ranges; and why."""
    fits_lat = [
        all(
            abs(_number(row[c], decimal_comma, f"CSV line {n}, column {c + 1}")) <= 90
            for n, row in rows
            if len(row) > c
        )
        for c in (0, 1)
    ]
    if fits_lat == [False, True]:
        return 1, 0, "column 1 exceeds 90 degrees, so it must be the longitude"
    if fits_lat == [True, False]:
        return 0, 1, "column 2 exceeds 90 degrees, so it must be the longitude"
    return 0, 1, "both columns fit either; assumed latitude first, check the map"


def parse_csv(data: bytes) -> Parsed:
    """One polygon from a CSV of latitude/longitude rows.

    Examples
    --------
    >>> parsed = parse_csv(b"longitude,latitude\\n5.0,52.0\\n5.001,52.0\\n5.001,52.001\\n")
    >>> parsed.polygons[0].exterior[0]
    (52.0, 5.0)
    >>> parse_csv(b"5.0 52.0\\n5.001 52.0\\n5.001 52.001\\n").polygons[0].warnings[0][:40]
    'CSV has no header: read column 1 as lati'
    """
    rows, decimal_comma = _read_rows(data)
    first_line, first = rows[0]
    warnings: list[str] = []
    if len(first) < 2 or not all(_NUMBER.match(c.strip().strip('"')) for c in first[:2]):
        lat_col, lon_col = _header_columns(first_line, first)
        body = rows[1:]
    else:
        lat_col, lon_col, why = _guess_columns(rows, decimal_comma)
        body = rows
        warnings.append(
            f"CSV has no header: read column {lat_col + 1} as latitude and column {lon_col + 1} "
            f"as longitude ({why})"
        )
    ring: RawRing = []
    for n, row in body:
        if len(row) <= max(lat_col, lon_col):
            raise FenceError(
                f"CSV line {n}: expected at least {max(lat_col, lon_col) + 1} columns, "
                f"got {row!r:.60}"
            )
        lat = _number(row[lat_col], decimal_comma, f"CSV line {n}, latitude column {lat_col + 1}")
        lon = _number(row[lon_col], decimal_comma, f"CSV line {n}, longitude column {lon_col + 1}")
        ring.append((lat, lon))
    polygon = RawPolygon(
        name=None,
        exterior=ring,
        holes=[],
        where="CSV",
        closed_rings=False,
        warnings=tuple(warnings),
        axis_order="lat, lon" if lat_col < lon_col else "lon, lat",
    )
    return Parsed("csv", polygons=[polygon])
