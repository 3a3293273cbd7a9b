"""GML 2 and 3 polygons (cadastral and parcel exports), in geographic coordinates.

Axis order follows the ``srsName`` (inherited from ancestors): the URN and ``/def/crs/EPSG/0/``
forms mean the EPSG axis order, latitude first; the short ``EPSG:4326`` and the
``epsg.xml#4326`` forms and CRS84 mean longitude first, as GIS software writes them. Without an
srsName, longitude first is assumed and said in a warning. ETRS89, NAD83, GDA and NZGD2000
coordinates are read as WGS84: their datums agree with WGS84 to about a metre, below what a
field boundary is surveyed to; a warning says so. Projected CRSs are refused with a clear message.
"""

from __future__ import annotations

import re
from collections import Counter

from .model import FenceError, RawPolygon, RawRing
from .parsed import Parsed, to_float
from .text import quoted
from .xmlsafe import Element, children, local_name

__all__ = ["looks_like_gml", "parse_gml"]

_GML_NS = "http://www.opengis.net/gml"
# Geographic CRSs whose datum matches WGS84 to about a metre (EPSG code -> name).
_GEOGRAPHIC = {
    4326: "WGS 84",
    4258: "ETRS89",
    4269: "NAD83",
    4283: "GDA94",
    7844: "GDA2020",
    4167: "NZGD2000",
    4937: "ETRS89 (3D)",
    4979: "WGS 84 (3D)",
}
_LAT_FIRST = re.compile(r"(?:urn:(?:x-)?ogc:def:crs:epsg:[^:]*:|/def/crs/epsg/0/)(\d+)$", re.I)
_LON_FIRST = re.compile(r"(?:^epsg:|epsg\.xml#)(\d+)$", re.I)
_CRS84 = re.compile(r"crs:?84$", re.I)
_NON_POLYGONS = {"Point", "LineString", "Curve", "MultiPoint", "MultiCurve", "MultiLineString"}


def looks_like_gml(root: Element) -> bool:
    """True if any element is in a GML namespace (GML 2, 3.1 or 3.2).

    Examples
    --------
    >>> from .xmlsafe import parse_xml
    >>> looks_like_gml(parse_xml(b'<a xmlns:g="http://www.opengis.net/gml/3.2"><g:Point/></a>', ""))
    True
    """
    return any(str(e.tag).startswith("{" + _GML_NS) for e in root.iter())


def _axis_order(srs: str | None, where: str, warnings: set[str]) -> bool:
    """True if coordinates come latitude first."""
    if srs is None:
        warnings.add("GML: no srsName; read coordinates as longitude, latitude (WGS84)")
        return False
    text = srs.strip()
    if _CRS84.search(text):
        return False
    lat_first = _LAT_FIRST.search(text)
    match = lat_first or _LON_FIRST.search(text)
    if match is None:
        raise FenceError(
            f"{where}: srsName {srs!r} is not a CRS this importer reads; use EPSG:4326"
        )
    code = int(match.group(1))
    if code not in _GEOGRAPHIC:
        raise FenceError(
            f"{where}: srsName {srs!r} is not a geographic latitude/longitude CRS; "
            "export the fence in EPSG:4326 (WGS84)"
        )
    if code not in (4326, 4979):
        warnings.add(
            f"GML: {_GEOGRAPHIC[code]} (EPSG:{code}) coordinates read as WGS84 "
            "(the datums agree to about a metre)"
        )
    return lat_first is not None


def _dimension(value: str | None, inherited: int, where: str) -> int:
    if value is None:
        return inherited
    if not value.strip().isdigit() or not 2 <= int(value) <= 4:
        raise FenceError(f"{where}: srsDimension must be 2, 3 or 4, got {value!r}")
    return int(value)


def _numbers(text: str, where: str) -> list[float]:
    return [to_float(v, where) for v in text.split()]


