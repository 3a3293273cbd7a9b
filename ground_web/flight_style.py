"""How a plan is flown, and what that means for its time, its cruise share and its turn area.

The coverage planner places the turning points; the flight style says how the vehicle flies
them (:class:`shared.messages.FlightStyle`). Both styles are timed with the trajectory code the
daemon flies (:mod:`shared.trajectory`): rest to rest, each segment stops at its end; stop-free,
each line is flown at cruise and the turns lie beyond the line ends.

A stop-free plan must keep its turns in the **turn area**: the field's outer boundary grown by
``turn_margin_m``, without its holes. A plan whose turns leave it is refused with the margin the
turns need, so the operator can allow it or fly rest to rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageError
from shared.messages import FlightStyle
from shared.trajectory import (
    Limits,
    LineSegment,
    StopFreePath,
    TrajectoryError,
    stop_free_path,
)

__all__ = ["CRUISE_TOLERANCE", "FlightFigures", "flight_figures", "turn_area_enu"]

CRUISE_TOLERANCE = 0.05
"""A line counts as cruised where the speed is within 5 % of the cruise speed."""
_CHECK_STEP_S = 0.1  # the stop-free path is checked against the turn area at this time step
_INSIDE_M = 1e-6

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class FlightFigures:
    """A plan's figures in its flight style.

    ``segment_durations_s`` are the mission segments' flight times; ``flight_time_s`` their sum
    (stop-free: with the run-up before the first line and the run-out after the last);
    ``cruise_fraction`` the share of line length flown within 5 % of the cruise speed;
    ``max_overshoot_m`` how far the motion reaches beyond the line ends (0.0 rest to rest).
    """

    style: FlightStyle
    turn_margin_m: float
    segment_durations_s: tuple[float, ...]
    flight_time_s: float
    cruise_fraction: float
    max_overshoot_m: float


def turn_area_enu(field_enu: Polygon, turn_margin_m: float) -> BaseGeometry:
    """The field's outer boundary grown by ``turn_margin_m``, without the field's holes.

    Examples
    --------
    >>> square = Polygon([(0, 0), (10, 0), (10, 10), (0, 10)], [[(4, 4), (6, 4), (6, 6), (4, 6)]])
    >>> round(turn_area_enu(square, 1.0).area, 1)
    139.1
    """
    grown = Polygon(field_enu.exterior).buffer(turn_margin_m) if turn_margin_m > 0.0 else None
    area: BaseGeometry = Polygon(field_enu.exterior) if grown is None else grown
    for hole in field_enu.interiors:
        area = area.difference(Polygon(hole))
    return area


def flight_figures(
    points_enu_m: Sequence[Vec2],
    kinds: Sequence[str],
    limits: Limits,
    style: FlightStyle,
    *,
    field_enu: Polygon,
    turn_margin_m: float = 0.0,
) -> FlightFigures:
    """The figures of the path ``points_enu_m`` flown in ``style`` over ``field_enu``.

    Raises
    ------
    CoverageError
        A stop-free flight that no turn can fly, or whose turns leave the turn area (the message
        says where and how much margin they need).

    Examples
    --------
    Two 50 m lines 6 m apart in a 50 x 6 m field at 8 m/s and 3 m/s^2:

    >>> field = Polygon([(0, 0), (50, 0), (50, 6), (0, 6)])
    >>> points, kinds = [(0, 0), (50, 0), (50, 6), (0, 6)], ["line", "connection", "line"]
    >>> rest = flight_figures(points, kinds, Limits(8.0, 3.0), FlightStyle.REST_TO_REST,
    ...                       field_enu=field)
    >>> round(rest.flight_time_s, 2), round(rest.cruise_fraction, 2)
    (23.56, 0.5)
    >>> free = flight_figures(points, kinds, Limits(8.0, 3.0), FlightStyle.STOP_FREE,
    ...                       field_enu=field, turn_margin_m=13.0)
    >>> round(free.flight_time_s, 2), free.cruise_fraction, round(free.max_overshoot_m, 1)
    (24.23, 1.0, 12.2)
    >>> flight_figures(points, kinds, Limits(8.0, 3.0), FlightStyle.STOP_FREE, field_enu=field)
    Traceback (most recent call last):
    ...
    ground_web.coverage.errors.CoverageError: stop-free: the turn after segment 0 reaches 12.2 m \
outside the turn area (the fence + turn_margin_m 0 m, holes excluded); allow turn_margin_m of \
at least 12.2 m or fly rest-to-rest
    """
    if style is FlightStyle.REST_TO_REST:
        return _rest_to_rest(points_enu_m, kinds, limits, turn_margin_m)
    try:
        path = stop_free_path(points_enu_m, kinds, limits)
    except TrajectoryError as exc:
        raise CoverageError(f"stop-free: {exc}") from exc
    _check_turn_area(path, field_enu, turn_margin_m)
    return FlightFigures(
        style=style,
        turn_margin_m=turn_margin_m,
        segment_durations_s=path.segment_durations_s,
        flight_time_s=path.duration_s,
        cruise_fraction=path.line_cruise_fraction,
        max_overshoot_m=path.max_overshoot_m,
    )


def _rest_to_rest(
    points: Sequence[Vec2], kinds: Sequence[str], limits: Limits, turn_margin_m: float
) -> FlightFigures:
    segments = [
        LineSegment.rest_to_rest(a, b, limits, kind)
        for a, b, kind in zip(points[:-1], points[1:], kinds, strict=True)
    ]
    lines = [seg for seg in segments if seg.kind == "line"]
    line_m = sum(seg.length_m for seg in lines)
    floor = (1.0 - CRUISE_TOLERANCE) * limits.v_max_m_s
    cruise_m = sum(seg.distance_above_speed_m(floor) for seg in lines)
    durations = tuple(seg.duration_s for seg in segments)
    return FlightFigures(
        style=FlightStyle.REST_TO_REST,
        turn_margin_m=turn_margin_m,
        segment_durations_s=durations,
        flight_time_s=sum(durations),
        cruise_fraction=cruise_m / line_m if line_m > 0.0 else 0.0,
        max_overshoot_m=0.0,
    )


def _check_turn_area(path: StopFreePath, field_enu: Polygon, turn_margin_m: float) -> None:
    area = turn_area_enu(field_enu, turn_margin_m)
    steps = max(math.ceil(path.duration_s / _CHECK_STEP_S), 1)
    samples = [path.sample(path.duration_s * k / steps) for k in range(steps + 1)]
    points = shapely.points([s.position_xy_m for s in samples])
    outside = shapely.distance(area, points)
    worst = int(outside.argmax())
    if float(outside[worst]) <= _INSIDE_M:
        return
    # The margin the turns need past the outer boundary (holes cannot be fixed by a margin).
    needed_m = float(shapely.distance(Polygon(field_enu.exterior), points).max())
    index = samples[worst].segment_index
    where = "the run-up" if index < 0 else f"the turn after segment {max(index - 1, 0)}"
    if index >= len(path.segments):
        where = "the run-out"
    elif index >= 0 and path.kinds[index] == "line":
        where = f"segment {index} (line)"
    advice = (
        f"allow turn_margin_m of at least {math.ceil(needed_m * 10.0) / 10.0:.1f} m"
        if needed_m > turn_margin_m
        else "a hole is in the way: fly rest-to-rest"
    )
    raise CoverageError(
        f"stop-free: {where} reaches {float(outside[worst]):.1f} m outside the turn area (the"
        f" fence + turn_margin_m {turn_margin_m:g} m, holes excluded); {advice}"
        + (" or fly rest-to-rest" if needed_m > turn_margin_m else "")
    )
