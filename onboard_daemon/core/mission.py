"""A mission body from the ground turned into a path in the vehicle's local NED frame.

The turning points arrive in WGS84. The vehicle flies in PX4's local frame, an azimuthal
equidistant projection around its local origin, which is what :class:`shared.geo.LocalFrame`
computes; so the path is projected once, with the vehicle's origin, when the mission is accepted.
Horizontal positions are ``(north_m, east_m)`` pairs, the ``(x, y)`` of :mod:`shared.trajectory`.
``altitude_m`` is height above the origin, so the path is flown at ``down_m = -altitude_m``.

In the ``rest-to-rest`` flight style each segment is the paper's rest-to-rest profile (Section
4.1): the vehicle stops at every turning point. In the ``stop-free`` style the plan also holds the
:class:`~shared.trajectory.StopFreePath` the executor flies (lines at cruise, turns at speed);
``segments`` stay the straight lines between the points, which progress, photos and resume
points are measured along.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from onboard_daemon.core.safety import FenceGuard, SafetyError
from shared.energy import EnergyModel
from shared.geo import GeoError, GeoPoint, LocalFrame
from shared.messages import FlightStyle, LatLon, Mission, MissionLimits, SegmentKind
from shared.trajectory import (
    Limits,
    LineSegment,
    Segment,
    StopFreePath,
    TrajectoryError,
    stop_free_path,
)

__all__ = [
    "MissionError",
    "MissionPlan",
    "PreparedFlight",
    "cruise_limits",
    "limits_from_message",
    "stop_free_flight",
]

#: The stop-free path is checked against the guard's area at this time step.
_CHECK_STEP_S = 0.1
#: How far a planned stop-free path may graze the edge of that area (the ground station's
#: turn fitting allows as much: round-off of turns along an edge).
_AREA_TOLERANCE_M = 0.05

Vec2 = tuple[float, float]


class MissionError(ValueError):
    """A mission cannot be flown from this vehicle's origin; the message says why, for the ack."""


def limits_from_message(limits: MissionLimits) -> Limits:
    """Trajectory limits from the wire limits.

    Examples
    --------
    >>> limits_from_message(MissionLimits(v_max_m_s=5, a_max_m_s2=3))
    Limits(v_max_m_s=5.0, a_max_m_s2=3.0)
    """
    return Limits(limits.v_max_m_s, limits.a_max_m_s2)


#: The cruise margin takes at most this fraction of v_max: a slow mission keeps its speed, and
#: the lines stay inside the 5 % band the ground station counts as cruise (ground_web.cruise_share).
_MAX_MARGIN_FRACTION = 0.03


def cruise_limits(limits: Limits, margin_m_s: float) -> Limits:
    """The limits the path is planned with: v_max less the cruise margin.

    A tracker that follows a reference cruising at v_max overshoots it a little, catching up
    after a turn or in a gust, and its speed estimate lags the truth; so the plan cruises
    ``margin_m_s`` under the limit (at most 3 % of it), and the tracker's speed cap holds
    the limit less the error of the speed it reads (``TrackerGains.speed_margin_m_s``).
    ``margin_m_s`` 0 plans at v_max.

    Examples
    --------
    >>> cruise_limits(Limits(5.0, 2.5), 0.15)
    Limits(v_max_m_s=4.85, a_max_m_s2=2.5)
    >>> cruise_limits(Limits(2.0, 1.0), 0.15)  # 3 % of v_max at most
    Limits(v_max_m_s=1.94, a_max_m_s2=1.0)
    """
    if not (math.isfinite(margin_m_s) and margin_m_s >= 0.0):
        raise MissionError(f"the cruise margin must be a finite number >= 0, got {margin_m_s}")
    if margin_m_s == 0.0:
        return limits
    margin = min(margin_m_s, _MAX_MARGIN_FRACTION * limits.v_max_m_s)
    return Limits(round(limits.v_max_m_s - margin, 9), limits.a_max_m_s2)


