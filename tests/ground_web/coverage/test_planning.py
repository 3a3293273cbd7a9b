"""Planning over fences in WGS84: the layer the CLI, REST API and demo call."""

from __future__ import annotations

import itertools
import json
import math

import pytest
from shapely.geometry import LineString, Point

from ground_web.coverage import CoverageError
from ground_web.fences import fence_from_geojson
from ground_web.planning import PlanRequest, plan_fence
from shared.geo import GeoPoint
from shared.messages import FlightStyle

from ._fields import real_fence

POND_FIELD = ("fields2cover.geojson", "f2c_ee_field_130")


def test_turning_points_are_the_enu_plan_in_wgs84() -> None:
    fence = real_fence(*POND_FIELD)
    geo = plan_fence(fence, PlanRequest(width_m=4.0, bearing_deg=30.0))
    frame = fence.frame()
    assert len(geo.turning_points) == len(geo.plan.turning_points_enu_m)
    for point, (east, north) in zip(geo.turning_points, geo.plan.turning_points_enu_m, strict=True):
        e, n, _ = frame.point_to_enu(point)
        assert math.hypot(e - east, n - north) < 1e-6
    field = fence.polygon_enu()
    path = LineString(geo.plan.turning_points_enu_m)
    assert field.buffer(1e-6).covers(path)


def test_the_json_object_has_the_agreed_shape_and_is_strict_json() -> None:
    request = PlanRequest(width_m=6.0, auto=True, flight_style=FlightStyle.REST_TO_REST)
    geo = plan_fence(real_fence(*POND_FIELD), request)
    doc = json.loads(json.dumps(geo.to_json_dict(), allow_nan=False))
    assert {"turning_points", "segments", "metrics", "direction_bearing_deg"} <= doc.keys()
    assert set(doc["turning_points"][0]) == {"lat", "lon"}
    assert len(doc["segments"]) == len(doc["turning_points"]) - 1
    assert {s["kind"] for s in doc["segments"]} == {"line", "connection"}
    assert all(s["duration_s"] > 0 and s["length_m"] > 0 for s in doc["segments"])
    m = doc["metrics"]
    for key in ("lines", "line_length_m", "connection_length_m", "area_ha", "coverage_fraction",
                "flight_time_s", "rate_ha_h"):  # fmt: skip
        assert isinstance(m[key], int | float), key
    assert m["flight_time_s"] == pytest.approx(sum(s["duration_s"] for s in doc["segments"]))
    assert m["area_ha"] == pytest.approx(1.9629, abs=0.01)


def test_path_geojson_runs_of_lines_and_connections() -> None:
    geo = plan_fence(real_fence(*POND_FIELD), PlanRequest(width_m=4.0, bearing_deg=0.0))
    fc = geo.path_geojson()
    assert fc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in fc["features"]]
    assert all(a != b for a, b in itertools.pairwise(kinds))
    total = sum(len(f["geometry"]["coordinates"]) - 1 for f in fc["features"])
    assert total == len(geo.plan.segments)
    first = fc["features"][0]["geometry"]["coordinates"][0]
    assert first == [geo.turning_points[0].lon_deg, geo.turning_points[0].lat_deg]


def test_the_start_is_the_line_end_nearest_the_uav() -> None:
    fence = real_fence(*POND_FIELD)
    frame = fence.frame()
    far_corner = max(fence.exterior, key=lambda p: p.lat_deg)
    geo = plan_fence(fence, PlanRequest(width_m=4.0, bearing_deg=0.0, start=far_corner))
    e, n, _ = frame.point_to_enu(far_corner)
    first = geo.plan.turning_points_enu_m[0]
    others = [
        p for s in geo.plan.segments if s.kind == "line" for p in (s.start_enu_m, s.end_enu_m)
    ]
    assert math.dist(first, (e, n)) <= min(math.dist(p, (e, n)) for p in others) + 1e-9


def test_the_margin_is_kept_in_metres_on_the_ground() -> None:
    fence = real_fence(*POND_FIELD)
    geo = plan_fence(fence, PlanRequest(width_m=4.0, bearing_deg=0.0, margin_m=2.0))
    field = fence.polygon_enu()
    assert not geo.plan.warnings
    for xy in geo.plan.turning_points_enu_m:
        assert field.boundary.distance(Point(xy)) >= 2.0 - 1e-6


def test_a_fence_across_the_antimeridian_plans_in_metres() -> None:
    ring = [[179.9995, 10.0], [-179.9995, 10.0], [-179.9995, 10.0008], [179.9995, 10.0008]]
    fence = fence_from_geojson({"type": "Polygon", "coordinates": [[*ring, ring[0]]]})
    geo = plan_fence(fence, PlanRequest(width_m=5.0, bearing_deg=90.0))
    assert geo.plan.metrics.area_ha == pytest.approx(0.97, abs=0.02)
    assert geo.plan.metrics.lines == 18
    assert all(abs(p.lon_deg) > 179.999 for p in geo.turning_points)


@pytest.mark.parametrize(
    ("request_", "match"),
    [
        (PlanRequest(width_m=4.0, bearing_deg=10.0, auto=True), "only one of"),
        (PlanRequest(width_m=4.0, bearing_deg=10.0, direction_xy=(1.0, 0.0)), "only one of"),
        (PlanRequest(width_m=-4.0, bearing_deg=10.0), "width_m must be positive"),
        (PlanRequest(width_m=4.0, direction_xy=(0.0, 0.0)), "zero length"),
        (PlanRequest(width_m=4.0, mode="paper", margin_m=1.0), "no margin"),
    ],
)
def test_bad_requests_say_what_is_wrong(request_: PlanRequest, match: str) -> None:
    with pytest.raises(CoverageError, match=match):
        plan_fence(real_fence(*POND_FIELD), request_)


def test_no_direction_means_auto() -> None:
    fence = real_fence(*POND_FIELD)
    implicit = plan_fence(fence, PlanRequest(width_m=6.0))
    explicit = plan_fence(fence, PlanRequest(width_m=6.0, auto=True))
    assert implicit.plan.direction_bearing_deg == explicit.plan.direction_bearing_deg
    assert GeoPoint(0.0, 0.0) != implicit.turning_points[0]
