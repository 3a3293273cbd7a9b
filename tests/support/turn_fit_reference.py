"""The turn fitting as it was before it went local: the whole path planned and checked every round.

:func:`ground_web.turn_fit.fit_turns` plans and checks again only the parts of the path whose
speeds changed; this is the algorithm it replaced, kept as it was (its sampling of the path
included), so that a test can show both give the same speeds and a benchmark can time both in
one run. Not product code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageError
from ground_web.turn_fit import (
    _CHECK_STEP_S,
    _ROUNDS,
    _SAFETY,
    _STEP,
    MIN_TURN_SPEED_M_S,
    FittedTurns,
    _speed_for_reach,
    checked_pieces,
    points_to_slow,
)
from shared.trajectory import Limits, StopFreePath, stop_free_path
from shared.trajectory.stop_free import run_up_length_m

Vec2 = tuple[float, float]


def whole_path_excursions_m(
    path: StopFreePath, area: BaseGeometry
) -> tuple[list[int], npt.NDArray[np.float64]]:
    """Every non-cruise piece sampled one point at a time, every distance from shapely."""
    indices: list[int] = []
    xy: list[tuple[float, float]] = []
    for index, piece in checked_pieces(path):
        steps = max(math.ceil(piece.duration_s / _CHECK_STEP_S), 1)
        for k in range(steps + 1):
            xy.append(piece.sample(piece.duration_s * k / steps).position_xy_m)
            indices.append(index)
    if not xy:
        return [], np.zeros(0)
    return indices, np.asarray(shapely.distance(area, shapely.points(xy)), dtype=np.float64)


def whole_path_fit_turns(
    points_xy_m: Sequence[Vec2], kinds: Sequence[str], limits: Limits, area: BaseGeometry
) -> FittedTurns:
    """:func:`ground_web.turn_fit.fit_turns` as it was: the whole path planned every round."""
    v = limits.v_max_m_s
    speeds = [v] * len(points_xy_m)
    jerk = None
    first_excess = 0.0
    for round_ in range(_ROUNDS):
        path = stop_free_path(points_xy_m, kinds, limits, point_speeds_m_s=speeds)
        jerk = path.jerk_max_m_s3
        indices, outside = whole_path_excursions_m(path, area)
        if round_ == 0:
            first_excess = float(outside.max(initial=0.0))
        worst = points_to_slow(zip(indices, outside.tolist(), strict=True), path.kinds, speeds)
        if not worst:
            slowed = sum(1 for s in speeds if s < v)
            return FittedTurns(path, slowed, first_excess, sum(1 for s in speeds if s == 0.0))
        for point, excess in worst.items():
            now = speeds[point]
            if now <= MIN_TURN_SPEED_M_S * (1.0 + 1e-9):
                speeds[point] = 0.0
                continue
            room_m = (run_up_length_m(now, limits, jerk) - excess) * _SAFETY
            guess = _speed_for_reach(room_m, limits, jerk) if room_m > 0.0 else 0.5 * now
            speeds[point] = max(min(guess, _STEP * now), MIN_TURN_SPEED_M_S)
    raise CoverageError(f"stop-free: the turn speeds did not settle in {_ROUNDS} rounds")
