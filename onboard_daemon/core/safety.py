"""Safety guards the executor and the control loop apply: geofence, acceleration clamp, policies,
and the plausibility guards that keep an implausible state from being flown.

All pure: they take positions, limits and times and return verdicts. What to do about a verdict
(hold, land, return) is the executor's decision; sending it is the adapter's.

Plausibility (:class:`PlausibilityLimits`): an estimate that is not finite, jumps (a position change
the velocity and the time step do not explain, or a velocity change no vehicle can make), lies far
from the mission's field, moves faster than the limit allows, strays far from the reference or
climbs above the ceiling is not flown on: :func:`check_estimate` and :func:`check_flight` name the
guard and the measured value, and the executor holds. :func:`check_mission_start` refuses a
mission the vehicle is too far from, or that flies above the ceiling.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import shapely
from shapely.geometry import Polygon

from shared.checks import check_fields
from shared.messages import EndBehaviour

__all__ = [
    "EstimateSample",
    "Failsafe",
    "FailsafePolicy",
    "FenceGuard",
    "Guard",
    "GuardTrip",
    "Latches",
    "LinkLossAction",
    "MissionArea",
    "PlausibilityLimits",
    "SafetyError",
    "check_estimate",
    "check_flight",
    "check_mission_start",
    "clamp_acceleration",
    "failsafe_due",
    "link_loss_due",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


class SafetyError(ValueError):
    """A fence or a limit given to a guard is unusable; the message says which and why."""


class LinkLossAction(StrEnum):
    """What to do once the ground link has been down for the configured time."""

    CONTINUE = "continue"  # keep flying the stored mission (why the paper computes onboard)
    HOLD = "hold"
    RETURN = "return"


@dataclass(frozen=True)
class FenceGuard:
    """The field boundary in the vehicle's horizontal frame, grown by a margin.

    ``ring_xy_m`` is the boundary (open or closed) in the same ``(x, y)`` frame as the
    trajectories (the executor uses north, east). References must stay within ``margin_m`` of the
    field; a measured position may stray ``tolerance_m`` further (tracking error, GNSS noise)
    before it counts as a breach.

    Examples
    --------
    >>> guard = FenceGuard.from_ring([(0, 0), (10, 0), (10, 10), (0, 10)], margin_m=1.0)
    >>> guard.reference_ok((10.5, 5.0)), guard.reference_ok((11.5, 5.0))
    (True, False)
    >>> guard.measured_ok((11.5, 5.0)), round(guard.outside_by_m((13.0, 5.0)), 6)
    (True, 3.0)
    """

    ring_xy_m: tuple[Vec2, ...]
    margin_m: float
    tolerance_m: float = 1.0
    _reference_area: shapely.Geometry = field(init=False, repr=False, compare=False)
    _measured_area: shapely.Geometry = field(init=False, repr=False, compare=False)
    _field: shapely.Geometry = field(init=False, repr=False, compare=False)

    @classmethod
    def from_ring(
        cls, ring_xy_m: Sequence[Sequence[float]], margin_m: float, tolerance_m: float = 1.0
    ) -> FenceGuard:
        """Build a guard; raises :class:`SafetyError` for a degenerate or self-crossing ring."""
        return cls(tuple((float(p[0]), float(p[1])) for p in ring_xy_m), margin_m, tolerance_m)

    def __post_init__(self) -> None:
        check_fields(self, ("margin_m", "tolerance_m"), error=SafetyError, where="fence ")
        ring = list(self.ring_xy_m)
        if len(ring) >= 2 and ring[0] == ring[-1]:
            ring = ring[:-1]
        if len(ring) < 3:
            raise SafetyError(f"a fence needs at least 3 distinct points, got {len(ring)}")
        if not all(math.isfinite(c) for p in ring for c in p):
            raise SafetyError("fence coordinates must be finite numbers")
        polygon = Polygon(ring)
        if not polygon.is_valid:
            reason = shapely.is_valid_reason(polygon)
            raise SafetyError(f"the fence is not a simple polygon: {reason}")
        if polygon.area <= 0.0:
            raise SafetyError("the fence encloses no area")
        reference_area = polygon.buffer(self.margin_m) if self.margin_m > 0 else polygon
        measured_area = polygon.buffer(self.margin_m + self.tolerance_m)
        for geom in (polygon, reference_area, measured_area):
            shapely.prepare(geom)
        object.__setattr__(self, "_field", polygon)
        object.__setattr__(self, "_reference_area", reference_area)
        object.__setattr__(self, "_measured_area", measured_area)

    def reference_ok(self, xy_m: Sequence[float]) -> bool:
        """True if a commanded position is inside the field grown by ``margin_m``."""
        return bool(shapely.intersects_xy(self._reference_area, float(xy_m[0]), float(xy_m[1])))

    def measured_ok(self, xy_m: Sequence[float]) -> bool:
        """True if a measured position is inside the field grown by ``margin_m + tolerance_m``."""
        return bool(shapely.intersects_xy(self._measured_area, float(xy_m[0]), float(xy_m[1])))

    def worst_excursion_m(self, points_xy_m: Sequence[Sequence[float]]) -> float:
        """How far the worst of the points lies beyond fence + margin (0: all within).

        Examples
        --------
        >>> guard = FenceGuard.from_ring([(0, 0), (10, 0), (10, 10), (0, 10)], margin_m=1.0)
        >>> guard.worst_excursion_m([(5, 5), (14, 5), (12, 5)]), guard.worst_excursion_m([])
        (3.0, 0.0)
        """
        if len(points_xy_m) == 0:
            return 0.0
        return max(self.excursions_m(points_xy_m))

    def excursions_m(self, points_xy_m: Sequence[Sequence[float]]) -> list[float]:
        """How far each point lies beyond fence + margin (0.0 within).

        Examples
        --------
        >>> guard = FenceGuard.from_ring([(0, 0), (10, 0), (10, 10), (0, 10)], margin_m=1.0)
        >>> guard.excursions_m([(5, 5), (14, 5)])
        [0.0, 3.0]
        """
        points = shapely.points([(float(p[0]), float(p[1])) for p in points_xy_m])
        return [float(d) for d in shapely.distance(self._reference_area, points)]

    def outside_by_m(self, xy_m: Sequence[float]) -> float:
        """Distance from the field itself (0 inside), for messages."""
        point = shapely.Point(float(xy_m[0]), float(xy_m[1]))
        return float(self._field.distance(point))


def clamp_acceleration(
    acceleration_ned_m_s2: Sequence[float], max_horizontal_m_s2: float, max_vertical_m_s2: float
) -> tuple[Vec3, bool]:
    """Limit an acceleration setpoint: horizontal norm and vertical magnitude; NaN becomes 0.

    Returns the clamped vector and whether anything was changed. The horizontal part is scaled
    (its direction kept), the vertical part clipped on its own, since PX4 spends thrust on the
    vertical axis first.

    Examples
    --------
    >>> clamp_acceleration((3.0, 4.0, -5.0), 2.5, 2.0)
    ((1.5, 2.0, -2.0), True)
    >>> clamp_acceleration((0.1, 0.0, float("nan")), 2.5, 2.0)
    ((0.1, 0.0, 0.0), True)
    >>> clamp_acceleration((0.1, 0.2, 0.3), 2.5, 2.0)
    ((0.1, 0.2, 0.3), False)
    """
    if not (max_horizontal_m_s2 > 0.0 and max_vertical_m_s2 > 0.0):
        raise SafetyError(
            f"acceleration clamps must be > 0, got {max_horizontal_m_s2!r}, {max_vertical_m_s2!r}"
        )
    changed = False
    values = []
    for value in acceleration_ned_m_s2:
        v = float(value)
        if not math.isfinite(v):
            v, changed = 0.0, True
        values.append(v)
    north, east, down = values
    horizontal = math.hypot(north, east)
    if horizontal > max_horizontal_m_s2:
        scale = max_horizontal_m_s2 / horizontal
        north, east, changed = north * scale, east * scale, True
    if abs(down) > max_vertical_m_s2:
        down, changed = math.copysign(max_vertical_m_s2, down), True
    return (north, east, down), changed


def link_loss_due(
    link_down_since_s: float | None, now_s: float, action: LinkLossAction, timeout_s: float
) -> bool:
    """True when the link-loss policy says to act now (never for ``continue``).

    Examples
    --------
    >>> link_loss_due(10.0, 41.0, LinkLossAction.HOLD, 30.0)
    True
    >>> link_loss_due(10.0, 41.0, LinkLossAction.CONTINUE, 30.0)
    False
    >>> link_loss_due(None, 41.0, LinkLossAction.HOLD, 30.0)
    False
    """
    if action is LinkLossAction.CONTINUE or link_down_since_s is None:
        return False
    return now_s - link_down_since_s >= timeout_s


@dataclass(frozen=True)
class Latches:
    """What the failsafes remember between ticks.

    ``fence_armed``: the measured-position fence is checked once the vehicle flies the path (a
    transit from outside the field must not trip it); ``battery_acted`` and ``link_acted``: each
    action is taken once (until a new mission, or until the link is back);
    ``link_down_since_s``: since when the ground link is down (None: up).
    """

    fence_armed: bool = False
    battery_acted: bool = False
    link_acted: bool = False
    link_down_since_s: float | None = None


@dataclass(frozen=True)
class Failsafe:
    """A failsafe to act on: ``action`` hold is a failsafe hold; land or return an end action."""

    code: str
    text: str
    action: EndBehaviour


@dataclass(frozen=True)
class FailsafePolicy:
    """The configured reactions: low-battery threshold and action, link-loss policy."""

    low_battery_fraction: float | None
    low_battery_action: EndBehaviour
    link_loss_action: LinkLossAction
    link_loss_timeout_s: float


def failsafe_due(
    latches: Latches,
    policy: FailsafePolicy,
    *,
    now_s: float,
    fence: FenceGuard | None,
    position_xy_m: Vec2,
    battery_fraction: float | None,
) -> tuple[Latches, Failsafe | None]:
    """The first failsafe due now (fence breach, low battery, link loss), and the latches after.

    Examples
    --------
    >>> policy = FailsafePolicy(0.2, EndBehaviour.RETURN, LinkLossAction.HOLD, 30.0)
    >>> latches, due = failsafe_due(Latches(), policy, now_s=5.0, fence=None,
    ...                             position_xy_m=(0.0, 0.0), battery_fraction=0.15)
    >>> due.code, due.action.value, latches.battery_acted
    ('battery.low', 'return', True)
    >>> failsafe_due(latches, policy, now_s=6.0, fence=None, position_xy_m=(0.0, 0.0),
    ...              battery_fraction=0.1)[1] is None
    True
    """
    if latches.fence_armed and fence is not None and not fence.measured_ok(position_xy_m):
        text = (
            f"measured position is {fence.outside_by_m(position_xy_m):.1f} m outside the field"
            f" (allowed {fence.margin_m + fence.tolerance_m:.1f} m)"
        )
        return latches, Failsafe("fence.breach", text, EndBehaviour.HOLD)
    threshold = policy.low_battery_fraction
    if (
        not latches.battery_acted
        and battery_fraction is not None
        and threshold is not None
        and battery_fraction < threshold
    ):
        action = policy.low_battery_action
        text = f"battery at {battery_fraction:.0%} (below {threshold:.0%}): {action.value}"
        return dataclasses.replace(latches, battery_acted=True), Failsafe(
            "battery.low", text, action
        )
    if not latches.link_acted and link_loss_due(
        latches.link_down_since_s, now_s, policy.link_loss_action, policy.link_loss_timeout_s
    ):
        loss = policy.link_loss_action
        text = f"ground link down for {policy.link_loss_timeout_s:.0f} s: {loss.value}"
        if loss is LinkLossAction.HOLD:
            due = Failsafe("link.lost_hold", text, EndBehaviour.HOLD)
        else:
            due = Failsafe("link.lost_return", text, EndBehaviour.RETURN)
        return dataclasses.replace(latches, link_acted=True), due
    return latches, None


# --- plausibility ----------------------------------------------------------------------------


class Guard(StrEnum):
    """A plausibility guard; its value is the event code the executor reports a trip with."""

    NON_FINITE = "guard.non_finite"
    ESTIMATE_JUMP = "guard.estimate_jump"
    FAR_FROM_MISSION = "guard.far_from_mission"
    OVER_SPEED = "guard.over_speed"
    TRACKING_ERROR = "guard.tracking_error"
    CEILING = "guard.ceiling"


@dataclass(frozen=True)
class PlausibilityLimits:
    """Bounds beyond which the vehicle's state is not flown on (the executor holds).

    Attributes
    ----------
    position_jump_m
        A position change farther than this from what the velocity and the time step explain
        (plus ``max_acceleration_m_s2 * dt**2 / 2``) is a jump.
    velocity_jump_m_s
        A velocity change larger than ``max_acceleration_m_s2 * dt`` by this much is a jump.
    max_acceleration_m_s2
        The most any vehicle of the fleet can accelerate (2 g by default).
    max_distance_from_field_m
        The vehicle's estimate may lie this far from the field (the fence, or the path without
        one): farther in flight holds, and a mission (or a resume) from farther is refused.
    speed_margin_m_s
        Measured speed may exceed the mission's limit (or the reference's speed, when the
        reference is still braking from a faster one) by this much: gusts, overshoot.
    max_tracking_error_m
        Measured position farther than this from the reference holds (once in offboard).
    ceiling_m
        Highest mission altitude above home; missions above it are refused.
    ceiling_tolerance_m
        Measured height above ``ceiling_m`` by more than this holds.

    Examples
    --------
    >>> PlausibilityLimits().ceiling_m
    120.0
    >>> PlausibilityLimits(ceiling_m=-1.0)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    onboard_daemon.core.safety.SafetyError: PlausibilityLimits.ceiling_m must be ... > 0, got -1.0
    """

    position_jump_m: float = 10.0
    velocity_jump_m_s: float = 5.0
    max_acceleration_m_s2: float = 20.0
    max_distance_from_field_m: float = 1000.0
    speed_margin_m_s: float = 3.0
    max_tracking_error_m: float = 10.0
    ceiling_m: float = 120.0
    ceiling_tolerance_m: float = 3.0

    def __post_init__(self) -> None:
        check_fields(self, positive=True, error=SafetyError, where="PlausibilityLimits.")


@dataclass(frozen=True, slots=True)
class GuardTrip:
    """Which guard fired, what it measured and the limit it compared with (same unit)."""

    guard: Guard
    measured: float
    limit: float
    text: str


@dataclass(frozen=True, slots=True)
class EstimateSample:
    """One position / velocity estimate and when it was measured."""

    t_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3

    @property
    def finite(self) -> bool:
        return all(math.isfinite(c) for c in (*self.position_ned_m, *self.velocity_ned_m_s))


def check_estimate(
    previous: EstimateSample | None, current: EstimateSample, limits: PlausibilityLimits
) -> GuardTrip | None:
    """Non-finite values, or a jump from ``previous`` to ``current``; None if plausible.

    The position is predicted with the mean of both velocities over the time step; what the
    prediction misses beyond ``position_jump_m + a_max dt^2 / 2`` is a jump.

    Examples
    --------
    >>> a = EstimateSample(0.0, (0.0, 0.0, -10.0), (8.0, 0.0, 0.0))
    >>> check_estimate(a, EstimateSample(0.02, (0.16, 0.0, -10.0), (8.0, 0.0, 0.0)),
    ...                PlausibilityLimits()) is None
    True
    >>> trip = check_estimate(a, EstimateSample(0.04, (3.7e10, 0.0, -10.0), (8.0, 0.0, 0.0)),
    ...                       PlausibilityLimits())
    >>> trip.guard.value, f"{trip.measured:.3g}"
    ('guard.estimate_jump', '3.7e+10')
    >>> check_estimate(None, EstimateSample(0.0, (float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0)),
    ...                PlausibilityLimits()).guard.value
    'guard.non_finite'
    """
    if not current.finite:
        return GuardTrip(
            Guard.NON_FINITE,
            math.nan,
            0.0,
            f"position / velocity estimate is not finite: position {current.position_ned_m},"
            f" velocity {current.velocity_ned_m_s}",
        )
    if previous is None or not previous.finite:
        return None
    dt = max(current.t_s - previous.t_s, 0.0)
    a_max = limits.max_acceleration_m_s2
    p0, p1 = previous.position_ned_m, current.position_ned_m
    v0, v1 = previous.velocity_ned_m_s, current.velocity_ned_m_s
    miss_m = math.dist(p1, tuple(p0[i] + 0.5 * (v0[i] + v1[i]) * dt for i in range(3)))
    allowed_m = limits.position_jump_m + 0.5 * a_max * dt * dt
    if miss_m > allowed_m:
        return GuardTrip(
            Guard.ESTIMATE_JUMP,
            miss_m,
            allowed_m,
            f"position estimate jumped {miss_m:.4g} m in {dt:.3f} s beyond what its velocity"
            f" explains (allowed {allowed_m:.1f} m)",
        )
    dv = math.dist(v0, v1)
    allowed_m_s = limits.velocity_jump_m_s + a_max * dt
    if dv > allowed_m_s:
        return GuardTrip(
            Guard.ESTIMATE_JUMP,
            dv,
            allowed_m_s,
            f"velocity estimate jumped {dv:.4g} m/s in {dt:.3f} s (allowed {allowed_m_s:.1f} m/s)",
        )
    return None


@dataclass(frozen=True)
class MissionArea:
    """Where a mission flies, for distances: the fence ring, or the path's turning points.

    Examples
    --------
    >>> area = MissionArea.of([(0, 0), (10, 0)], fence_xy_m=[(0, 0), (10, 0), (10, 10), (0, 10)])
    >>> area.distance_m((5.0, 5.0)), area.distance_m((13.0, 14.0))
    (0.0, 5.0)
    >>> MissionArea.of([(0, 0), (10, 0)]).distance_m((5.0, 3.0))
    3.0
    """

    geometry: shapely.Geometry

    @classmethod
    def of(
        cls,
        path_xy_m: Sequence[Sequence[float]],
        fence_xy_m: Sequence[Sequence[float]] | None = None,
    ) -> MissionArea:
        if fence_xy_m is not None and len(fence_xy_m) >= 3:
            geometry: shapely.Geometry = Polygon([(float(p[0]), float(p[1])) for p in fence_xy_m])
        elif len(path_xy_m) >= 2:
            geometry = shapely.LineString([(float(p[0]), float(p[1])) for p in path_xy_m])
        elif len(path_xy_m) == 1:
            geometry = shapely.Point(float(path_xy_m[0][0]), float(path_xy_m[0][1]))
        else:
            raise SafetyError("a mission area needs a fence or at least one turning point")
        shapely.prepare(geometry)
        return cls(geometry)

    def distance_m(self, xy_m: Sequence[float]) -> float:
        """Horizontal distance from the area (0 inside the fence or on the path); inf if not
        finite."""
        x, y = float(xy_m[0]), float(xy_m[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            return math.inf
        return float(self.geometry.distance(shapely.Point(x, y)))


def check_flight(
    estimate: EstimateSample,
    *,
    area: MissionArea,
    reference_ned_m: Vec3 | None,
    reference_velocity_ned_m_s: Vec3,
    v_max_m_s: float,
    v_max_vertical_m_s: float,
    limits: PlausibilityLimits,
) -> GuardTrip | None:
    """The guards of a mission in flight, in order: far from the field, ceiling, speed, tracking.

    ``reference_ned_m`` is the reference when the estimate was measured (None: not compared, as
    before offboard is confirmed); ``reference_velocity_ned_m_s`` raises the speed limit while the
    reference itself is faster (braking from a faster limit).

    Examples
    --------
    >>> area = MissionArea.of([(0, 0), (100, 0)])
    >>> est = EstimateSample(0.0, (50.0, 0.5, -20.0), (17.4, 0.0, 0.0))
    >>> trip = check_flight(est, area=area, reference_ned_m=None,
    ...                     reference_velocity_ned_m_s=(8.0, 0.0, 0.0), v_max_m_s=8.0,
    ...                     v_max_vertical_m_s=1.5, limits=PlausibilityLimits())
    >>> trip.guard.value, trip.measured, trip.limit
    ('guard.over_speed', 17.4, 11.0)
    """
    p, v = estimate.position_ned_m, estimate.velocity_ned_m_s
    distance_m = area.distance_m(p)
    if distance_m > limits.max_distance_from_field_m:
        return GuardTrip(
            Guard.FAR_FROM_MISSION,
            distance_m,
            limits.max_distance_from_field_m,
            f"position estimate is {distance_m:.4g} m from the field"
            f" (allowed {limits.max_distance_from_field_m:.0f} m)",
        )
    height_m = -p[2]
    ceiling_m = limits.ceiling_m + limits.ceiling_tolerance_m
    if height_m > ceiling_m:
        return GuardTrip(
            Guard.CEILING,
            height_m,
            ceiling_m,
            f"height {height_m:.1f} m above home is over the ceiling of {limits.ceiling_m:.0f} m"
            f" (+{limits.ceiling_tolerance_m:.0f} m tolerance)",
        )
    rv = reference_velocity_ned_m_s
    speed = math.hypot(v[0], v[1])
    allowed = max(v_max_m_s, math.hypot(rv[0], rv[1])) + limits.speed_margin_m_s
    if speed > allowed:
        return GuardTrip(
            Guard.OVER_SPEED,
            speed,
            allowed,
            f"horizontal speed {speed:.1f} m/s is over the limit {v_max_m_s:.1f} m/s"
            f" + {limits.speed_margin_m_s:.1f} m/s",
        )
    climb = abs(v[2])
    allowed = max(v_max_vertical_m_s, abs(rv[2])) + limits.speed_margin_m_s
    if climb > allowed:
        return GuardTrip(
            Guard.OVER_SPEED,
            climb,
            allowed,
            f"vertical speed {climb:.1f} m/s is over the limit {v_max_vertical_m_s:.1f} m/s"
            f" + {limits.speed_margin_m_s:.1f} m/s",
        )
    if reference_ned_m is not None:
        error_m = math.dist(p, reference_ned_m)
        if error_m > limits.max_tracking_error_m:
            return GuardTrip(
                Guard.TRACKING_ERROR,
                error_m,
                limits.max_tracking_error_m,
                f"tracking error {error_m:.1f} m (allowed {limits.max_tracking_error_m:.1f} m)",
            )
    return None


def check_mission_start(
    distance_from_field_m: float, altitude_m: float, limits: PlausibilityLimits
) -> str | None:
    """Why a mission may not be flown from here (None: it may): too far, or above the ceiling.

    Examples
    --------
    >>> check_mission_start(20.0, 999.0, PlausibilityLimits())
    'mission altitude 999.0 m is above the ceiling of 120.0 m above home'
    >>> check_mission_start(2500.0, 20.0, PlausibilityLimits())
    'the vehicle is 2500 m from the field (at most 1000 m): wrong field or implausible position'
    >>> check_mission_start(20.0, 20.0, PlausibilityLimits()) is None
    True
    """
    if not altitude_m <= limits.ceiling_m:
        return (
            f"mission altitude {altitude_m:.1f} m is above the ceiling of"
            f" {limits.ceiling_m:.1f} m above home"
        )
    if not distance_from_field_m <= limits.max_distance_from_field_m:
        return (
            f"the vehicle is {distance_from_field_m:.4g} m from the field (at most"
            f" {limits.max_distance_from_field_m:.0f} m): wrong field or implausible position"
        )
    return None
