"""A reduced closed-loop vehicle model for tests and benchmarks of the trackers.

What PX4 does with an offboard acceleration setpoint, reduced to what matters for tracking: the
vehicle reaches the commanded acceleration with a first-order lag (attitude and thrust response),
and linear drag acts on the velocity relative to the air. The air moves with a constant wind plus
gusts, a seeded Ornstein-Uhlenbeck process per horizontal axis (exactly discretised, so a run is
the same for the same seed and time step). Gravity is already balanced: a zero setpoint hovers.
Time steps come in as arguments; each step is split into substeps of at most ``max_substep_s``.

:meth:`PlantParams.px4_sih` is PX4 v1.16's SIH quadrotor as the daemon flies it: offboard
acceleration is fed forward open loop (no velocity loop in PX4), drag ``SIH_KDV / SIH_MASS`` =
1 /s, and the commanded tilt capped at ``MPC_TILTMAX_AIR`` = 45 degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from onboard_daemon.core.timescale import (
    ReferenceClock,
    TimeScaling,
    advance,
    allowed_speed_m_s,
)
from onboard_daemon.core.tracker import GRAVITY_M_S2, Measurement, Reference, Tracker
from shared.checks import check_fields

__all__ = [
    "Plant",
    "PlantError",
    "PlantParams",
    "PlantState",
    "TrackingRun",
    "fly",
    "planar_reference",
]

Vec3 = tuple[float, float, float]


class ReferenceSample(Protocol):
    """What ``fly`` reads from a trajectory sample (a TrajectorySample or a MissionSample)."""

    @property
    def position_xy_m(self) -> tuple[float, float]: ...
    @property
    def velocity_xy_m_s(self) -> tuple[float, float]: ...
    @property
    def acceleration_xy_m_s2(self) -> tuple[float, float]: ...
    @property
    def jerk_xy_m_s3(self) -> tuple[float, float]: ...


class SupportsSample(Protocol):
    """A segment or a mission trajectory: anything with a duration and ``sample(t_s)``."""

    @property
    def duration_s(self) -> float: ...

    def sample(self, t_s: float, /) -> ReferenceSample: ...


class PlantError(ValueError):
    """A model parameter or step that makes no physical sense; the message names it."""


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Model parameters. ``drag_per_s`` is linear drag per unit mass (PX4 SIH: KDV / MASS).

    Examples
    --------
    >>> PlantParams(response_lag_s=-1.0)
    Traceback (most recent call last):
    ...
    onboard_daemon.core.plant.PlantError: response_lag_s must be a finite number >= 0, got -1.0
    """

    response_lag_s: float = 0.1
    drag_per_s: float = 0.3
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    gust_std_m_s: float = 0.0
    gust_time_constant_s: float = 2.0
    seed: int = 0
    max_substep_s: float = 0.005
    position_noise_m: float = 0.0
    velocity_noise_m_s: float = 0.0
    #: The autopilot's tilt limit: the horizontal command is cut to ``g tan(tilt)``; None: no cut.
    tilt_max_deg: float | None = None

    @classmethod
    def px4_sih(
        cls, *, response_lag_s: float = 0.1, wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0), seed: int = 0
    ) -> PlantParams:
        """PX4 v1.16 SIH quadrotor: drag 1 /s (KDV 1 N s/m on 1 kg), 45 degree tilt limit.

        The lag is the vehicle's; measure it (``onboard_daemon/core/calibration.py``) rather than
        trust the default.

        Examples
        --------
        >>> PlantParams.px4_sih().drag_per_s, PlantParams.px4_sih().tilt_max_deg
        (1.0, 45.0)
        """
        return cls(
            response_lag_s=response_lag_s,
            drag_per_s=1.0,
            wind_ned_m_s=wind_ned_m_s,
            seed=seed,
            tilt_max_deg=45.0,
        )

    @property
    def horizontal_max_m_s2(self) -> float:
        """The horizontal acceleration the tilt limit allows (infinite without one)."""
        if self.tilt_max_deg is None:
            return math.inf
        return GRAVITY_M_S2 * math.tan(math.radians(self.tilt_max_deg))

    def __post_init__(self) -> None:
        check_fields(
            self,
            (
                "response_lag_s",
                "drag_per_s",
                "gust_std_m_s",
                "position_noise_m",
                "velocity_noise_m_s",
            ),
            error=PlantError,
        )
        check_fields(
            self, ("gust_time_constant_s", "max_substep_s"), positive=True, error=PlantError
        )
        if self.tilt_max_deg is not None and not (0.0 < self.tilt_max_deg < 90.0):
            raise PlantError(f"tilt_max_deg must be in (0, 90), got {self.tilt_max_deg!r}")
        if len(self.wind_ned_m_s) != 3 or not all(math.isfinite(w) for w in self.wind_ned_m_s):
            raise PlantError(f"wind_ned_m_s must be three finite numbers, got {self.wind_ned_m_s}")


@dataclass(frozen=True, slots=True)
class PlantState:
    """The true state: position, velocity, the acceleration being flown, the wind, the time."""

    t_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    acceleration_ned_m_s2: Vec3
    wind_ned_m_s: Vec3


