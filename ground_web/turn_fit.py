"""Stop-free turns fitted into the turn area: a turn that does not fit at cruise is flown slower.

At cruise speed a boustrophedon turn reaches some ``v^2 / (2 a)`` beyond the line ends (12 m at
8 m/s and 3 m/s^2). Where the turn area (fence + turn margin, holes excluded) is shorter than
that, the line ends next to the turn are passed at a lower speed: the line slows down before its
end, inside the field, and the turn, smaller at that speed, fits. :func:`fit_turns` finds those
speeds, one per turning point, by flying the whole path through the trajectory code the daemon
flies (:func:`shared.trajectory.stop_free_path`) and lowering the speed at the line ends next to
each stretch that leaves the area, until none does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageError
from shared.trajectory import Limits, MissionSample, StopFreePath, stop_free_path
from shared.trajectory.stop_free import run_up_length_m

__all__ = ["MIN_TURN_SPEED_M_S", "FittedTurns", "excursions_m", "fit_turns"]

MIN_TURN_SPEED_M_S = 0.5
"""Line ends are not passed slower than this: a turn that needs less stops there instead (the
connection between two stops is flown along its chord, as rest to rest)."""
_ROUNDS = 16
_CHECK_STEP_S = 0.1  # the path is checked against the turn area at this time step
_INSIDE_M = 1e-6
_SAFETY = 0.9  # of the room a turn has: the reach is only close to a straight brake's

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class FittedTurns:
    """The stop-free path that stays in the turn area, and what fitting it cost.

    ``slowed`` is the number of turning points passed slower than cruise (``stops`` of them at
    rest); ``full_speed_excess_m`` how far the path at cruise everywhere went outside the area
    (0.0: it fitted as it was).
    """

    path: StopFreePath
    slowed: int
    full_speed_excess_m: float
    stops: int = 0


def excursions_m(
    path: StopFreePath, area: BaseGeometry
) -> tuple[list[MissionSample], npt.NDArray[np.float64]]:
    """The path sampled every 0.1 s, and how far each sample lies outside ``area``."""
    steps = max(math.ceil(path.duration_s / _CHECK_STEP_S), 1)
    samples = [path.sample(path.duration_s * k / steps) for k in range(steps + 1)]
    points = shapely.points([s.position_xy_m for s in samples])
    return samples, np.asarray(shapely.distance(area, points), dtype=np.float64)


def _points_to_slow(kinds: Sequence[str], index: int) -> list[int]:
    """The turning points whose speed shapes the motion flown as segment ``index``."""
    n = len(kinds)
    if index < 0:  # the run-up onto the first line
        return [0]
    if index >= n:  # the run-out after the last line
        return [n]
    if kinds[index] == "line":  # a line's end looping back onto the next line
        return [index + 1]
    before = [i for i in range(index - 1, -1, -1) if kinds[i] == "line"][:1]
    after = [i for i in range(index + 1, n) if kinds[i] == "line"][:1]
    # The end of the line before the link, the start of the line after it, and the vertices
    # of the link the connection touches.
    vertices = [p for p in (index, index + 1) if 0 < p < n and kinds[p - 1] == kinds[p]]
    return sorted({*(i + 1 for i in before), *after, *vertices})


def _speed_for_reach(reach_m: float, limits: Limits, jerk_max_m_s3: float) -> float:
    """The highest speed whose straight run from rest is at most ``reach_m`` long."""
    lo, hi = 0.0, limits.v_max_m_s
    for _ in range(40):
        mid = (lo + hi) / 2.0
        if mid > 0.0 and run_up_length_m(mid, limits, jerk_max_m_s3) > reach_m:
            hi = mid
        else:
            lo = mid
    return lo


def fit_turns(
    points_xy_m: Sequence[Vec2], kinds: Sequence[str], limits: Limits, area: BaseGeometry
) -> FittedTurns:
    """The stop-free path of the points that stays within ``area``, line ends slowed where needed.

    A stretch that does not fit even with its line ends at :data:`MIN_TURN_SPEED_M_S` stops
    at them: the link between the stops is then flown along its chord, as rest to rest.

    Raises
    ------
    CoverageError
        Where a stretch leaves the area even with stops at its ends (or has no line end to slow:
        a link from the start), or the speeds do not settle.

    Examples
    --------
    Two 50 m lines 6 m apart, the field 2 m longer at each end than the lines, no margin:

    >>> from shapely.geometry import Polygon
    >>> area = Polygon([(-2, -2), (52, -2), (52, 8), (-2, 8)])
    >>> fitted = fit_turns([(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"],
    ...                    Limits(8.0, 3.0), area)
    >>> [round(s, 1) for s in fitted.path.point_speeds_m_s], fitted.slowed
    ([2.9, 2.2, 2.2, 2.9], 4)
    >>> round(fitted.full_speed_excess_m, 1), round(fitted.path.line_cruise_fraction, 2)
    (10.2, 0.64)
    """
    v = limits.v_max_m_s
    speeds = [v] * len(points_xy_m)
    jerk = None
    first_excess = 0.0
    for round_ in range(_ROUNDS):
        path = stop_free_path(points_xy_m, kinds, limits, point_speeds_m_s=speeds)
        jerk = path.jerk_max_m_s3
        samples, outside = excursions_m(path, area)
        if round_ == 0:
            first_excess = float(outside.max())
        worst: dict[int, float] = {}
        for sample, excess in zip(samples, outside.tolist(), strict=True):
            if excess <= _INSIDE_M:
                continue
            to_slow = _points_to_slow(path.kinds, sample.segment_index)
            if not to_slow:
                raise CoverageError(
                    f"stop-free: segment {sample.segment_index} (a link with no line end to"
                    f" slow) leaves the turn area by {excess:.1f} m: fly rest-to-rest"
                )
            for point in to_slow:
                worst[point] = max(worst.get(point, 0.0), excess)
        if not worst:
            slowed = sum(1 for s in speeds if s < v)
            return FittedTurns(path, slowed, first_excess, sum(1 for s in speeds if s == 0.0))
        for point, excess in worst.items():
            now = speeds[point]
            if now == 0.0:
                raise CoverageError(
                    f"stop-free: the motion at turning point {point} leaves the turn area by"
                    f" {excess:.1f} m even with a stop there: fly rest-to-rest"
                )
            if now <= MIN_TURN_SPEED_M_S * (1.0 + 1e-9):
                speeds[point] = 0.0  # stop there: the link between stops follows its chord
                continue
            # The room the turn has, if a straight brake's reach tells it; halve the speed
            # where the turn reaches further than that (a turn onto a line at an angle).
            room_m = (run_up_length_m(now, limits, jerk) - excess) * _SAFETY
            guess = _speed_for_reach(room_m, limits, jerk) if room_m > 0.0 else 0.5 * now
            speeds[point] = max(min(guess, 0.85 * now), MIN_TURN_SPEED_M_S)
    raise CoverageError(f"stop-free: the turn speeds did not settle in {_ROUNDS} rounds")