def _ring_coordinates(ring: Element, lat_first: bool, dim: int, where: str) -> RawRing:
    pairs: list[tuple[float, float]] = []
    for element in ring.iter():
        tag = local_name(element.tag)
        text = (element.text or "").strip()
        if tag == "coordinates":  # GML 2: "x,y x,y" (cs/ts attributes override)
            cs, ts = element.get("cs", ","), element.get("ts")
            for k, item in enumerate(text.split(ts) if ts else text.split(), start=1):
                parts = item.strip().split(cs)
                if len(parts) < 2:
                    raise FenceError(f"{where}, tuple {k}: expected 'x{cs}y', got {item!r:.60}")
                pairs.append((to_float(parts[0], where), to_float(parts[1], where)))
        elif tag == "posList":
            d = _dimension(element.get("srsDimension") or element.get("dimension"), dim, where)
            values = _numbers(text, where)
            if d < 2 or len(values) % d:
                raise FenceError(f"{where}: posList holds {len(values)} numbers, not pairs of {d}")
            pairs.extend((values[i], values[i + 1]) for i in range(0, len(values), d))
        elif tag == "pos":
            values = _numbers(text, where)
            if len(values) < 2:
                raise FenceError(f"{where}: <pos> needs two numbers, got {text!r:.60}")
            pairs.append((values[0], values[1]))
        elif tag == "coord":
            x, y = element.findtext("{*}X"), element.findtext("{*}Y")
            pairs.append((to_float(x, where), to_float(y, where)))
    if lat_first:
        return [(a, b) for a, b in pairs]
    return [(b, a) for a, b in pairs]


def _rings(
    polygon: Element, names: tuple[str, ...], lat_first: bool, dim: int, where: str
) -> list[RawRing]:
    rings: list[RawRing] = []
    for boundary_name in names:
        for boundary in children(polygon, boundary_name):
            label = (
                f"{where}, exterior"
                if boundary_name in ("exterior", "outerBoundaryIs")
                else f"{where}, hole {len(rings) + 1}"
            )
            for ring in boundary:
                rings.append(_ring_coordinates(ring, lat_first, dim, label))
    return rings


def _name_of(element: Element) -> str | None:
    for child in element:
        if local_name(child.tag) == "name" and (child.text or "").strip():
            return (child.text or "").strip()
    for key, value in element.attrib.items():
        if local_name(key) in ("id", "fid") and value.strip():
            return value.strip()
    return None


def parse_gml(root: Element) -> Parsed:
    """Every Polygon (or PolygonPatch) in a GML document.

    Examples
    --------
    >>> from .xmlsafe import parse_xml
    >>> doc = b'''<f xmlns:gml="http://www.opengis.net/gml" id="north"><gml:Polygon
    ... srsName="urn:ogc:def:crs:EPSG::4326"><gml:exterior><gml:LinearRing><gml:posList>
    ... 52 5 52 5.001 52.001 5.001 52 5</gml:posList></gml:LinearRing></gml:exterior>
    ... </gml:Polygon></f>'''
    >>> polygon = parse_gml(parse_xml(doc, "GML")).polygons[0]
    >>> polygon.name, polygon.exterior[1]
    ('north', (52.0, 5.001))
    """
    out = Parsed("gml")
    warnings: set[str] = set()
    skipped: Counter[str] = Counter()
    # Depth-first with inherited srsName, srsDimension and name; no recursion on deep files.
    stack: list[tuple[Element, str | None, int, str | None]] = [(root, None, 2, None)]
    count = 0
    while stack:
        element, srs, dim, name = stack.pop()
        srs = element.get("srsName") or srs
        dim = _dimension(element.get("srsDimension"), dim, f"GML <{local_name(element.tag)}>")
        tag = local_name(element.tag)
        if tag in ("Polygon", "PolygonPatch"):
            own = _name_of(element) or name
            count += 1
            where = f"GML Polygon #{count - 1}" + (f" {quoted(own)}" if own else "")
            lat_first = _axis_order(srs, where, warnings)
            outer = _rings(element, ("exterior", "outerBoundaryIs"), lat_first, dim, where)
            inner = _rings(element, ("interior", "innerBoundaryIs"), lat_first, dim, where)
            if len(outer) != 1:
                raise FenceError(
                    f"{where}: a Polygon needs exactly one exterior ring, got {len(outer)}"
                )
            out.polygons.append(
                RawPolygon(
                    name=own,
                    exterior=outer[0],
                    holes=inner,
                    where=where,
                    axis_order="lat, lon" if lat_first else "lon, lat",
                )
            )
            continue
        if tag in _NON_POLYGONS:
            skipped[tag] += 1
            continue
        inherited = _name_of(element) or name
        stack.extend((child, srs, dim, inherited) for child in reversed(list(element)))
    out.not_polygons.extend(f"{kind} (GML)" for kind, n in skipped.items() for _ in range(n))
    out.warnings.extend(sorted(warnings))
    return out
