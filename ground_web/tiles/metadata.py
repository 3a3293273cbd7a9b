"""Pure reading of an MBTiles ``metadata`` table: name, attribution, format, bounds, zooms.

The MBTiles 1.3 specification keeps these as text rows of a ``(name, value)`` table. Only
raster formats can be drawn by the station's map; vector tiles (``pbf``) are refused with a
message saying so. Optional values that cannot be read (bounds, zooms) are left out rather than
refusing a file whose tiles are fine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ground_web.tiles.errors import MBTilesError
from ground_web.tiles.grid import MAX_ZOOM, plain_attribution

__all__ = ["RASTER_FORMATS", "MBTilesInfo", "parse_metadata"]

RASTER_FORMATS = {
    "png": "image/png",
    "jpg": "image/jpeg",
    "jpeg": "image/jpeg",
    "webp": "image/webp",
}
_MERCATOR_MAX_LAT_DEG = 85.0511287798
_NAME_MAX_CHARS = 200


@dataclass(frozen=True)
class MBTilesInfo:
    """What an MBTiles file says about itself (``None``: not given or not readable)."""

    name: str | None
    attribution: str | None
    format: str | None
    bounds_deg: tuple[float, float, float, float] | None  # west, south, east, north
    min_zoom: int | None
    max_zoom: int | None

    @property
    def content_type(self) -> str | None:
        """The media type its tiles declare."""
        return None if self.format is None else RASTER_FORMATS[self.format]

    def as_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "attribution": self.attribution,
            "format": self.format,
            "bounds_deg": None if self.bounds_deg is None else list(self.bounds_deg),
            "min_zoom": self.min_zoom,
            "max_zoom": self.max_zoom,
        }


def _bounds(text: str | None) -> tuple[float, float, float, float] | None:
    if text is None:
        return None
    try:
        west, south, east, north = (float(part) for part in text.split(","))
    except ValueError:
        return None
    lons_ok = all(math.isfinite(v) and -180.0 <= v <= 180.0 for v in (west, east))
    lats_ok = all(
        math.isfinite(v) and -_MERCATOR_MAX_LAT_DEG - 1e-6 <= v <= _MERCATOR_MAX_LAT_DEG + 1e-6
        for v in (south, north)
    )
    if not (lons_ok and lats_ok and south < north):
        return None
    return (west, south, east, north)


def _zoom(text: str | None) -> int | None:
    if text is None:
        return None
    text = text.strip()
    if not (text.isascii() and text.isdigit()) or int(text) > MAX_ZOOM:
        return None
    return int(text)


def parse_metadata(values: Mapping[str, str]) -> MBTilesInfo:
    """The readable metadata of an MBTiles file.

    Parameters
    ----------
    values
        The rows of its ``metadata`` table, name to value.

    Raises
    ------
    MBTilesError
        The tiles are vector tiles, or of a format no browser draws.

    Examples
    --------
    >>> info = parse_metadata({"name": "Farm 2024", "format": "png", "bounds": "5.1,52.0,5.2,52.1",
    ...                        "minzoom": "12", "maxzoom": "18",
    ...                        "attribution": "<a href='https://x.org'>&copy; Farm survey</a>"})
    >>> info.name, info.attribution, info.content_type, info.bounds_deg, info.max_zoom
    ('Farm 2024', '© Farm survey', 'image/png', (5.1, 52.0, 5.2, 52.1), 18)
    >>> parse_metadata({"format": "pbf"})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.tiles.errors.MBTilesError: format 'pbf' holds vector tiles; the map draws ...
    """
    fmt = values.get("format")
    if fmt is not None:
        fmt = fmt.strip().lower()
        if fmt in ("pbf", "mvt"):
            raise MBTilesError(
                f"format {fmt!r} holds vector tiles; the map draws raster tiles (png, jpg, webp)"
            )
        if fmt not in RASTER_FORMATS:
            raise MBTilesError(
                f"format {fmt!r} is not a raster format the map draws (png, jpg, webp)"
            )
    name = values.get("name")
    name = " ".join(name.split())[:_NAME_MAX_CHARS] if name else None
    attribution = plain_attribution(values.get("attribution") or "") or None
    min_zoom, max_zoom = _zoom(values.get("minzoom")), _zoom(values.get("maxzoom"))
    if min_zoom is not None and max_zoom is not None and min_zoom > max_zoom:
        min_zoom = max_zoom = None
    return MBTilesInfo(
        name=name or None,
        attribution=attribution,
        format=fmt,
        bounds_deg=_bounds(values.get("bounds")),
        min_zoom=min_zoom,
        max_zoom=max_zoom,
    )
