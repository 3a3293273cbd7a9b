"""Stop-free turns fitted into the turn area: a turn that does not fit at cruise is flown slower.

At cruise speed a boustrophedon turn reaches some ``v^2 / (2 a)`` beyond the line ends (12 m at
8 m/s and 3 m/s^2). Where the turn area (fence + turn margin, holes excluded) is shorter than
that, the line ends next to the turn are passed at a lower speed: the line slows down before its
end, inside the field, and the turn, smaller at that speed, fits. :func:`fit_turns` finds those
speeds, one per turning point, with the trajectory code the daemon flies
(:mod:`shared.trajectory.stop_free`), lowering the speed at the line ends next to each stretch
that leaves the area, until none does.

A stretch depends only on the speeds of a few turning points (a line on its two ends, the motion
between two lines on the end of the one, the start of the other and the vertices between), so
each round plans and checks again only the parts whose speeds changed, and the whole path is
built once, at the end, from turns already planned.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageError
from shared.messages import SegmentKind
from shared.trajectory import (
    ChainedSegment,
    CruiseSegment,
    Limits,
    Segment,
    StopFreePath,
    stop_free_path,
)
from shared.trajectory.base import check_vec2
from shared.trajectory.sampling import positions_xy_m
from shared.trajectory.stop_free import (
    LINE,
    connections_between,
    corner_loop,
    line_piece,
    run_out_turn,
    run_up_length_m,
    run_up_turn,
    straight_change_m,
)

__all__ = [
    "AREA_TOLERANCE_M",
    "MIN_TURN_SPEED_M_S",
    "FittedTurns",
    "checked_pieces",
    "excursions_m",
    "fit_turns",
    "points_to_slow",
]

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
FloatArray = npt.NDArray[np.float64]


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


def _check_times_s(duration_s: float) -> FloatArray:
    """The times a piece is checked at: every 0.1 s or less, both ends included."""
    steps = max(math.ceil(duration_s / _CHECK_STEP_S), 1)
    return np.asarray(duration_s * np.arange(steps + 1) / steps, dtype=np.float64)


def _outside_m(area: BaseGeometry, xy: FloatArray) -> FloatArray:
    """Each point's distance outside ``area``: 0.0 inside (a prepared point-in-polygon test,
    far cheaper than a distance), the distance only for the rest. Prepares ``area`` in place
    (:func:`shapely.prepare`), which changes nothing but the speed of later tests."""
    shapely.prepare(area)
    out = np.zeros(len(xy))
    if len(xy):
        rest = ~shapely.contains_xy(area, xy[:, 0], xy[:, 1])
        if rest.any():
            out[rest] = shapely.distance(area, shapely.points(xy[rest]))
    return out


def _pieces_outside_m(pieces: Sequence[Segment], area: BaseGeometry) -> list[float]:
    """How far each piece gets outside ``area``, sampled as :func:`excursions_m` samples."""
    if not pieces:
        return []
    xy = [positions_xy_m(piece, _check_times_s(piece.duration_s)) for piece in pieces]
    starts = np.cumsum([0, *(len(p) for p in xy[:-1])])
    return [float(d) for d in np.maximum.reduceat(_outside_m(area, np.concatenate(xy)), starts)]


def excursions_m(
    path: StopFreePath, area: BaseGeometry
) -> tuple[list[int], npt.NDArray[np.float64]]:
    """How far the path gets outside ``area``: samples every 0.1 s of everything but the plain
    cruises (straight lines between two points of the field), as the segment index of each
    (-1: the run-up, ``len(segments)``: the run-out) and its distance outside."""
    indices: list[int] = []
    xy: list[FloatArray] = []
    for index, piece in checked_pieces(path):
        xy.append(positions_xy_m(piece, _check_times_s(piece.duration_s)))
        indices += [index] * len(xy[-1])
    if not xy:
        return [], np.zeros(0)
    return indices, _outside_m(area, np.concatenate(xy))


def checked_pieces(path: StopFreePath) -> list[tuple[int, Segment]]:
    """What is checked against the turn area: everything but the plain cruises, each with its
    segment index (-1: the run-up, ``len(segments)``: the run-out)."""
    pieces: list[tuple[int, Segment]] = []
    if path.run_up is not None:
        pieces.append((-1, path.run_up))
    pieces += [
        (i, seg) for i, seg in enumerate(path.segments) if not isinstance(seg, CruiseSegment)
    ]
    if path.run_out is not None:
        pieces.append((len(path.segments), path.run_out))
    return pieces


def points_to_slow(
    outside: Iterable[tuple[int, float]], kinds: Sequence[str], speeds: Sequence[float]
) -> dict[int, float]:
    """The turning points to slow, each with the largest excursion it shapes, from (segment
    index, distance outside the area) pairs; points already at rest are not slowed again.

    Examples
    --------
    The run-up (-1) and the loop at the end of line 0 leave the area, the turn onto line 2
    (segment 1) only by the tolerance:

    >>> points_to_slow([(-1, 0.4), (0, 1.2), (1, 0.01)], ["line", "line", "line"], [8.0] * 4)
    {0: 0.4, 1: 1.2}
    """
    worst: dict[int, float] = {}
    for index, excess in outside:
        if excess <= AREA_TOLERANCE_M:
            continue
        to_slow = [p for p in _points_to_slow(kinds, index) if speeds[p]]
        # No point to slow: it stops at every point that shapes it, and the motion is the
        # straight chord the planner drew, which rest-to-rest flies too.
        for point in to_slow:
            worst[point] = max(worst.get(point, 0.0), excess)
    return worst


def _points_to_slow(kinds: Sequence[str], index: int) -> list[int]:
    """The turning points whose speed shapes the motion flown as segment ``index``."""
    n = len(kinds)
    if index < 0:  # the run-up onto the first line
        return [0]
    if index >= n:  # the run-out after the last line
        return [n]
    if kinds[index] == SegmentKind.LINE:  # a line's end looping back onto the next line
        return [index + 1]
    before = [i for i in range(index - 1, -1, -1) if kinds[i] == SegmentKind.LINE][:1]
    after = [i for i in range(index + 1, n) if kinds[i] == SegmentKind.LINE][:1]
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


@dataclass(frozen=True)
class _Part:
    """A part of the path planned on its own: the turning points whose speeds shape it, and
    how to plan it, as (segment index, motion to check) pairs."""

    points: frozenset[int]
    plan: Callable[[], list[tuple[int, Segment]]]


@dataclass(frozen=True)
class _Lines:
    """The path's turning points and lines: each line's unit vector (``None`` for a
    connection) and whether the line lies in the turn area."""

    points: list[Vec2]
    kinds: tuple[str, ...]
    directions: list[Vec2 | None]
    in_area: list[bool]

    @classmethod
    def of(cls, points: list[Vec2], kinds: tuple[str, ...], area: BaseGeometry) -> _Lines:
        directions: list[Vec2 | None] = []
        for i, kind in enumerate(kinds):
            # As the line pieces have it, so that velocities built here match to the bit.
            dx, dy = points[i + 1][0] - points[i][0], points[i + 1][1] - points[i][1]
            length = math.hypot(dx, dy)
            directions.append((dx / length, dy / length) if kind == LINE else None)
        shapely.prepare(area)
        lines = shapely.linestrings([[points[i], points[i + 1]] for i in range(len(kinds))])
        return cls(points, kinds, directions, shapely.covered_by(lines, area).tolist())

    def velocity(self, line: int, speed_m_s: float) -> Vec2:
        """The velocity along ``line`` at ``speed_m_s`` (zero past either end of the path)."""
        if not 0 <= line < len(self.kinds):
            return (0.0, 0.0)
        u = self.directions[line]
        assert u is not None
        return (speed_m_s * u[0], speed_m_s * u[1])


def _parts(lines: _Lines, limits: Limits, jerk_max_m_s3: float, speeds: list[float]) -> list[_Part]:
    """The run-up, each line (with its loop onto a next line), each run of connections between
    two lines, and the run-out, planned as :func:`~shared.trajectory.stop_free_path` plans them
    at the current ``speeds``; in path order."""
    points, kinds, n = lines.points, lines.kinds, len(lines.kinds)
    v = limits.v_max_m_s
    parts: list[_Part] = []

    def line(i: int) -> list[tuple[int, Segment]]:
        ends = (speeds[i], speeds[i + 1])
        loop = None
        if i + 1 < n and kinds[i + 1] == LINE:
            loop = corner_loop(
                i, lines.velocity(i, ends[1]), lines.velocity(i + 1, ends[1]), points[i + 1],
                limits, jerk_max_m_s3=jerk_max_m_s3,
            )  # fmt: skip
        if loop is None and min(ends) >= v * (1.0 - 1e-12):
            return []  # a plain cruise, along the line
        if loop is None and lines.in_area[i]:
            length_m = math.dist(points[i], points[i + 1])
            if length_m >= 1.05 * straight_change_m(*ends, limits, jerk_max_m_s3) + 0.01:
                # Room for the speed change: the piece stays on its line, which is in the
                # area. Not planned until the whole path is.
                return []
        piece = line_piece(i, points[i], points[i + 1], ends, limits, jerk_max_m_s3=jerk_max_m_s3)
        return [(i, piece if loop is None else ChainedSegment([piece, loop], kind=LINE))]

    def link(first: int, last: int) -> list[tuple[int, Segment]]:
        run = connections_between(
            points[first : last + 2],
            lines.velocity(first - 1, speeds[first]),
            lines.velocity(last + 1, speeds[last + 1]),
            limits,
            jerk_max_m_s3=jerk_max_m_s3,
            vertex_speeds_m_s=speeds[first + 1 : last + 1],
            first_index=first,
        )
        return list(enumerate(run, start=first))

    def run_up() -> list[tuple[int, Segment]]:
        u = lines.directions[0]
        assert u is not None
        turn = run_up_turn(
            points[0], lines.velocity(0, speeds[0]), u, limits, jerk_max_m_s3=jerk_max_m_s3
        )
        return [] if turn is None else [(-1, turn)]

    def run_out() -> list[tuple[int, Segment]]:
        u = lines.directions[n - 1]
        assert u is not None
        turn = run_out_turn(
            points[n], lines.velocity(n - 1, speeds[n]), u, limits, jerk_max_m_s3=jerk_max_m_s3
        )
        return [] if turn is None else [(n, turn)]

    if kinds[0] == LINE:
        parts.append(_Part(frozenset({0}), run_up))
    i = 0
    while i < n:
        if kinds[i] == LINE:
            parts.append(_Part(frozenset({i, i + 1}), functools.partial(line, i)))
            i += 1
            continue
        last = i
        while last + 1 < n and kinds[last + 1] != LINE:
            last += 1
        # The end of the line before, the vertices, the start of the line after.
        parts.append(_Part(frozenset(range(i, last + 2)), functools.partial(link, i, last)))
        i = last + 1
    if kinds[-1] == LINE:
        parts.append(_Part(frozenset({n}), run_out))
    return parts


def fit_turns(
    points_xy_m: Sequence[Vec2], kinds: Sequence[str], limits: Limits, area: BaseGeometry
) -> FittedTurns:
    """The stop-free path of the points that stays within ``area``, line ends slowed where needed.

    A stretch that does not fit even with its line ends at :data:`MIN_TURN_SPEED_M_S` stops
    at them: the link between the stops is then flown along its chord, as rest to rest (and
    accepted as the planner drew it). Each round plans and checks again only the parts of the
    path whose speeds changed; the result is the same as planning the whole path every round.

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
    # At cruise first, as a whole: it checks the points and kinds, and plans the cruise turns.
    cruise = stop_free_path(points_xy_m, kinds, limits)
    jerk = cruise.jerk_max_m_s3
    points = [check_vec2(f"points_xy_m[{i}]", p) for i, p in enumerate(points_xy_m)]
    v = limits.v_max_m_s
    speeds = [v] * len(points)
    parts = _parts(_Lines.of(points, cruise.kinds, area), limits, jerk, speeds)
    outside: list[list[tuple[int, float]]] = [[] for _ in parts]
    changed = set(range(len(points)))
    first_excess = 0.0
    for round_ in range(_ROUNDS):
        redo = [k for k, part in enumerate(parts) if not changed.isdisjoint(part.points)]
        planned = [parts[k].plan() for k in redo]
        flat = [motion for motions in planned for _, motion in motions]
        distances = iter(_pieces_outside_m(flat, area))
        for k, motions in zip(redo, planned, strict=True):
            outside[k] = [(index, next(distances)) for index, _ in motions]
        if round_ == 0:
            first_excess = max((d for found in outside for _, d in found), default=0.0)
        worst = points_to_slow(itertools.chain.from_iterable(outside), cruise.kinds, speeds)
        if not worst:
            # Built once, of the turns planned above (remembered by the trajectory code).
            path = stop_free_path(points, cruise.kinds, limits, point_speeds_m_s=speeds)
            slowed = sum(1 for s in speeds if s < v)
            return FittedTurns(path, slowed, first_excess, sum(1 for s in speeds if s == 0.0))
        changed = set()
        for point, excess in worst.items():
            now = speeds[point]
            changed.add(point)
            if now <= MIN_TURN_SPEED_M_S * (1.0 + 1e-9):
                speeds[point] = 0.0  # stop there: the link between stops follows its chord
                continue
            # The room the turn has, if a straight brake's reach tells it; halve the speed
            # where the turn reaches further than that (a turn onto a line at an angle).
            room_m = (run_up_length_m(now, limits, jerk) - excess) * _SAFETY
            guess = _speed_for_reach(room_m, limits, jerk) if room_m > 0.0 else 0.5 * now
            speeds[point] = max(min(guess, _STEP * now), MIN_TURN_SPEED_M_S)
    raise CoverageError(f"stop-free: the turn speeds did not settle in {_ROUNDS} rounds")
