"""A plan's flight style: stop-free against rest-to-rest on the paper's field, the turn area."""

from __future__ import annotations

from dataclasses import replace

import pytest
from shapely.geometry import Polygon

from ground_web.fences import Fence
from ground_web.flight_style import flight_figures, turn_area_enu
from ground_web.planning import MissionOptions, PlanRequest, mission_from_plan, plan_fence
from ground_web.turn_fit import AREA_TOLERANCE_M, MIN_TURN_SPEED_M_S, excursions_m
from shared.geo import GeoPoint, LocalFrame
from shared.messages import FlightStyle
from shared.trajectory import Limits, stop_free_path, velocity_reversal_bound_s
from tests.ground_web.coverage._fields import real_fence

V, A = 8.0, 3.0


def _paper_field() -> Fence:
    """The paper's 24 m x 55 m field near 52 N (x east along the 55 m side)."""
    local = LocalFrame(GeoPoint(52.0, 5.0))
    corners = [(0.0, 0.0), (55.0, 0.0), (55.0, 24.0), (0.0, 24.0)]
    lats, lons = local.to_geo([c[0] for c in corners], [c[1] for c in corners])
    return Fence(exterior=tuple(GeoPoint(a, o) for a, o in zip(lats, lons, strict=True)))


def _rest_to_rest(width_m: float) -> PlanRequest:
    """The paper field's lines across its width, flown rest to rest at the paper's limits."""
    return PlanRequest(
        width_m=width_m,
        bearing_deg=90.0,
        v_max_m_s=V,
        a_max_m_s2=A,
        flight_style=FlightStyle.REST_TO_REST,
    )


@pytest.mark.parametrize(("width_m", "lines"), [(4.0, 6), (6.0, 4)])
def test_stop_free_on_the_paper_field_is_near_the_velocity_reversal_bound(
    width_m: float, lines: int
) -> None:
    fence = _paper_field()
    asked = _rest_to_rest(width_m)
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


@pytest.mark.parametrize("width_m", [4.0, 6.0])
def test_without_a_turn_margin_the_turns_are_slowed_to_stay_inside_the_field(
    width_m: float,
) -> None:
    fence = _paper_field()
    asked = _rest_to_rest(width_m)
    rest = plan_fence(fence, asked)
    tight = plan_fence(fence, replace(asked, flight_style=FlightStyle.STOP_FREE))
    flight = tight.flight
    assert flight is not None and rest.flight is not None
    assert flight.slowed_points > 0 and 0.5 < flight.cruise_fraction < 0.95
    assert len(flight.point_speeds_m_s) == len(tight.turning_points)
    assert min(flight.point_speeds_m_s) >= MIN_TURN_SPEED_M_S
    # The whole flight, run-up and run-out included, stays in the field.
    path = stop_free_path(
        tight.plan.turning_points_enu_m,
        [s.kind for s in tight.plan.segments],
        Limits(V, A),
        point_speeds_m_s=flight.point_speeds_m_s,
    )
    _, outside = excursions_m(path, fence.polygon_enu())
    assert float(outside.max()) <= AREA_TOLERANCE_M
    # At least 10 % faster than rest-to-rest, line ends slowed and all.
    assert sum(flight.segment_durations_s) <= 0.9 * rest.flight.flight_time_s
    doc = tight.to_json_dict()
    assert doc["point_speeds_m_s"] == list(flight.point_speeds_m_s)
    assert any("flown slower than cruise" in w for w in doc["warnings"])


