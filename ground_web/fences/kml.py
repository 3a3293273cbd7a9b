"""KML (Google Earth, QGIS, most farm apps' "export to Google Earth") and KMZ.

Every Polygon inside a Placemark is a candidate, also inside MultiGeometry; the Placemark's
``name`` names it. Coordinates are ``lon,lat[,alt]`` tuples separated by whitespace.
"""

from __future__ import annotations

import re
from typing import Any

from .model import FenceError, FenceLimits, RawPolygon, RawRing
from .parsed import Parsed, to_float
from .text import quoted
from .xmlsafe import Element, children, local_name, text_of
from .zipsafe import SafeZip

__all__ = ["kml_from_kmz", "parse_kml"]

_NON_POLYGONS = {"Point", "LineString", "Track", "MultiTrack", "Model"}
_COMMA = re.compile(r"\s*,\s*")


def _coordinates(text: str | None, where: str) -> RawRing:
    if text is None:
        raise FenceError(f"{where}: the LinearRing has no <coordinates>")
    ring: RawRing = []
    tuples = _COMMA.sub(",", text.strip()).split()
    for i, item in enumerate(tuples, start=1):
        parts = item.split(",")
        at = f"{where}, vertex {i} of {len(tuples)}"
        if len(parts) < 2:
            raise FenceError(f"{at}: expected 'lon,lat[,alt]', got {item!r:.60}")
        ring.append((to_float(parts[1], at), to_float(parts[0], at)))
    return ring


def _ring(boundary: Element, where: str) -> list[RawRing]:
    rings = [
        _coordinates(next((c.text for c in children(lr, "coordinates")), None), where)
        for lr in children(boundary, "LinearRing")
    ]
    if not rings:
        raise FenceError(f"{where}: the boundary has no <LinearRing>")
    return rings


def _polygon(polygon: Element, name: str | None, where: str, props: dict[str, Any]) -> RawPolygon:
    outers = [
        o for b in children(polygon, "outerBoundaryIs") for o in _ring(b, f"{where}, exterior")
    ]
    if len(outers) != 1:
        raise FenceError(
            f"{where}: a Polygon needs exactly one <outerBoundaryIs>, got {len(outers)}"
        )
    inners: list[RawRing] = []
    for boundary in children(polygon, "innerBoundaryIs"):
        for ring in _ring(boundary, f"{where}, hole {len(inners) + 1}"):
            inners.append(ring)
    return RawPolygon(name=name, exterior=outers[0], holes=inners, where=where, properties=props)


def _extended_data(placemark: Element) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for element in placemark.iter():
        tag = local_name(element.tag)
        if tag == "Data" and element.get("name"):
            props[str(element.get("name"))] = text_of(element, "value")
        elif tag == "SimpleData" and element.get("name"):
            props[str(element.get("name"))] = (element.text or "").strip()
    description = text_of(placemark, "description")
    if description:
        props.setdefault("description", description)
    return props


def _geometries(element: Element) -> list[Element]:
    """Geometry elements of a Placemark, MultiGeometry members flattened, in order."""
    found: list[Element] = []
    stack = [child for child in reversed(list(element))]
    while stack:
        node = stack.pop()
        tag = local_name(node.tag)
        if tag == "MultiGeometry":
            stack.extend(reversed(list(node)))
        elif tag == "Polygon" or tag in _NON_POLYGONS or tag == "LinearRing":
            found.append(node)
    return found


def parse_kml(root: Element) -> Parsed:
    """Every Polygon of every Placemark in a KML document.

    Examples
    --------
    >>> from .xmlsafe import parse_xml
    >>> doc = b'''<kml xmlns="http://www.opengis.net/kml/2.2"><Placemark><name>North</name>
    ... <Polygon><outerBoundaryIs><LinearRing><coordinates>5,52 5.001,52 5.001,52.001 5,52
    ... </coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>'''
    >>> polygon = parse_kml(parse_xml(doc, "KML")).polygons[0]
    >>> polygon.name, polygon.exterior[:2]
    ('North', [(52.0, 5.0), (52.0, 5.001)])
    """
    if local_name(root.tag) != "kml":
        raise FenceError(f"KML: the root element is <{local_name(root.tag)}>, not <kml>")
    out = Parsed("kml")
    placemarks = [e for e in root.iter() if local_name(e.tag) == "Placemark"]
    for index, placemark in enumerate(placemarks):
        name = text_of(placemark, "name")
        label = f"KML Placemark #{index}" + (f" {quoted(name)}" if name else "")
        geometries = _geometries(placemark)
        polygons = [g for g in geometries if local_name(g.tag) == "Polygon"]
        props = _extended_data(placemark)
        for k, geometry in enumerate(polygons, start=1):
            many = len(polygons) > 1
            part_name = f"{name} part {k}" if many and name else name
            where = f"{label}, Polygon {k}" if many else label
            out.polygons.append(_polygon(geometry, part_name, where, props))
        for geometry in geometries:
            if local_name(geometry.tag) != "Polygon":
                out.not_polygons.append(f"{local_name(geometry.tag)} ({label})")
    return out


def kml_from_kmz(data: bytes, limits: FenceLimits) -> bytes:
    """The main KML document of a KMZ archive (``doc.kml``, else the first ``.kml``).

    Examples
    --------
    >>> import io, zipfile
    >>> buffer = io.BytesIO()
    >>> with zipfile.ZipFile(buffer, "w") as archive:
    ...     archive.writestr("images/a.kml", "<kml>a</kml>")
    ...     archive.writestr("doc.kml", "<kml>main</kml>")
    >>> kml_from_kmz(buffer.getvalue(), FenceLimits())
    b'<kml>main</kml>'
    """
    archive = SafeZip.open(data, "KMZ", limits)
    kml_names = [n for n in archive.names() if n.lower().endswith(".kml")]
    if not kml_names:
        raise FenceError(
            f"KMZ: the archive holds no .kml document (members: {archive.names()[:10]})"
        )
    main = next((n for n in kml_names if n.lower() == "doc.kml"), None)
    top_level = [n for n in kml_names if "/" not in n]
    return archive.read(main or (top_level or kml_names)[0])
