"""How a plan is flown, and what that means for its time, its cruise share and its turn area.

The coverage planner places the turning points; the flight style says how the vehicle flies
them (:class:`shared.messages.FlightStyle`). Both styles are timed with the trajectory code the
daemon flies (:mod:`shared.trajectory`): rest to rest, each segment stops at its end; stop-free,
each line is flown at cruise and the turns lie beyond the line ends.

A stop-free plan keeps its turns in the **turn area**: the field's outer boundary grown by
``turn_margin_m``, without its holes. Where a turn at cruise speed does not fit, the line ends
next to it are flown slower (:mod:`ground_web.turn_fit`); a turn that does not fit even slowed
right down is refused, with what to change.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageError
from ground_web.turn_fit import fit_turns
from shared.geo import GeoError, GeoPoint, LocalFrame
from shared.messages import FlightStyle, SegmentKind
from shared.trajectory import (
    Limits,
    LineSegment,
    Segment,
    StopFreePath,
    TrajectoryError,
    stop_free_path,
)

__all__ = [
    "CRUISE_TOLERANCE",
    "FlightFigures",
    "flight_figures",
    "flown_path_latlon",
    "turn_area_enu",
]

CRUISE_TOLERANCE = 0.05
"""A line counts as cruised where the speed is within 5 % of the cruise speed."""

Vec2 = tuple[float, float]


@dataclass(frozen=True)
class FlightFigures:
    """A plan's figures in its flight style.

    ``segment_durations_s`` are the mission segments' flight times; ``flight_time_s`` their sum
    (stop-free: with the run-up before the first line and the run-out after the last);
    ``cruise_fraction`` the share of line length flown within 5 % of the cruise speed, and
    ``line_cruise_fractions`` that share for each segment (None for a connection);
    ``max_overshoot_m`` how far the motion reaches beyond the line ends (0.0 rest to rest).
    Stop-free only: ``turn_area_enu`` is the area the turns must stay in, ``turns_enu`` the
    flown path of each turn, run-up and run-out (ENU metres, every 0.25 s), for the map;
    ``point_speeds_m_s`` the speed each turning point is passed at where some turns had to be
    slowed to fit (:mod:`ground_web.turn_fit`), ``slowed_points`` how many (``stops`` of them
    at rest), and
    ``full_speed_excess_m`` how far the turns at cruise would have left the turn area, and
    ``path`` the stop-free trajectory itself (what the daemon flies; its energy is the plan's)
    and ``rest_to_rest_time_s`` the flight time of the same points flown rest to rest.
    """

    style: FlightStyle
    turn_margin_m: float
    segment_durations_s: tuple[float, ...]
    flight_time_s: float
    cruise_fraction: float
    max_overshoot_m: float
    line_cruise_fractions: tuple[float | None, ...] = ()
    turn_area_enu: BaseGeometry | None = field(default=None, repr=False, compare=False)
    turns_enu: tuple[tuple[Vec2, ...], ...] = field(default=(), repr=False, compare=False)
    point_speeds_m_s: tuple[float, ...] = ()  # () : every line end at cruise
    slowed_points: int = 0
    stops: int = 0
    full_speed_excess_m: float = 0.0
    path: StopFreePath | None = field(default=None, repr=False, compare=False)
    rest_to_rest_time_s: float | None = None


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

    Without a turn margin the turns are slowed to fit the field: the lines end at its edge.

    >>> tight = flight_figures(points, kinds, Limits(8.0, 3.0), FlightStyle.STOP_FREE,
    ...                        field_enu=field.buffer(1.0, join_style="mitre"))
    >>> tight.slowed_points, [round(s, 1) for s in tight.point_speeds_m_s]
    (4, [1.9, 1.0, 1.0, 1.9])
    """
    if style is FlightStyle.REST_TO_REST:
        return _rest_to_rest(points_enu_m, kinds, limits, turn_margin_m)
    area = turn_area_enu(field_enu, turn_margin_m)
    try:
        fitted = fit_turns(points_enu_m, kinds, limits, area)
    except TrajectoryError as exc:
        raise CoverageError(f"stop-free: {exc}") from exc
    path = fitted.path
    return FlightFigures(
        style=style,
        turn_margin_m=turn_margin_m,
        segment_durations_s=path.segment_durations_s,
        flight_time_s=path.duration_s,
        cruise_fraction=path.line_cruise_fraction,
        max_overshoot_m=path.max_overshoot_m,
        line_cruise_fractions=tuple(
            None if piece is None else _at_cruise(piece, limits) for piece in path.line_pieces
        ),
        turn_area_enu=area,
        turns_enu=_turns(path),
        point_speeds_m_s=path.point_speeds_m_s if fitted.slowed else (),
        slowed_points=fitted.slowed,
        stops=fitted.stops,
        full_speed_excess_m=fitted.full_speed_excess_m,
        path=path,
        rest_to_rest_time_s=_rest_to_rest(points_enu_m, kinds, limits, 0.0).flight_time_s,
    )


def _turns(path: StopFreePath, step_s: float = 0.25) -> tuple[tuple[Vec2, ...], ...]:
    """The run-up, every connection and the run-out as sampled positions."""
    pieces = [
        seg for seg, kind in zip(path.segments, path.kinds, strict=True) if kind != SegmentKind.LINE
    ]
    pieces = [*([path.run_up] if path.run_up else []), *pieces]
    pieces += [path.run_out] if path.run_out else []
    out = []
    for piece in pieces:
        n = max(math.ceil(piece.duration_s / step_s), 1)
        out.append(
            tuple(piece.sample(piece.duration_s * k / n).position_xy_m for k in range(n + 1))
        )
    return tuple(out)


def _rest_to_rest(
    points: Sequence[Vec2], kinds: Sequence[str], limits: Limits, turn_margin_m: float
) -> FlightFigures:
    segments = [
        LineSegment.rest_to_rest(a, b, limits, kind)
        for a, b, kind in zip(points[:-1], points[1:], kinds, strict=True)
    ]
    lines = [seg for seg in segments if seg.kind == SegmentKind.LINE]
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
        line_cruise_fractions=tuple(
            _at_cruise(seg, limits) if seg.kind == SegmentKind.LINE else None for seg in segments
        ),
    )


