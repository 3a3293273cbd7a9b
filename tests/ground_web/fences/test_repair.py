"""Quiet repairs (each with a warning line) and the optional simplification in metres."""

from __future__ import annotations

import json

import pytest
import shapely

from ground_web.fences import fence_from_geojson, load_fence
from shared.geo import GeoPoint, LocalFrame

from .conftest import REAL_FIELDS
from .test_bad_inputs import SQUARE, collection, feature, polygon, ring_m


def test_open_ring_is_closed_with_a_warning() -> None:
    fence = fence_from_geojson(polygon(SQUARE[:-1]))
    assert len(fence.exterior) == 4
    assert fence.warnings == ("GeoJSON geometry, exterior: ring was not closed; closed it",)


def test_closing_vertex_is_dropped_silently() -> None:
    fence = fence_from_geojson(polygon(SQUARE))
    assert len(fence.exterior) == 4 and fence.warnings == ()


def test_consecutive_duplicates_are_dropped_with_a_count() -> None:
    a, b, c, d, _ = SQUARE
    fence = fence_from_geojson(polygon([a, a, b, b, b, c, d, a, a]))
    assert len(fence.exterior) == 4
    assert any("exterior: dropped 4 repeated consecutive vertices" in w for w in fence.warnings)


def test_winding_is_fixed_both_ways() -> None:
    clockwise_exterior = list(reversed(SQUARE))
    counter_clockwise_hole = ring_m((20, 20), (40, 20), (40, 40), (20, 40))
    fence = fence_from_geojson(polygon(clockwise_exterior, counter_clockwise_hole))
    assert fence.polygon_enu().exterior.is_ccw
    assert not fence.polygon_enu().interiors[0].is_ccw
    assert any("exterior: ring was clockwise; reversed it" in w for w in fence.warnings)
    assert any("hole 1: ring was counter-clockwise; reversed it" in w for w in fence.warnings)
    assert fence.area_ha() == pytest.approx((100 * 100 - 20 * 20) / 1e4, rel=1e-3)


def test_repaired_fence_keeps_the_file_coordinates() -> None:
    fence = fence_from_geojson(polygon(list(reversed(SQUARE))))
    given = {(lat, lon) for lon, lat in SQUARE}
    assert {(p.lat_deg, p.lon_deg) for p in fence.exterior} == given


def _enu(frame: LocalFrame, ring: tuple[GeoPoint, ...]) -> list[tuple[float, float]]:
    east, north = frame.to_enu([p.lat_deg for p in ring], [p.lon_deg for p in ring])
    return list(zip(east.tolist(), north.tolist(), strict=True))


@pytest.mark.parametrize("name", ["fiboa_india_10k_56", "fiboa_nl_67", "f2c_ee_field_130"])
def test_simplify_drops_near_collinear_vertices_and_keeps_holes(name: str) -> None:
    field = next(f for f in REAL_FIELDS if f.name == name)
    full = load_fence(field.data(), field.file, feature=name)
    simple = load_fence(field.data(), field.file, feature=name, simplify_m=0.3)
    assert simple.vertex_count() < full.vertex_count()
    assert len(simple.holes) == len(full.holes)
    assert simple.polygon_enu().is_valid
    assert simple.area_ha() == pytest.approx(full.area_ha(), rel=0.005)
    # Every original vertex within the tolerance of the simplified boundary, in metres.
    frame = full.frame()
    simplified = shapely.Polygon(
        _enu(frame, simple.exterior), [_enu(frame, h) for h in simple.holes]
    )
    vertices = shapely.points(shapely.get_coordinates(full.polygon_enu()))
    assert shapely.distance(vertices, simplified.boundary).max() <= 0.3 + 1e-9
    kept = {(p.lat_deg, p.lon_deg) for p in simple.exterior}
    assert kept <= {(p.lat_deg, p.lon_deg) for p in full.exterior}  # a subset, not moved points
    warning = next(w for w in simple.warnings if "simplified" in w)
    assert f"{full.vertex_count()} -> {simple.vertex_count()} vertices" in warning


def test_simplify_never_removes_a_small_hole() -> None:
    tiny_hole = ring_m((50, 50), (50.5, 50), (50.5, 50.5), (50, 50.5))
    data = collection(feature(polygon(SQUARE, list(reversed(tiny_hole)))))
    fence = load_fence(data, "f.geojson", simplify_m=5.0)
    assert len(fence.holes) == 1


def test_simplify_that_removes_nothing_says_nothing() -> None:
    # A square has no near-collinear vertex: no "4 -> 4 vertices" line.
    fence = load_fence(collection(feature(polygon(SQUARE))), "f.geojson", simplify_m=0.3)
    assert len(fence.exterior) == 4
    assert not [w for w in fence.warnings if "simplif" in w], fence.warnings


def test_simplify_zero_changes_nothing() -> None:
    field = REAL_FIELDS[1]
    a = load_fence(field.data(), field.file, feature=field.name)
    b = load_fence(field.data(), field.file, feature=field.name, simplify_m=0.0)
    assert a == b


def test_antimeridian_field_stays_small() -> None:
    ring = [[179.9995, -16.0], [-179.9995, -16.0], [-179.9995, -15.999], [179.9995, -15.999]]
    fence = fence_from_geojson(polygon([*ring, ring[0]]))
    width_m = fence.polygon_enu().bounds[2] - fence.polygon_enu().bounds[0]
    assert width_m == pytest.approx(107, rel=0.01)
    assert fence.area_ha() == pytest.approx(fence.polygon_enu().area / 1e4, rel=1e-3)
    assert json.loads(json.dumps(fence.to_geojson()))["geometry"]["type"] == "Polygon"
