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
from shared.trajectory import CruiseSegment, Limits, Segment, StopFreePath, stop_free_path
from shared.trajectory.stop_free import run_up_length_m

__all__ = ["AREA_TOLERANCE_M", "MIN_TURN_SPEED_M_S", "FittedTurns", "excursions_m", "fit_turns"]

MIN_TURN_SPEED_M_S = 0.5
"""Line ends are not passed slower than this: a turn that needs less stops there instead (the
connection between two stops is flown along its chord, as rest to rest)."""
_ROUNDS = 16
_CHECK_STEP_S = 0.1  # the path is checked against the turn area at this time step
AREA_TOLERANCE_M = 0.05
"""A planned path may graze the turn area's edge by this much (round-off of turns along an
edge; the vehicle's tracking error is larger)."""
_SAFETY = 0.9  # of the room a turn has: the reach is only close to a straight brake's
_STEP = 0.75  # a slowed point is at least this much slower each round: few rounds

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
) -> tuple[list[int], npt.NDArray[np.float64]]:
    """How far the path gets outside ``area``: samples every 0.1 s of everything but the plain
    cruises (straight lines between two points of the field), as the segment index of each
    (-1: the run-up, ``len(segments)``: the run-out) and its distance outside."""
    pieces: list[tuple[int, Segment]] = []
    if path.run_up is not None:
        pieces.append((-1, path.run_up))
    pieces += [
        (i, seg) for i, seg in enumerate(path.segments) if not isinstance(seg, CruiseSegment)
    ]
    if path.run_out is not None:
        pieces.append((len(path.segments), path.run_out))
    indices: list[int] = []
    xy: list[tuple[float, float]] = []
    for index, piece in pieces:
        steps = max(math.ceil(piece.duration_s / _CHECK_STEP_S), 1)
        for k in range(steps + 1):
            xy.append(piece.sample(piece.duration_s * k / steps).position_xy_m)
            indices.append(index)
    if not xy:
        return [], np.zeros(0)
    return indices, np.asarray(shapely.distance(area, shapely.points(xy)), dtype=np.float64)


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
    at them: the link between the stops is then flown along its chord, as rest to rest (and
    accepted as the planner drew it).

    Raises
    ------
    CoverageError
        If the speeds do not settle.

    Examples
    --------
    Two 50 m lines 6 m apart, the field 2 m longer at each end than the lines, no margin:

    >>> from shapely.geometry import Polygon
    >>> area = Polygon([(-2, -2), (52, -2), (52, 8), (-2, 8)])
    >>> fitted = fit_turns([(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"],
    ...                    Limits(8.0, 3.0), area)
    >>> [round(s, 1) for s in fitted.path.point_speeds_m_s], fitted.slowed
    ([2.9, 2.0, 2.0, 2.9], 4)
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
        indices, outside = excursions_m(path, area)
        if round_ == 0:
            first_excess = float(outside.max(initial=0.0))
        worst: dict[int, float] = {}
        for index, excess in zip(indices, outside.tolist(), strict=True):
            if excess <= AREA_TOLERANCE_M:
                continue
            to_slow = [p for p in _points_to_slow(path.kinds, index) if speeds[p]]
            if not to_slow:
                # Stops at every point that shapes it: the motion is the straight chord the
                # planner drew, which rest-to-rest flies too.
                continue
            for point in to_slow:
                worst[point] = max(worst.get(point, 0.0), excess)
        if not worst:
            slowed = sum(1 for s in speeds if s < v)
            return FittedTurns(path, slowed, first_excess, sum(1 for s in speeds if s == 0.0))
        for point, excess in worst.items():
            now = speeds[point]
            if now <= MIN_TURN_SPEED_M_S * (1.0 + 1e-9):
                speeds[point] = 0.0  # stop there: the link between stops follows its chord
                continue
            # The room the turn has, if a straight brake's reach tells it; halve the speed
            # where the turn reaches further than that (a turn onto a line at an angle).
            room_m = (run_up_length_m(now, limits, jerk) - excess) * _SAFETY
            guess = _speed_for_reach(room_m, limits, jerk) if room_m > 0.0 else 0.5 * now
            speeds[point] = max(min(guess, _STEP * now), MIN_TURN_SPEED_M_S)
    raise CoverageError(f"stop-free: the turn speeds did not settle in {_ROUNDS} rounds")