@dataclass(frozen=True)
class MissionPlan:
    """The mission in the local frame: points, segments, their lengths and durations.

    ``limits`` are the limits it is planned with, ``speed_limit_m_s`` the v_max they were made
    from (:func:`cruise_limits`, ``cruise_margin_m_s``): the speed the tracker and the guards
    hold. ``cumulative_length_m[i]`` is the path length before segment ``i`` (``[n]`` is the total);
    ``remaining_duration_s[i]`` the flight time of segments ``i..n-1``. ``home_xy_m`` is the
    mission's landing point between battery sorties (None: the take-off point), ``energy`` the
    vehicle's energy model if the mission carries one, ``sortie_starts`` the segments where
    sortie 2, 3, ... begin.

    Examples
    --------
    >>> plan = MissionPlan.build(_example_plan().mission, GeoPoint(52.0, 5.0))
    >>> round(plan.total_length_m, 2), plan.down_m, plan.segment_count
    (55.63, -10.0, 1)
    """

    mission: Mission
    origin: GeoPoint
    limits: Limits
    points_xy_m: tuple[Vec2, ...]
    kinds: tuple[SegmentKind, ...]
    down_m: float
    segments: tuple[LineSegment, ...]
    cumulative_length_m: tuple[float, ...]
    remaining_duration_s: tuple[float, ...]
    fence: FenceGuard | None
    speed_limit_m_s: float
    cruise_margin_m_s: float
    home_xy_m: Vec2 | None = None
    energy: EnergyModel | None = None
    flight: StopFreePath | None = None  # the stop-free style's path; None: rest to rest

    @functools.cached_property  # the control loop asks every tick
    def reference_rate(self) -> float:
        """The rate of the reference clock the plan is flown at (improved tracker).

        A stop-free path keeps its shape at v_max (the ground station's path), so its cruise
        margin is taken in time instead: flown at ``(v_max - margin) / v_max`` it cruises the
        margin under v_max on the same path. A rest-to-rest plan is planned under v_max: 1.

        Examples
        --------
        >>> plan = MissionPlan.build(_example_plan().mission, GeoPoint(52.0, 5.0))
        >>> plan.reference_rate
        1.0
        """
        if self.flight is None:
            return 1.0
        return cruise_limits(self.limits, self.cruise_margin_m_s).v_max_m_s / self.limits.v_max_m_s

    @property
    def cruise_speed_m_s(self) -> float:
        """The speed the plan cruises at: its planned v_max at its :attr:`reference_rate`.

        Examples
        --------
        >>> MissionPlan.build(_example_plan().mission, GeoPoint(52.0, 5.0)).cruise_speed_m_s
        5.0
        """
        return self.limits.v_max_m_s * self.reference_rate

    @property
    def sortie_starts(self) -> tuple[int, ...]:
        return tuple(self.mission.sortie_starts)

    @property
    def has_sorties(self) -> bool:
        """The mission is flown in battery sorties (planned breaks or an energy budget)."""
        return bool(self.mission.sortie_starts) or self.energy is not None

    @classmethod
    def build(
        cls,
        mission: Mission,
        origin: GeoPoint,
        *,
        limits: Limits | None = None,
        max_distance_m: float = 20_000.0,
        fence_tolerance_m: float = 1.0,
        flight: PreparedFlight | MissionError | None = None,
        cruise_margin_m_s: float = 0.0,
    ) -> MissionPlan:
        """Project ``mission`` around ``origin`` and plan every segment.

        ``limits`` (default: the mission's) are planned with ``cruise_margin_m_s`` taken off
        v_max (:func:`cruise_limits`) in the rest-to-rest style; a stop-free path keeps v_max,
        since its turns' shape depends on the speed and it must be the ground station's path.

        ``flight`` is the stop-free path if the caller built and checked it already, or the
        error that raised (:func:`stop_free_flight`, off the control loop: it can take a second
        on a large field); it is used only if it flies these points, speeds and limits and was
        checked against this fence.

        Raises
        ------
        MissionError
            A point is too far from the origin (wrong origin or wrong field), the fence is not a
            simple polygon, a turning point lies outside fence + margin, or a stop-free path
            cannot be planned or leaves the turn area.
        """
        try:
            frame = LocalFrame(origin)
            lats = [p.lat for p in mission.turning_points]
            lons = [p.lon for p in mission.turning_points]
            east, north = frame.to_enu(lats, lons)
        except GeoError as exc:
            raise MissionError(f"cannot project the turning points: {exc}") from exc
        points = tuple((float(n), float(e)) for n, e in zip(north, east, strict=True))
        for i, (n, e) in enumerate(points):
            distance = math.hypot(n, e)
            if not distance <= max_distance_m:
                raise MissionError(
                    f"turning point {i} is {distance / 1000.0:.1f} km from the vehicle's origin"
                    f" (more than {max_distance_m / 1000.0:.1f} km): wrong field or wrong origin"
                )
        home = None
        if mission.home is not None:
            h_east, h_north = frame.to_enu([mission.home.lat], [mission.home.lon])
            home = (float(h_north[0]), float(h_east[0]))
            distance = math.hypot(*home)
            if not distance <= max_distance_m:
                raise MissionError(
                    f"the home point is {distance / 1000.0:.1f} km from the vehicle's origin"
                    f" (more than {max_distance_m / 1000.0:.1f} km): wrong home or wrong origin"
                )
        fence = _fence_guard(mission, frame, fence_tolerance_m)
        if fence is not None:
            for i, point in enumerate(points):
                if not fence.reference_ok(point):
                    where = mission.turning_points[i]
                    raise MissionError(
                        f"turning point {i} ({where.lat:.7f}, {where.lon:.7f}) is"
                        f" {fence.outside_by_m(point):.2f} m outside the fence"
                        f" (margin {fence.margin_m} m)"
                    )
        given = limits if limits is not None else limits_from_message(mission.limits)
        # A stop-free path keeps v_max: its turns' shape depends on the speed, and it must be
        # the path the ground station planned and shows (its margin is taken in time,
        # reference_rate).
        stop_free_style = mission.flight_style is FlightStyle.STOP_FREE
        use_limits = cruise_limits(given, 0.0 if stop_free_style else cruise_margin_m_s)
        try:
            segments = tuple(
                LineSegment.rest_to_rest(a, b, use_limits, kind.value)
                for a, b, kind in zip(points[:-1], points[1:], mission.segment_kinds, strict=True)
            )
        except TrajectoryError as exc:
            raise MissionError(f"cannot plan the segments: {exc}") from exc
        stop_free = None
        if mission.flight_style is FlightStyle.STOP_FREE:
            stop_free = _checked_flight(mission, points, use_limits, fence, flight)
        cumulative = [0.0]
        for seg in segments:
            cumulative.append(cumulative[-1] + seg.length_m)
        flown: tuple[Segment, ...] = segments if stop_free is None else stop_free.segments
        remaining = [0.0 if stop_free is None else stop_free.run_out_s]
        for piece in reversed(flown):
            remaining.append(remaining[-1] + piece.duration_s)
        return cls(
            mission=mission,
            origin=origin,
            limits=use_limits,
            points_xy_m=points,
            kinds=tuple(mission.segment_kinds),
            down_m=-mission.altitude_m,
            segments=segments,
            cumulative_length_m=tuple(cumulative),
            remaining_duration_s=tuple(reversed(remaining)),
            fence=fence,
            home_xy_m=home,
            energy=None if mission.energy is None else EnergyModel(**mission.energy.model_dump()),
            flight=stop_free,
            speed_limit_m_s=given.v_max_m_s,
            cruise_margin_m_s=cruise_margin_m_s,
        )

    def with_limits(
        self, limits: Limits, flight: PreparedFlight | MissionError | None = None
    ) -> MissionPlan:
        """The same path re-planned with other limits (the change_limits command)."""
        return MissionPlan.build(
            self.mission,
            self.origin,
            limits=limits,
            fence_tolerance_m=self.fence.tolerance_m if self.fence else 1.0,
            flight=flight,
            cruise_margin_m_s=self.cruise_margin_m_s,
        )

    @property
    def segment_count(self) -> int:
        return len(self.segments)

    @property
    def total_length_m(self) -> float:
        return self.cumulative_length_m[-1]

    @property
    def key(self) -> tuple[str, int]:
        """(mission_id, version) of the body this plan flies."""
        return (self.mission.mission_id, self.mission.version)

    def point_at(self, index: int, offset_m: float) -> Vec2:
        """The point ``offset_m`` along segment ``index`` (clamped to the segment).

        Examples
        --------
        >>> [round(c, 6) for c in _example_plan().point_at(0, 10.0)]
        [10.0, 0.0]
        """
        seg = self.segments[index]
        (x0, y0), (x1, y1) = seg.start_xy_m, seg.end_xy_m
        if seg.length_m <= 0.0:
            return (x0, y0)
        u = min(max(offset_m / seg.length_m, 0.0), 1.0)
        return (x0 + u * (x1 - x0), y0 + u * (y1 - y0))

    def offset_of(self, index: int, xy_m: Vec2) -> float:
        """How far along segment ``index`` the projection of ``xy_m`` lies (clamped).

        Examples
        --------
        >>> round(_example_plan().offset_of(0, (3.0, 1.0)), 6)
        3.0
        """
        seg = self.segments[index]
        if seg.length_m <= 0.0:
            return 0.0
        (x0, y0), (x1, y1) = seg.start_xy_m, seg.end_xy_m
        ux, uy = (x1 - x0) / seg.length_m, (y1 - y0) / seg.length_m
        along = (xy_m[0] - x0) * ux + (xy_m[1] - y0) * uy
        return min(max(along, 0.0), seg.length_m)

    def same_path(self, other: MissionPlan) -> bool:
        """True if ``other`` flies the same turning points (only limits, altitude... differ)."""
        return self.points_xy_m == other.points_xy_m and self.kinds == other.kinds


