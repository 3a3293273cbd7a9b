"""The transit onto a stop-free path that does not stop before the run-up.

A vehicle joining a stop-free path from elsewhere (the take-off point, a pause, a change of
mission) can fly to where :func:`~shared.trajectory.stop_free_entry.entry` has it wait, stop
there, and run up along the line to the joining point. That is always possible, and it flies over
known ground: a straight transit, then the line's backward extension. Stopping costs time,
though: up to 3.8 s per transit at 8 m/s and 3 m/s^2.

:func:`approach` flies the same ground without the stop: one turn from the start state to the
joining point at the path's speed. It is accepted only where every point of it stays within
``corridor_m`` of the stopping transit and run-up, so it never flies over ground the stopping
one would not. From a start on the line's axis (behind the joining point, or ahead of it after a
pause's brake) that is a straight motion along the line; from beside the axis the turn onto the
line needs room the corridor does not give, and the vehicle stops as before. The start must be
at constant velocity (no acceleration): a hover, or cruise.

It is planned in the daemon's control loop, whose setpoints the safety watchdog wants every
0.2 s: one turn is planned, and only for a start near the axis and near the joining point (the
farthest such plan took 23 ms on a desktop core).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from shared.trajectory.base import Limits, Segment, TrajectoryError, Vec2
from shared.trajectory.sampling import positions_xy_m
from shared.trajectory.stop_free import _turn

__all__ = [
    "ACROSS_M_S",
    "BESIDE_TRIED_M",
    "FARTHEST_TRIED_M",
    "TRANSIT_CORRIDOR_M",
    "approach",
    "corridor_excess_m",
]

#: How far a transit that does not stop may stray from the one that does (metres). Below the
#: daemon's geofence tolerance (1 m), and small beside a working width.
TRANSIT_CORRIDOR_M = 0.5
#: The farthest beside the line's axis a start is tried from (metres): beyond, the turn onto
#: the line leaves a corridor of a metre or so anyway.
BESIDE_TRIED_M = 2.0
#: The farthest from the joining point a start is tried from (metres): the planning stays
#: short, and a longer transit is mostly cruise anyway.
FARTHEST_TRIED_M = 100.0
#: The most a start may move across the line and still be tried: hover noise, not a turn.
ACROSS_M_S = 0.5
_SAMPLE_S = 0.05  # time step of the corridor check: 0.4 m at 8 m/s, well below the corridor
_FloatArray = npt.NDArray[np.float64]


def _samples(segment: Segment) -> _FloatArray:
    n = max(math.ceil(segment.duration_s / _SAMPLE_S), 1)
    return positions_xy_m(segment, np.linspace(0.0, segment.duration_s, n + 1))


def corridor_excess_m(flown: Segment, reference: Sequence[Segment], corridor_m: float) -> float:
    """How far ``flown`` strays beyond ``corridor_m`` of the path of ``reference`` (0: within).

    Both are sampled every 0.05 s; the reference's samples are joined into a polyline, so the
    distance is exact to the polyline and within the sampling's chord error of the path.

    Examples
    --------
    >>> from shared.trajectory.segments import LineSegment
    >>> limits = Limits(5.0, 2.0)
    >>> ref = LineSegment.rest_to_rest((0.0, 0.0), (20.0, 0.0), limits)
    >>> beside = LineSegment.rest_to_rest((0.0, 1.0), (20.0, 1.0), limits)
    >>> corridor_excess_m(beside, [ref], 0.5), corridor_excess_m(beside, [ref], 1.5)
    (0.5, 0.0)
    """
    points = _samples(flown)
    polyline = np.concatenate([_samples(piece) for piece in reference])
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    # Distance of every flown point to every reference piece: (points, pieces).
    ap = points[:, None, :] - a[None, :, :]
    u = np.clip(np.einsum("pij,ij->pi", ap, ab) / length2, 0.0, 1.0)
    nearest = a[None, :, :] + u[:, :, None] * ab[None, :, :]
    distance = np.sqrt(((points[:, None, :] - nearest) ** 2).sum(axis=2)).min(axis=1)
    return float(max(distance.max() - corridor_m, 0.0))


def approach(
    start: tuple[Vec2, Vec2],
    run_up: Segment,
    stopping: Segment,
    limits: Limits,
    *,
    jerk_max_m_s3: float,
    corridor_m: float = TRANSIT_CORRIDOR_M,
) -> Segment | None:
    """The transit from ``start`` to ``run_up``'s end state in one turn, without stopping.

    ``start`` is the vehicle's (position, velocity), at no acceleration; ``run_up`` the straight
    run from rest to the joining point at speed (:attr:`Entry.run_up
    <shared.trajectory.stop_free_entry.Entry>`); ``stopping`` the transit that stops where the
    run-up starts. ``None`` where the turn strays more than ``corridor_m`` from ``stopping`` and
    ``run_up``, is not quicker, or cannot be planned; and at once, without planning, for a
    start more than :data:`BESIDE_TRIED_M` beside the line's axis, :data:`FARTHEST_TRIED_M`
    from the joining point, or moving across the axis faster than :data:`ACROSS_M_S`.

    Examples
    --------
    A vehicle hovering 40 m behind the first line's start, on its axis: it flies straight
    onto the line and saves the stop, 3.8 s.

    >>> from shared.trajectory.segments import LineSegment
    >>> from shared.trajectory.stop_free import run_up_turn
    >>> limits = Limits(8.0, 3.0)
    >>> run_up = run_up_turn((0.0, 0.0), (8.0, 0.0), (1.0, 0.0), limits)
    >>> stopping = LineSegment.rest_to_rest((-40.0, 0.0), run_up.start_xy_m, limits)
    >>> seg = approach(((-40.0, 0.0), (0.0, 0.0)), run_up, stopping, limits, jerk_max_m_s3=10.0)
    >>> seg.end_xy_m, seg.end_velocity_xy_m_s
    ((0.0, 0.0), (8.0, 0.0))
    >>> round(stopping.duration_s + run_up.duration_s - seg.duration_s, 1)
    3.8

    Hovering 30 m beside the joining point, the corridor has no room for a turn at speed:
    the vehicle stops where the run-up starts, as before.

    >>> stopping = LineSegment.rest_to_rest((0.0, 30.0), run_up.start_xy_m, limits)
    >>> approach(((0.0, 30.0), (0.0, 0.0)), run_up, stopping, limits, jerk_max_m_s3=10.0) is None
    True
    """
    joining, velocity = run_up.end_xy_m, run_up.end_velocity_xy_m_s
    speed = math.hypot(*velocity)
    if speed <= 0.0:
        return None
    ux, uy = velocity[0] / speed, velocity[1] / speed
    # Off the line's axis the corridor has no room for the turn onto the line, and the plan
    # costs time in the control loop: only a start near the axis, not moving across it.
    (sx, sy), (vx, vy) = start
    beside_m = abs((sx - joining[0]) * uy - (sy - joining[1]) * ux)
    far_m = math.hypot(sx - joining[0], sy - joining[1])
    if far_m > FARTHEST_TRIED_M or beside_m > BESIDE_TRIED_M or abs(vx * uy - vy * ux) > ACROSS_M_S:
        return None
    try:
        flown = _turn(*start, joining, velocity, limits, jerk_max_m_s3=jerk_max_m_s3)
    except TrajectoryError:
        return None
    if flown.duration_s >= stopping.duration_s + run_up.duration_s:
        return None
    if corridor_excess_m(flown, [stopping, run_up], corridor_m) > 0.0:
        return None
    return flown
