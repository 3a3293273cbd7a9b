"""Translational quadrotor dynamics in NED: thrust vector with tilt and thrust limits, lag, drag.

The flight controller hands over a *kinematic* acceleration setpoint (what the vehicle should do,
gravity excluded), exactly as PX4's position controller does with an offboard acceleration
setpoint. The vehicle turns it into a specific-thrust vector using its hover-thrust *estimate*;
an estimate error ``hover_thrust_error`` makes the real thrust a little off, as on a real PX4
whose hover-thrust estimator has not fully converged. The thrust vector is limited in tilt and
magnitude (from the thrust/weight ratio), follows the command with a first-order lag (the
attitude and motor response), and drag acts on the velocity relative to the air. The transport
and estimation delay ``latency_s`` (setpoint to thrust, and the telemetry's own age) is the
owner's to apply: :class:`SimVehicle` and :func:`onboard_daemon.sim.airframes.replay` hold the
command back by it before it reaches :func:`step`.

Everything here is pure: state, inputs and dt in, new state out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

Vec3 = tuple[float, float, float]

GRAVITY_M_S2 = 9.80665
ZERO3: Vec3 = (0.0, 0.0, 0.0)

__all__ = [
    "GRAVITY_M_S2",
    "ZERO3",
    "PhysicsError",
    "Vec3",
    "VehicleParams",
    "VehicleState",
    "limit_thrust",
    "specific_thrust_command",
    "step",
]


class PhysicsError(ValueError):
    """A vehicle parameter or input is out of range."""


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Physical parameters of the simulated airframe.

    Examples
    --------
    >>> round(VehicleParams().max_thrust_m_s2, 2)
    15.79
    """

    thrust_weight: float = 1.61
    tau_s: float = 0.15
    hover_thrust_error: float = 0.0
    tilt_max_deg: float = 45.0
    min_thrust_fraction: float = 0.1
    drag_linear_1_s: float = 0.08
    drag_quadratic_1_m: float = 0.015
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        checks = {
            "thrust_weight": self.thrust_weight > 1.0,
            "tau_s": self.tau_s > 0.0,
            "hover_thrust_error": -0.5 < self.hover_thrust_error < 0.5,
            "tilt_max_deg": 0.0 < self.tilt_max_deg < 90.0,
            "min_thrust_fraction": 0.0 <= self.min_thrust_fraction < 1.0,
            "drag_linear_1_s": self.drag_linear_1_s >= 0.0,
            "drag_quadratic_1_m": self.drag_quadratic_1_m >= 0.0,
            "latency_s": 0.0 <= self.latency_s <= 1.0,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise PhysicsError(f"vehicle parameter {name}={value!r} is out of range")

    @property
    def max_thrust_m_s2(self) -> float:
        """Largest specific thrust (thrust / mass)."""
        return self.thrust_weight * GRAVITY_M_S2


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Ground-truth translational state.

    ``thrust_ned_m_s2`` is the specific thrust actually produced (thrust / mass, NED); at hover
    it is ``(0, 0, -g)``. ``on_ground`` means resting on the ground plane at ``down = 0``.
    """

    position_ned_m: Vec3 = ZERO3
    velocity_ned_m_s: Vec3 = ZERO3
    acceleration_ned_m_s2: Vec3 = ZERO3
    thrust_ned_m_s2: Vec3 = ZERO3
    on_ground: bool = True


def _norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def specific_thrust_command(acceleration_ned_m_s2: Vec3, params: VehicleParams) -> Vec3:
    """Specific thrust the controller asks for to get a kinematic acceleration.

    The controller believes hover needs ``g``; with an estimate error ``e`` the real thrust is
    ``(1 + e)`` times what it meant.

    Examples
    --------
    >>> specific_thrust_command((0.0, 0.0, 0.0), VehicleParams())
    (0.0, 0.0, -9.80665)
    """
    scale = 1.0 + params.hover_thrust_error
    ax, ay, az = acceleration_ned_m_s2
    return (ax * scale, ay * scale, (az - GRAVITY_M_S2) * scale)


def limit_thrust(thrust_ned_m_s2: Vec3, params: VehicleParams) -> tuple[Vec3, bool]:
    """Apply PX4-style limits: vertical thrust first, then tilt, then the thrust magnitude.

    Returns the limited vector and whether any limit was active. Horizontal thrust is what gives
    way, so the altitude is kept when the vehicle is asked for too much (as PX4 prioritises).

    Examples
    --------
    >>> (fx, fy, fz), saturated = limit_thrust((30.0, 0.0, -9.8), VehicleParams())
    >>> saturated, round(math.degrees(math.atan2(fx, -fz)), 1)
    (True, 45.0)
    """
    fx, fy, fz = thrust_ned_m_s2
    saturated = False
    t_max = params.max_thrust_m_s2
    up = -fz
    up_min = params.min_thrust_fraction * GRAVITY_M_S2
    if up < up_min:
        up, saturated = up_min, True
    if up > t_max:
        up, saturated = t_max, True
    horizontal = math.hypot(fx, fy)
    h_tilt = up * math.tan(math.radians(params.tilt_max_deg))
    h_thrust = math.sqrt(max(t_max * t_max - up * up, 0.0))
    h_max = min(h_tilt, h_thrust)
    if horizontal > h_max:
        scale = h_max / horizontal
        fx, fy, saturated = fx * scale, fy * scale, True
    return (fx, fy, -up), saturated


def step(
    state: VehicleState,
    thrust_command_ned_m_s2: Vec3,
    wind_ned_m_s: Vec3,
    params: VehicleParams,
    dt_s: float,
    *,
    armed: bool,
) -> VehicleState:
    """Advance the vehicle by ``dt_s`` with a (limited) specific-thrust command.

    A disarmed vehicle produces no thrust. On the ground, the ground carries the weight and
    friction stops horizontal motion; the vehicle lifts off once thrust exceeds weight.

    Examples
    --------
    >>> p = VehicleParams()
    >>> s = VehicleState(thrust_ned_m_s2=(0.0, 0.0, -GRAVITY_M_S2), on_ground=False,
    ...                  position_ned_m=(0.0, 0.0, -10.0))
    >>> s = step(s, (0.0, 0.0, -GRAVITY_M_S2), (0.0, 0.0, 0.0), p, 0.004, armed=True)
    >>> s.position_ned_m
    (0.0, 0.0, -10.0)
    """
    if not (dt_s > 0.0 and math.isfinite(dt_s)):
        raise PhysicsError(f"dt_s={dt_s!r} must be a positive finite number")
    target = thrust_command_ned_m_s2 if armed else ZERO3
    if armed:
        target, _ = limit_thrust(target, params)
    # Exact first-order lag over the step, so the response does not depend on the step size.
    alpha = 1.0 - math.exp(-dt_s / params.tau_s)
    f = tuple(c + (t - c) * alpha for c, t in zip(state.thrust_ned_m_s2, target, strict=True))
    thrust: Vec3 = (f[0], f[1], f[2])

    v = state.velocity_ned_m_s
    air = (v[0] - wind_ned_m_s[0], v[1] - wind_ned_m_s[1], v[2] - wind_ned_m_s[2])
    speed = _norm(air)
    k = params.drag_linear_1_s + params.drag_quadratic_1_m * speed
    a: Vec3 = (
        thrust[0] - k * air[0],
        thrust[1] - k * air[1],
        thrust[2] + GRAVITY_M_S2 - k * air[2],
    )
    p = state.position_ned_m
    if state.on_ground and a[2] >= 0.0:
        # Resting: the ground pushes back and friction holds the vehicle still.
        return replace(
            state,
            position_ned_m=(p[0], p[1], 0.0),
            velocity_ned_m_s=ZERO3,
            acceleration_ned_m_s2=ZERO3,
            thrust_ned_m_s2=thrust,
            on_ground=True,
        )
    # Semi-implicit Euler: velocity first, then position with the new velocity.
    nv: Vec3 = (v[0] + a[0] * dt_s, v[1] + a[1] * dt_s, v[2] + a[2] * dt_s)
    np_: Vec3 = (p[0] + nv[0] * dt_s, p[1] + nv[1] * dt_s, p[2] + nv[2] * dt_s)
    if np_[2] >= 0.0 and nv[2] >= 0.0:
        # Touchdown: vertical motion stops at the ground plane.
        return VehicleState(
            position_ned_m=(np_[0], np_[1], 0.0),
            velocity_ned_m_s=ZERO3,
            acceleration_ned_m_s2=ZERO3,
            thrust_ned_m_s2=thrust,
            on_ground=True,
        )
    return VehicleState(
        position_ned_m=np_,
        velocity_ned_m_s=nv,
        acceleration_ned_m_s2=a,
        thrust_ned_m_s2=thrust,
        on_ground=False,
    )
