"""A plan's flight style: stop-free against rest-to-rest on the paper's field, the turn area."""

from __future__ import annotations

from dataclasses import replace

import pytest
from shapely.geometry import Polygon

from ground_web.coverage import CoverageError
from ground_web.fences import Fence
from ground_web.flight_style import flight_figures, turn_area_enu
from ground_web.planning import MissionOptions, PlanRequest, mission_from_plan, plan_fence
from shared.geo import GeoPoint, LocalFrame
from shared.messages import FlightStyle
from shared.trajectory import Limits, velocity_reversal_bound_s

V, A = 8.0, 3.0


def _paper_field() -> Fence:
    """The paper's 24 m x 55 m field near 52 N (x east along the 55 m side)."""
    local = LocalFrame(GeoPoint(52.0, 5.0))
    corners = [(0.0, 0.0), (55.0, 0.0), (55.0, 24.0), (0.0, 24.0)]
    lats, lons = local.to_geo([c[0] for c in corners], [c[1] for c in corners])
    return Fence(exterior=tuple(GeoPoint(a, o) for a, o in zip(lats, lons, strict=True)))


@pytest.mark.parametrize(("width_m", "lines"), [(4.0, 6), (6.0, 4)])
def test_stop_free_on_the_paper_field_is_near_the_velocity_reversal_bound(
    width_m: float, lines: int
) -> None:
    fence = _paper_field()
    asked = PlanRequest(width_m=width_m, bearing_deg=90.0, v_max_m_s=V, a_max_m_s2=A)
    rest = plan_fence(fence, asked)
    free = plan_fence(fence, replace(asked, flight_style=FlightStyle.STOP_FREE, turn_margin_m=13.0))
    assert rest.plan.turning_points_enu_m == free.plan.turning_points_enu_m
    line_m = [s.length_m for s in free.plan.segments if s.kind == "line"]
    assert len(line_m) == lines
    bound_s = velocity_reversal_bound_s(line_m, lines - 1, Limits(V, A))
    assert free.flight is not None and rest.flight is not None
    run_s = free.flight.flight_time_s - sum(free.flight.segment_durations_s)  # run-up and -out
    coverage_s = free.flight.flight_time_s - run_s
    assert coverage_s <= 1.05 * bound_s
    assert free.flight.cruise_fraction == pytest.approx(1.0)
    assert rest.flight.cruise_fraction < 0.6
    assert coverage_s < 0.9 * rest.flight.flight_time_s
    doc = free.to_json_dict()
    assert doc["flight_style"] == "stop-free" and doc["turn_margin_m"] == 13.0
    assert doc["metrics"]["flight_time_s"] == pytest.approx(free.flight.flight_time_s)
    assert doc["metrics"]["cruise_fraction"] == pytest.approx(1.0)
    assert [s["duration_s"] for s in doc["segments"]] == list(free.flight.segment_durations_s)
    assert rest.to_json_dict()["metrics"]["flight_time_s"] == rest.plan.metrics.flight_time_s


def test_turns_that_leave_the_turn_area_are_refused_with_the_margin_they_need() -> None:
    fence = _paper_field()
    request = PlanRequest(width_m=6.0, bearing_deg=90.0, flight_style=FlightStyle.STOP_FREE)
    with pytest.raises(CoverageError, match=r"allow turn_margin_m of at least 9\.\d m"):
        plan_fence(fence, request)


def test_a_hole_in_the_way_of_a_turn_cannot_be_fixed_by_a_margin() -> None:
    field = Polygon(
        [(0, 0), (100, 0), (100, 20), (0, 20)], [[(45, 5), (55, 5), (55, 15), (45, 15)]]
    )
    points, kinds = [(0, 8), (44, 8), (44, 12), (0, 12)], ["line", "connection", "line"]
    with pytest.raises(CoverageError, match="a hole is in the way: fly rest-to-rest"):
        flight_figures(
            points, kinds, Limits(V, A), FlightStyle.STOP_FREE, field_enu=field,
            turn_margin_m=30.0,
        )  # fmt: skip
    rest = flight_figures(points, kinds, Limits(V, A), FlightStyle.REST_TO_REST, field_enu=field)
    assert rest.max_overshoot_m == 0.0
    area = turn_area_enu(field, 30.0)
    assert not area.contains(Polygon([(46, 6), (54, 6), (54, 14), (46, 14)]))


def test_the_mission_carries_the_flight_style_and_turn_margin() -> None:
    result = {
        "turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.0001, "lon": 5.0}],
        "segments": [{"kind": "line"}],
    }
    params = {"flight_style": "stop-free", "turn_margin_m": 14.0}
    mission = mission_from_plan(result, params, {}, MissionOptions("m-1", 1))
    assert mission.flight_style is FlightStyle.STOP_FREE and mission.turn_margin_m == 14.0
    default = mission_from_plan(result, {}, {}, MissionOptions("m-1", 1))
    assert default.flight_style is FlightStyle.REST_TO_REST and default.turn_margin_m == 0.0