class Plant:
    """Double integrator + first-order acceleration lag + linear drag relative to the air + wind.

    Examples
    --------
    >>> plant = Plant(PlantParams(drag_per_s=0.5, wind_ned_m_s=(4.0, 0.0, 0.0), response_lag_s=0.0))
    >>> for _ in range(2000):
    ...     state = plant.step((0.0, 0.0, 0.0), 0.01)
    >>> round(state.velocity_ned_m_s[0], 3)  # drifts with the wind
    4.0
    """

    def __init__(
        self,
        params: PlantParams,
        position_ned_m: Vec3 = (0.0, 0.0, 0.0),
        velocity_ned_m_s: Vec3 = (0.0, 0.0, 0.0),
    ) -> None:
        self.params = params
        self._rng = np.random.default_rng(params.seed)
        # A separate stream, so that measurement noise does not change the gusts of a seed.
        self._noise_rng = np.random.default_rng([params.seed, 1])
        self._t = 0.0
        self._p = list(position_ned_m)
        self._v = list(velocity_ned_m_s)
        self._a = [0.0, 0.0, 0.0]
        self._gust = [0.0, 0.0]
        if params.gust_std_m_s > 0.0:  # start in the gust process's stationary distribution
            self._gust = [float(x) * params.gust_std_m_s for x in self._rng.standard_normal(2)]

    @property
    def state(self) -> PlantState:
        w = self.params.wind_ned_m_s
        return PlantState(
            self._t,
            (self._p[0], self._p[1], self._p[2]),
            (self._v[0], self._v[1], self._v[2]),
            (self._a[0], self._a[1], self._a[2]),
            (w[0] + self._gust[0], w[1] + self._gust[1], w[2]),
        )

    def measure(self) -> Measurement:
        """What the vehicle's estimator reports: the true state plus seeded white noise."""
        prm = self.params
        p, v = self._p, self._v
        if prm.position_noise_m == 0.0 and prm.velocity_noise_m_s == 0.0:
            return Measurement((p[0], p[1], p[2]), (v[0], v[1], v[2]))
        n = self._noise_rng.standard_normal(6)
        sp, sv = prm.position_noise_m, prm.velocity_noise_m_s
        return Measurement(
            (p[0] + sp * float(n[0]), p[1] + sp * float(n[1]), p[2] + sp * float(n[2])),
            (v[0] + sv * float(n[3]), v[1] + sv * float(n[4]), v[2] + sv * float(n[5])),
        )

    def step(self, acceleration_cmd_ned_m_s2: Vec3, dt_s: float) -> PlantState:
        """Fly the commanded acceleration for ``dt_s`` seconds; return the new true state."""
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise PlantError(f"dt_s must be a finite number > 0, got {dt_s!r}")
        if not all(math.isfinite(c) for c in acceleration_cmd_ned_m_s2):
            raise PlantError(
                f"acceleration command must be finite, got {acceleration_cmd_ned_m_s2}"
            )
        prm = self.params
        cn, ce, cd = acceleration_cmd_ned_m_s2
        h_max = prm.horizontal_max_m_s2
        if math.hypot(cn, ce) > h_max:  # the autopilot's tilt limit keeps the direction
            cut = h_max / math.hypot(cn, ce)
            cn, ce = cn * cut, ce * cut
        command = (cn, ce, cd)
        n = max(1, math.ceil(dt_s / prm.max_substep_s - 1e-9))
        h = dt_s / n
        lag = 1.0 if prm.response_lag_s == 0.0 else -math.expm1(-h / prm.response_lag_s)
        decay = math.exp(-h / prm.gust_time_constant_s)
        spread = prm.gust_std_m_s * math.sqrt(max(1.0 - decay * decay, 0.0))
        k = prm.drag_per_s
        p, v, a, gust = self._p, self._v, self._a, self._gust
        for _ in range(n):
            if spread > 0.0:
                noise = self._rng.standard_normal(2)
                gust[0] = gust[0] * decay + spread * float(noise[0])
                gust[1] = gust[1] * decay + spread * float(noise[1])
            wind = (
                prm.wind_ned_m_s[0] + gust[0],
                prm.wind_ned_m_s[1] + gust[1],
                prm.wind_ned_m_s[2],
            )
            for i in range(3):
                a[i] += lag * (command[i] - a[i])
                v[i] += h * (a[i] - k * (v[i] - wind[i]))
                p[i] += h * v[i]
        self._t += dt_s
        return self.state


@dataclass(frozen=True, slots=True)
class TrackingRun:
    """One closed-loop run, one entry per control tick.

    ``error_m`` is the horizontal distance to the reference being flown, ``position_ne_m`` and
    ``speed_m_s`` the true horizontal position and ground speed, ``rate`` the reference clock's
    rate (1 throughout without time scaling), ``reference_end_s`` the reference time reached at
    the end of the last tick.
    """

    t_s: tuple[float, ...]
    error_m: tuple[float, ...]
    saturated_ticks: int
    position_ne_m: tuple[tuple[float, float], ...] = ()
    speed_m_s: tuple[float, ...] = ()
    rate: tuple[float, ...] = ()
    reference_end_s: float = 0.0

    @property
    def rms_error_m(self) -> float:
        return math.sqrt(sum(e * e for e in self.error_m) / len(self.error_m))

    @property
    def max_error_m(self) -> float:
        return max(self.error_m)

    @property
    def mean_error_m(self) -> float:
        return sum(self.error_m) / len(self.error_m)

    @property
    def max_speed_m_s(self) -> float:
        return max(self.speed_m_s, default=0.0)


