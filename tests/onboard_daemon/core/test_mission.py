"""Mission bodies to local NED plans: projection, altitude, segment profiles, refusals."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.mission import (
    MissionError,
    MissionPlan,
    cruise_limits,
    stop_free_flight,
)
from shared.geo import GeoPoint, LocalFrame
from shared.messages import LatLon, Mission, MissionLimits
from shared.trajectory import Limits, rest_to_rest_duration_s
from tests.support.executor_harness import (
    ORIGIN,
    mission_from_ned,
    real_field_mission,
)


def test_points_land_where_the_vehicle_frame_puts_them() -> None:
    pts = [(100.0, 0.0), (100.0, 50.0), (-20.0, 50.0)]
    plan = MissionPlan.build(mission_from_ned(pts, altitude_m=15.0), ORIGIN)
    for (n, e), (pn, pe) in zip(pts, plan.points_xy_m, strict=True):
        assert (pn, pe) == pytest.approx((n, e), abs=1e-6)
    assert plan.down_m == -15.0


def test_segments_are_the_papers_rest_to_rest_profiles() -> None:
    # The Fig. 3 check: 50 m at v_max 10, a_max 5 takes 7.874 s.
    plan = MissionPlan.build(
        mission_from_ned([(0.0, 0.0), (30.0, 40.0)], v_max=10.0, a_max=5.0, kinds=["line"]), ORIGIN
    )
    seg = plan.segments[0]
    assert seg.length_m == pytest.approx(50.0, abs=1e-6)
    assert seg.duration_s == pytest.approx(7.874, abs=1e-3)
    assert plan.remaining_duration_s == pytest.approx((seg.duration_s, 0.0))
    assert plan.total_length_m == pytest.approx(50.0, abs=1e-6)


def test_real_field_plan_lengths_and_durations_add_up() -> None:
    mission, origin = real_field_mission()
    plan = MissionPlan.build(mission, origin)
    limits = Limits(mission.limits.v_max_m_s, mission.limits.a_max_m_s2)
    assert plan.segment_count == len(mission.turning_points) - 1
    assert plan.remaining_duration_s[0] == pytest.approx(
        sum(rest_to_rest_duration_s(s.length_m, limits) for s in plan.segments)
    )
    assert plan.fence is not None
    for point in plan.points_xy_m:
        assert plan.fence.reference_ok(point)
    assert [k.value for k in plan.kinds] == [s.kind for s in plan.segments]


def test_far_from_the_origin_is_refused() -> None:
    with pytest.raises(MissionError, match=r"turning point 0 is 25\.0 km"):
        MissionPlan.build(mission_from_ned([(25_000.0, 0.0), (25_010.0, 0.0)]), ORIGIN)


def test_a_self_crossing_fence_is_refused() -> None:
    bow_tie = [(0.0, 0.0), (50.0, 50.0), (50.0, 0.0), (0.0, 50.0)]
    with pytest.raises(MissionError, match="not a simple polygon"):
        MissionPlan.build(mission_from_ned([(10.0, 1.0), (20.0, 1.0)], fence_ne=bow_tie), ORIGIN)


def test_the_margin_admits_points_just_outside() -> None:
    fence = [(0.0, 0.0), (30.0, 0.0), (30.0, 30.0), (0.0, 30.0)]
    body = mission_from_ned([(10.0, -1.5), (20.0, 10.0)], fence_ne=fence, fence_margin_m=2.0)
    MissionPlan.build(body, ORIGIN)
    tight = mission_from_ned([(10.0, -1.5), (20.0, 10.0)], fence_ne=fence, fence_margin_m=1.0)
    with pytest.raises(MissionError, match=r"turning point 0 .* 1\.50 m outside"):
        MissionPlan.build(tight, ORIGIN)


def test_antimeridian_mission_projects_continuously() -> None:
    origin = GeoPoint(-16.5, 179.9995)
    frame = LocalFrame(origin)
    east_pts = [frame.point_from_ned(0.0, e) for e in (-50.0, 50.0, 150.0)]
    body = Mission(
        mission_id="fiji",
        version=1,
        turning_points=[LatLon(lat=p.lat_deg, lon=p.lon_deg) for p in east_pts],
        segment_kinds=["line", "line"],
        altitude_m=10.0,
        limits=MissionLimits(v_max_m_s=5.0, a_max_m_s2=3.0),
    )
    plan = MissionPlan.build(body, origin)
    assert [round(p[1], 3) for p in plan.points_xy_m] == [-50.0, 50.0, 150.0]
    assert plan.total_length_m == pytest.approx(200.0, abs=1e-3)


def test_with_limits_keeps_the_path() -> None:
    plan = MissionPlan.build(mission_from_ned([(0.0, 0.0), (40.0, 0.0), (40.0, 5.0)]), ORIGIN)
    slow = plan.with_limits(Limits(2.0, 1.0))
    assert slow.same_path(plan) and slow.limits == Limits(2.0, 1.0)
    assert slow.remaining_duration_s[0] > plan.remaining_duration_s[0]


def test_the_cruise_margin_plans_under_v_max_and_keeps_v_max_as_the_limit() -> None:
    mission = mission_from_ned([(0.0, 0.0), (60.0, 0.0), (60.0, 5.0)], v_max=5.0)
    at_limit = MissionPlan.build(mission, ORIGIN)
    under = MissionPlan.build(mission, ORIGIN, cruise_margin_m_s=0.15)
    assert at_limit.limits.v_max_m_s == 5.0 and at_limit.speed_limit_m_s == 5.0
    assert under.limits.v_max_m_s == pytest.approx(4.85) and under.speed_limit_m_s == 5.0
    peak = max(
        abs(under.segments[0].sample(k * 0.01).velocity_xy_m_s[0])
        for k in range(int(under.segments[0].duration_s / 0.01))
    )
    assert peak == pytest.approx(4.85, abs=1e-6)
    # A change of limits keeps the margin: the new v_max is the limit, the plan under it.
    slow = under.with_limits(Limits(3.0, 2.0))
    assert slow.speed_limit_m_s == 3.0 and slow.limits == Limits(2.91, 2.0)  # 3 % at most


def test_the_cruise_margin_takes_at_most_3_percent_and_refuses_nonsense() -> None:
    assert cruise_limits(Limits(1.0, 1.0), 0.15) == Limits(0.97, 1.0)
    assert cruise_limits(Limits(5.0, 1.0), 0.0) == Limits(5.0, 1.0)
    for bad in (-0.1, math.nan, math.inf):
        with pytest.raises(MissionError, match="cruise margin"):
            cruise_limits(Limits(5.0, 1.0), bad)


def test_a_stop_free_plan_keeps_v_max_whatever_the_cruise_margin() -> None:
    # Its turns' shape depends on the speed: it must be the path the ground station planned.
    mission = _stop_free()
    prepared = stop_free_flight(mission, ORIGIN)
    assert prepared is not None
    plan = MissionPlan.build(mission, ORIGIN, flight=prepared, cruise_margin_m_s=0.2)
    assert plan.flight is prepared.path  # the prepared path is used as it is
    assert plan.limits.v_max_m_s == 8.0 and plan.speed_limit_m_s == 8.0


def test_a_stop_free_plan_takes_its_cruise_margin_in_time() -> None:
    # The same path flown at (v_max - margin) / v_max: the margin under v_max, the shape kept.
    mission = _stop_free()
    prepared = stop_free_flight(mission, ORIGIN)
    assert prepared is not None
    plan = MissionPlan.build(mission, ORIGIN, flight=prepared, cruise_margin_m_s=0.2)
    assert plan.reference_rate == pytest.approx((8.0 - 0.2) / 8.0)
    assert plan.cruise_speed_m_s == pytest.approx(7.8)  # what the energy guard plans home with
    assert MissionPlan.build(mission, ORIGIN, flight=prepared).reference_rate == 1.0
    # At most 3 % of v_max, as the margin of a rest-to-rest plan.
    wide = MissionPlan.build(mission, ORIGIN, flight=prepared, cruise_margin_m_s=1.0)
    assert wide.reference_rate == pytest.approx(0.97)
    rest = MissionPlan.build(
        mission_from_ned([(0.0, 0.0), (30.0, 0.0)]), ORIGIN, cruise_margin_m_s=0.2
    )
    assert rest.reference_rate == 1.0  # planned under v_max already


def test_zero_length_segments_are_allowed() -> None:
    plan = MissionPlan.build(mission_from_ned([(0.0, 0.0), (0.0, 0.0), (10.0, 0.0)]), ORIGIN)
    assert plan.segments[0].duration_s == 0.0 and plan.offset_of(0, (5.0, 5.0)) == 0.0


@settings(deadline=None, max_examples=30)  # each example builds two pyproj frames
@given(
    n=st.floats(-500, 500),
    e=st.floats(-500, 500),
    u=st.floats(0.0, 1.0),
    lateral=st.floats(-20, 20),
)
def test_point_at_and_offset_of_are_inverse(n: float, e: float, u: float, lateral: float) -> None:
    plan = MissionPlan.build(mission_from_ned([(0.0, 0.0), (n, e)], kinds=["line"]), ORIGIN)
    seg = plan.segments[0]
    offset = u * seg.length_m
    x, y = plan.point_at(0, offset)
    assert plan.offset_of(0, (x, y)) == pytest.approx(offset, abs=1e-6)
    if seg.length_m > 1e-3:
        # Moving sideways does not change the offset.
        ux, uy = seg.direction_xy
        side = (x - uy * lateral, y + ux * lateral)
        assert plan.offset_of(0, side) == pytest.approx(offset, abs=1e-6)
        assert math.hypot(x - seg.start_xy_m[0], y - seg.start_xy_m[1]) == pytest.approx(
            offset, abs=1e-6
        )


_ZIGZAG = [(10.0, 0.0), (60.0, 0.0), (60.0, 6.0), (10.0, 6.0)]
_FENCE = [(10.0, -1.0), (60.0, -1.0), (60.0, 7.0), (10.0, 7.0)]


def _stop_free(**kw: object) -> Mission:
    kw = {
        "v_max": 8.0,
        "fence_ne": _FENCE,
        "flight_style": "stop-free",
        "turn_margin_m": 15.0,
        **kw,
    }
    return mission_from_ned(_ZIGZAG, **kw)  # type: ignore[arg-type]


def test_a_stop_free_path_built_off_the_loop_is_used_as_it_is() -> None:
    mission = _stop_free()
    prepared = stop_free_flight(mission, ORIGIN)
    assert prepared is not None and prepared.checked_fence is not None
    plan = MissionPlan.build(mission, ORIGIN, flight=prepared)
    assert plan.flight is prepared.path  # not built (nor checked) again
    # Another mission's path, or one checked against another fence, is not trusted.
    other = stop_free_flight(_stop_free(turn_margin_m=20.0), ORIGIN)
    assert other is not None
    rebuilt = MissionPlan.build(mission, ORIGIN, flight=other)
    assert rebuilt.flight is not other.path and rebuilt.flight == prepared.path
    assert stop_free_flight(mission_from_ned(_ZIGZAG), ORIGIN) is None  # rest to rest


def test_a_stop_free_path_that_leaves_the_turn_area_is_refused_with_its_reason() -> None:
    tight = _stop_free(turn_margin_m=3.0)
    with pytest.raises(MissionError, match=r"leaves the turn area by .* turn margin 3\.0 m") as err:
        stop_free_flight(tight, ORIGIN)
    # The error raised off the loop is the ack's, without planning again.
    with pytest.raises(MissionError, match="leaves the turn area"):
        MissionPlan.build(tight, ORIGIN, flight=err.value)
    plan = MissionPlan.build(_stop_free(), ORIGIN)
    assert (
        plan.fence is not None and plan.fence.margin_m == 15.0
    )  # the guard's area is the turn area