@dataclass(frozen=True)
class PreparedFlight:
    """A stop-free path built off the control loop, and the fence it was checked to stay in."""

    path: StopFreePath
    checked_fence: FenceGuard | None


def stop_free_flight(
    mission: Mission,
    origin: GeoPoint,
    limits: Limits | None = None,
    *,
    fence_tolerance_m: float = 1.0,
) -> PreparedFlight | None:
    """The stop-free path of ``mission`` around ``origin``, checked against its turn area (None
    for the rest-to-rest style).

    For :meth:`MissionPlan.build`'s ``flight``: pure, and safe to run in a worker thread (on a
    large field, building and checking the path takes a second or more).

    Raises
    ------
    MissionError
        The points or fence cannot be projected, no stop-free path flies them, or it leaves the
        turn area.
    """
    if mission.flight_style is not FlightStyle.STOP_FREE:
        return None
    try:
        frame = LocalFrame(origin)
        east, north = frame.to_enu(
            [p.lat for p in mission.turning_points], [p.lon for p in mission.turning_points]
        )
    except GeoError as exc:
        raise MissionError(f"cannot project the turning points: {exc}") from exc
    points = tuple((float(n), float(e)) for n, e in zip(north, east, strict=True))
    use_limits = limits if limits is not None else limits_from_message(mission.limits)
    fence = _fence_guard(mission, frame, fence_tolerance_m)
    return PreparedFlight(_checked_flight(mission, points, use_limits, fence, None), fence)


