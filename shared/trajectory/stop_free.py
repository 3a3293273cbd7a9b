"""The stop-free path of a whole mission: lines at cruise speed, turns between them that never stop.

Every inspection line is a :class:`~shared.trajectory.cruise.CruiseSegment` at ``v_max``; every
connection between two lines is a jerk-limited turn (:func:`~shared.trajectory.turn.plan_turn`)
from the end of one line at cruise to the start of the next at cruise. The vehicle waits at rest
on the backward extension of the first line and runs up to cruise speed before it (the run-up);
after the last line it brakes to rest beyond it (the run-out).

The mission's segment indexing is kept 1:1 (photos, sorties and progress are addressed by segment
index): ``segments[i]`` flies mission segment ``i``. The run-up and run-out are extra pieces
outside that indexing. Edge cases:

- a connection at the very start or end of the path (say from the UAV's start point) starts or
  ends at rest, and then takes the place of the run-up or run-out;
- two connections in a row (a link routed round a corner): the shared vertex is passed moving
  where that is quicker;
- two lines in a row: chained at cruise if the velocity does not change, otherwise the first is
  flown to its end and then loops back onto the second (a turn at the shared point);
- a long connection, between blocks of a concave field, that no single turn keeps within the
  limits, or that a single turn flies slowly: turned onto the chord, flown at cruise along it,
  and turned onto the next line.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from shared.trajectory.base import Limits, Segment, TrajectoryError, Vec2, check_vec2
from shared.trajectory.composite import ChainedSegment
from shared.trajectory.cruise import CruiseSegment
from shared.trajectory.mission import JOIN_TOLERANCE_M_S, MissionSample, MissionTrajectory
from shared.trajectory.turn import TURN_JERK_M_S3, TurnSegment, _projection_max, plan_turn

__all__ = ["StopFreePath", "stop_free_path", "velocity_reversal_bound_s"]

LINE, CONNECTION = "line", "connection"
CRUISE_TOLERANCE = 0.05  # a line counts as cruised where the speed is within 5 % of v_max
_ZERO: Vec2 = (0.0, 0.0)
# A connection longer than this many v^2 / a also tries the turn-cruise-turn form: a single turn
# onto a far line is feasible there only with a low cross speed, which is slow.
_LONG_CHORD_TURNS = 2.0
_LEAD_TURNS = (0.5, 1.0, 2.0)  # lead-in distances (in v^2 / a) of the turns onto the chord tried
_THROUGH_SPEEDS = (1.0, 0.4)  # of v_max cos(half the turn angle): vertex speeds tried
_THROUGH_MIN_COS = 0.1  # sharper vertices than some 170 degrees are passed at rest


#: :func:`~shared.trajectory.turn.plan_turn`, remembered: the turn fitting
#: (:mod:`ground_web.turn_fit`) plans the pieces of a path one turn at a time and then the whole
#: path once, which plans none of them again. Turns are immutable values, so sharing them is safe.
_turn = functools.lru_cache(maxsize=16_384)(plan_turn)


def velocity_reversal_bound_s(
    line_lengths_m: Sequence[float], turn_count: int, limits: Limits
) -> float:
    """The lower bound on a boustrophedon's coverage time: lines at cruise, a reversal per turn.

    Each line takes ``length / v_max``; each turn reverses the velocity from ``+v_max`` to
    ``-v_max``, which at ``|a| <= a_max`` takes at least ``2 v_max / a_max``.

    Examples
    --------
    The paper's field at 4 m: 6 lines of 51 m and 5 turns at v 8 m/s, a 3 m/s^2.

    >>> round(velocity_reversal_bound_s([51.0] * 6, 5, Limits(8.0, 3.0)), 1)
    64.9
    >>> velocity_reversal_bound_s([-1.0], 0, Limits(8.0, 3.0))
    Traceback (most recent call last):
    ...
    shared.trajectory.base.TrajectoryError: line_lengths_m[0] must be a finite length >= 0, got -1.0
    """
    if not isinstance(limits, Limits):
        raise TrajectoryError(f"limits must be a Limits, got {limits!r}")
    if isinstance(turn_count, bool) or not isinstance(turn_count, int) or turn_count < 0:
        raise TrajectoryError(f"turn_count must be an integer >= 0, got {turn_count!r}")
    total_m = 0.0
    for i, length in enumerate(line_lengths_m):
        if not (math.isfinite(length) and length >= 0.0):
            raise TrajectoryError(
                f"line_lengths_m[{i}] must be a finite length >= 0, got {length!r}"
            )
        total_m += float(length)
    v, a = limits.v_max_m_s, limits.a_max_m_s2
    return total_m / v + turn_count * 2.0 * v / a


def _reach_m(segment: Segment, origin: Vec2, direction: Vec2) -> float:
    """Exact maximum of ``(p(t) - origin) . direction`` over a segment (turns, cruises, chains)."""
    if isinstance(segment, TurnSegment):
        return _projection_max(
            segment.section_times_s, segment.sections, segment.duration_s, origin, direction
        )
    if isinstance(segment, ChainedSegment):
        return max(_reach_m(piece, origin, direction) for piece in segment.pieces)
    # A straight piece: the extremes of a linear function are at its ends.
    return max(
        (p[0] - origin[0]) * direction[0] + (p[1] - origin[1]) * direction[1]
        for p in (segment.start_xy_m, segment.end_xy_m)
    )


@dataclass(frozen=True, slots=True)
class _Motion:
    """A piece flown between lines, and the lines it leaves and joins (segment indices)."""

    segment: Segment
    after_line: int | None
    before_line: int | None


@dataclass(frozen=True, slots=True)
class StopFreePath:
    """A mission flown stop-free; build it with :func:`stop_free_path`.

    ``segments[i]`` flies mission segment ``i`` (of kind ``kinds[i]``); ``line_pieces[i]`` is the
    motion along line ``i`` (``None`` for a connection): a cruise, or where a line end is passed
    slower than cruise (``point_speeds_m_s``, one per turning point), a straight run that slows
    to that speed at the end and speeds up from it at the start. ``run_up`` starts at rest where the
    vehicle waits and ends at the first line's start at cruise; ``run_out`` brakes from the last
    line's end to rest. Either is ``None`` where the path starts or ends with a connection (that
    connection then starts or ends at rest). The path's clock starts at the run-up's start.
    """

    segments: tuple[Segment, ...]
    kinds: tuple[str, ...]
    line_pieces: tuple[Segment | None, ...]
    run_up: TurnSegment | None
    run_out: TurnSegment | None
    limits: Limits
    jerk_max_m_s3: float
    point_speeds_m_s: tuple[float, ...]
    # How it is flown, for the properties below: not part of the value's contract.
    _motions: tuple[_Motion, ...] = field(repr=False, compare=False)
    _chain: MissionTrajectory = field(repr=False, compare=False)

    @property
    def start_xy_m(self) -> Vec2:
        """Where the vehicle waits at rest before the path."""
        return self._chain.segments[0].start_xy_m

    @property
    def end_xy_m(self) -> Vec2:
        """Where the vehicle comes to rest after the path."""
        return self._chain.segments[-1].end_xy_m

    @property
    def duration_s(self) -> float:
        """Run-up, all segments and run-out."""
        return self._chain.duration_s

    @property
    def segment_durations_s(self) -> tuple[float, ...]:
        return tuple(seg.duration_s for seg in self.segments)

    def remaining_s(self, index: int) -> float:
        """Flight time of segments ``index..`` and the run-out (0.0 past the last segment)."""
        return sum(seg.duration_s for seg in self.segments[max(index, 0) :]) + self.run_out_s

    def flown_segment(self, index: int) -> Segment:
        """What flying segment ``index`` means: the segment, with the run-out after the last."""
        seg = self.segments[index]
        if index == len(self.segments) - 1 and self.run_out is not None:
            return ChainedSegment([seg, self.run_out], kind=seg.kind)
        return seg

    @property
    def run_up_s(self) -> float:
        return self.run_up.duration_s if self.run_up is not None else 0.0

    @property
    def run_out_s(self) -> float:
        return self.run_out.duration_s if self.run_out is not None else 0.0

    @property
    def coverage_duration_s(self) -> float:
        """From the first line's start to the last line's end (0.0 without lines)."""
        lines = [i for i, kind in enumerate(self.kinds) if kind == LINE]
        if not lines:
            return 0.0
        return sum(seg.duration_s for seg in self.segments[lines[0] : lines[-1] + 1])

    @property
    def line_cruise_fraction(self) -> float:
        """Share of inspection-line length flown within 5 % of the cruise speed ``v_max``.

        Measured from the line pieces' speed profiles, not assumed (0.0 without lines).
        """
        pieces = [p for p in self.line_pieces if p is not None]
        total_m = sum(p.length_m for p in pieces)
        floor_m_s = (1.0 - CRUISE_TOLERANCE) * self.limits.v_max_m_s
        cruise_m = sum(p.distance_above_speed_m(floor_m_s) for p in pieces)
        return cruise_m / total_m if total_m > 0.0 else 0.0

    @property
    def max_overshoot_m(self) -> float:
        """How far the motion between lines reaches beyond the line ends, along each line.

        For every line end: the furthest the adjacent turn, run-up or run-out goes beyond the end
        point along the line's direction (beyond its start: against it). The turn area an operator
        must allow past the line ends; 0.0 without lines. A connection to a far block of a
        concave field counts its whole reach: where that block lies beyond a line end along the
        line, the figure is the length of the link, not a turn area.
        """
        best = 0.0
        for motion in self._motions:
            if motion.after_line is not None:
                line = self.line_pieces[motion.after_line]
                assert line is not None
                best = max(best, _reach_m(motion.segment, line.end_xy_m, line_direction(line)))
            if motion.before_line is not None:
                line = self.line_pieces[motion.before_line]
                assert line is not None
                ux, uy = line_direction(line)
                best = max(best, _reach_m(motion.segment, line.start_xy_m, (-ux, -uy)))
        return best

    def sample(self, t_s: float) -> MissionSample:
        """The reference at ``t_s`` from the run-up's start, clamped to ``[0, duration_s]``.

        ``segment_index`` is the mission's: -1 during the run-up, ``len(segments)`` during the
        run-out; ``distance_along_m`` counts from the run-up's start.

        Examples
        --------
        >>> points, kinds = [(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"]
        >>> path = stop_free_path(points, kinds, Limits(8.0, 3.0))
        >>> path.sample(0.0).segment_index, path.sample(0.0).velocity_xy_m_s
        (-1, (0.0, 0.0))
        >>> on_line = path.sample(path.run_up_s + 1.0)
        >>> on_line.segment_index, on_line.position_xy_m, on_line.velocity_xy_m_s
        (0, (8.0, 0.0), (8.0, 0.0))
        >>> path.sample(1e9).segment_index, path.sample(1e9).finished
        (3, True)
        """
        s = self._chain.sample(t_s)
        index = s.segment_index - (1 if self.run_up is not None else 0)
        return MissionSample(
            s.position_xy_m,
            s.velocity_xy_m_s,
            s.acceleration_xy_m_s2,
            s.jerk_xy_m_s3,
            index,
            s.segment_t_s,
            s.distance_along_m,
            s.finished,
        )


def line_direction(piece: Segment) -> Vec2:
    """The unit vector from a line piece's start to its end."""
    (x0, y0), (x1, y1) = piece.start_xy_m, piece.end_xy_m
    length = math.hypot(x1 - x0, y1 - y0)
    return ((x1 - x0) / length, (y1 - y0) / length)


def line_piece(
    index: int,
    start_xy_m: Vec2,
    end_xy_m: Vec2,
    speeds_m_s: tuple[float, float],
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
) -> Segment:
    """Line ``index`` from ``start_xy_m`` at ``speeds_m_s[0]`` to ``end_xy_m`` at
    ``speeds_m_s[1]``, at cruise between them; a plain cruise when both are the cruise speed.

    Raises
    ------
    TrajectoryError
        Where no turn flies it (the message names the segment).

    Examples
    --------
    >>> limits = Limits(8.0, 3.0)
    >>> type(line_piece(0, (0.0, 0.0), (50.0, 0.0), (8.0, 8.0), limits)).__name__
    'CruiseSegment'
    >>> slowed = line_piece(0, (0.0, 0.0), (50.0, 0.0), (8.0, 2.0), limits)
    >>> slowed.end_velocity_xy_m_s, round(slowed.duration_s, 2)
    ((2.0, 0.0), 7.11)
    """
    v = limits.v_max_m_s
    start, end, speeds = start_xy_m, end_xy_m, speeds_m_s
    if min(speeds) >= v * (1.0 - 1e-12):
        return CruiseSegment(start, end, v, limits)
    dx, dy = end[0] - start[0], end[1] - start[1]
    length = math.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    try:
        return _turn(
            start, (speeds[0] * ux, speeds[0] * uy), end, (speeds[1] * ux, speeds[1] * uy),
            limits, jerk_max_m_s3=jerk_max_m_s3,
        )  # fmt: skip
    except TrajectoryError as error:
        raise TrajectoryError(f"segment {index} (line): {error}") from error


def corner_loop(
    index: int,
    velocity_in_xy_m_s: Vec2,
    velocity_out_xy_m_s: Vec2,
    at_xy_m: Vec2,
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
) -> TurnSegment | None:
    """The loop at ``at_xy_m`` from the end of line ``index`` onto the line after it (``None``
    where the velocity does not change: the lines are chained at cruise).

    Raises
    ------
    TrajectoryError
        Where no turn flies it (the message names the segment).

    Examples
    --------
    A right angle at cruise: the loop goes on beyond the corner and comes back to it.

    >>> loop = corner_loop(0, (8.0, 0.0), (0.0, 8.0), (50.0, 0.0), Limits(8.0, 3.0))
    >>> loop.start_xy_m == loop.end_xy_m == (50.0, 0.0), round(loop.overshoot_start_m, 1)
    (True, 15.9)
    >>> corner_loop(0, (8.0, 0.0), (8.0, 0.0), (50.0, 0.0), Limits(8.0, 3.0)) is None
    True
    """
    if math.dist(velocity_in_xy_m_s, velocity_out_xy_m_s) <= JOIN_TOLERANCE_M_S:
        return None
    try:
        return _turn(
            at_xy_m, velocity_in_xy_m_s, at_xy_m, velocity_out_xy_m_s, limits,
            jerk_max_m_s3=jerk_max_m_s3,
        )  # fmt: skip
    except TrajectoryError as error:
        raise TrajectoryError(
            f"segment {index} (line): the corner onto line {index + 1}: {error}"
        ) from error


def run_up_turn(
    start_xy_m: Vec2,
    velocity_xy_m_s: Vec2,
    direction_xy: Vec2,
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
) -> TurnSegment | None:
    """The run from rest, on the backward extension of the path's first line (unit vector
    ``direction_xy``), to its start ``start_xy_m`` at ``velocity_xy_m_s`` (``None`` at rest).

    Examples
    --------
    >>> run_up = run_up_turn((0.0, 0.0), (8.0, 0.0), (1.0, 0.0), Limits(8.0, 3.0))
    >>> [round(c, 2) for c in run_up.start_xy_m], round(run_up.duration_s, 2)
    ([-11.87, 0.0], 2.97)
    """
    return _rest_turn(
        start_xy_m, velocity_xy_m_s, direction_xy, limits, jerk_max_m_s3, to_rest=False
    )


def run_out_turn(
    end_xy_m: Vec2,
    velocity_xy_m_s: Vec2,
    direction_xy: Vec2,
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
) -> TurnSegment | None:
    """The brake from the end ``end_xy_m`` of the path's last line (unit vector
    ``direction_xy``), passed at ``velocity_xy_m_s``, to rest beyond it (``None`` at rest).

    Examples
    --------
    >>> run_out = run_out_turn((50.0, 0.0), (8.0, 0.0), (1.0, 0.0), Limits(8.0, 3.0))
    >>> [round(c, 2) for c in run_out.end_xy_m], run_out.end_velocity_xy_m_s
    ([61.87, 0.0], (0.0, 0.0))
    """
    return _rest_turn(end_xy_m, velocity_xy_m_s, direction_xy, limits, jerk_max_m_s3, to_rest=True)


def _rest_turn(
    at_xy_m: Vec2,
    velocity_xy_m_s: Vec2,
    direction_xy: Vec2,
    limits: Limits,
    jerk_max_m_s3: float,
    *,
    to_rest: bool,
) -> TurnSegment | None:
    """The straight run between rest and ``at_xy_m`` at ``velocity_xy_m_s`` along the unit vector
    ``direction_xy``: from rest behind the point, or (``to_rest``) to rest beyond it."""
    speed = math.hypot(*velocity_xy_m_s)
    if speed <= 0.0:
        return None
    lead_m = run_up_length_m(speed, limits, jerk_max_m_s3)
    (x, y), (ux, uy) = at_xy_m, direction_xy
    if to_rest:
        return _turn(
            (x, y), velocity_xy_m_s, (x + lead_m * ux, y + lead_m * uy), _ZERO,
            limits, jerk_max_m_s3=jerk_max_m_s3,
        )  # fmt: skip
    return _turn(
        (x - lead_m * ux, y - lead_m * uy), _ZERO, (x, y), velocity_xy_m_s,
        limits, jerk_max_m_s3=jerk_max_m_s3,
    )  # fmt: skip


def straight_change_m(v0_m_s: float, v1_m_s: float, limits: Limits, jerk_max_m_s3: float) -> float:
    """How far a time-optimal, jerk-limited straight change from ``v0_m_s`` to ``v1_m_s`` goes.

    Under ``|a| <= a_max`` and ``|jerk| <= jerk_max`` the profile is symmetric in time, so its
    mean speed is the mean of the two speeds.

    Examples
    --------
    >>> round(straight_change_m(8.0, 2.0, Limits(8.0, 3.0), 10.0), 2)
    11.5
    >>> round(straight_change_m(0.0, 8.0, Limits(8.0, 3.0), 10.0), 2)  # a run-up to cruise
    11.87
    """
    dv, a = abs(v1_m_s - v0_m_s), limits.a_max_m_s2
    if dv >= a * a / jerk_max_m_s3:  # the acceleration reaches a_max: ramp, hold, ramp down
        duration_s = dv / a + a / jerk_max_m_s3
    else:  # it peaks at sqrt(dv j) half way
        duration_s = 2.0 * math.sqrt(dv / jerk_max_m_s3)
    return (v0_m_s + v1_m_s) / 2.0 * duration_s


def run_up_length_m(speed_m_s: float, limits: Limits, jerk_max_m_s3: float) -> float:
    """How far behind a point a run from rest to ``speed_m_s`` there starts (a hair more than
    the straight, time-optimal run needs: never short of speed)."""
    return straight_change_m(0.0, speed_m_s, limits, jerk_max_m_s3) + 1e-6


def _point_speeds(given: Sequence[float] | None, count: int, v_max_m_s: float) -> tuple[float, ...]:
    if given is None:
        return (v_max_m_s,) * count
    speeds = tuple(given)
    if len(speeds) != count:
        raise TrajectoryError(
            f"point_speeds_m_s must have one entry per turning point ({count}), got {len(speeds)}"
        )
    for i, speed in enumerate(speeds):
        if not (math.isfinite(speed) and speed >= 0.0):
            raise TrajectoryError(f"point_speeds_m_s[{i}] must be a speed >= 0, got {speed!r}")
    return tuple(min(float(speed), v_max_m_s) for speed in speeds)


def _connection(
    index: int,
    start: tuple[Vec2, Vec2],
    end: tuple[Vec2, Vec2],
    limits: Limits,
    jerk_max_m_s3: float,
) -> Segment:
    """The quickest of a single turn and, for a long chord, turn onto it, cruise, turn off it.

    ``start`` and ``end`` are (position, velocity) pairs.
    """
    (p0, v0), (p1, v1) = start, end
    candidates: list[Segment] = []
    failure: TrajectoryError | None = None
    try:
        candidates.append(_turn(p0, v0, p1, v1, limits, jerk_max_m_s3=jerk_max_m_s3))
    except TrajectoryError as error:
        failure = error
    v, a = limits.v_max_m_s, limits.a_max_m_s2
    chord = (p1[0] - p0[0], p1[1] - p0[1])
    chord_m = math.hypot(*chord)
    scale_m = v * v / a
    if chord_m > _LONG_CHORD_TURNS * scale_m or not candidates:
        c = (chord[0] / chord_m, chord[1] / chord_m)
        vc = (v * c[0], v * c[1])
        for lead in _LEAD_TURNS:
            lead_m = lead * scale_m
            if 2.0 * lead_m >= chord_m:
                continue
            q0 = (p0[0] + lead_m * c[0], p0[1] + lead_m * c[1])
            q1 = (p1[0] - lead_m * c[0], p1[1] - lead_m * c[1])
            try:
                onto = _turn(p0, v0, q0, vc, limits, jerk_max_m_s3=jerk_max_m_s3)
                off = _turn(q1, vc, p1, v1, limits, jerk_max_m_s3=jerk_max_m_s3)
            except TrajectoryError as error:
                failure = error
                continue
            cruise = CruiseSegment(q0, q1, v, limits)
            candidates.append(ChainedSegment([onto, cruise, off], kind=CONNECTION))
    if not candidates:
        raise TrajectoryError(f"segment {index} (connection): {failure}")
    return min(candidates, key=lambda seg: seg.duration_s)


def _through_link(
    index: int,
    start: tuple[Vec2, Vec2],
    ahead: Sequence[Vec2],
    after_velocity_xy_m_s: Vec2,
    *,
    limits: Limits,
    jerk_max_m_s3: float,
    vertex_speed_m_s: float,
) -> Segment:
    """Connection ``index``, followed by another connection: through their shared vertex moving.

    A link routed as several connections (round a concave corner) would otherwise stop at every
    vertex. The vertex is passed along the bisector of the two chords, at a speed chosen from a
    few (rest included) for the shortest of this connection and a first plan of the next one
    (to ``ahead[1]``, arriving with ``after_velocity_xy_m_s``): greedy, one vertex at a time;
    never faster than ``vertex_speed_m_s`` (0: the vertex is passed at rest).
    """
    (p0, _), (p1, p2) = start, ahead
    c_in = (p1[0] - p0[0], p1[1] - p0[1])
    c_out = (p2[0] - p1[0], p2[1] - p1[1])
    n_in, n_out = math.hypot(*c_in), math.hypot(*c_out)
    bx, by = c_in[0] / n_in + c_out[0] / n_out, c_in[1] / n_in + c_out[1] / n_out
    half_cos = math.hypot(bx, by) / 2.0  # cos of half the turn angle at the vertex
    candidates: list[Vec2] = [_ZERO]
    if half_cos > _THROUGH_MIN_COS:
        b = math.hypot(bx, by)
        for fraction in _THROUGH_SPEEDS:
            speed = min(fraction * half_cos * limits.v_max_m_s, vertex_speed_m_s)
            if speed > 0.0:
                candidates.append((speed * bx / b, speed * by / b))
    best: tuple[float, Segment] | None = None
    failure: TrajectoryError | None = None
    for velocity in candidates:
        try:
            here = _connection(index, start, (p1, velocity), limits, jerk_max_m_s3)
            nxt = _connection(
                index + 1, (p1, velocity), (p2, after_velocity_xy_m_s), limits, jerk_max_m_s3
            )
        except TrajectoryError as error:
            failure = error
            continue
        total = here.duration_s + nxt.duration_s
        if best is None or total < best[0]:
            best = (total, here)
    if best is None:
        assert failure is not None
        raise failure
    return best[1]


def connections_between(
    points_xy_m: Sequence[Vec2],
    start_velocity_xy_m_s: Vec2,
    end_velocity_xy_m_s: Vec2,
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
    vertex_speeds_m_s: Sequence[float] | None = None,
    first_index: int = 0,
) -> tuple[Segment, ...]:
    """The motion between two lines: connections through ``points_xy_m``, one fewer than points.

    It leaves ``points_xy_m[0]`` (the end of the line before, or the path's start) with
    ``start_velocity_xy_m_s`` and reaches ``points_xy_m[-1]`` (the start of the line after, or
    the path's end) with ``end_velocity_xy_m_s``; each vertex between two connections is passed
    at most at its ``vertex_speeds_m_s`` entry (default ``v_max``). This is what
    :func:`stop_free_path` flies between two lines, and depends on nothing else: a turn can be
    planned again alone when its end speeds change. ``first_index`` is the mission segment index
    of the first connection, for the messages.

    Raises
    ------
    TrajectoryError
        Where no turn flies a connection (the message names its segment index).

    Examples
    --------
    A turn onto the next line 6 m away, at cruise and at 2 m/s:

    >>> limits = Limits(8.0, 3.0)
    >>> fast = connections_between([(50, 0), (50, 6)], (8.0, 0.0), (-8.0, 0.0), limits)
    >>> slow = connections_between([(50, 0), (50, 6)], (2.0, 0.0), (-2.0, 0.0), limits)
    >>> round(fast[0].duration_s, 2), round(fast[0].overshoot_start_m, 1)
    (5.79, 12.2)
    >>> round(slow[0].duration_s, 2), round(slow[0].overshoot_start_m, 1)
    (3.26, 1.7)
    """
    points = [check_vec2(f"points_xy_m[{i}]", p) for i, p in enumerate(points_xy_m)]
    count = len(points) - 1
    caps = (
        (limits.v_max_m_s,) * (count - 1) if vertex_speeds_m_s is None else tuple(vertex_speeds_m_s)
    )
    if count < 1 or len(caps) != count - 1:
        raise TrajectoryError(
            f"connections_between needs 2 or more points and one vertex speed per inner point, "
            f"got {len(points)} points and {len(caps)} speeds"
        )
    segments: list[Segment] = []
    velocity = start_velocity_xy_m_s
    for k in range(count):
        index = first_index + k
        start = (points[k], velocity)
        if k + 1 < count:
            # The next connection's first plan arrives as this run ends, or at rest at a vertex.
            ahead = end_velocity_xy_m_s if k + 2 == count else _ZERO
            seg = _through_link(
                index, start, points[k + 1 : k + 3], ahead,
                limits=limits, jerk_max_m_s3=jerk_max_m_s3, vertex_speed_m_s=caps[k],
            )  # fmt: skip
        else:
            seg = _connection(
                index, start, (points[k + 1], end_velocity_xy_m_s), limits, jerk_max_m_s3
            )
        segments.append(seg)
        velocity = seg.end_velocity_xy_m_s
    return tuple(segments)


def stop_free_path(
    points_xy_m: Sequence[Vec2],
    kinds: Sequence[str],
    limits: Limits,
    *,
    jerk_max_m_s3: float = TURN_JERK_M_S3,
    point_speeds_m_s: Sequence[float] | None = None,
) -> StopFreePath:
    """The stop-free path of a mission: each line at ``v_max``, turns between them at speed.

    ``points_xy_m`` are the mission's turning points (any horizontal frame, metres), ``kinds``
    the kind of each segment between them (``"line"`` or ``"connection"``). The limits are norms
    in the plane; ``jerk_max_m_s3`` bounds the jerk of turns, run-up and run-out per axis of each
    turn's frame. ``point_speeds_m_s`` (one per turning point, default ``v_max`` everywhere;
    above ``v_max`` counts as ``v_max``) is the speed a line passes its end points at, and the
    most a vertex between two connections is passed at: a turn in a tight turn area is flown
    slower, the line slowing down before its end and speeding up after its start; at 0 the
    vehicle stops there, and a connection between two stops is flown straight along its chord.
    See the module notes for the edge cases.

    Raises
    ------
    TrajectoryError
        For fewer than two points, a ``kinds`` of the wrong length or with an unknown kind, a
        non-finite point, a zero-length segment, or a connection no turn can fly (the message
        names the segment index).

    Examples
    --------
    Two 50 m lines 6 m apart at 8 m/s with 3 m/s^2: the turn takes a little more than the
    velocity reversal ``2 v / a = 5.33 s`` and reaches 12.2 m beyond the line ends.

    >>> path = stop_free_path([(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"],
    ...                       Limits(8.0, 3.0))
    >>> [type(s).__name__ for s in path.segments]
    ['CruiseSegment', 'TurnSegment', 'CruiseSegment']
    >>> [round(t, 2) for t in path.segment_durations_s], round(path.run_up_s, 2)
    ([6.25, 5.79, 6.25], 2.97)
    >>> [round(c, 2) for c in path.start_xy_m], path.line_cruise_fraction
    ([-11.87, 0.0], 1.0)
    >>> round(path.max_overshoot_m, 1), round(path.duration_s, 2)
    (12.2, 24.23)
    >>> stop_free_path([(0, 0), (50, 0), (50, 0)], ["line", "connection"], Limits(8.0, 3.0))
    Traceback (most recent call last):
    ...
    shared.trajectory.base.TrajectoryError: segment 1 (connection) has zero length at (50.0, 0.0)
    """
    if not isinstance(limits, Limits):
        raise TrajectoryError(f"limits must be a Limits, got {limits!r}")
    points = [check_vec2(f"points_xy_m[{i}]", p) for i, p in enumerate(points_xy_m)]
    if len(points) < 2:
        raise TrajectoryError(
            f"a stop-free path needs at least 2 turning points, got {len(points)}"
        )
    n = len(points) - 1
    kinds_t = tuple(kinds)
    if len(kinds_t) != n:
        raise TrajectoryError(
            f"kinds must have one entry per segment ({n} for {n + 1} points), got {len(kinds_t)}"
        )
    for i, kind in enumerate(kinds_t):
        if kind not in (LINE, CONNECTION):
            raise TrajectoryError(f"segment {i}: kind must be 'line' or 'connection', got {kind!r}")
        if points[i] == points[i + 1]:
            raise TrajectoryError(f"segment {i} ({kind}) has zero length at {points[i]}")
    v = limits.v_max_m_s
    speeds = _point_speeds(point_speeds_m_s, len(points), v)
    cruises: list[Segment | None] = [
        line_piece(
            i, points[i], points[i + 1], (speeds[i], speeds[i + 1]), limits,
            jerk_max_m_s3=jerk_max_m_s3,
        )
        if kind == LINE
        else None
        for i, kind in enumerate(kinds_t)
    ]  # fmt: skip

    def entry_velocity(i: int) -> Vec2:  # the velocity segment i starts with
        cruise = cruises[i] if 0 <= i < n else None
        return cruise.start_velocity_xy_m_s if cruise is not None else _ZERO

    segments: list[Segment] = []
    motions: list[_Motion] = []
    i = 0
    while i < n:
        cruise = cruises[i]
        if cruise is None:  # a run of connections, from line i - 1 (if any) to the next line
            last = i
            while last + 1 < n and cruises[last + 1] is None:
                last += 1
            start_velocity = segments[-1].end_velocity_xy_m_s if segments else _ZERO
            run = connections_between(
                points[i : last + 2], start_velocity, entry_velocity(last + 1), limits,
                jerk_max_m_s3=jerk_max_m_s3, vertex_speeds_m_s=speeds[i + 1 : last + 1],
                first_index=i,
            )  # fmt: skip
            for k, seg in enumerate(run, start=i):
                after = k - 1 if k > 0 and cruises[k - 1] is not None else None
                before = k + 1 if k + 1 < n and cruises[k + 1] is not None else None
                segments.append(seg)
                motions.append(_Motion(seg, after, before))
            i = last + 1
            continue
        following = cruises[i + 1] if i + 1 < n else None
        loop = (
            None
            if following is None
            else corner_loop(
                i, cruise.end_velocity_xy_m_s, following.start_velocity_xy_m_s, points[i + 1],
                limits, jerk_max_m_s3=jerk_max_m_s3,
            )
        )  # fmt: skip
        if loop is None:
            segments.append(cruise)
        else:
            segments.append(ChainedSegment([cruise, loop], kind=LINE))
            motions.append(_Motion(loop, i, i + 1))
        i += 1

    run_up = run_out = None
    first, last_piece = cruises[0], cruises[-1]
    if first is not None:
        run_up = run_up_turn(
            first.start_xy_m, first.start_velocity_xy_m_s, line_direction(first), limits,
            jerk_max_m_s3=jerk_max_m_s3,
        )  # fmt: skip
    if run_up is not None:
        motions.insert(0, _Motion(run_up, None, 0))
    if last_piece is not None:
        run_out = run_out_turn(
            last_piece.end_xy_m, last_piece.end_velocity_xy_m_s, line_direction(last_piece),
            limits, jerk_max_m_s3=jerk_max_m_s3,
        )  # fmt: skip
    if run_out is not None:
        motions.append(_Motion(run_out, n - 1, None))
    chain = MissionTrajectory(
        [*([run_up] if run_up else []), *segments, *([run_out] if run_out else [])]
    )
    return StopFreePath(
        segments=tuple(segments),
        kinds=kinds_t,
        line_pieces=tuple(cruises),
        run_up=run_up,
        run_out=run_out,
        limits=limits,
        jerk_max_m_s3=jerk_max_m_s3,
        point_speeds_m_s=speeds,
        _motions=tuple(motions),
        _chain=chain,
    )
