"""QGroundControl ``.plan`` files: survey polygons of the mission and geofence polygons.

Candidates are the polygons of ``survey`` complex items and the geofence's inclusion polygons
(version 2 ``polygons`` list, or the version 1 single ``polygon``). An exclusion polygon that lies
inside a candidate becomes one of its holes, so the plan keeps clear of it. Vertices are
``[lat, lon]`` pairs, rings open.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import shapely

from .model import FenceError, RawPolygon, RawRing
from .parsed import Parsed, parse_ring
from .text import quoted

__all__ = ["is_qgc_plan", "parse_qgc_plan"]


def is_qgc_plan(obj: object) -> bool:
    """True for a QGroundControl plan document.

    Examples
    --------
    >>> is_qgc_plan({"fileType": "Plan"}), is_qgc_plan({"type": "Feature"})
    (True, False)
    """
    return isinstance(obj, Mapping) and obj.get("fileType") == "Plan"


def _ring(value: object, where: str) -> RawRing:
    return parse_ring(value, where, lon_first=False)


def _raw(name: str, ring: RawRing, props: dict[str, Any]) -> RawPolygon:
    return RawPolygon(
        name=name,
        exterior=ring,
        holes=[],
        where=f"QGC plan {quoted(name)}",
        properties=props,
        closed_rings=False,
        axis_order="lat, lon",
    )


def _fence_polygons(fence: Mapping[str, Any]) -> list[tuple[bool, object]]:
    polygons: list[tuple[bool, object]] = []
    listed = fence.get("polygons")
    if isinstance(listed, list):
        for entry in listed:
            if not isinstance(entry, Mapping):
                raise FenceError("QGC plan geoFence: each polygons entry must be an object")
            polygons.append((bool(entry.get("inclusion", True)), entry.get("polygon")))
    if isinstance(fence.get("polygon"), list) and fence["polygon"]:  # version 1
        polygons.append((True, fence["polygon"]))
    return polygons


def _inside(outer: RawRing, inner: RawRing) -> bool:
    # Degrees are fine for containment of field-sized rings: it is a topological test.
    shell = shapely.Polygon([(lon, lat) for lat, lon in outer])
    return bool(
        shell.is_valid and shell.contains(shapely.Polygon([(lon, lat) for lat, lon in inner]))
    )


def parse_qgc_plan(obj: Mapping[str, Any]) -> Parsed:
    """Survey and inclusion-geofence polygons of a QGC plan.

    Examples
    --------
    >>> plan = {"fileType": "Plan", "mission": {"items": [{"type": "ComplexItem",
    ...     "complexItemType": "survey", "polygon": [[52, 5], [52, 5.001], [52.001, 5.001]]}]}}
    >>> parse_qgc_plan(plan).polygons[0].name
    'survey 1'
    """
    out = Parsed("qgc_plan")
    mission = obj.get("mission")
    items = mission.get("items") if isinstance(mission, Mapping) else None
    surveys = 0
    for item in items if isinstance(items, list) else []:
        if not isinstance(item, Mapping) or item.get("type") != "ComplexItem":
            continue
        kind = item.get("complexItemType")
        if kind == "survey":
            surveys += 1
            name = f"survey {surveys}"
            out.polygons.append(_raw(name, _ring(item.get("polygon"), f"QGC plan {name}"), {}))
        else:
            out.not_polygons.append(f"{kind} complex item (QGC plan mission)")
    fence = obj.get("geoFence")
    exclusions: list[tuple[str, RawRing]] = []
    if isinstance(fence, Mapping):
        n_in = n_out = 0
        for inclusion, polygon in _fence_polygons(fence):
            if inclusion:
                n_in += 1
                name = f"geofence inclusion {n_in}"
                out.polygons.append(_raw(name, _ring(polygon, f"QGC plan {name}"), {}))
            else:
                n_out += 1
                name = f"geofence exclusion {n_out}"
                exclusions.append((name, _ring(polygon, f"QGC plan {name}")))
        circles = fence.get("circles")
        for _ in circles if isinstance(circles, list) else []:
            out.not_polygons.append("circle (QGC plan geofence)")
    for name, ring in exclusions:
        hosts = [
            k for k, p in enumerate(out.polygons) if len(ring) >= 3 and _inside(p.exterior, ring)
        ]
        for k in hosts:
            host = out.polygons[k]
            out.polygons[k] = replace(
                host,
                holes=[*host.holes, ring],
                warnings=(*host.warnings, f"QGC plan {name} is inside {host.name}: used as a hole"),
            )
        if not hosts:
            out.warnings.append(
                f"QGC plan {name} is not inside any survey or inclusion polygon: ignored"
            )
    return out
