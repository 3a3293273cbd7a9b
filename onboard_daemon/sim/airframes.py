"""Airframe presets, and the replay of recorded acceleration setpoints through the physics.

Two presets of :class:`~onboard_daemon.sim.physics.VehicleParams`:

* ``light``: a light, not very draggy quadrotor (the simulator's original vehicle): thrust/weight
  1.61, a 0.15 s thrust lag, drag 0.08 /s + 0.015 /m, no latency.
* ``px4-sih``: PX4 v1.16.0's SIH quadrotor (airframe 10040 ``sihsim_quadx``) as it answers
  offboard acceleration setpoints, fitted to the recordings in ``tests/data/px4`` by
  ``benchmarks/px4_fit.py``: the latency from the setpoint leaving MAVSDK to the velocity coming
  back (transport, the position controller, the estimator), the attitude/thrust lag, the SIH
  linear drag (``SIH_KDV / SIH_MASS``, 1 /s nominal) and the hover-thrust estimate's error; the
  tilt limit is MPC_TILTMAX_AIR (45 deg) and the thrust/weight SIH's ``4 SIH_T_MAX / (m g)``.

:func:`replay` feeds a recorded setpoint series (zero-order hold, as sent) into
:func:`onboard_daemon.sim.physics.step` and returns the velocity at the recorded times.
:func:`parse_recording` reads the CSV that ``benchmarks/px4_sysid.py`` writes. Pure.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from onboard_daemon.sim import physics
from onboard_daemon.sim.physics import GRAVITY_M_S2, PhysicsError, Vec3, VehicleParams

__all__ = [
    "AIRFRAMES",
    "DEFAULT_AIRFRAME",
    "Recording",
    "Segment",
    "parse_recording",
    "replay",
    "replay_errors",
    "segments",
]

#: SIH: four motors of SIH_T_MAX = 5 N on SIH_MASS = 1 kg.
SIH_THRUST_WEIGHT = 4.0 * 5.0 / (1.0 * GRAVITY_M_S2)

AIRFRAMES: dict[str, VehicleParams] = {
    "light": VehicleParams(thrust_weight=1.61, tau_s=0.15, hover_thrust_error=0.01),
    # Fitted by benchmarks/px4_fit.py on tests/data/px4 (see its README for the figures).
    "px4-sih": VehicleParams(
        thrust_weight=SIH_THRUST_WEIGHT,
        tau_s=0.148,
        hover_thrust_error=-0.004,
        tilt_max_deg=45.0,
        min_thrust_fraction=0.1,
        drag_linear_1_s=1.01,
        drag_quadratic_1_m=0.0,
        latency_s=0.105,
    ),
}
DEFAULT_AIRFRAME = "light"


@dataclass(frozen=True)
class Recording:
    """One recorded session: per sample, the setpoint sent after it and the response.

    ``excited[k]`` is 0 under the position hold, 1/2/3 while the N/E/D axis was excited;
    ``wind_ned_m_s`` is the steady wind the simulator was given (SIH_WIND_N/E).
    """

    t_s: np.ndarray
    segment: tuple[str, ...]
    excited: np.ndarray
    accel_sp_ned_m_s2: np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    attitude_deg: np.ndarray
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Segment:
    """One excitation: sample indices ``[start, stop)`` and the axis excited (0 N, 1 E, 2 D)."""

    name: str
    start: int
    stop: int
    axis: int


def parse_recording(text: str) -> Recording:
    """Parse the CSV text of ``benchmarks/px4_sysid.py``.

    Examples
    --------
    >>> header = ("t_s,segment,excited,acc_sp_n,acc_sp_e,acc_sp_d,pos_n,pos_e,pos_d,"
    ...           "vel_n,vel_e,vel_d,roll_deg,pitch_deg,yaw_deg")
    >>> rec = parse_recording(header + "\\n0.0,hold,0,1,0,0,0,0,-10,0,0,0,0,0,0\\n")
    >>> rec.accel_sp_ned_m_s2.tolist(), rec.segment
    ([[1.0, 0.0, 0.0]], ('hold',))
    """
    rows = list(csv.DictReader(io.StringIO(text)))
    if not rows:
        raise ValueError("recording has no rows")

    def cols(*names: str) -> np.ndarray:
        try:
            return np.array([[float(r[n]) for n in names] for r in rows], dtype=float)
        except (KeyError, ValueError) as exc:
            raise ValueError(f"recording column {exc} is missing or not a number") from exc

    wind = cols("sih_wind_n", "sih_wind_e")[0] if "sih_wind_n" in rows[0] else np.zeros(2)
    return Recording(
        wind_ned_m_s=(float(wind[0]), float(wind[1]), 0.0),
        t_s=cols("t_s")[:, 0],
        segment=tuple(r["segment"] for r in rows),
        excited=cols("excited")[:, 0].astype(int),
        accel_sp_ned_m_s2=cols("acc_sp_n", "acc_sp_e", "acc_sp_d"),
        position_ned_m=cols("pos_n", "pos_e", "pos_d"),
        velocity_ned_m_s=cols("vel_n", "vel_e", "vel_d"),
        attitude_deg=cols("roll_deg", "pitch_deg", "yaw_deg"),
    )


def segments(rec: Recording) -> list[Segment]:
    """The excitations of a recording, in order (runs of one non-hold segment name)."""
    out: list[Segment] = []
    k, n = 0, len(rec.segment)
    while k < n:
        if rec.excited[k] == 0:
            k += 1
            continue
        j = k
        while j < n and rec.segment[j] == rec.segment[k]:
            j += 1
        out.append(Segment(rec.segment[k], k, j, int(rec.excited[k]) - 1))
        k = j
    return out


def _check_series(t_s: np.ndarray, accel: np.ndarray) -> None:
    if t_s.ndim != 1 or t_s.size < 2:
        raise PhysicsError(f"t_s must be a 1-D series of at least 2 times, got shape {t_s.shape}")
    if accel.shape != (t_s.size, 3):
        raise PhysicsError(f"accel setpoints must have shape ({t_s.size}, 3), got {accel.shape}")
    if not (np.all(np.isfinite(t_s)) and np.all(np.isfinite(accel))):
        raise PhysicsError("t_s and the accel setpoints must be finite")
    if np.any(np.diff(t_s) <= 0.0):
        raise PhysicsError("t_s must be strictly increasing")


def replay(
    params: VehicleParams,
    t_s: np.ndarray,
    accel_sp_ned_m_s2: np.ndarray,
    velocity0_ned_m_s: Vec3,
    *,
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0),
    dt_s: float = 0.004,
) -> np.ndarray:
    """Fly a recorded setpoint series open loop; the velocity NED at each time of ``t_s``.

    Setpoint ``k`` holds from ``t_s[k]`` to ``t_s[k + 1]`` and reaches the physics
    ``params.latency_s`` later; each physics step flies the mean of that delayed setpoint over
    the step, so the result is continuous in the latency. The vehicle starts airborne at
    ``velocity0_ned_m_s`` with the thrust of the first setpoint already built up.

    Examples
    --------
    >>> p = VehicleParams(drag_linear_1_s=1.0, drag_quadratic_1_m=0.0, tau_s=0.05)
    >>> t = np.arange(0.0, 6.0, 0.02)
    >>> acc = np.tile([2.0, 0.0, 0.0], (t.size, 1))
    >>> round(float(replay(p, t, acc, (0.0, 0.0, 0.0))[-1, 0]), 2)  # 2 m/s2 against 1 /s drag
    2.0
    """
    t = np.asarray(t_s, dtype=float)
    acc = np.asarray(accel_sp_ned_m_s2, dtype=float)
    _check_series(t, acc)
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise PhysicsError(f"dt_s={dt_s!r} must be a positive finite number")
    # Cumulative integral of the held setpoint at the knots t; linear in between, and extended
    # with the first and last setpoints outside the series.
    cum = np.zeros((t.size, 3))
    cum[1:] = np.cumsum(acc[:-1] * np.diff(t)[:, None], axis=0)
    n_steps = math.ceil((t[-1] - t[0]) / dt_s)
    edges = t[0] + dt_s * np.arange(n_steps + 1) - params.latency_s

    def integral(x: np.ndarray) -> np.ndarray:
        out = np.empty((x.size, 3))
        for i in range(3):
            out[:, i] = np.interp(x, t, cum[:, i])
        before, after = x < t[0], x > t[-1]
        out[before] += (x[before] - t[0])[:, None] * acc[0]
        out[after] += (x[after] - t[-1])[:, None] * acc[-1]
        return out

    mean_sp = np.diff(integral(edges), axis=0) / dt_s
    first = physics.specific_thrust_command(_vec(acc[0]), params)
    state = physics.VehicleState(
        position_ned_m=(0.0, 0.0, -1.0e4),
        velocity_ned_m_s=velocity0_ned_m_s,
        thrust_ned_m_s2=physics.limit_thrust(first, params)[0],
        on_ground=False,
    )
    v = np.empty((n_steps + 1, 3))
    v[0] = velocity0_ned_m_s
    for k in range(n_steps):
        cmd = physics.specific_thrust_command(_vec(mean_sp[k]), params)
        state = physics.step(state, cmd, wind_ned_m_s, params, dt_s, armed=True)
        v[k + 1] = state.velocity_ned_m_s
    grid = t[0] + dt_s * np.arange(n_steps + 1)
    return np.stack([np.interp(t, grid, v[:, i]) for i in range(3)], axis=1)


#: A replay window: from this long before an excitation to this long after it.
BEFORE_S, AFTER_S = 0.3, 2.0


def replay_errors(
    params: VehicleParams, rec: Recording, seg: Segment, *, dt_s: float = 0.004
) -> np.ndarray:
    """Recorded minus replayed velocity over one excitation's window, shape ``(n, 3)``.

    The window runs from ``BEFORE_S`` before the excitation to ``AFTER_S`` after it (under the
    hold again, its setpoints replayed open loop as well), from the recorded velocity. The
    error's mean over the window is removed per axis: PX4's estimated velocity carries a slowly
    varying offset of 0.1-0.3 m/s (its integral drifts from the position by metres a minute),
    which no airframe parameter explains.
    """
    t = rec.t_s
    lo = int(np.searchsorted(t, t[seg.start] - BEFORE_S))
    hi = min(int(np.searchsorted(t, t[seg.stop - 1] + AFTER_S)), t.size)
    v = rec.velocity_ned_m_s[lo:hi]
    sim = replay(
        params,
        t[lo:hi],
        rec.accel_sp_ned_m_s2[lo:hi],
        _vec(v[0]),
        wind_ned_m_s=rec.wind_ned_m_s,
        dt_s=dt_s,
    )
    err = v - sim
    return np.asarray(err - err.mean(axis=0))


def _vec(a: np.ndarray) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))
