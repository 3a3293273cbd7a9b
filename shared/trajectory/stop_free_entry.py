"""Joining a stop-free flight from rest: a start, a resume after a pause, a restart, a new limit.

A stop-free path is flown at speed from its run-up to its run-out; a vehicle that joins it part
way stands still somewhere first. :func:`entry` says where it waits and what it flies from there
to be back on the path at speed: for a line, a run-up along the line's backward extension that
reaches the joining point at cruise, then the rest of the line; for a connection, a turn from
rest at the joining point into the state the connection ends in. Either way the flight ends in
the state the path's segment ends in, so the path's next segments follow without a jump.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.trajectory.base import Segment, TrajectoryError, Vec2
from shared.trajectory.composite import ChainedSegment, LaterPart, time_at_distance_s
from shared.trajectory.stop_free import (
    CONNECTION,
    LINE,
    StopFreePath,
    _connection,
    _turn,
    line_direction,
    run_up_length_m,
)

__all__ = ["Entry", "entry"]

_ZERO: Vec2 = (0.0, 0.0)
_AT_END_M = 1e-6


@dataclass(frozen=True, slots=True)
class Entry:
    """Where a vehicle waits at rest to join a stop-free path, and what it flies from there.

    ``segment`` starts at rest at ``rest_xy_m``, passes the joining point ``offset_m`` along
    mission segment ``index`` and ends in the state the path's segment ``index`` ends in (after
    the last segment: at rest, the run-out included). For a line joined at speed, ``run_up`` is
    its first piece, the straight run from rest to the joining point, and ``onward`` the rest,
    from the joining point at speed (a transit that arrives there at speed flies that); else
    ``run_up`` is ``None`` and ``onward`` is ``segment``.
    """

    index: int
    offset_m: float
    rest_xy_m: Vec2
    segment: Segment
    run_up: Segment | None = None
    onward: Segment | None = None


def entry(path: StopFreePath, index: int, offset_m: float) -> Entry:
    """How to join ``path`` at ``offset_m`` along segment ``index`` from rest.

    A joining point at the very end of a connection joins the next segment at its start.

    Raises
    ------
    TrajectoryError
        For an index outside the path, or a turn no plan can fly (the message names the segment).

    Examples
    --------
    Two 50 m lines 6 m apart at 8 m/s: joining the first line 20 m along waits 11.9 m behind
    that point (on the line) and runs up to cruise there.

    >>> from shared.trajectory.base import Limits
    >>> from shared.trajectory.stop_free import stop_free_path
    >>> path = stop_free_path([(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"],
    ...                       Limits(8.0, 3.0))
    >>> e = entry(path, 0, 20.0)
    >>> [round(c, 2) for c in e.rest_xy_m], e.segment.end_xy_m, e.segment.end_velocity_xy_m_s
    ([8.13, 0.0], (50.0, 0.0), (8.0, 0.0))
    >>> e = entry(path, 1, 3.0)  # on the turn: from rest at the chord's midpoint to line 2
    >>> e.rest_xy_m, e.segment.end_xy_m, e.segment.end_velocity_xy_m_s
    ((50.0, 3.0), (50.0, 6.0), (-8.0, 0.0))
    >>> entry(path, 3, 0.0)
    Traceback (most recent call last):
    ...
    shared.trajectory.base.TrajectoryError: segment 3 is not on the path (3 segments)
    """
    n = len(path.segments)
    if not 0 <= index < n:
        raise TrajectoryError(f"segment {index} is not on the path ({n} segments)")
    if path.kinds[index] == CONNECTION:
        return _connection_entry(path, index, offset_m)
    return _line_entry(path, index, offset_m)


def _with_run_out(path: StopFreePath, index: int, pieces: list[Segment], kind: str) -> Segment:
    if index == len(path.segments) - 1 and path.run_out is not None:
        pieces = [*pieces, path.run_out]
    return pieces[0] if len(pieces) == 1 else ChainedSegment(pieces, kind=kind)


def _line_entry(path: StopFreePath, index: int, offset_m: float) -> Entry:
    line = path.line_pieces[index]
    assert line is not None  # a line's piece is its motion along it
    offset = min(max(offset_m, 0.0), line.length_m)
    t_s = time_at_distance_s(line, offset)
    state = line.sample(t_s)
    joining = state.position_xy_m
    ux, uy = line_direction(line)
    pieces: list[Segment] = []
    rest = joining
    run_up: Segment | None = None
    if state.speed_m_s > 0.0:  # (the line may start at rest: a stop the station chose)
        lead_m = run_up_length_m(state.speed_m_s, path.limits, path.jerk_max_m_s3)
        rest = (joining[0] - lead_m * ux, joining[1] - lead_m * uy)
        try:
            run_up = _turn(  # remembered: the transit plans it, its arrival asks again
                rest,
                _ZERO,
                joining,
                state.velocity_xy_m_s,
                path.limits,
                jerk_max_m_s3=path.jerk_max_m_s3,
            )
        except TrajectoryError as error:
            raise TrajectoryError(f"segment {index} (line): the run-up: {error}") from error
    if line.length_m - offset > _AT_END_M:
        pieces.append(LaterPart(line, t_s))
    flown = path.segments[index]
    if isinstance(flown, ChainedSegment):  # the line's end loops back onto the next line
        pieces.extend(flown.pieces[1:])
    if run_up is None:
        if not pieces:  # joined at the very end of a line that ends at rest
            pieces.append(_at_rest(joining, path))
        whole = _with_run_out(path, index, pieces, LINE)
        return Entry(index, offset, rest, whole, onward=whole)
    last = index == len(path.segments) - 1 and path.run_out is not None
    # (Nothing onward: joined at the very end of a line that the next segment leaves at rest.)
    onward = _with_run_out(path, index, pieces, LINE) if pieces or last else None
    whole = _with_run_out(path, index, [run_up, *pieces], LINE)
    return Entry(index, offset, rest, whole, run_up=run_up, onward=onward)


def _connection_entry(path: StopFreePath, index: int, offset_m: float) -> Entry:
    flown = path.segments[index]
    (x0, y0) = flown.start_xy_m  # the turning point the connection leaves
    x1, y1 = flown.end_xy_m
    chord_m = math.hypot(x1 - x0, y1 - y0)
    offset = min(max(offset_m, 0.0), chord_m)
    if chord_m - offset <= _AT_END_M and index + 1 < len(path.segments):
        return entry(path, index + 1, 0.0)
    u = offset / chord_m if chord_m > 0.0 else 0.0
    joining = (x0 + u * (x1 - x0), y0 + u * (y1 - y0)) if offset > 0.0 else (x0, y0)
    end = (flown.end_xy_m, flown.end_velocity_xy_m_s)
    if math.dist(joining, flown.end_xy_m) <= _AT_END_M:  # the path's last point: nothing to fly
        from shared.trajectory.segments import LineSegment  # noqa: PLC0415 (a rare case)

        still = LineSegment.rest_to_rest(joining, joining, path.limits)
        return Entry(index, offset, joining, still, onward=still)
    seg = _connection(index, (joining, _ZERO), end, path.limits, path.jerk_max_m_s3)
    whole = _with_run_out(path, index, [seg], CONNECTION)
    return Entry(index, offset, joining, whole, onward=whole)


def _at_rest(point: Vec2, path: StopFreePath) -> Segment:
    """Nothing to fly: a segment that stays at rest at ``point``."""
    from shared.trajectory.segments import LineSegment  # noqa: PLC0415 (a rare case)

    return LineSegment.rest_to_rest(point, point, path.limits)