def planar_reference(sample: ReferenceSample, down_m: float = 0.0) -> Reference:
    """A planar trajectory sample as the tracker's reference, at ``down_m``, jerk included.

    Examples
    --------
    >>> from shared.trajectory import Limits, MissionTrajectory
    >>> line = MissionTrajectory.from_waypoints([(0.0, 0.0), (20.0, 0.0)], Limits(5.0, 3.0))
    >>> planar_reference(line.sample(0.0), -10.0).position_ned_m
    (0.0, 0.0, -10.0)
    """
    (rn, re), (vn, ve), (an, ae), (jn, je) = (
        sample.position_xy_m,
        sample.velocity_xy_m_s,
        sample.acceleration_xy_m_s2,
        sample.jerk_xy_m_s3,
    )
    return Reference((rn, re, down_m), (vn, ve, 0.0), (an, ae, 0.0), (jn, je, 0.0))


def fly(
    trajectory: SupportsSample,
    tracker: Tracker,
    plant: Plant,
    *,
    dt_s: float,
    down_m: float = 0.0,
    extra_s: float = 0.0,
    time_scaling: TimeScaling | None = None,
    speed_max_m_s: float | None = None,
    max_duration_s: float | None = None,
) -> TrackingRun:
    """Fly a planar trajectory ``(north, east)`` at ``down_m`` with ``tracker`` on ``plant``.

    The control loop samples the reference at ``k dt_s`` (absolute times, no accumulated steps),
    runs the tracker on the measured state and steps the plant by ``dt_s``; ``extra_s`` keeps
    holding the end point after the trajectory finishes. Errors are of the true position.

    With ``time_scaling`` the reference is sampled on a :class:`ReferenceClock` advanced as the
    daemon's control loop does it (the wind allowance from the tracker's disturbance estimate and
    the plant's tilt limit), and the run lasts until the reference time has covered the
    trajectory plus ``extra_s``, or ``max_duration_s`` of wall time (default 4x the trajectory).
    ``speed_max_m_s`` goes to the tracker's velocity-aware saturation.

    Examples
    --------
    >>> from shared.trajectory import Limits, MissionTrajectory
    >>> from onboard_daemon.core.tracker import make_tracker
    >>> mission = MissionTrajectory.from_waypoints([(0.0, 0.0), (20.0, 0.0)], Limits(5.0, 3.0))
    >>> run = fly(mission, make_tracker("paper"), Plant(PlantParams(drag_per_s=0.0)), dt_s=0.02)
    >>> run.max_error_m < 0.2
    True
    """
    end_s = trajectory.duration_s + extra_s
    if time_scaling is None:
        ticks = math.ceil(end_s / dt_s) + 1
    else:
        ticks = math.ceil((max_duration_s or 4.0 * end_s + 10.0) / dt_s) + 1
    h_max = min(tracker.limits.horizontal_m_s2, plant.params.horizontal_max_m_s2)
    clock = ReferenceClock()
    times: list[float] = []
    errors: list[float] = []
    positions: list[tuple[float, float]] = []
    speeds: list[float] = []
    rates: list[float] = []
    saturated = 0
    state = plant.state
    for k in range(ticks):
        t = k * dt_s
        tau = clock.reference_time_s(t)
        if time_scaling is not None and tau > end_s:
            break
        ref = trajectory.sample(tau)
        nominal = planar_reference(ref, down_m)
        vn, ve = ref.velocity_xy_m_s
        rn, re = ref.position_xy_m
        measurement = plant.measure()
        out = tracker.update(clock.scale(nominal), measurement, dt_s, speed_max_m_s=speed_max_m_s)
        if time_scaling is not None:
            d = tracker.disturbance_ned_m_s2
            allowed = allowed_speed_m_s((vn, ve), tracker.gains.drag_per_s, (d[0], d[1]), h_max)
            clock = advance(clock, time_scaling, t, dt_s, nominal, measurement, allowed)
        saturated += out.saturated
        times.append(t)
        errors.append(math.hypot(state.position_ned_m[0] - rn, state.position_ned_m[1] - re))
        positions.append((state.position_ned_m[0], state.position_ned_m[1]))
        speeds.append(math.hypot(state.velocity_ned_m_s[0], state.velocity_ned_m_s[1]))
        rates.append(clock.rate)
        state = plant.step(out.acceleration_ned_m_s2, dt_s)
    return TrackingRun(
        tuple(times),
        tuple(errors),
        saturated,
        tuple(positions),
        tuple(speeds),
        tuple(rates),
        clock.reference_time_s(times[-1] + dt_s) if times else 0.0,
    )
