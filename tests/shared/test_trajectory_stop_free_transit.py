"""The transit onto a stop-free path at speed: it ends in the run-up's end state, keeps to the
ground of the transit that stops, within the limits, and is quicker; elsewhere it is not flown."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.trajectory import TURN_JERK_M_S3, Limits, LineSegment, Segment
from shared.trajectory.stop_free import run_up_turn
from shared.trajectory.stop_free_transit import (
    TRANSIT_CORRIDOR_M,
    approach,
    corridor_excess_m,
)

LIMITS = Limits(8.0, 3.0)


def _dense(segment: Segment, step_s: float = 0.005) -> np.ndarray:
    n = max(math.ceil(segment.duration_s / step_s), 1)
    return np.array(
        [segment.sample(segment.duration_s * k / n).position_xy_m for k in range(n + 1)]
    )


def _distance_to(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Each point's distance to a polyline, written out plainly (not the module's code)."""
    out = np.full(len(points), np.inf)
    for a, b in itertools.pairwise(polyline):
        ab = b - a
        u = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(points - (a + u[:, None] * ab), axis=1))
    return out


def _case(start_xy: tuple[float, float], speed_m_s: float = 8.0) -> tuple[Segment, Segment]:
    """The run-up onto a line along +x through the origin, and the transit that stops at it."""
    run_up = run_up_turn((0.0, 0.0), (speed_m_s, 0.0), (1.0, 0.0), LIMITS)
    assert run_up is not None
    return run_up, LineSegment.rest_to_rest(start_xy, run_up.start_xy_m, LIMITS)


def _check(flown: Segment, start: tuple[tuple[float, float], tuple[float, float]],
           run_up: Segment, stopping: Segment) -> None:  # fmt: skip
    assert math.dist(flown.start_xy_m, start[0]) < 1e-9
    assert math.dist(flown.start_velocity_xy_m_s, start[1]) < 1e-9
    assert math.dist(flown.end_xy_m, run_up.end_xy_m) < 1e-5
    assert math.dist(flown.end_velocity_xy_m_s, run_up.end_velocity_xy_m_s) < 1e-6
    assert flown.duration_s < stopping.duration_s + run_up.duration_s
    polyline = np.concatenate([_dense(stopping), _dense(run_up)])
    assert _distance_to(_dense(flown), polyline).max() <= TRANSIT_CORRIDOR_M + 0.01
    for k in range(401):
        s = flown.sample(flown.duration_s * k / 400)
        assert s.speed_m_s <= LIMITS.v_max_m_s + 1e-6
        assert math.hypot(*s.acceleration_xy_m_s2) <= LIMITS.a_max_m_s2 + 1e-6


@pytest.mark.parametrize(
    ("start_x", "saved_s"),
    [(-60.0, 3.8), (-25.0, 3.39), (-13.0, 1.34), (-10.0, 0.29), (5.0, 0.9), (20.0, 1.2)],
)
def test_a_start_on_the_axis_meets_the_run_up_at_speed(start_x: float, saved_s: float) -> None:
    """Behind the line: straight on at cruise; ahead of it (a pause's brake): back along the
    line and forward again without dwelling at the run-up's start."""
    run_up, stopping = _case((start_x, 0.0))
    start = ((start_x, 0.0), (0.0, 0.0))
    flown = approach(start, run_up, stopping, LIMITS, jerk_max_m_s3=TURN_JERK_M_S3)
    assert flown is not None
    _check(flown, start, run_up, stopping)
    saved = stopping.duration_s + run_up.duration_s - flown.duration_s
    assert saved == pytest.approx(saved_s, abs=0.05)


@pytest.mark.parametrize(
    "start_xy", [(0.0, 30.0), (-20.0, 20.0), (-30.0, -3.0), (10.0, -8.0), (-120.0, 0.0)]
)
def test_a_start_beside_the_axis_stops_before_the_run_up(start_xy: tuple[float, float]) -> None:
    """Beside the axis there is no room for the turn; 120 m away is not tried (the planning
    time in the control loop)."""
    run_up, stopping = _case(start_xy)
    assert approach((start_xy, (0.0, 0.0)), run_up, stopping, LIMITS,
                    jerk_max_m_s3=TURN_JERK_M_S3) is None  # fmt: skip


def test_a_start_moving_across_the_line_is_not_tried() -> None:
    run_up, stopping = _case((-30.0, 0.0))
    start = ((-30.0, 0.0), (0.0, 2.0))
    assert approach(start, run_up, stopping, LIMITS, jerk_max_m_s3=TURN_JERK_M_S3) is None


def test_a_wider_corridor_lets_a_turn_onto_the_line_through() -> None:
    """The corridor decides: 15 m behind the run-up and 1.5 m beside its axis, 0.5 m is too
    narrow for the turn onto the line, 3 m is not."""
    run_up, stopping = _case((-26.9, 1.5))
    start = ((-26.9, 1.5), (0.0, 0.0))
    kw = {"jerk_max_m_s3": TURN_JERK_M_S3}
    assert approach(start, run_up, stopping, LIMITS, **kw) is None
    wide = approach(start, run_up, stopping, LIMITS, corridor_m=3.0, **kw)
    assert wide is not None
    assert corridor_excess_m(wide, [stopping, run_up], 3.0) == 0.0
    assert corridor_excess_m(wide, [stopping, run_up], 0.5) > 0.0


@settings(max_examples=40, deadline=None)
@given(
    along_m=st.floats(-90.0, 40.0),
    beside_m=st.floats(-0.5, 0.5),
    vx=st.floats(-0.3, 0.3),
    vy=st.floats(-0.3, 0.3),
    speed_m_s=st.floats(2.0, 8.0),
)
def test_whatever_is_flown_keeps_to_the_corridor_and_the_limits(
    along_m: float, beside_m: float, vx: float, vy: float, speed_m_s: float
) -> None:
    """Starts near the axis with hover noise, joining at any line speed: an approach, where one
    is flown, ends in the run-up's end state, quicker, within the corridor and the limits."""
    run_up, stopping = _case((along_m, beside_m), speed_m_s)
    start = ((along_m, beside_m), (vx, vy))
    flown = approach(start, run_up, stopping, LIMITS, jerk_max_m_s3=TURN_JERK_M_S3)
    if flown is not None:
        _check(flown, start, run_up, stopping)
    if beside_m == 0.0 and vx == vy == 0.0 and -80.0 < along_m < run_up.start_xy_m[0]:
        assert flown is not None  # straight behind the run-up: always flown at speed