def test_a_hole_in_the_way_slows_the_turn_or_stops_at_it() -> None:
    field = Polygon(
        [(0, 0), (100, 0), (100, 20), (0, 20)], [[(45, 5), (55, 5), (55, 15), (45, 15)]]
    )
    kinds = ["line", "connection", "line"]
    near = flight_figures(
        [(3, 8), (43, 8), (43, 12), (3, 12)], kinds, Limits(V, A), FlightStyle.STOP_FREE,
        field_enu=field, turn_margin_m=30.0,
    )  # fmt: skip
    # The turn by the hole is slowed (2 m of room); the run-up and run-out have 30 m of margin.
    speeds = near.point_speeds_m_s
    assert 0.0 < speeds[1] == speeds[2] < 4.0 and speeds[0] == speeds[3] == V
    # Lines that end on the hole: the vehicle stops there and flies the connection straight.
    on_edge = flight_figures(
        [(3, 8), (45, 8), (45, 12), (3, 12)], kinds, Limits(V, A), FlightStyle.STOP_FREE,
        field_enu=field, turn_margin_m=30.0,
    )  # fmt: skip
    assert on_edge.point_speeds_m_s[1:3] == (0.0, 0.0) and on_edge.stops == 2
    rest = flight_figures(
        [(3, 8), (45, 8), (45, 12), (3, 12)], kinds, Limits(V, A), FlightStyle.REST_TO_REST,
        field_enu=field,
    )  # fmt: skip
    assert rest.max_overshoot_m == 0.0
    assert sum(on_edge.segment_durations_s) < rest.flight_time_s  # the lines still at cruise
    area = turn_area_enu(field, 30.0)
    assert not area.contains(Polygon([(46, 6), (54, 6), (54, 14), (46, 14)]))


def test_a_link_the_planner_drew_outside_the_area_is_flown_straight_between_stops() -> None:
    field = Polygon([(0, 0), (100, 0), (100, 20), (0, 20)])
    # A link from a point outside the field onto the first line: no turn fits; as rest-to-rest
    # would, the vehicle flies that chord straight and stops where it meets the line.
    points, kinds = [(-20, 8), (3, 8), (90, 8)], ["connection", "line"]
    fig = flight_figures(points, kinds, Limits(V, A), FlightStyle.STOP_FREE, field_enu=field)
    assert fig.point_speeds_m_s[1] == 0.0 and fig.stops == 1


def test_the_mission_carries_the_flight_style_and_turn_margin() -> None:
    result = {
        "turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.0001, "lon": 5.0}],
        "segments": [{"kind": "line"}],
    }
    params = {"flight_style": "stop-free", "turn_margin_m": 14.0}
    mission = mission_from_plan(result, params, {}, MissionOptions("m-1", 1))
    assert mission.flight_style is FlightStyle.STOP_FREE and mission.turn_margin_m == 14.0
    slowed = mission_from_plan(
        {**result, "point_speeds_m_s": [8.0, 2.5]}, params, {}, MissionOptions("m-1", 1)
    )
    assert slowed.point_speeds_m_s == (8.0, 2.5)
    default = mission_from_plan(result, {}, {}, MissionOptions("m-1", 1))
    assert default.flight_style is FlightStyle.REST_TO_REST and default.turn_margin_m == 0.0


def test_a_stop_free_plan_slower_than_rest_to_rest_says_so() -> None:
    """Three lines 16 m apart and no turn margin: the slowed turns cost more than the stops."""
    fence = real_fence("isoxml_py.geojson", "isoxml_blt")
    asked = PlanRequest(width_m=16.0, auto=True, v_max_m_s=7.0, a_max_m_s2=3.0)
    free = plan_fence(fence, asked)
    rest = plan_fence(fence, replace(asked, flight_style=FlightStyle.REST_TO_REST))
    assert free.flight is not None and rest.flight is not None
    assert free.flight.rest_to_rest_time_s == pytest.approx(rest.flight.flight_time_s)
    assert free.flight.flight_time_s > rest.flight.flight_time_s
    slower = [w for w in free.to_json_dict()["warnings"] if "rest-to-rest would take" in w]
    assert len(slower) == 1 and f"{rest.flight.flight_time_s:.0f} s" in slower[0], slower
    assert "allow a turn margin of about" in slower[0]
    # Even with every turn at cruise the run-up, two wide turns and the run-out take longer
    # than three lines rest to rest: said too, without a margin to allow.
    wide = plan_fence(fence, replace(asked, turn_margin_m=15.0))
    assert wide.flight is not None and wide.flight.slowed_points == 0
    assert wide.flight.flight_time_s > rest.flight.flight_time_s
    slower = [w for w in wide.to_json_dict()["warnings"] if "rest-to-rest would take" in w]
    assert len(slower) == 1 and "turn margin" not in slower[0], slower
    # The paper's field at 4 m: stop-free is the quicker, and nothing is said.
    paper = plan_fence(_paper_field(), PlanRequest(width_m=4.0, bearing_deg=90.0))
    assert not any("rest-to-rest would take" in w for w in paper.to_json_dict()["warnings"])
