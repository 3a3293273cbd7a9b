"""ISO 11783-10 (ISOXML) task data: the field boundaries of partfields (``PFD``).

A field boundary is a ``PLN`` of type 1 (PolygonType "boundary"; type 9 "mainfield" when there is
no type 1) directly under a ``PFD``. Its
``LSG`` children of type 1 are exterior rings, type 2 interior rings (holes). Each ``PNT`` has
``C`` = north (latitude) and ``D`` = east (longitude) in WGS84 decimal degrees. Guidance lines,
headlands and other polygon types are not fences and are skipped. Partfields may live in external
files (``XFR`` references, e.g. ``PFD00000.XML``); a resolver callback supplies them when the
whole TASKDATA folder was uploaded as a zip.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import Any

import shapely

from .model import FenceError, RawPolygon, RawRing
from .parsed import Parsed, to_float
from .text import quoted
from .xmlsafe import Element, children, local_name

__all__ = ["parse_isoxml"]

_ROOTS = {"ISO11783_TaskData", "XFC"}
_PLN_BOUNDARY = "1"
_PLN_MAINFIELD = "9"
_PLN_OBSTACLES = {"3", "4", "6"}
_LSG_EXTERIOR = "1"
_LSG_INTERIOR = "2"

Resolver = Callable[[str], Element | None]


def _ring(lsg: Element, where: str) -> RawRing:
    points = list(children(lsg, "PNT"))
    ring: RawRing = []
    for i, pnt in enumerate(points, start=1):
        at = f"{where}, PNT {i} of {len(points)}"
        lat, lon = pnt.get("C"), pnt.get("D")
        if lat is None or lon is None:
            raise FenceError(f"{at}: needs attributes C (latitude) and D (longitude)")
        ring.append((to_float(lat, f"{at}, attribute C"), to_float(lon, f"{at}, attribute D")))
    return ring


def _contains(outer: RawRing, inner: RawRing) -> bool:
    shell = shapely.Polygon([(lon, lat) for lat, lon in outer])
    point = shapely.Point(inner[0][1], inner[0][0])
    return bool(shell.is_valid and shell.covers(point))


def _partfield(pfd: Element, index: int, out: Parsed) -> None:
    name = pfd.get("C") or pfd.get("A")
    label = f"ISOXML PFD #{index}" + (f" {quoted(name)}" if name else "")
    exteriors: list[tuple[str, RawRing]] = []
    interiors: list[tuple[str, RawRing]] = []
    polygons = list(children(pfd, "PLN"))
    types = [pln.get("A") for pln in polygons]
    # The partfield boundary; some software only writes the "mainfield" polygon.
    wanted = _PLN_BOUNDARY if _PLN_BOUNDARY in types else _PLN_MAINFIELD
    if wanted == _PLN_MAINFIELD and wanted in types:
        out.warnings.append(
            f"{label}: no boundary polygon (PLN type 1); used the mainfield (type 9)"
        )
    obstacles = sum(t in _PLN_OBSTACLES for t in types)
    if obstacles:
        out.warnings.append(
            f"{label}: {obstacles} water, building or obstacle polygons (PLN types 3, 4, 6) are "
            "not part of the fence; check they are clear of the flight altitude"
        )
    for p, pln in enumerate(polygons, start=1):
        if pln.get("A") != wanted:
            continue
        for s, lsg in enumerate(children(pln, "LSG"), start=1):
            where = f"{label}, PLN {p}, LSG {s}"
            if lsg.get("A") == _LSG_EXTERIOR:
                exteriors.append((where, _ring(lsg, where)))
            elif lsg.get("A") == _LSG_INTERIOR:
                interiors.append((where, _ring(lsg, where)))
    props: dict[str, Any] = {"isoxml_partfield_id": pfd.get("A")}
    with contextlib.suppress(ValueError):  # informative only: never blocks the boundary
        props["declared_area_m2"] = float(pfd.get("D", ""))
    if not exteriors:
        out.not_polygons.append(f"partfield without a boundary polygon ({label})")
    for k, (where, exterior) in enumerate(exteriors, start=1):
        holes = [
            ring
            for _, ring in interiors
            if ring and (len(exteriors) == 1 or _contains(exterior, ring))
        ]
        many = len(exteriors) > 1
        out.polygons.append(
            RawPolygon(
                name=f"{name} part {k}" if many and name else name,
                exterior=exterior,
                holes=holes,
                where=where if many else label,
                properties=props,
                closed_rings=False,
                axis_order="lat (C), lon (D)",
            )
        )


def parse_isoxml(root: Element, resolve: Resolver | None = None) -> Parsed:
    """Boundary polygons of all partfields, from TASKDATA.XML or an external ``PFD*.XML``.

    Examples
    --------
    >>> from .xmlsafe import parse_xml
    >>> doc = b'''<ISO11783_TaskData><PFD A="PFD1" C="North"><PLN A="1"><LSG A="1">
    ... <PNT A="2" C="52.0" D="5.0"/><PNT A="2" C="52.0" D="5.001"/><PNT A="2" C="52.001" D="5.0"/>
    ... </LSG></PLN></PFD></ISO11783_TaskData>'''
    >>> polygon = parse_isoxml(parse_xml(doc, "ISOXML")).polygons[0]
    >>> polygon.name, polygon.exterior[1]
    ('North', (52.0, 5.001))
    """
    if local_name(root.tag) not in _ROOTS:
        raise FenceError(
            f"ISOXML: the root element is <{local_name(root.tag)}>, not <ISO11783_TaskData>"
        )
    out = Parsed("isoxml")
    documents = [root]
    missing: list[str] = []
    for xfr in children(root, "XFR"):
        file_name = f"{xfr.get('A', '')}.XML"
        external = resolve(file_name) if resolve is not None else None
        if external is None:
            missing.append(file_name)
        else:
            documents.append(external)
    partfields = [pfd for doc in documents for pfd in children(doc, "PFD")]
    for index, pfd in enumerate(partfields):
        _partfield(pfd, index, out)
    if not partfields and missing:
        raise FenceError(
            f"ISOXML: TASKDATA.XML keeps its partfields in external files ({', '.join(missing)}); "
            "upload those files, or the whole TASKDATA folder as a .zip"
        )
    if missing:
        out.warnings.append(f"ISOXML: external files not supplied, skipped: {', '.join(missing)}")
    return out
