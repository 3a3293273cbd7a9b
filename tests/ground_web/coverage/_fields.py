"""The 25 real fields of ``tests/data/fields`` as fences, random test polygons, and the checks
every flyable plan passes."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

from hypothesis import strategies as st
from shapely.geometry import LineString, MultiPoint, Point, Polygon

from ground_web.coverage import CoveragePlan
from ground_web.fences import Fence, load_fence

FIELDS_DIR = Path(__file__).resolve().parents[2] / "data" / "fields"
FIELD_FILES = ("fields2cover.geojson", "fiboa_cli.geojson", "isoxml_py.geojson")


def field_names() -> list[tuple[str, str]]:
    """(file name, feature name) of every real field."""
    out: list[tuple[str, str]] = []
    for name in FIELD_FILES:
        doc = json.loads((FIELDS_DIR / name).read_text(encoding="utf-8"))
        out.extend((name, f["properties"]["name"]) for f in doc["features"])
    return out


@cache
def real_fence(file_name: str, feature: str) -> Fence:
    """One real field, loaded the way users load it."""
    return load_fence((FIELDS_DIR / file_name).read_bytes(), file_name, feature=feature)


def _star(
    radii: list[float], angles: list[float], cx: float = 0.0, cy: float = 0.0
) -> list[tuple[float, float]]:
    order = sorted(range(len(angles)), key=lambda i: angles[i])
    return [
        (cx + radii[i] * math.cos(angles[i]), cy + radii[i] * math.sin(angles[i])) for i in order
    ]


@st.composite
def star_polygons(draw: st.DrawFn, holes: bool = True) -> Polygon:
    """Star-shaped fields (often concave), 40-300 m across, with up to two square holes."""
    n = draw(st.integers(5, 24))
    size = draw(st.floats(20.0, 150.0))
    # Gaps between vertex angles of at least ~3 degrees: sharp corners, but no zero-width spikes.
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    spin = draw(st.floats(0.0, 2 * math.pi))
    scale = 2 * math.pi / sum(gaps)
    angles = [spin + scale * sum(gaps[:i]) for i in range(n)]
    radii = draw(st.lists(st.floats(0.35 * size, size), min_size=n, max_size=n))
    outer = Polygon(_star(radii, angles))
    if not outer.is_valid or outer.area < 0.05 * size * size:
        outer = outer.convex_hull
    rings: list[list[tuple[float, ...]]] = []
    if holes:
        for _ in range(draw(st.integers(0, 2))):
            r = draw(st.floats(2.0, 0.15 * size))
            cx = draw(st.floats(-0.5 * size, 0.5 * size))
            cy = draw(st.floats(-0.5 * size, 0.5 * size))
            turn = draw(st.floats(0.0, math.pi / 2))
            hole = Polygon(_star([r] * 4, [turn + k * math.pi / 2 for k in range(4)], cx, cy))
            if outer.buffer(-2.0).contains(hole) and all(
                hole.distance(Polygon(h)) > 2.0 for h in rings
            ):
                rings.append(list(hole.exterior.coords))
    return Polygon(outer.exterior.coords, rings)


@st.composite
def convex_polygons(draw: st.DrawFn) -> Polygon:
    """Convex fields: the hull of random points, 30-300 m across."""
    size = draw(st.floats(15.0, 150.0))
    pts = draw(
        st.lists(st.tuples(st.floats(-size, size), st.floats(-size, size)), min_size=3, max_size=30)
    )
    # Surveyed to the millimetre: GEOS's hull of points a few 1e-142 m apart can keep a
    # reflex vertex (seen with (0, 0), (-3.8e-142, 0) and (0, 1.2e-229) among the points).
    hull = MultiPoint([(round(x, 3), round(y, 3)) for x, y in pts]).convex_hull
    if not isinstance(hull, Polygon) or hull.area < 0.05 * size * size:
        hull = Polygon([(-size, -size), (size, -size), (size, size), (-size, size)])
    return hull


def assert_flyable(field: Polygon, plan: CoveragePlan, margin_m: float) -> None:
    """The path stays inside the fence, clear of the holes, and (unless the plan warns that it
    cannot) every turning point keeps the margin from the fence."""
    path = LineString(plan.turning_points_enu_m)
    assert path.difference(field.buffer(1e-6)).length <= 1e-6
    for ring in field.interiors:
        assert path.intersection(Polygon(ring)).length <= 1e-6
    if not plan.warnings:
        for xy in plan.turning_points_enu_m:
            assert field.boundary.distance(Point(xy)) >= margin_m - 1e-6
