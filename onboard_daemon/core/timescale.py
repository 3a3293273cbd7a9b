"""Reference time scaling: the reference waits for a vehicle that cannot keep up with it.

A mission's reference is a function of time. Flown open loop in time, a vehicle that cannot follow
it (a headwind beyond its tilt or thrust limit) falls further and further behind, and the
tracker, chasing a point that runs away, commands ever more: in wind the vehicle cuts corners and
flies far faster than the plan once the wind turns with it. Here the reference is sampled at a
*reference time* ``tau`` instead of the wall time ``t``, with::

    d tau / d t = rate,   rate in [0, 1]

``rate`` is 1 while the vehicle follows. It drops, cross-track first, as the vehicle leaves the
path or falls behind along it, and it is capped by the speed the estimated wind allows
(:func:`allowed_speed_m_s`), so the vehicle is not asked for what it cannot do. Sampled at ``tau``
the path stays the same; only its timing stretches. The derivatives the tracker feeds forward
scale with it (:meth:`ReferenceClock.scale`): ``v rate``, ``a rate^2``, ``j rate^3``.

:class:`ReferenceClock` is the value the executor asks for the reference time; :func:`advance`
makes the next one from the tracking state. Pure: the wall time comes in as an argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_daemon.core.tracker import Measurement, Reference
from shared.checks import check_fields

__all__ = [
    "ReferenceClock",
    "TimeScaling",
    "TimeScalingError",
    "advance",
    "allowed_speed_m_s",
    "rate_target",
]

Vec3 = tuple[float, float, float]
#: Below this reference speed there is no direction to be behind along, and nothing to slow.
_MOVING_M_S = 0.3


class TimeScalingError(ValueError):
    """A time-scaling parameter that makes no sense; the message names it."""


@dataclass(frozen=True, slots=True)
class TimeScaling:
    """How the rate of the reference time follows the tracking state.

    The rate's target falls linearly from 1 to 0 as the cross-track error grows from
    ``cross_track_start_m`` to ``cross_track_stop_m`` (the path matters most: this is the tight
    band), and as the along-track lag grows from ``along_track_start_m`` to ``along_track_stop_m``.
    It is also capped at ``speed_margin`` times the speed the wind allows over the nominal speed.
    The rate then moves to its target at most ``slow_down_per_s`` / ``speed_up_per_s``.

    Examples
    --------
    >>> TimeScaling().cross_track_stop_m
    1.0
    >>> TimeScaling(cross_track_start_m=0.5, cross_track_stop_m=0.2)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    onboard_daemon.core.timescale.TimeScalingError: cross_track_stop_m 0.2 must exceed ...
    """

    cross_track_start_m: float = 0.3
    cross_track_stop_m: float = 1.0
    # The reference waits from 0.3 m of lag: a vehicle that the speed cap holds under a reference
    # cruising near v_max falls behind along a line and, with the lag made up in the next turn,
    # flies the turn faster than planned and swings wide (PX4 SITL, 3 m/s wind: 0.28-0.32 m off
    # the path with the reference waiting only from 1 m, 0.19-0.25 m from 0.3 m).
    along_track_start_m: float = 0.3
    along_track_stop_m: float = 3.0
    speed_margin: float = 0.85
    slow_down_per_s: float = 0.6
    speed_up_per_s: float = 0.3
    #: The rate below which the daemon tells the operator the plan's speed cannot be flown.
    notice_rate: float = 0.8

    def __post_init__(self) -> None:
        check_fields(self, error=TimeScalingError)
        for start, stop in (
            ("cross_track_start_m", "cross_track_stop_m"),
            ("along_track_start_m", "along_track_stop_m"),
        ):
            if getattr(self, stop) <= getattr(self, start):
                raise TimeScalingError(
                    f"{stop} {getattr(self, stop)} must exceed {start} {getattr(self, start)}"
                )
        for name in ("speed_margin", "notice_rate"):
            if getattr(self, name) > 1.0:
                raise TimeScalingError(f"{name} must be <= 1, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
class ReferenceClock:
    """The reference time: ``tau(t) = reference_s + rate (t - t_s)``.

    The default is the identity (``tau = t``), which is what a tracker without time scaling flies.
    ``slowed`` latches while the rate is below the notice level (see :func:`advance`).

    Examples
    --------
    >>> ReferenceClock().reference_time_s(12.5)
    12.5
    >>> clock = ReferenceClock().with_rate(10.0, 0.5)
    >>> clock.reference_time_s(12.0)
    11.0
    """

    t_s: float = 0.0
    reference_s: float = 0.0
    rate: float = 1.0
    slowed: bool = False

    def reference_time_s(self, now_s: float) -> float:
        """The reference time at wall time ``now_s`` (earlier times too, for a measurement)."""
        if self.rate == 1.0 and self.reference_s == self.t_s:
            return now_s  # exactly the wall time while nothing was ever slowed
        return self.reference_s + self.rate * (now_s - self.t_s)

    def with_rate(self, now_s: float, rate: float, *, slowed: bool | None = None) -> ReferenceClock:
        """The clock continuing from ``now_s`` at ``rate`` (clamped to [0, 1])."""
        rate = min(max(rate, 0.0), 1.0) if math.isfinite(rate) else 0.0
        return ReferenceClock(
            now_s,
            self.reference_time_s(now_s),
            rate,
            self.slowed if slowed is None else slowed,
        )

    def scale(self, reference: Reference) -> Reference:
        """The reference as flown at this rate: position kept, ``v r``, ``a r^2``, ``j r^3``.

        Examples
        --------
        >>> ref = Reference((1.0, 0.0, -5.0), (4.0, 0.0, 0.0), (2.0, 0.0, 0.0), (8.0, 0.0, 0.0))
        >>> slow = ReferenceClock(rate=0.5).scale(ref)
        >>> slow.velocity_ned_m_s[0], slow.acceleration_ned_m_s2[0], slow.jerk_ned_m_s3[0]
        (2.0, 0.5, 1.0)
        """
        r = self.rate
        if r == 1.0:
            return reference
        r2, r3 = r * r, r * r * r
        v, a, j = (
            reference.velocity_ned_m_s,
            reference.acceleration_ned_m_s2,
            reference.jerk_ned_m_s3,
        )
        return Reference(
            reference.position_ned_m,
            (v[0] * r, v[1] * r, v[2] * r),
            (a[0] * r2, a[1] * r2, a[2] * r2),
            (j[0] * r3, j[1] * r3, j[2] * r3),
        )


def allowed_speed_m_s(
    direction_ne: tuple[float, float],
    drag_per_s: float,
    disturbance_ne_m_s2: tuple[float, float],
    horizontal_max_m_s2: float,
) -> float:
    """The highest steady ground speed along ``direction_ne`` the acceleration limit allows.

    Holding ground velocity ``s u`` against linear drag ``k`` and a disturbance ``d`` (the wind's
    push ``k w``, as the improved tracker estimates it) takes a setpoint ``k s u - d``; the
    largest ``s >= 0`` with ``|k s u - d| <= A`` is ``(u.d + sqrt((u.d)^2 - |d|^2 + A^2)) / k``.
    Zero if the crosswind alone needs more than ``A``; infinite with no drag model.

    Examples
    --------
    >>> # drag 1 /s, 9 m/s^2 of tilt: a 5 m/s headwind leaves 4 m/s, a tailwind 14 m/s
    >>> allowed_speed_m_s((1.0, 0.0), 1.0, (-5.0, 0.0), 9.0)
    4.0
    >>> allowed_speed_m_s((-1.0, 0.0), 1.0, (-5.0, 0.0), 9.0)
    14.0
    >>> allowed_speed_m_s((0.0, 1.0), 1.0, (-10.0, 0.0), 9.0)
    0.0
    """
    un, ue = direction_ne
    norm = math.hypot(un, ue)
    if norm == 0.0 or not math.isfinite(norm):
        return math.inf
    un, ue = un / norm, ue / norm
    dn, de = disturbance_ne_m_s2
    along = un * dn + ue * de
    disc = along * along - (dn * dn + de * de) + horizontal_max_m_s2 * horizontal_max_m_s2
    if disc < 0.0:
        return 0.0
    if drag_per_s <= 0.0:
        return math.inf
    return max((along + math.sqrt(disc)) / drag_per_s, 0.0)


def _ramp(value: float, start: float, stop: float) -> float:
    """1 at or below ``start``, 0 at or above ``stop``, linear between."""
    return min(max((stop - value) / (stop - start), 0.0), 1.0)


def rate_target(
    scaling: TimeScaling,
    nominal: Reference,
    measurement: Measurement,
    allowed_m_s: float = math.inf,
    max_rate: float = 1.0,
) -> float:
    """The rate the tracking state asks for, in [0, ``max_rate``] (before the slew limits).

    ``nominal`` is the reference at the reference time, unscaled; the errors are horizontal.
    ``max_rate`` is the plan's own rate (:attr:`~onboard_daemon.core.mission.MissionPlan.
    reference_rate`, a cruise margin taken in time), at most 1.

    Examples
    --------
    >>> ref = Reference((10.0, 0.0, -5.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    >>> on_path = Measurement((10.0, 0.05, -5.0), (5.0, 0.0, 0.0))
    >>> rate_target(TimeScaling(), ref, on_path)
    1.0
    >>> off_path = Measurement((10.0, 1.0, -5.0), (5.0, 0.0, 0.0))
    >>> rate_target(TimeScaling(), ref, off_path)
    0.0
    >>> round(rate_target(TimeScaling(), ref, on_path, allowed_m_s=2.0), 3)  # 0.85 * 2 / 5
    0.34
    >>> rate_target(TimeScaling(), ref, on_path, max_rate=0.97)
    0.97
    """
    ceiling = min(max(max_rate, 0.0), 1.0) if math.isfinite(max_rate) else 0.0
    p_ref, v_ref = nominal.position_ned_m, nominal.velocity_ned_m_s
    p = measurement.position_ned_m
    en, ee = p[0] - p_ref[0], p[1] - p_ref[1]
    speed = math.hypot(v_ref[0], v_ref[1])
    if speed < _MOVING_M_S:
        return ceiling  # a (nearly) resting reference runs away from nothing
    un, ue = v_ref[0] / speed, v_ref[1] / speed
    behind = -(en * un + ee * ue)
    cross = abs(en * ue - ee * un)
    target = min(
        ceiling,
        _ramp(cross, scaling.cross_track_start_m, scaling.cross_track_stop_m),
        _ramp(behind, scaling.along_track_start_m, scaling.along_track_stop_m),
    )
    if math.isfinite(allowed_m_s):
        target = min(target, scaling.speed_margin * allowed_m_s / speed)
    return min(max(target, 0.0), 1.0) if math.isfinite(target) else 0.0


def advance(  # noqa: PLR0917 (all are needed, in their natural order)
    clock: ReferenceClock,
    scaling: TimeScaling,
    now_s: float,
    dt_s: float,
    nominal: Reference,
    measurement: Measurement,
    allowed_m_s: float = math.inf,
    max_rate: float = 1.0,
) -> ReferenceClock:
    """The clock for the next tick: the rate slewed toward :func:`rate_target`.

    ``slowed`` is set when the rate falls below ``scaling.notice_rate`` and cleared when it is
    back above halfway between that and 1, so one slow stretch gives one notice. A ``dt_s`` that
    is not finite and positive keeps the rate. Non-finite inputs stop the reference (rate 0):
    when in doubt, hold position.

    Examples
    --------
    >>> ref = Reference((10.0, 0.0, -5.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    >>> far_behind = Measurement((7.0, 0.0, -5.0), (2.0, 0.0, 0.0))
    >>> clock = ReferenceClock(t_s=0.0, reference_s=0.0)
    >>> for k in range(1, 101):
    ...     clock = advance(clock, TimeScaling(), 0.02 * k, 0.02, ref, far_behind)
    >>> round(clock.rate, 6), clock.slowed, round(clock.reference_time_s(2.0), 2)
    (0.0, True, 0.84)
    """
    if not (math.isfinite(dt_s) and dt_s > 0.0):
        return clock.with_rate(now_s, clock.rate)
    target = rate_target(scaling, nominal, measurement, allowed_m_s, max_rate)
    step = target - clock.rate
    step = min(max(step, -scaling.slow_down_per_s * dt_s), scaling.speed_up_per_s * dt_s)
    rate = clock.rate + step
    slowed = clock.slowed
    if rate < scaling.notice_rate:
        slowed = True
    elif rate > 0.5 * (1.0 + scaling.notice_rate):
        slowed = False
    return clock.with_rate(now_s, rate, slowed=slowed)
