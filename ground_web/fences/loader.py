"""Entry points: bytes of any supported file (or a GeoJSON object) in, a validated Fence out.

The format is chosen from the content first (zip, JSON, XML root element, WKT keyword) and the
file name's extension second, so a ``.json`` QGC plan or a ``.txt`` WKT still load. Every error
is a :class:`FenceError` whose message starts with the file name.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import replace
from pathlib import PurePath
from typing import Any

import shapely

from shared.geo import GeoError

from .csvfile import parse_csv
from .geojson import parse_geojson
from .gml import looks_like_gml, parse_gml
from .isoxml import parse_isoxml
from .kml import kml_from_kmz, parse_kml
from .model import Fence, FenceError, FenceLimits
from .parsed import Parsed
from .qgc import is_qgc_plan, parse_qgc_plan
from .select import select_polygon, selectors
from .validate import build_fence
from .wkt import looks_like_wkt, parse_wkt
from .xmlsafe import Element, local_name, parse_xml
from .zipsafe import SafeZip

__all__ = ["fence_from_geojson", "list_features", "load_fence"]

_ZIP_MAGIC = b"PK\x03\x04"


def _json(data: bytes, label: str) -> Any:
    try:
        return json.loads(data)
    except json.JSONDecodeError as error:
        raise FenceError(f"{label}: not valid JSON ({error})") from None
    except (UnicodeDecodeError, RecursionError) as error:
        raise FenceError(f"{label}: not readable JSON ({type(error).__name__})") from None


def _xml(root: Element, data_label: str, resolve_zip: SafeZip | None = None) -> Parsed:
    tag = local_name(root.tag)
    if tag == "kml":
        return parse_kml(root)
    if tag in ("ISO11783_TaskData", "XFC"):
        resolver = None
        if resolve_zip is not None:
            archive = resolve_zip
            by_name = {PurePath(n).name.upper(): n for n in archive.names()}

            def resolver(file_name: str) -> Element | None:
                member = by_name.get(file_name.upper())
                return (
                    None
                    if member is None
                    else parse_xml(archive.read(member), f"ISOXML {file_name}")
                )

        return parse_isoxml(root, resolver)
    if looks_like_gml(root):
        return parse_gml(root)
    raise FenceError(
        f"{data_label}: XML root element <{tag}> is not KML, ISOXML (ISO11783_TaskData) or GML"
    )


def _zip(data: bytes, extension: str, limits: FenceLimits) -> Parsed:
    archive = SafeZip.open(data, "KMZ" if extension == ".kmz" else "zip", limits)
    names = archive.names()
    if any(n.lower().endswith(".kml") for n in names):
        parsed = parse_kml(parse_xml(kml_from_kmz(data, limits), "KMZ"))
        parsed.source_format = "kmz"
        return parsed
    taskdata = [n for n in names if PurePath(n).name.upper() == "TASKDATA.XML"]
    if taskdata:
        root = parse_xml(archive.read(taskdata[0]), "ISOXML")
        return _xml(root, "ISOXML", archive)
    raise FenceError(
        f"zip: the archive holds neither a .kml document nor an ISOXML TASKDATA.XML "
        f"(members: {names[:10]})"
    )


def _parse(data: bytes, filename: str, limits: FenceLimits) -> Parsed:
    extension = PurePath(filename).suffix.lower()
    if data.startswith(_ZIP_MAGIC) or extension == ".kmz":
        return _zip(data, extension, limits)
    head = data[:64].lstrip(b"\xef\xbb\xbf \t\r\n")
    if head.startswith((b"{", b"[")):
        obj = _json(data, "JSON")
        if is_qgc_plan(obj):
            return parse_qgc_plan(obj)
        if extension == ".plan":
            raise FenceError('QGC plan: the JSON has no "fileType": "Plan"; not a plan file')
        return parse_geojson(obj)
    if head.startswith(b"<"):
        return _xml(parse_xml(data, "XML"), "XML")
    text = data.decode("utf-8-sig", errors="replace")
    if extension == ".wkt" or looks_like_wkt(text):
        return parse_wkt(text)
    if extension in (".json", ".geojson", ".plan"):
        raise FenceError(f"{extension[1:].upper()}: the file does not start with a JSON object")
    if extension in (".kml", ".xml", ".gml"):
        raise FenceError(f"{extension[1:].upper()}: the file does not start with an XML element")
    return parse_csv(data)


def _choose(
    parsed: Parsed, feature: str | int | None, limits: FenceLimits, simplify_m: float
) -> Fence:
    raw = select_polygon(parsed, feature)
    extra = list(parsed.warnings)
    if parsed.not_polygons:
        kinds = Counter(item.split(" (")[0] for item in parsed.not_polygons)
        extra.append(
            "ignored what is not a polygon: " + ", ".join(f"{n} {k}" for k, n in kinds.items())
        )
    if extra:
        raw = replace(raw, warnings=(*raw.warnings, *extra))
    try:
        return build_fence(raw, parsed.source_format, limits, simplify_m)
    except (GeoError, shapely.errors.GEOSException) as error:
        # Validation screens for what these raise on; keep the one documented error type anyway.
        raise FenceError(f"{raw.where}: the geometry cannot be used ({error})") from None


def _check_size(data: bytes, limits: FenceLimits) -> None:
    """Refuse a file over the size limit before anything reads it.

    Examples
    --------
    >>> _check_size(b"POLYGON", FenceLimits(max_bytes=4))
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: the file is 7 bytes, more than the limit of 4 bytes
    """
    if len(data) > limits.max_bytes:
        raise FenceError(
            f"the file is {len(data)} bytes, more than the limit of {limits.max_bytes} bytes"
        )


def load_fence(
    data: bytes,
    filename: str,
    *,
    feature: str | int | None = None,
    simplify_m: float = 0.0,
    limits: FenceLimits = FenceLimits(),  # noqa: B008 - frozen, so one shared default is safe
) -> Fence:
    """Read, select and validate one fence from a file's bytes.

    Examples
    --------
    >>> wkt = b"POLYGON ((5 52, 5.001 52, 5.001 52.001, 5 52.001, 5 52))"
    >>> fence = load_fence(wkt, "north.wkt")
    >>> fence.source_format, len(fence.exterior), round(fence.area_ha(), 2)
    ('wkt', 4, 0.76)
    >>> load_fence(b"POINT (5 52)", "p.wkt")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: p.wkt: WKT: no polygon found, only POINT (WKT line 1, ...
    """
    if not isinstance(data, bytes | bytearray | memoryview):
        raise FenceError(f"{filename}: expected the file's bytes, got {type(data).__name__}")
    data = bytes(data)
    try:
        _check_size(data, limits)
        if not data.strip():
            raise FenceError("the file is empty")
        return _choose(_parse(data, filename, limits), feature, limits, simplify_m)
    except FenceError as error:
        raise FenceError(f"{filename}: {error}") from None


def fence_from_geojson(
    obj: object,
    *,
    feature: str | int | None = None,
    simplify_m: float = 0.0,
    limits: FenceLimits = FenceLimits(),  # noqa: B008 - frozen, so one shared default is safe
) -> Fence:
    """Validate one fence from an already parsed GeoJSON object (or a QGC plan object).

    Examples
    --------
    >>> ring = [[5.0, 52.0], [5.001, 52.0], [5.001, 52.001], [5.0, 52.0]]
    >>> fence_from_geojson({"type": "Polygon", "coordinates": [ring]}).exterior[0]
    GeoPoint(lat_deg=52.0, lon_deg=5.0, alt_m=0.0)
    """
    parsed = parse_qgc_plan(obj) if is_qgc_plan(obj) else parse_geojson(obj)  # type: ignore[arg-type]
    return _choose(parsed, feature, limits, simplify_m)


def list_features(data: bytes, filename: str, *, limits: FenceLimits = FenceLimits()) -> list[str]:  # noqa: B008
    """Selectors of the file's polygons: names where unique, else ``#<index>``.

    Examples
    --------
    >>> list_features(b"POLYGON ((5 52, 5.001 52, 5 52.001, 5 52))", "a.wkt")
    ['#0']
    """
    try:
        _check_size(data, limits)
        return selectors(_parse(bytes(data), filename, limits).polygons)
    except FenceError as error:
        raise FenceError(f"{filename}: {error}") from None
