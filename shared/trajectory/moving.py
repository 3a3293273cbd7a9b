"""Moves that start moving: from the commanded state (p0, v0, a0) to rest at a target.

Needed for mid-flight mission changes and resumes, where the vehicle's commanded state is not at
rest. Candidates, the quickest within the limits wins:

1. one planar minimum-jerk move straight to rest (a ``MovingStartSegment``);
2. far from the target, a minimum-jerk ramp onto ``v_max`` heading for the target, then the tail of
   the paper's profile (cruise, brake: Eq. 21-23);
3. only when neither keeps the limits: a ramp to rest, then the paper's rest-to-rest line.

A ramp ends where the minimum-jerk move with a free end position would (``v0 T / 2 + a0 T^2 / 12``
per axis, plus ``v1 T / 2`` for an end velocity ``v1``), so it makes no detour. A single move's
peaks are exact (see :mod:`shared.trajectory.planar`).

Choosing ``T``. Feasibility is not monotone in ``T``: too short and the acceleration is too large,
too long and an initial acceleration keeps acting for longer, so the speed grows again (the
position excursion caused by ``a0`` scales with ``T^2``). So ``T`` is found by a geometric scan from
a lower bound that every feasible ``T`` respects (``|v0| <= a T`` and ``|D| <= v T``) up to a
generous upper bound, followed by bisection (to a relative 1e-7) between the last infeasible and
the first feasible scan point. A feasible window narrower than one scan step (a ratio of about
1.2) can be missed; the result is then a longer, still feasible, duration.

Starting beyond the limits. If ``|v0| > v_max`` (or ``|a0| > a_max``), for instance after the
limits were lowered mid-flight, the limit cannot hold at ``t = 0``. The bound used is then the
initial value itself: the speed may never exceed ``|v0|`` and must come down from there, and
likewise for the acceleration. If no candidate respects the bounds (say at ``v_max`` and still
accelerating outward), the one with the smallest relative excess is used and ``within_limits``
is False, so the caller can decide; the move still ends at rest at the target.

A start that is already at rest gets the paper's rest-to-rest profile
(:class:`~shared.trajectory.segments.LineSegment`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shared.messages import SEGMENT_KINDS
from shared.trajectory.base import Limits, Segment, TrajectoryError, Vec2, check_vec2
from shared.trajectory.composite import ChainedSegment, TailSegment
from shared.trajectory.minjerk import ACCEL_PEAK_FACTOR, threshold_length_m
from shared.trajectory.planar import (
    REL_TOL,
    MovingStartSegment,
    StartState,
    limit_excess,
    planar_peaks,
)
from shared.trajectory.segments import LineSegment

__all__ = ["MovingStartSegment", "moving_start_segment", "planar_peaks"]

_AT_REST = 1e-9  # m/s, m/s^2: below this a start state counts as at rest
_SCAN_POINTS = 48
_BISECT_REL = 1e-7


def _shortest_feasible(
    excess_at: Callable[[float], float], lo: float, hi: float, limit: float
) -> float:
    """Bisect ``[lo, hi]`` (``lo`` infeasible, ``hi`` feasible) down to a feasible ``T``.

    Plain bisection on feasibility: the excess can be flat at the limit (a start beyond the limit
    attains its own bound at ``t = 0`` for every ``T``), which defeats secant-type steps.
    """
    while hi - lo > _BISECT_REL * hi:
        mid = (lo + hi) / 2.0
        if excess_at(mid) <= limit:
            hi = mid
        else:
            lo = mid
    return hi


def _search_duration(
    excess_at: Callable[[float], float], t_lo: float, t_hi: float
) -> tuple[float, float]:
    """``(T, excess)``: the shortest T in the first feasible scan window, else the least excess."""
    limit = 1.0 + REL_TOL
    grid = np.geomspace(t_lo, t_hi, _SCAN_POINTS).tolist()
    excesses: list[float] = []
    for i, T in enumerate(grid):  # stop at the first feasible point
        excesses.append(excess_at(T))
        if excesses[-1] <= limit:
            if i == 0:
                return T, excesses[-1]
            shortest = _shortest_feasible(excess_at, grid[i - 1], T, limit)
            return shortest, excess_at(shortest)
    # No duration keeps the bounds: the scan point with the least excess (a fallback only, not
    # worth refining: the caller sees within_limits False either way).
    k = int(np.argmin(excesses))
    return grid[k], excesses[k]


def _build(
    start: StartState, p1: Vec2, v1: Vec2, T: float, limits: Limits, *, kind: str
) -> MovingStartSegment:
    return MovingStartSegment.plan(start, p1, v1, T, limits, kind=kind)


@dataclass(frozen=True, slots=True)
class _Candidate:
    """One way of flying the move: duration, excess over the bounds, and how to build it."""

    duration_s: float
    excess: float
    build: Callable[[], Segment]


def _free_end_m(start: StartState, T: float) -> Vec2:
    # Where a minimum-jerk move with a free end position and zero end acceleration ends, relative
    # to its start, per axis: v0 T / 2 + a0 T^2 / 12 (an end velocity v1 adds v1 T / 2).
    (vx, vy), (ax, ay) = start.velocity, start.acceleration
    return (vx * T / 2.0 + ax * T * T / 12.0, vy * T / 2.0 + ay * T * T / 12.0)


def _ramp_then_line(
    start: StartState,
    target: Vec2,
    limits: Limits,
    *,
    kind: str,
    bounds: tuple[float, float],
    t_range: tuple[float, float],
    cruise: bool,
) -> _Candidate | None:
    """Ramp to rest (``cruise`` False) or onto ``v_max`` towards the target, then fly the rest.

    The ramp ends where a free-end minimum-jerk move would (no wasted excursion); from there a
    straight rest-to-rest line (after a stop) or the tail of one (cruise, then brake) reaches the
    target. Returns None where no ramp duration leaves room for the rest.
    """
    s_half = threshold_length_m(limits) / 2.0 if cruise else 0.0
    v_c = limits.v_max_m_s if cruise else 0.0
    p0 = start.position

    def ramp_end(T: float) -> tuple[Vec2, Vec2] | None:
        dx, dy = _free_end_m(start, T)
        qx, qy = p0[0] + dx, p0[1] + dy
        rest = math.hypot(target[0] - qx, target[1] - qy)
        if cruise and rest - v_c * T / 2.0 <= s_half * (1.0 + 1e-9):
            return None  # no room left to brake from v_max
        ux, uy = ((target[0] - qx) / rest, (target[1] - qy) / rest) if rest > 0 else (0.0, 0.0)
        return (qx + ux * v_c * T / 2.0, qy + uy * v_c * T / 2.0), (ux * v_c, uy * v_c)

    def excess_at(T: float) -> float:
        end = ramp_end(T)
        return math.inf if end is None else limit_excess(start, end[0], end[1], T, bounds)

    T, excess = _search_duration(excess_at, *t_range)
    end = ramp_end(T)
    if end is None or not math.isfinite(excess):
        return None
    p1, v1 = end
    if cruise:
        # The tail of a piecewise line whose nominal start lies s_th / 2 behind p1.
        ux, uy = v1[0] / v_c, v1[1] / v_c
        virtual = (p1[0] - ux * s_half, p1[1] - uy * s_half)
        rest: Segment = TailSegment(LineSegment.rest_to_rest(virtual, target, limits, kind))
    else:
        rest = LineSegment.rest_to_rest(p1, target, limits, kind)

    def build() -> Segment:
        ramp = _build(start, p1, v1, T, limits, kind=kind)
        pieces = [ramp, rest] if rest.duration_s > 0.0 else [ramp]
        return ChainedSegment(pieces, kind=kind, within_limits=ramp.within_limits)

    return _Candidate(T + rest.duration_s, excess, build)


def moving_start_segment(
    position_xy_m: Vec2,
    velocity_xy_m_s: Vec2,
    acceleration_xy_m_s2: Vec2,
    target_xy_m: Vec2,
    limits: Limits,
    *,
    kind: str = "connection",
) -> Segment:
    """The quickest smooth move from a moving state to rest at ``target_xy_m`` within limits.

    Candidates (see the module notes), the quickest within the bounds wins: one minimum-jerk move
    straight to rest; a ramp onto ``v_max`` towards the target, then the paper's cruise and
    brake (far targets); and, only if neither keeps the bounds, a ramp to rest followed by the
    paper's rest-to-rest line. From rest it is the paper's profile itself.

    Examples
    --------
    >>> limits = Limits(5.0, 3.0)
    >>> seg = moving_start_segment((0.0, 0.0), (4.0, 0.0), (0.0, 0.0), (0.0, 20.0), limits)
    >>> seg.sample(seg.duration_s).position_xy_m, seg.within_limits
    ((0.0, 20.0), True)
    >>> round(seg.peak_velocity_m_s, 6), seg.peak_acceleration_m_s2 <= 3.0
    (5.0, True)
    >>> round(seg.duration_s, 3)
    7.315
    """
    if not isinstance(limits, Limits):
        raise TrajectoryError(f"limits must be a Limits, got {limits!r}")
    if kind not in SEGMENT_KINDS:
        raise TrajectoryError(f"segment kind must be 'line' or 'connection', got {kind!r}")
    start = StartState(
        check_vec2("position_xy_m", position_xy_m),
        check_vec2("velocity_xy_m_s", velocity_xy_m_s),
        check_vec2("acceleration_xy_m_s2", acceleration_xy_m_s2),
    )
    target = check_vec2("target_xy_m", target_xy_m)
    p0 = start.position
    speed0, accel0 = math.hypot(*start.velocity), math.hypot(*start.acceleration)
    if speed0 <= _AT_REST and accel0 <= _AT_REST:
        return LineSegment.rest_to_rest(p0, target, limits, kind)

    v_max, a_max = limits.v_max_m_s, limits.a_max_m_s2
    bounds = (max(v_max, speed0), max(a_max, accel0))
    distance = math.hypot(target[0] - p0[0], target[1] - p0[1])
    # Every feasible T satisfies |v0| <= a_bound T and distance <= v_bound T.
    t_lo = max(speed0 / bounds[1], distance / bounds[0], 1e-6)
    t_rest = math.sqrt(ACCEL_PEAK_FACTOR * (distance + speed0 * speed0 / (2.0 * a_max)) / a_max)
    t_hi = 10.0 * (t_lo + t_rest + speed0 / a_max + accel0 / a_max)
    T, excess = _search_duration(
        lambda T: limit_excess(start, target, (0.0, 0.0), T, bounds), t_lo, t_hi
    )
    candidates = [
        _Candidate(
            T, excess, functools.partial(_build, start, target, (0.0, 0.0), T, limits, kind=kind)
        )
    ]
    # A ramp needs at most the time to change the velocity by |v0| + v_max at a_max, many times.
    t_range = (max((speed0 - v_max) / bounds[1], 1e-3), 10.0 * ((speed0 + v_max + accel0) / a_max))
    for cruise in (True, False):
        if cruise and distance < threshold_length_m(limits) / 2.0:
            continue  # too close to reach the cruise at all
        if not cruise and min(c.excess for c in candidates) <= 1.0 + REL_TOL:
            break  # stop-and-go only when nothing smoother keeps the bounds
        found = _ramp_then_line(
            start, target, limits, kind=kind, bounds=bounds, t_range=t_range, cruise=cruise
        )
        if found is not None:
            candidates.append(found)
    feasible = [c for c in candidates if c.excess <= 1.0 + REL_TOL]
    if feasible:
        return min(feasible, key=lambda c: c.duration_s).build()
    return min(candidates, key=lambda c: c.excess).build()
