"""The transit onto a stop-free path that does not stop before the run-up.

A vehicle joining a stop-free path from elsewhere (the take-off point, a pause, a change of
mission) can fly to where :func:`~shared.trajectory.stop_free_entry.entry` has it wait, stop
there, and run up along the line to the joining point. That is always possible, and it flies over
known ground: a straight transit, then the line's backward extension. Stopping
costs time, though: up to 3.8 s per transit at 8 m/s and 3 m/s^2.

:func:`approach` flies the same ground without the stop: one motion from the start state onto
the run-up, met at a speed along the line, that reaches the joining point at its speed. It is
accepted only where every point of it stays within ``corridor_m`` of the stopping transit and
run-up, so it never flies over ground the stopping one would not: the space a turn needs is
taken from the corridor, and where the corridor is too narrow for a turn at any of the speeds
tried (a start beside the line's axis), the vehicle stops as before. The start
must be at constant velocity (no acceleration): a hover, or cruise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from shared.trajectory.base import Limits, Segment, TrajectoryError, Vec2
from shared.trajectory.composite import ChainedSegment
from shared.trajectory.stop_free import _connection, _turn, straight_change_m

__all__ = [
    "ACROSS_M_S",
    "BESIDE_TRIED_M",
    "FARTHEST_TRIED_M",
    "MEETING_SPEEDS",
    "TRANSIT_CORRIDOR_M",
    "approach",
    "corridor_excess_m",
]

#: How far a transit that does not stop may stray from the one that does (metres). Below the
#: daemon's geofence tolerance (1 m), and small beside a working width.
TRANSIT_CORRIDOR_M = 0.5
#: The speeds tried where the approach meets the run-up, as fractions of the joining speed,
#: fastest first (the first that keeps to the corridor is flown).
MEETING_SPEEDS = (1.0, 0.75, 0.5, 0.25)
#: The farthest beside the line's axis a start is tried from (metres): beyond, the turn onto
#: the line leaves any corridor of a metre or so, and trying costs up to 0.2 s of turn planning.
BESIDE_TRIED_M = 2.0
#: The farthest from the joining point a start is tried from (metres): bounds the planning
#: (some 50 ms at most on a desktop core), and a longer transit is mostly cruise anyway.
FARTHEST_TRIED_M = 100.0
#: The most a start may move across the line and still be tried: hover noise, not a turn.
ACROSS_M_S = 0.5
_SAMPLE_S = 0.05  # time step of the corridor check: 0.4 m at 8 m/s, well below the corridor
_FloatArray = npt.NDArray[np.float64]


def _samples(segment: Segment) -> _FloatArray:
    n = max(math.ceil(segment.duration_s / _SAMPLE_S), 1)
    times = np.linspace(0.0, segment.duration_s, n + 1)
    return np.array([segment.sample(float(t)).position_xy_m for t in times], dtype=np.float64)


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
    """The quickest transit from ``start`` onto ``run_up``'s end state without stopping.

    ``start`` is the vehicle's (position, velocity), at no acceleration; ``run_up`` the straight
    run from rest to the joining point at speed (:attr:`Entry.run_up
    <shared.trajectory.stop_free_entry.Entry>`); ``stopping`` the transit that stops where the
    run-up starts. The motion meets the run-up at one of :data:`MEETING_SPEEDS` of the joining
    speed, the fastest whose whole path keeps within ``corridor_m`` of ``stopping`` and
    ``run_up``, and then speeds up along it. ``None`` where none does, or none is quicker.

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
    # Off the line's axis the corridor has no room for the turn onto the line, and each try
    # plans a few turns in the control loop: only a start near the axis, not moving across
    # it, is tried.
    (sx, sy), (vx, vy) = start
    beside_m = abs((sx - joining[0]) * uy - (sy - joining[1]) * ux)
    far_m = math.hypot(sx - joining[0], sy - joining[1])
    if far_m > FARTHEST_TRIED_M or beside_m > BESIDE_TRIED_M or abs(vx * uy - vy * ux) > ACROSS_M_S:
        return None
    reference = [stopping, run_up]
    stopping_s = stopping.duration_s + run_up.duration_s
    for fraction in MEETING_SPEEDS:
        meet_m_s = fraction * speed
        back_m = (
            0.0 if fraction == 1.0 else straight_change_m(meet_m_s, speed, limits, jerk_max_m_s3)
        )
        back_m += 1e-6 if back_m else 0.0  # a hair more than the change needs: never short
        meeting = (joining[0] - back_m * ux, joining[1] - back_m * uy)
        try:
            pieces: list[Segment] = [
                _connection(
                    0, start, (meeting, (meet_m_s * ux, meet_m_s * uy)), limits, jerk_max_m_s3
                )
            ]
            if fraction < 1.0:
                pieces.append(
                    _turn(
                        meeting,
                        (meet_m_s * ux, meet_m_s * uy),
                        joining,
                        velocity,
                        limits,
                        jerk_max_m_s3=jerk_max_m_s3,
                    )
                )
        except TrajectoryError:
            continue
        flown = pieces[0] if len(pieces) == 1 else ChainedSegment(pieces, kind="connection")
        if flown.duration_s >= stopping_s:
            continue
        if corridor_excess_m(flown, reference, corridor_m) == 0.0:
            return flown
    return None