def _fence_guard(mission: Mission, frame: LocalFrame, tolerance_m: float) -> FenceGuard | None:
    """The geofence guard of ``mission`` in ``frame`` (stop-free: the turn margin if larger)."""
    if mission.fence is None:
        return None
    f_east, f_north = frame.to_enu([p.lat for p in mission.fence], [p.lon for p in mission.fence])
    ring = [(float(n), float(e)) for n, e in zip(f_north, f_east, strict=True)]
    margin_m = mission.fence_margin_m
    if mission.flight_style is FlightStyle.STOP_FREE:
        margin_m = max(margin_m, mission.turn_margin_m)
    try:
        return FenceGuard.from_ring(ring, margin_m, tolerance_m)
    except SafetyError as exc:
        raise MissionError(str(exc)) from exc


def _checked_flight(
    mission: Mission,
    points: tuple[Vec2, ...],
    limits: Limits,
    fence: FenceGuard | None,
    given: PreparedFlight | MissionError | None,
) -> StopFreePath:
    """The stop-free path of ``points`` inside the turn area: ``given``'s if it flies them and
    was checked against this fence, else built and checked here."""
    if isinstance(given, MissionError):
        raise MissionError(str(given))
    checked = given is not None and given.checked_fence == fence
    if given is not None and checked and _flies(given.path, points, limits, mission):
        return given.path
    try:
        flight = stop_free_path(
            points,
            [k.value for k in mission.segment_kinds],
            limits,
            point_speeds_m_s=_speeds(mission),
        )
    except TrajectoryError as exc:
        raise MissionError(f"cannot plan the stop-free flight: {exc}") from exc
    if fence is None:
        return flight
    steps = max(math.ceil(flight.duration_s / _CHECK_STEP_S), 1)
    times = [flight.duration_s * k / steps for k in range(steps + 1)]
    samples = [flight.sample(t) for t in times]
    over = fence.excursions_m([s.position_xy_m for s in samples])
    worst = max(range(len(over)), key=over.__getitem__)
    if over[worst] > _AREA_TOLERANCE_M:
        index = min(max(samples[worst].segment_index, 0), len(points) - 2)
        raise MissionError(
            f"the stop-free flight leaves the turn area by {over[worst]:.1f} m near segment"
            f" {index} (the turns need {flight.max_overshoot_m:.1f} m beyond the line ends;"
            f" turn margin {mission.turn_margin_m} m): raise turn_margin_m or fly rest-to-rest"
        )
    return flight


