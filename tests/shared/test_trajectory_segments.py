"""Planar segments, moving starts and the chained mission trajectory."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from shared.trajectory import (
    ChainedSegment,
    Limits,
    LineSegment,
    MinJerkAxis,
    MissionTrajectory,
    MovingStartSegment,
    TailSegment,
    TrajectoryError,
    moving_start_segment,
    planar_peaks,
    rest_to_rest_duration_s,
)

LIMITS = Limits(5.0, 3.0)


def _dense_peaks(seg: object, n: int = 4001) -> tuple[float, float]:
    t = np.linspace(0.0, seg.duration_s, n)  # type: ignore[attr-defined]
    samples = [seg.sample(x) for x in t]  # type: ignore[attr-defined]
    v = max(math.hypot(*s.velocity_xy_m_s) for s in samples)
    a = max(math.hypot(*s.acceleration_xy_m_s2) for s in samples)
    return v, a


def test_line_segment_maps_profile_onto_direction() -> None:
    seg = LineSegment.rest_to_rest((10.0, -5.0), (10.0 + 30.0, -5.0 - 40.0), Limits(10.0, 5.0))
    assert seg.length_m == pytest.approx(50.0)
    assert seg.duration_s == pytest.approx(7.874, abs=5e-4)
    mid = seg.sample(seg.duration_s / 2)
    assert mid.velocity_xy_m_s == pytest.approx((6.0, -8.0))
    assert mid.position_xy_m == pytest.approx((25.0, -25.0))
    assert seg.sample(seg.duration_s).position_xy_m == (40.0, -45.0)
    assert seg.sample(0.0).position_xy_m == (10.0, -5.0)


def test_line_segment_rejects_bad_input() -> None:
    with pytest.raises(TrajectoryError, match="start_xy_m"):
        LineSegment.rest_to_rest((math.nan, 0.0), (1.0, 0.0), LIMITS)
    with pytest.raises(TrajectoryError, match="kind"):
        LineSegment.rest_to_rest((0.0, 0.0), (1.0, 0.0), LIMITS, kind="turn")


def test_moving_start_from_rest_uses_paper_profile() -> None:
    seg = moving_start_segment((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (60.0, 0.0), LIMITS)
    assert isinstance(seg, LineSegment)
    assert seg.kind == "connection"
    assert seg.duration_s == pytest.approx(rest_to_rest_duration_s(60.0, LIMITS))


def test_moving_start_at_rest_on_target_takes_zero_time() -> None:
    seg = moving_start_segment((3.0, 4.0), (0.0, 0.0), (0.0, 0.0), (3.0, 4.0), LIMITS)
    assert seg.duration_s == 0.0
    assert seg.sample(0.0).position_xy_m == (3.0, 4.0)


def test_moving_start_near_target_is_the_shortest_min_jerk_move() -> None:
    # Too close to cruise: one minimum-jerk move, as short as the limits allow.
    seg = moving_start_segment((0.0, 0.0), (4.0, 1.0), (1.0, -0.5), (-3.0, 4.0), LIMITS)
    assert isinstance(seg, MovingStartSegment)
    assert seg.within_limits
    assert seg.sample(0.0).velocity_xy_m_s == (4.0, 1.0)
    assert seg.sample(0.0).acceleration_xy_m_s2 == (1.0, -0.5)
    v, a = _dense_peaks(seg)
    assert v <= 5.0 * (1 + 1e-9) and a <= 3.0 * (1 + 1e-9)
    # One of the two limits is active, and shrinking the duration breaks one.
    assert max(seg.peak_velocity_m_s / 5.0, seg.peak_acceleration_m_s2 / 3.0) == pytest.approx(
        1.0, abs=1e-6
    )
    T = seg.duration_s * (1 - 1e-5)
    x = MinJerkAxis((0.0, 4.0, 1.0), (-3.0, 0.0, 0.0), T)
    y = MinJerkAxis((0.0, 1.0, -0.5), (4.0, 0.0, 0.0), T)
    v_peak, a_peak, _ = planar_peaks(x, y)
    assert v_peak > 5.0 or a_peak > 3.0


def test_moving_start_far_target_ramps_onto_cruise_then_brakes() -> None:
    seg = moving_start_segment((0.0, 0.0), (4.0, 1.0), (1.0, -0.5), (-10.0, 60.0), LIMITS)
    assert isinstance(seg, ChainedSegment)
    ramp, tail = seg.pieces
    assert isinstance(ramp, MovingStartSegment) and isinstance(tail, TailSegment)
    assert seg.within_limits
    # The ramp hands over at v_max, heading for the target, with zero acceleration.
    handover = ramp.sample(ramp.duration_s)
    assert math.hypot(*handover.velocity_xy_m_s) == pytest.approx(5.0)
    assert tail.start_velocity_xy_m_s == pytest.approx(handover.velocity_xy_m_s, abs=1e-9)
    assert tail.start_xy_m == pytest.approx(handover.position_xy_m, abs=1e-9)
    heading = (-10.0 - handover.position_xy_m[0], 60.0 - handover.position_xy_m[1])
    cross = heading[0] * handover.velocity_xy_m_s[1] - heading[1] * handover.velocity_xy_m_s[0]
    assert cross == pytest.approx(0.0, abs=1e-9 * math.hypot(*heading))
    v, a = _dense_peaks(seg)
    assert v <= 5.0 * (1 + 1e-9) and a <= 3.0 * (1 + 1e-9)
    # Faster than any single minimum-jerk move to rest within the limits (scanned independently).
    direct = None
    for T in np.arange(5.0, 40.0, 0.05):
        x = MinJerkAxis((0.0, 4.0, 1.0), (-10.0, 0.0, 0.0), T)
        y = MinJerkAxis((0.0, 1.0, -0.5), (60.0, 0.0, 0.0), T)
        v_peak, a_peak, _ = planar_peaks(x, y)
        if v_peak <= 5.0 and a_peak <= 3.0:
            direct = T
            break
    # Here no single move keeps the limits at all (the lateral 4 m/s must be undone on the way).
    assert direct is None or seg.duration_s < direct
    assert seg.sample(seg.duration_s).position_xy_m == (-10.0, 60.0)


def test_moving_start_beyond_speed_limit_only_slows_down() -> None:
    # Limits lowered mid-flight to 5 m/s while flying at 8 m/s.
    seg = moving_start_segment((0.0, 0.0), (8.0, 0.0), (0.0, 0.0), (40.0, 0.0), LIMITS)
    assert seg.within_limits  # type: ignore[attr-defined]
    assert seg.peak_velocity_m_s == pytest.approx(8.0, rel=1e-9)
    t = np.linspace(0.0, seg.duration_s, 2001)
    speed = np.array([seg.sample(x).speed_m_s for x in t])
    assert speed.max() <= 8.0 * (1 + 1e-9)
    assert seg.sample(seg.duration_s).position_xy_m == (40.0, 0.0)


def test_moving_start_accelerating_at_the_limit_overshoots_least() -> None:
    # At v_max and still accelerating forward: the speed must rise at t = 0 whatever the plan.
    seg = moving_start_segment((0.0, 0.0), (5.0, 0.0), (3.0, 0.0), (30.0, 0.0), LIMITS)
    assert not seg.within_limits  # type: ignore[attr-defined]
    assert 5.0 < seg.peak_velocity_m_s < 5.0 * 1.01
    assert seg.peak_acceleration_m_s2 <= 3.0 * (1 + 1e-9)
    assert seg.sample(seg.duration_s).position_xy_m == (30.0, 0.0)


def test_moving_start_rejects_bad_input() -> None:
    with pytest.raises(TrajectoryError, match="velocity_xy_m_s"):
        moving_start_segment((0.0, 0.0), (math.inf, 0.0), (0.0, 0.0), (1.0, 0.0), LIMITS)
    with pytest.raises(TrajectoryError, match="limits"):
        moving_start_segment((0.0, 0.0), (1.0, 0.0), (0.0, 0.0), (1.0, 0.0), (5.0, 3.0))  # type: ignore[arg-type]


coordinate = st.floats(min_value=-200.0, max_value=200.0)


angle = st.floats(min_value=0.0, max_value=2 * math.pi)
fraction = st.floats(min_value=0.0, max_value=1.0)


@settings(max_examples=80, deadline=None, derandomize=True)
@given(
    st.tuples(coordinate, coordinate),
    st.tuples(angle, fraction),
    st.tuples(angle, fraction),
    st.floats(min_value=0.5, max_value=15.0),
    st.floats(min_value=0.5, max_value=8.0),
)
def test_moving_start_property(
    target: tuple[float, float],
    v_polar: tuple[float, float],
    a_polar: tuple[float, float],
    v_max: float,
    a_max: float,
) -> None:
    # Any start within the limits: speed and acceleration up to the limits, any directions.
    limits = Limits(v_max, a_max)
    v0 = (v_polar[1] * v_max * math.cos(v_polar[0]), v_polar[1] * v_max * math.sin(v_polar[0]))
    a0 = (a_polar[1] * a_max * math.cos(a_polar[0]), a_polar[1] * a_max * math.sin(a_polar[0]))
    assume(math.hypot(*v0) > 1e-3)
    seg = moving_start_segment((1.0, 2.0), v0, a0, target, limits)
    end = seg.sample(seg.duration_s)
    assert end.position_xy_m == target
    assert end.velocity_xy_m_s == (0.0, 0.0) and end.acceleration_xy_m_s2 == (0.0, 0.0)
    # Just before the end the state is already close to the target at rest (continuity).
    near = seg.sample(seg.duration_s * (1 - 1e-7))
    assert math.dist(near.position_xy_m, target) < 1e-5 * (1 + math.dist((1.0, 2.0), target))
    # Velocity is continuous across the pieces: no step larger than the peak acceleration allows.
    t = np.linspace(0.0, seg.duration_s, 3001)
    samples = [seg.sample(x) for x in t]
    dv = max(
        math.dist(p.velocity_xy_m_s, q.velocity_xy_m_s) for p, q in itertools.pairwise(samples)
    )
    assert dv <= seg.peak_acceleration_m_s2 * (t[1] - t[0]) * (1 + 1e-6) + 1e-12
    if not seg.within_limits:  # type: ignore[attr-defined]
        # Only starts near a limit and pushing past it: the least overshoot is small. At the
        # speed limit itself any push goes past it (the acceleration cannot drop at once).
        assert max(seg.peak_velocity_m_s / v_max, seg.peak_acceleration_m_s2 / a_max) < 1.2
        assert v_polar[1] > 0.5 and (a_polar[1] > 0.1 or v_polar[1] > 0.99)
    else:
        assert seg.peak_velocity_m_s <= v_max * (1 + 1e-9)
        assert seg.peak_acceleration_m_s2 <= a_max * (1 + 1e-9)
        v, a = _dense_peaks(seg, 1501)
        assert v <= seg.peak_velocity_m_s * (1 + 1e-9) and a <= seg.peak_acceleration_m_s2 * (
            1 + 1e-9
        )
        assert v >= seg.peak_velocity_m_s * (1 - 1e-3) or a >= seg.peak_acceleration_m_s2 * (
            1 - 1e-3
        )


def test_mission_sample_is_continuous_and_indexed() -> None:
    points = [(0.0, 0.0), (50.0, 0.0), (50.0, 4.0), (0.0, 4.0), (0.0, 8.0), (50.0, 8.0)]
    mission = MissionTrajectory.from_waypoints(points, Limits(8.0, 3.0))
    assert [s.kind for s in mission.segments] == ["line", "connection"] * 2 + ["line"]
    assert mission.duration_s == pytest.approx(sum(mission.segment_durations_s))
    assert mission.length_m == pytest.approx(50 * 3 + 4 * 2)
    for i, start in enumerate(mission.segment_start_times_s):
        s = mission.sample(start + 1e-9)
        assert s.segment_index == i
        assert s.position_xy_m == pytest.approx(points[i], abs=1e-6)
    t = np.linspace(0.0, mission.duration_s, 5001)
    samples = [mission.sample(x) for x in t]
    steps = [math.dist(a.position_xy_m, b.position_xy_m) for a, b in itertools.pairwise(samples)]
    assert max(steps) <= 8.0 * (t[1] - t[0]) * (1 + 1e-6)
    distances = [s.distance_along_m for s in samples]
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(distances))
    last = mission.sample(mission.duration_s)
    assert last.finished and last.position_xy_m == (50.0, 8.0)
    assert last.distance_along_m == pytest.approx(mission.length_m)
    assert not mission.sample(mission.duration_s - 1e-6).finished
    assert mission.sample(-5.0).position_xy_m == (0.0, 0.0)
    assert mission.sample(math.nan).position_xy_m == (0.0, 0.0)


def test_mission_zero_length_segment_is_skipped() -> None:
    mission = MissionTrajectory.from_waypoints(
        [(0.0, 0.0), (10.0, 0.0), (10.0, 0.0), (0.0, 0.0)], LIMITS
    )
    assert mission.segment_durations_s[1] == 0.0
    assert mission.sample(mission.segment_start_times_s[2] + 1e-9).segment_index == 2


def test_mission_rejects_gaps_and_bad_kinds() -> None:
    a = LineSegment.rest_to_rest((0.0, 0.0), (10.0, 0.0), LIMITS)
    b = LineSegment.rest_to_rest((10.5, 0.0), (20.0, 0.0), LIMITS)
    with pytest.raises(TrajectoryError, match="segment 1 starts at"):
        MissionTrajectory([a, b])
    with pytest.raises(TrajectoryError, match="kinds"):
        MissionTrajectory.from_waypoints([(0.0, 0.0), (1.0, 0.0)], LIMITS, kinds=["line", "line"])
    with pytest.raises(TrajectoryError, match="no"):
        MissionTrajectory([])


def test_mission_rejects_a_velocity_jump() -> None:
    # A ramp onto cruise ends moving: only a segment starting at that velocity may follow it.
    seg = moving_start_segment((0.0, 0.0), (4.0, 0.0), (0.0, 0.0), (0.0, 80.0), LIMITS)
    assert isinstance(seg, ChainedSegment)
    ramp = seg.pieces[0]
    assert math.hypot(*ramp.end_velocity_xy_m_s) == pytest.approx(5.0)
    at_rest = LineSegment.rest_to_rest(ramp.end_xy_m, (0.0, 100.0), LIMITS)
    with pytest.raises(TrajectoryError, match="velocity would jump"):
        MissionTrajectory([ramp, at_rest])
    assert MissionTrajectory([ramp, seg.pieces[1]]).duration_s == pytest.approx(seg.duration_s)


def test_mission_can_start_with_a_moving_segment() -> None:
    first = moving_start_segment((0.0, 0.0), (3.0, 0.0), (0.0, 0.0), (20.0, 10.0), LIMITS)
    line = LineSegment.rest_to_rest((20.0, 10.0), (80.0, 10.0), LIMITS)
    mission = MissionTrajectory([first, line])
    assert mission.sample(0.0).velocity_xy_m_s == (3.0, 0.0)
    assert mission.sample(mission.segment_start_times_s[1]).position_xy_m == pytest.approx(
        (20.0, 10.0)
    )
    assert mission.sample(mission.duration_s).distance_along_m == pytest.approx(
        first.length_m + 60.0
    )
    assert first.length_m >= math.hypot(20.0, 10.0)


def test_cruise_fraction_counts_lines_only() -> None:
    limits = Limits(8.0, 3.0)
    one_line = MissionTrajectory.from_waypoints([(0.0, 0.0), (51.6, 0.0)], limits)
    with_connection = MissionTrajectory.from_waypoints(
        [(0.0, 0.0), (51.6, 0.0), (51.6, 300.0)], limits
    )
    assert one_line.cruise_fraction() == pytest.approx(with_connection.cruise_fraction())
    # Strict cruise only (tolerance 0): the cruise period of the paper's profile, about a third.
    uniform_m = 51.6 - 64 / 225 * 10 / math.sqrt(3) * 64 / 3
    assert one_line.cruise_fraction(0.0) == pytest.approx(uniform_m / 51.6, rel=1e-9)
    assert 0.33 < one_line.cruise_fraction() < 0.6
    short = MissionTrajectory.from_waypoints([(0.0, 0.0), (5.0, 0.0)], limits)
    assert short.cruise_fraction() == 0.0


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    st.lists(st.tuples(coordinate, coordinate), min_size=2, max_size=40),
    st.floats(min_value=0.5, max_value=15.0),
    st.floats(min_value=0.5, max_value=8.0),
)
def test_mission_property_ends_exactly_and_indexes_every_segment(
    points: list[tuple[float, float]], v_max: float, a_max: float
) -> None:
    mission = MissionTrajectory.from_waypoints(points, Limits(v_max, a_max))
    end = mission.sample(mission.duration_s)
    assert end.finished and end.position_xy_m == points[-1]
    assert end.velocity_xy_m_s == (0.0, 0.0)
    assert end.distance_along_m == pytest.approx(mission.length_m, abs=1e-9)
    for i, (start, duration) in enumerate(
        zip(mission.segment_start_times_s, mission.segment_durations_s, strict=True)
    ):
        if duration > 1e-9:
            mid = mission.sample(start + duration / 2)
            assert mid.segment_index == i
            assert mid.segment_t_s == pytest.approx(duration / 2)
    assert mission.peak_velocity_m_s <= v_max * (1 + 1e-12)
    assert mission.peak_acceleration_m_s2 <= a_max * (1 + 1e-12)
