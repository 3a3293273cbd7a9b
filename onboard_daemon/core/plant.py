"""A reduced closed-loop vehicle model for tests and benchmarks of the trackers.

What PX4 does with an offboard acceleration setpoint, reduced to what matters for tracking: the
vehicle reaches the commanded acceleration with a first-order lag (attitude and thrust response),
and linear drag acts on the velocity relative to the air. The air moves with a constant wind plus
gusts, a seeded Ornstein-Uhlenbeck process per horizontal axis (exactly discretised, so a run is
the same for the same seed and time step). Gravity is already balanced: a zero setpoint hovers.
Time steps come in as arguments; each step is split into substeps of at most ``max_substep_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from onboard_daemon.core.tracker import Measurement, Reference, Tracker

__all__ = ["Plant", "PlantError", "PlantParams", "PlantState", "TrackingRun", "fly"]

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

    def __post_init__(self) -> None:
        for name in (
            "response_lag_s",
            "drag_per_s",
            "gust_std_m_s",
            "position_noise_m",
            "velocity_noise_m_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise PlantError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("gust_time_constant_s", "max_substep_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PlantError(f"{name} must be a finite number > 0, got {value!r}")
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
                a[i] += lag * (acceleration_cmd_ned_m_s2[i] - a[i])
                v[i] += h * (a[i] - k * (v[i] - wind[i]))
                p[i] += h * v[i]
        self._t += dt_s
        return self.state


@dataclass(frozen=True, slots=True)
class TrackingRun:
    """Horizontal position errors of one closed-loop run, one per control tick."""

    t_s: tuple[float, ...]
    error_m: tuple[float, ...]
    saturated_ticks: int

    @property
    def rms_error_m(self) -> float:
        return math.sqrt(sum(e * e for e in self.error_m) / len(self.error_m))

    @property
    def max_error_m(self) -> float:
        return max(self.error_m)

    @property
    def mean_error_m(self) -> float:
        return sum(self.error_m) / len(self.error_m)


def fly(
    trajectory: SupportsSample,
    tracker: Tracker,
    plant: Plant,
    *,
    dt_s: float,
    down_m: float = 0.0,
    extra_s: float = 0.0,
) -> TrackingRun:
    """Fly a planar trajectory ``(north, east)`` at ``down_m`` with ``tracker`` on ``plant``.

    The control loop samples the reference at ``k dt_s`` (absolute times, no accumulated steps),
    runs the tracker on the measured state and steps the plant by ``dt_s``; ``extra_s`` keeps
    holding the end point after the trajectory finishes. Errors are of the true position.

    Examples
    --------
    >>> from shared.trajectory import Limits, MissionTrajectory
    >>> from onboard_daemon.core.tracker import make_tracker
    >>> mission = MissionTrajectory.from_waypoints([(0.0, 0.0), (20.0, 0.0)], Limits(5.0, 3.0))
    >>> run = fly(mission, make_tracker("paper"), Plant(PlantParams(drag_per_s=0.0)), dt_s=0.02)
    >>> run.max_error_m < 0.2
    True
    """
    ticks = math.ceil((trajectory.duration_s + extra_s) / dt_s) + 1
    times: list[float] = []
    errors: list[float] = []
    saturated = 0
    state = plant.state
    for k in range(ticks):
        t = k * dt_s
        ref = trajectory.sample(t)
        (rn, re), (vn, ve), (an, ae), (jn, je) = (
            ref.position_xy_m,
            ref.velocity_xy_m_s,
            ref.acceleration_xy_m_s2,
            ref.jerk_xy_m_s3,
        )
        out = tracker.update(
            Reference((rn, re, down_m), (vn, ve, 0.0), (an, ae, 0.0), (jn, je, 0.0)),
            plant.measure(),
            dt_s,
        )
        saturated += out.saturated
        times.append(t)
        errors.append(math.hypot(state.position_ned_m[0] - rn, state.position_ned_m[1] - re))
        state = plant.step(out.acceleration_ned_m_s2, dt_s)
    return TrackingRun(tuple(times), tuple(errors), saturated)