def _speeds(mission: Mission) -> tuple[float, ...] | None:
    """The speeds the ground station slowed the turns to (None: every line end at cruise)."""
    return tuple(mission.point_speeds_m_s) or None


def _flies(
    flight: StopFreePath, points: tuple[Vec2, ...], limits: Limits, mission: Mission
) -> bool:
    """``flight`` was planned for these points, speeds and limits."""
    if flight.limits != limits or len(flight.segments) != len(points) - 1:
        return False
    speeds = _speeds(mission)
    wanted = (limits.v_max_m_s,) * len(points) if speeds is None else speeds
    if flight.point_speeds_m_s != tuple(min(s, limits.v_max_m_s) for s in wanted):
        return False
    starts = [seg.start_xy_m for seg in flight.segments] + [flight.segments[-1].end_xy_m]
    return all(math.dist(a, b) <= 1e-6 for a, b in zip(starts, points, strict=True))


def _example_plan() -> MissionPlan:
    """One 55.6 m line due north from the origin at 52 N, for the examples."""
    body = Mission(
        mission_id="example",
        version=1,
        altitude_m=10.0,
        turning_points=[LatLon(lat=52.0, lon=5.0), LatLon(lat=52.0005, lon=5.0)],
        segment_kinds=[SegmentKind.LINE],
        limits=MissionLimits(v_max_m_s=5.0, a_max_m_s2=3.0),
    )
    return MissionPlan.build(body, GeoPoint(52.0, 5.0))
