"""Trajectory trackers: reference (p, v, a) and measured state in, acceleration setpoint out (NED).

PX4 flies offboard acceleration setpoints open loop: it turns them into a thrust vector and has no
velocity loop of its own, so drag and wind act on the vehicle uncorrected. Two trackers:

``PAPER`` (Fig. 4), horizontal, plus an altitude hold on the vertical axis::

    a_sp = ka a_ref + kp (p_ref - p) + kv (v_ref - v)

It has no integral action: a steady disturbance ``d`` (drag, wind) leaves a steady position error
``|d| / kp``.

``IMPROVED`` adds, horizontally,

* a drag feed-forward ``drag_per_s * v_ref``: the acceleration that cancels linear drag at the
  reference speed in still air;
* a lag lead ``response_lag_s * j_ref``: the vehicle reaches a commanded acceleration with a
  first-order lag ``tau``, so it flies ``a_cmd`` delayed by about ``tau``; commanding
  ``a_ref + tau j_ref`` (the reference acceleration ``tau`` ahead, to first order) puts it back on
  time. Without it the vehicle falls behind wherever the acceleration changes and overshoots the
  end of every line by the braking it started late;
* a disturbance observer. The model is ``dv/dt = a_applied - drag_per_s v + d`` with
  ``a_applied`` the previous setpoint passed through the vehicle's first-order response lag and
  ``d`` what the model misses (wind pushing through the drag, model error); the observer
  predicts ``v`` and corrects its velocity and disturbance estimates from the measured velocity,
  with both poles at ``-observer_rad_s``. The setpoint subtracts the estimate ``d_hat``, so a
  constant wind leaves no steady error. Because the prediction uses the *clamped* setpoint, the
  estimate does not wind up while the output saturates; it is also clamped to
  ``disturbance_max_m_s2``. :mod:`onboard_daemon.core.wind_estimate` turns it into the
  operator's wind readout (``d / drag_per_s``);
* a velocity consistent with the position (:mod:`onboard_daemon.core.consistent_velocity`):
  the estimate's velocity with its slow part taken from the estimate's position, so that a
  velocity the position does not bear out (EKF2 on PX4 SITL: up to 0.9 m/s for seconds) does
  not steer the vehicle off the path. The observer, the speed cap and the calibration use it;
* an optional integral of the position error (``ki_per_s3``) for biases the velocity does not show,
  integrated only while the output is not saturated (conditional integration) and clamped;
* a velocity-aware saturation: given ``speed_max_m_s`` (the mission's v_max), the acceleration
  the vehicle will feel along its velocity, ``a_sp - drag_per_s v + d_hat`` by the observer's
  model, is capped at ``speed_gain_per_s (v_max - |v|)``. An acceleration clamp alone does not
  bound the speed: in a tailwind, or catching up with a reference it fell behind, the vehicle
  would otherwise fly well past v_max. The component across the velocity is left alone, so
  cross-track corrections still go through. ``|v|`` is the higher of the estimate's speed and,
  when given, a ground speed measured apart from it (the GNSS receiver's Doppler speed), so an
  estimate that under-reads for seconds cannot let the vehicle run past v_max. The speed over
  v_max is integrated into the cut as well: what the observer's model misses would otherwise leave
  the speed ``miss / speed_gain_per_s`` over v_max (on PX4 SITL about 0.1 m/s).
  The cap holds ``v_max - speed_margin_m_s``: no speed it reads is the truth. On PX4 SITL the
  estimate's speed read up to 0.34 m/s under SIH's true speed for a second at a time (EKF2's
  position advancing slower than the truth along a line), and the GNSS speed is right on average
  but 0.2 s late and noisy (0.06-0.08 m/s per axis); the vehicle, pushed by feedback on a speed
  that reads low, ran to 5.12 m/s under a cap at v_max 5 before the late GNSS speed cut it. With
  the cap 0.1 or 0.15 m/s under v_max it still reached 5.02-5.04 in some flights, with 0.2 (the
  daemon's default) at most 4.92 in calm air and 3 and 5 m/s of wind. The price is a vehicle
  that cruises a little slower than its reference; the time scaling makes the reference wait
  for it (:mod:`onboard_daemon.core.timescale`), so that it does not make the lag up in the
  next turn and swing wide. (A reference that runs away is the time scaling's business,
  :mod:`onboard_daemon.core.timescale`.)
  With it goes a bound on catching up: a vehicle behind its reference along the path is fed
  back no more of that lag than makes it aim at the reference speed plus half the room left to
  v_max (``kp e / kv <= (v_max - |v_ref|) / 2``). On PX4 SITL the vehicle fell 0.7 m behind in
  each run-up and then caught up at 0.3 m/s over a reference cruising under v_max, past v_max
  itself: the cap reads a speed estimate that is a few tenths off, the bound does not need one.
  The lag is made up where the reference slows (a turn, a stop); the path is unaffected.

The observer alone removes steady errors; the feed-forward removes most of the transient ones,
and works best with the vehicle's true drag (a wrong value costs some transient accuracy, never
the steady state). :func:`fit_drag` finds it from the observer's estimates logged on a flight with
lines in both directions.

Reset and hand-over. Both trackers are continuous across segment switches: the reference is, so
nothing needs resetting there, and :meth:`Tracker.reset` with the default ``keep_disturbance=True``
(safe to call at every switch) only restarts the observer's velocity prediction from the next
measurement. The disturbance estimate and the integral are kept: the wind does not change at a
turning point. Call ``reset(keep_disturbance=False)`` whenever the setpoints were not being flown
(before the first offboard setpoint, after a pilot take-over, after landing): the estimate is then
meaningless.

Safety. The output is always finite and clamped: the vertical component first (altitude matters
most), then the horizontal norm to what the remaining thrust and the tilt allow. A NaN or infinite
input gives a zero-acceleration setpoint (hover thrust, in PX4's acceleration mode) flagged
``input_fault``, and leaves the tracker's state untouched. A ``dt_s`` that is not in
``(0, MAX_STEP_S]`` skips the state update.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from onboard_daemon.core.consistent_velocity import ConsistentVelocity, VelocityBlend
from shared.checks import check_fields, check_number
from shared.messages import TrackerChoice

__all__ = [
    "GRAVITY_M_S2",
    "MAX_STEP_S",
    "DragCalibration",
    "DragFit",
    "Measurement",
    "Reference",
    "Tracker",
    "TrackerError",
    "TrackerGains",
    "TrackerKind",
    "TrackerLimits",
    "TrackerOutput",
    "fit_drag",
    "make_tracker",
]

GRAVITY_M_S2 = 9.80665
#: A tick later than this after the previous one (a stalled loop) does not update the estimates:
#: a prediction over such a gap means nothing. The setpoint is still computed.
MAX_STEP_S = 0.5
#: The speed cap's integral of the speed over v_max cuts at most this much.
_OVERSPEED_MAX_M_S2 = 2.0
#: Catching up, the vehicle aims at most this share of the way from the reference speed to v_max.
CATCH_UP_FRACTION = 0.5
#: Cruise (constant reference velocity of at least this speed) must have lasted this long before a
#: tick feeds the drag calibration: the observer (poles at -2 rad/s) has settled by then.
CALIBRATION_SETTLE_S = 1.5
CALIBRATION_MIN_SPEED_M_S = 1.0
_STEADY = 1e-6  # reference acceleration / jerk norms below this are cruise
# A speed-cap cut below this is estimate noise around v_max in cruise, not braking.
_CRUISE_CAP_NOISE_M_S2 = 0.2
# A larger cut with the speed this close to v_max is the cap holding a vehicle that lags its
# reference at v_max (a stop-free line after a gust): still cruise, the velocity is steady.
_CAP_HOLD_FRACTION = 0.03
Vec3 = tuple[float, float, float]
_ZERO3: Vec3 = (0.0, 0.0, 0.0)


class TrackerError(ValueError):
    """Gains or limits that cannot make a safe tracker; the message names the value."""


# Which tracker to fly: the paper's baseline or the wind-rejecting one. The mission message
# names it, so the message module defines it.
TrackerKind = TrackerChoice


def _check(name: str, value: float, *, positive: bool = False) -> None:
    check_number(name, value, positive=positive, error=TrackerError)


@dataclass(frozen=True, slots=True)
class TrackerGains:
    """Gains; horizontal ones apply to north and east alike.

    Defaults: ``kp 3``, ``kv 3.5`` as flown on PX4 SITL (with the velocity filter; without it
    EKF2's velocity errors made stiffer gains fly worse); the observer and lag suit a small
    quadrotor. ``drag_per_s`` is the linear drag per unit mass (for PX4's SIH model
    ``SIH_KDV / SIH_MASS``); zero disables the feed-forward. ``velocity_blend_rad_s`` is how fast
    the improved tracker takes its velocity's slow part from the position
    (:mod:`onboard_daemon.core.consistent_velocity`); zero uses the estimate's velocity as is.
    ``speed_margin_m_s`` is how far under the given v_max the speed cap holds (zero: at v_max;
    the daemon's setting defaults to what PX4 SITL needed, see the module notes).

    Examples
    --------
    >>> TrackerGains().kp_per_s2
    3.0
    >>> TrackerGains(kv_per_s=-1.0)
    Traceback (most recent call last):
    ...
    onboard_daemon.core.tracker.TrackerError: kv_per_s must be a finite number >= 0, got -1.0
    """

    kp_per_s2: float = 3.0
    kv_per_s: float = 3.5
    ka: float = 1.0
    kp_z_per_s2: float = 1.0
    kv_z_per_s: float = 2.0
    drag_per_s: float = 0.0
    observer_rad_s: float = 2.0
    response_lag_s: float = 0.1
    disturbance_max_m_s2: float = 6.0
    ki_per_s3: float = 0.0
    integral_max_m_s2: float = 2.0
    speed_gain_per_s: float = 2.0
    speed_margin_m_s: float = 0.0
    velocity_blend_rad_s: float = VelocityBlend().rate_rad_s

    def __post_init__(self) -> None:
        check_fields(self, error=TrackerError)


@dataclass(frozen=True, slots=True)
class TrackerLimits:
    """Bounds on the commanded acceleration (NED, gravity excluded, as PX4 takes it).

    ``horizontal_m_s2`` bounds the horizontal norm; ``up_m_s2`` / ``down_m_s2`` the vertical
    component. ``max_thrust_m_s2`` (optional) is the usable specific thrust: the horizontal norm is
    further bounded by what remains after the vertical demand, ``sqrt(T^2 - (g - a_down)^2)``.
    """

    horizontal_m_s2: float
    up_m_s2: float
    down_m_s2: float
    max_thrust_m_s2: float | None = None

    def __post_init__(self) -> None:
        for name in ("horizontal_m_s2", "up_m_s2", "down_m_s2"):
            _check(name, getattr(self, name), positive=True)
        if self.max_thrust_m_s2 is not None:
            _check("max_thrust_m_s2", self.max_thrust_m_s2, positive=True)
            if self.max_thrust_m_s2 <= GRAVITY_M_S2 + self.up_m_s2 - 1e-9:
                raise TrackerError(
                    f"max_thrust_m_s2 {self.max_thrust_m_s2} cannot give up_m_s2 {self.up_m_s2}"
                    f" on top of gravity {GRAVITY_M_S2}"
                )

    @classmethod
    def from_thrust_weight(
        cls, ratio: float, *, margin: float = 0.8, down_m_s2: float = 3.0
    ) -> TrackerLimits:
        """Limits for a vehicle of thrust/weight ``ratio``, keeping ``1 - margin`` in reserve.

        With usable ratio ``r = margin * ratio``: horizontal ``g sqrt(r^2 - 1)`` (the tilt at
        which the vertical thrust still carries the weight), up ``g (r - 1)``.

        Examples
        --------
        >>> lim = TrackerLimits.from_thrust_weight(1.61)
        >>> round(lim.horizontal_m_s2, 2), round(lim.up_m_s2, 2)
        (7.96, 2.82)
        >>> TrackerLimits.from_thrust_weight(1.1)
        Traceback (most recent call last):
        ...
        onboard_daemon.core.tracker.TrackerError: usable thrust/weight 0.8 * 1.1 = 0.88 must be > 1
        """
        _check("ratio", ratio, positive=True)
        _check("margin", margin, positive=True)
        usable = margin * ratio
        if usable <= 1.0:
            raise TrackerError(
                f"usable thrust/weight {margin} * {ratio} = {usable:.3g} must be > 1"
            )
        g = GRAVITY_M_S2
        return cls(g * math.sqrt(usable * usable - 1.0), g * (usable - 1.0), down_m_s2, g * usable)


@dataclass(frozen=True, slots=True)
class Reference:
    """The trajectory state to track, NED (down is positive); jerk feeds the lag lead only."""

    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    acceleration_ned_m_s2: Vec3
    jerk_ned_m_s3: Vec3 = _ZERO3


@dataclass(frozen=True, slots=True)
class Measurement:
    """The vehicle's estimated state, NED."""

    position_ned_m: Vec3
    velocity_ned_m_s: Vec3


@dataclass(frozen=True, slots=True)
class TrackerOutput:
    """An acceleration setpoint, NED; ``saturated`` if a limit cut it, ``input_fault`` if zeroed."""

    acceleration_ned_m_s2: Vec3
    saturated: bool
    input_fault: bool = False


_FAULT = TrackerOutput(_ZERO3, saturated=False, input_fault=True)


def _finite(*vectors: Vec3) -> bool:
    return all(math.isfinite(c) for v in vectors for c in v)


class Tracker:
    """The paper's tracker, or the improved one (see the module notes). Pure: no clock, no I/O.

    Examples
    --------
    >>> tracker = make_tracker(TrackerKind.PAPER)
    >>> ref = Reference((1.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    >>> out = tracker.update(ref, Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0)), 0.02)
    >>> out.acceleration_ned_m_s2, out.saturated
    ((3.0, 0.0, 0.0), False)
    >>> tracker.update(ref, Measurement((math.nan, 0.0, -10.0), (0.0, 0.0, 0.0)), 0.02).input_fault
    True
    """

    def __init__(self, kind: TrackerKind, gains: TrackerGains, limits: TrackerLimits) -> None:
        if not isinstance(gains, TrackerGains) or not isinstance(limits, TrackerLimits):
            raise TrackerError(
                f"gains and limits must be TrackerGains and TrackerLimits, got "
                f"{type(gains).__name__} and {type(limits).__name__}"
            )
        self.kind = TrackerKind(kind)
        self.gains = gains
        self.limits = limits
        self._dist_n = self._dist_e = 0.0  # disturbance estimate d_hat (m/s^2)
        self._int_n = self._int_e = 0.0  # ki * integral of the position error (m/s^2)
        self._overspeed_m_s2 = 0.0  # the speed cap's integral of the speed over v_max
        self._v_hat: tuple[float, float] | None = None  # observer's velocity prediction
        self._a_applied = (0.0, 0.0)  # lagged setpoint: what the vehicle actually flies
        self._last_cmd = (0.0, 0.0)  # last horizontal setpoint sent
        self._cruise_s = 0.0  # how long the reference has been in steady cruise
        self._observed_s = 0.0  # observer time since the last full reset
        self._velocity = ConsistentVelocity(VelocityBlend(rate_rad_s=gains.velocity_blend_rad_s))
        self.calibration = DragCalibration()

    @property
    def disturbance_ned_m_s2(self) -> Vec3:
        """The current horizontal disturbance estimate (improved tracker; zero for the paper's)."""
        return (self._dist_n, self._dist_e, 0.0)

    @property
    def velocity_correction_ne_m_s(self) -> tuple[float, float]:
        """What the improved tracker adds to the estimate's velocity to make it agree with the
        estimate's position (:mod:`onboard_daemon.core.consistent_velocity`); zero for the
        paper's."""
        return self._velocity.bias_ne_m_s

    @property
    def observed_s(self) -> float:
        """How long (in ticks' ``dt_s``) the observer has run since the last full reset.

        Its estimate has settled a few ``1 / observer_rad_s`` after that reset; zero for the
        paper's tracker, which has no observer.
        """
        return self._observed_s

    def reset(self, *, keep_disturbance: bool = True) -> None:
        """Restart the observer from the next measurement; see the module notes for when."""
        self._v_hat = None
        self._a_applied = self._last_cmd if keep_disturbance else (0.0, 0.0)
        self._cruise_s = 0.0  # the estimate must settle again before it calibrates anything
        self._velocity.reset(keep_bias=keep_disturbance)
        if not keep_disturbance:
            self._dist_n = self._dist_e = self._int_n = self._int_e = 0.0
            self._overspeed_m_s2 = 0.0
            self._last_cmd = (0.0, 0.0)
            self._observed_s = 0.0

    def take_drag_calibration(self) -> DragCalibration:
        """What the drag calibration has gathered so far; it starts afresh from here."""
        calibration, self.calibration = self.calibration, DragCalibration()
        return calibration

    def update(
        self,
        reference: Reference,
        measurement: Measurement,
        dt_s: float,
        *,
        speed_max_m_s: float | None = None,
        ground_speed_m_s: float | None = None,
    ) -> TrackerOutput:
        """One control tick: the setpoint for now, then the state update for the next tick.

        ``speed_max_m_s`` (improved tracker) caps the horizontal ground speed it commands.
        ``ground_speed_m_s``, a ground speed measured apart from the estimate (a GNSS receiver's
        Doppler speed), makes the cap hold whichever of the two reads higher: an estimate that
        under-reads the speed for seconds (EKF2 on PX4 SITL, by up to 0.3 m/s) would otherwise
        let the vehicle run past v_max.
        """
        p_ref, v_ref, a_ref = (
            reference.position_ned_m,
            reference.velocity_ned_m_s,
            reference.acceleration_ned_m_s2,
        )
        j_ref = reference.jerk_ned_m_s3
        p, v = measurement.position_ned_m, measurement.velocity_ned_m_s
        if not _finite(p_ref, v_ref, a_ref, j_ref, p, v):
            return _FAULT
        g = self.gains
        improved = self.kind is TrackerKind.IMPROVED
        step = 0.0 < dt_s <= MAX_STEP_S  # False for NaN too
        if improved:
            vn, ve = self._velocity.update((p[0], p[1]), (v[0], v[1]), dt_s if step else 0.0)
            v = (vn, ve, v[2])
        if improved and step:
            self._observe(v, dt_s)
            self._observed_s += dt_s
        en, ee, ez = p_ref[0] - p[0], p_ref[1] - p[1], p_ref[2] - p[2]
        if improved and speed_max_m_s is not None and math.isfinite(speed_max_m_s):
            en, ee = self._bound_catch_up(en, ee, v_ref, speed_max_m_s)
        an = g.ka * a_ref[0] + g.kp_per_s2 * en + g.kv_per_s * (v_ref[0] - v[0])
        ae = g.ka * a_ref[1] + g.kp_per_s2 * ee + g.kv_per_s * (v_ref[1] - v[1])
        az = g.ka * a_ref[2] + g.kp_z_per_s2 * ez + g.kv_z_per_s * (v_ref[2] - v[2])
        if improved:
            lead = g.response_lag_s
            an += lead * j_ref[0] + g.drag_per_s * v_ref[0] - self._dist_n + self._int_n
            ae += lead * j_ref[1] + g.drag_per_s * v_ref[1] - self._dist_e + self._int_e
        speed_cut, held = 0.0, False
        if improved and speed_max_m_s is not None and math.isfinite(speed_max_m_s):
            excess = self._speed_excess(v, speed_max_m_s, ground_speed_m_s)
            an, ae, speed_cut = self._cap_speed(an, ae, v, excess, dt_s=dt_s if step else 0.0)
            # Cruising at the cap it trims noise-sized amounts on and off, or holds a vehicle
            # that lags its reference there; that is still steady cruise for the drag
            # calibration. A real cut (braking from above the cap) is not.
            held = speed_cut > 0.0 and abs(excess) <= _CAP_HOLD_FRACTION * speed_max_m_s
        (an, ae, az), clamped = self._clamp(an, ae, az)
        saturated = clamped or speed_cut > 0.0
        steady_cap = not clamped and (speed_cut < _CRUISE_CAP_NOISE_M_S2 or held)
        if not math.isfinite(an + ae + az):  # overflow of huge but finite inputs
            return _FAULT
        if improved and step and g.ki_per_s3 > 0.0 and not saturated:
            self._integrate(en, ee, dt_s)
        if improved and step:
            self._calibrate(reference, v, dt_s, saturated=not steady_cap)
        self._last_cmd = (an, ae)
        return TrackerOutput((an, ae, az), saturated)

    def _bound_catch_up(
        self, en: float, ee: float, v_ref: Vec3, speed_max_m_s: float
    ) -> tuple[float, float]:
        """The position error with its along-track lag bounded (see the module notes)."""
        speed = math.hypot(v_ref[0], v_ref[1])
        g = self.gains
        if speed < 1e-3 or g.kp_per_s2 <= 0.0:
            return en, ee
        un, ue = v_ref[0] / speed, v_ref[1] / speed
        behind = en * un + ee * ue
        room_m_s = max(speed_max_m_s - speed, 0.0) * CATCH_UP_FRACTION
        bound = g.kv_per_s / g.kp_per_s2 * room_m_s
        if behind <= bound:
            return en, ee
        cut = behind - bound
        return en - cut * un, ee - cut * ue

    def _speed_excess(self, v: Vec3, speed_max_m_s: float, ground_speed_m_s: float | None) -> float:
        """How far the speed the cap reads is over what it holds: v_max less the speed margin
        (never below 0)."""
        target = max(speed_max_m_s - self.gains.speed_margin_m_s, 0.0)
        return _capped_speed(v, ground_speed_m_s) - target

    def _cap_speed(
        self, an: float, ae: float, v: Vec3, excess: float, *, dt_s: float = 0.0
    ) -> tuple[float, float, float]:
        """Cap the acceleration felt along the velocity so the speed settles at most at the cap.

        ``excess`` is how far the speed read is over the cap (:meth:`_speed_excess`). The felt
        acceleration is the observer's model; what the model misses (``e``) would
        leave the speed ``e / speed_gain_per_s`` over v_max (on PX4 SITL 0.1 m/s), so the speed
        over v_max is integrated too (at ``speed_gain_per_s^2``, charged only while over and
        bled off below, never negative). Returns the capped north and east components and how
        much was cut (0: not capped).
        """
        g = self.gains
        if dt_s > 0.0 and (excess > 0.0 or self._overspeed_m_s2 > 0.0):
            charged = self._overspeed_m_s2 + g.speed_gain_per_s**2 * excess * dt_s
            self._overspeed_m_s2 = min(max(charged, 0.0), _OVERSPEED_MAX_M_S2)
        vn, ve = v[0], v[1]
        speed = math.hypot(vn, ve)
        if speed < 1e-3:
            return an, ae, 0.0
        un, ue = vn / speed, ve / speed  # the estimate's direction, whatever speed is capped
        # What the vehicle will feel, by the observer's model (drag and the estimated wind).
        felt_along = (an - g.drag_per_s * vn + self._dist_n) * un + (
            ae - g.drag_per_s * ve + self._dist_e
        ) * ue
        allowed = -g.speed_gain_per_s * excess - self._overspeed_m_s2
        if felt_along <= allowed:
            return an, ae, 0.0
        cut = felt_along - allowed
        return an - cut * un, ae - cut * ue, cut

    def _clamp(self, an: float, ae: float, az: float) -> tuple[Vec3, bool]:
        lim = self.limits
        saturated = False
        # NED: up is negative z. Clamp the vertical first, it keeps the vehicle in the air.
        if az < -lim.up_m_s2 or az > lim.down_m_s2:
            az = min(max(az, -lim.up_m_s2), lim.down_m_s2)
            saturated = True
        h_max = lim.horizontal_m_s2
        if lim.max_thrust_m_s2 is not None:
            vertical = GRAVITY_M_S2 - az  # specific thrust carried vertically
            h_max = min(h_max, math.sqrt(max(lim.max_thrust_m_s2**2 - vertical * vertical, 0.0)))
        norm = math.hypot(an, ae)
        if norm > h_max:
            scale = h_max / norm  # keep the direction, cut the length
            an, ae = an * scale, ae * scale
            saturated = True
        return (an, ae, az), saturated

    def _observe(self, v: Vec3, dt_s: float) -> None:
        """Predict the velocity over the last tick, then correct from the measurement."""
        g = self.gains
        v_hat = self._v_hat
        if v_hat is None:
            self._v_hat = (v[0], v[1])
            return
        an, ae = self._a_applied
        # The modelled drag is compensated by the feed-forward, so d_hat estimates the rest.
        kd = g.drag_per_s
        pred_n = v_hat[0] + dt_s * (an + self._dist_n - kd * v[0])
        pred_e = v_hat[1] + dt_s * (ae + self._dist_e - kd * v[1])
        # The vehicle follows the setpoint with a first-order lag: advance that model too.
        lag = g.response_lag_s
        k = 1.0 if lag == 0.0 else -math.expm1(-dt_s / lag)
        cn, ce = self._last_cmd
        self._a_applied = (an + k * (cn - an), ae + k * (ce - ae))
        # Both observer poles at -w: gains 2 w dt and w^2 dt on the velocity residual. w dt is
        # capped at 0.5 so that a long tick cannot make the discrete update overshoot.
        w = g.observer_rad_s
        w_dt = min(w * dt_s, 0.5)
        rn, re = v[0] - pred_n, v[1] - pred_e
        self._v_hat = (pred_n + 2.0 * w_dt * rn, pred_e + 2.0 * w_dt * re)
        dn = self._dist_n + w * w_dt * rn
        de = self._dist_e + w * w_dt * re
        d_norm = math.hypot(dn, de)
        if d_norm > g.disturbance_max_m_s2:
            dn, de = dn * g.disturbance_max_m_s2 / d_norm, de * g.disturbance_max_m_s2 / d_norm
        if not math.isfinite(dn + de + self._v_hat[0] + self._v_hat[1] + sum(self._a_applied)):
            # Only absurd (overflowing) measurements get here: keep the last good estimate.
            self._v_hat, self._a_applied = None, (0.0, 0.0)
            return
        self._dist_n, self._dist_e = dn, de

    def _calibrate(self, reference: Reference, v: Vec3, dt_s: float, *, saturated: bool) -> None:
        """Feed the drag calibration with settled cruise ticks (see :class:`DragCalibration`)."""
        v_ref, a_ref, j_ref = (
            reference.velocity_ned_m_s,
            reference.acceleration_ned_m_s2,
            reference.jerk_ned_m_s3,
        )
        cruising = (
            not saturated
            and math.hypot(v_ref[0], v_ref[1]) >= CALIBRATION_MIN_SPEED_M_S
            and math.hypot(a_ref[0], a_ref[1]) < _STEADY
            and math.hypot(j_ref[0], j_ref[1]) < _STEADY
        )
        self._cruise_s = self._cruise_s + dt_s if cruising else 0.0
        if self._cruise_s >= CALIBRATION_SETTLE_S:
            self.calibration.add((v[0], v[1]), (self._dist_n, self._dist_e))

    def _integrate(self, en: float, ee: float, dt_s: float) -> None:
        g = self.gains
        n = self._int_n + g.ki_per_s3 * en * dt_s
        e = self._int_e + g.ki_per_s3 * ee * dt_s
        norm = math.hypot(n, e)
        if norm > g.integral_max_m_s2:
            n, e = n * g.integral_max_m_s2 / norm, e * g.integral_max_m_s2 / norm
        self._int_n, self._int_e = n, e


def _capped_speed(v: Vec3, ground_speed_m_s: float | None) -> float:
    """The speed the cap holds: the estimate's, or the ground speed measured apart if higher."""
    speed = math.hypot(v[0], v[1])
    if ground_speed_m_s is not None and math.isfinite(ground_speed_m_s):
        speed = max(speed, ground_speed_m_s)
    return speed


def make_tracker(
    kind: TrackerKind | str,
    gains: TrackerGains | None = None,
    limits: TrackerLimits | None = None,
) -> Tracker:
    """A tracker of ``kind`` (``"paper"`` or ``"improved"``).

    Defaults: :class:`TrackerGains` and the limits of the paper's vehicle (thrust/weight 1.61).

    Examples
    --------
    >>> make_tracker("improved").kind.value
    'improved'
    >>> make_tracker("pid")
    Traceback (most recent call last):
    ...
    onboard_daemon.core.tracker.TrackerError: tracker kind must be 'paper' or 'improved', got 'pid'
    """
    try:
        tracker_kind = TrackerKind(kind)
    except ValueError:
        raise TrackerError(f"tracker kind must be 'paper' or 'improved', got {kind!r}") from None
    return Tracker(
        tracker_kind,
        TrackerGains() if gains is None else gains,
        TrackerLimits.from_thrust_weight(1.61) if limits is None else limits,
    )


@dataclass(frozen=True, slots=True)
class DragFit:
    """Linear drag per unit mass and the steady wind, fitted from observer estimates."""

    drag_per_s: float
    wind_ne_m_s: tuple[float, float]
    samples: int


class DragCalibration:
    """Running least-squares fit of the drag from (velocity, disturbance estimate) pairs.

    Keeps sums only (constant memory, however long the flight). The observer estimates what its
    model misses: ``d = -(k - k_model) v + k w`` with ``k`` the true linear drag and ``w`` a
    steady wind; one slope shared by both axes and an offset per axis give ``k`` and ``w``. Needs
    pairs at different velocities: lines flown both ways.

    Examples
    --------
    >>> cal = DragCalibration()
    >>> for vn, ve in [(5.0, 0.0), (-5.0, 0.0), (0.0, 5.0), (0.0, -5.0)]:
    ...     cal.add((vn, ve), (-0.3 * (vn - 1.0), -0.3 * ve))  # k 0.3, wind 1 m/s north
    >>> fit = cal.fit()
    >>> round(fit.drag_per_s, 6), tuple(round(w, 6) for w in fit.wind_ne_m_s), fit.samples
    (0.3, (1.0, 0.0), 4)
    """

    __slots__ = ("_n", "_sum_d", "_sum_v", "_sum_vd", "_sum_vv")

    def __init__(self) -> None:
        self._n = 0
        self._sum_v = [0.0, 0.0]
        self._sum_d = [0.0, 0.0]
        self._sum_vv = 0.0  # sum of |v|^2
        self._sum_vd = 0.0  # sum of v . d

    @property
    def samples(self) -> int:
        return self._n

    def add(
        self, velocity_ne_m_s: tuple[float, float], disturbance_ne_m_s2: tuple[float, float]
    ) -> None:
        """Add one pair; non-finite pairs are ignored."""
        (vn, ve), (dn, de) = velocity_ne_m_s, disturbance_ne_m_s2
        if not math.isfinite(vn + ve + dn + de):
            return
        self._n += 1
        self._sum_v[0] += vn
        self._sum_v[1] += ve
        self._sum_d[0] += dn
        self._sum_d[1] += de
        self._sum_vv += vn * vn + ve * ve
        self._sum_vd += vn * dn + ve * de

    def fit(self, *, model_drag_per_s: float = 0.0) -> DragFit:
        """The drag and wind; raises :class:`TrackerError` without enough velocity spread."""
        n = self._n
        mean_v = [c / max(n, 1) for c in self._sum_v]
        spread = self._sum_vv - n * (mean_v[0] ** 2 + mean_v[1] ** 2)
        if n < 2 or spread < 1e-6 * max(n, 1):
            raise TrackerError(
                f"fitting drag needs finite samples at different velocities, got {n} samples "
                f"with a velocity spread of {max(spread, 0.0):.3g} (m/s)^2"
            )
        mean_d = [c / n for c in self._sum_d]
        cov = self._sum_vd - n * (mean_v[0] * mean_d[0] + mean_v[1] * mean_d[1])
        slope = -cov / spread
        k = slope + model_drag_per_s
        offset = [mean_d[i] + slope * mean_v[i] for i in range(2)]  # c = k w
        wind = (offset[0] / k, offset[1] / k) if k > 1e-9 else (0.0, 0.0)
        return DragFit(k, wind, n)


def fit_drag(
    velocities_ne_m_s: Sequence[tuple[float, float]],
    disturbances_ne_m_s2: Sequence[tuple[float, float]],
    *,
    model_drag_per_s: float = 0.0,
) -> DragFit:
    """Fit ``drag_per_s`` (and the wind) from pairs of velocity and the improved tracker's estimate.

    The batch form of :class:`DragCalibration` (see there); feed ``k`` back as
    ``TrackerGains.drag_per_s``.

    Examples
    --------
    >>> v = [(5.0, 0.0), (-5.0, 0.0), (0.0, 5.0), (0.0, -5.0)]
    >>> d = [(-0.3 * (vn - 1.0), -0.3 * ve) for vn, ve in v]  # k 0.3, wind 1 m/s north
    >>> fit = fit_drag(v, d)
    >>> round(fit.drag_per_s, 6), tuple(round(w, 6) for w in fit.wind_ne_m_s)
    (0.3, (1.0, 0.0))
    """
    if len(velocities_ne_m_s) != len(disturbances_ne_m_s2):
        raise TrackerError(
            f"need one disturbance per velocity, got {len(velocities_ne_m_s)} velocities and "
            f"{len(disturbances_ne_m_s2)} disturbances"
        )
    calibration = DragCalibration()
    for v, d in zip(velocities_ne_m_s, disturbances_ne_m_s2, strict=True):
        calibration.add(v, d)
    return calibration.fit(model_drag_per_s=model_drag_per_s)