def _at_cruise(piece: Segment, limits: Limits) -> float:
    """The share of a line piece's length flown within 5 % of the cruise speed."""
    floor = (1.0 - CRUISE_TOLERANCE) * limits.v_max_m_s
    return piece.distance_above_speed_m(floor) / piece.length_m if piece.length_m > 0.0 else 0.0


def flown_path_latlon(
    body: Mapping[str, Any], step_s: float = 0.1, *, whole: bool = False
) -> list[tuple[float, float]]:
    """The path a mission body is flown along, as (lat, lon): its turning points rest to rest,
    the stop-free trajectory from the first line's start to the last line's end (every
    ``step_s``; ``whole``: from the run-up's start to the run-out's end) for a stop-free body.
    A body the trajectory cannot be built for gives its points.

    Examples
    --------
    >>> body = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.0005, "lon": 5.0}],
    ...         "segment_kinds": ["line"], "limits": {"v_max_m_s": 5.0, "a_max_m_s2": 3.0}}
    >>> flown_path_latlon(body)
    [(52.0, 5.0), (52.0005, 5.0)]
    >>> len(flown_path_latlon({**body, "flight_style": "stop-free"}))
    113
    """
    points = [(float(p["lat"]), float(p["lon"])) for p in body.get("turning_points", [])]
    if body.get("flight_style") != FlightStyle.STOP_FREE.value or len(points) < 2:
        return points
    try:
        frame = LocalFrame(GeoPoint(*points[0]))
        east, north = frame.to_enu([p[0] for p in points], [p[1] for p in points])
        limits = Limits(float(body["limits"]["v_max_m_s"]), float(body["limits"]["a_max_m_s2"]))
        path = stop_free_path(
            list(zip(east.tolist(), north.tolist(), strict=True)),
            [str(k) for k in body["segment_kinds"]],
            limits,
            point_speeds_m_s=[float(v) for v in body.get("point_speeds_m_s") or ()] or None,
        )
    except (GeoError, TrajectoryError, KeyError, TypeError, ValueError):
        return points
    start_s, end_s = path.run_up_s, path.duration_s - path.run_out_s
    if whole:
        start_s, end_s = 0.0, path.duration_s
    steps = max(math.ceil((end_s - start_s) / step_s), 1)
    xy = [
        path.sample(start_s + (end_s - start_s) * k / steps).position_xy_m for k in range(steps + 1)
    ]
    lat, lon = frame.to_geo([p[0] for p in xy], [p[1] for p in xy])
    return list(zip(lat.tolist(), lon.tolist(), strict=True))
