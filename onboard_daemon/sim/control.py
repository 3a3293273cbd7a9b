"""The simulated autopilot's multicopter position controller (a small PX4 MPC look-alike).

Cascade as in PX4: position error -> velocity setpoint (P, limited), velocity error ->
acceleration setpoint (P + I, limited), plus feed-forward terms. The output is a kinematic
acceleration that :func:`onboard_daemon.sim.physics.specific_thrust_command` turns into thrust.
The vertical velocity integrator learns the hover-thrust estimate error, as PX4's does, so auto
modes hold altitude while raw offboard acceleration setpoints do not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_daemon.sim.params import px4_field
from onboard_daemon.sim.physics import ZERO3, Vec3

__all__ = ["ControlLimits", "ControllerState", "Setpoint", "control"]


@dataclass(frozen=True, slots=True)
class ControlLimits:
    """PX4 ``MPC_*`` limits and gains (names follow the parameters; defaults are PX4's)."""

    xy_vel_max_m_s: float = px4_field("MPC_XY_VEL_MAX")
    z_vel_max_up_m_s: float = px4_field("MPC_Z_VEL_MAX_UP")
    z_vel_max_dn_m_s: float = px4_field("MPC_Z_VEL_MAX_DN")
    acc_hor_m_s2: float = px4_field("MPC_ACC_HOR")
    acc_up_m_s2: float = px4_field("MPC_ACC_UP_MAX")
    acc_down_m_s2: float = px4_field("MPC_ACC_DOWN_MAX")
    xy_p: float = px4_field("MPC_XY_P")
    z_p: float = px4_field("MPC_Z_P")
    xy_vel_p: float = px4_field("MPC_XY_VEL_P_ACC")
    z_vel_p: float = px4_field("MPC_Z_VEL_P_ACC")
    # The integral gains are not parameters of the simulated autopilot.
    xy_vel_i: float = 0.4
    z_vel_i: float = 2.0


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What to track; ``None`` parts are not controlled (feed-forward only where given)."""

    position_ned_m: Vec3 | None = None
    velocity_ned_m_s: Vec3 | None = None
    acceleration_ned_m_s2: Vec3 | None = None


@dataclass(frozen=True, slots=True)
class ControllerState:
    """Integrator of the velocity loop (kinematic acceleration, NED)."""

    integral_ned_m_s2: Vec3 = ZERO3


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _limit_xy(x: float, y: float, limit: float) -> tuple[float, float]:
    n = math.hypot(x, y)
    if n > limit > 0.0:
        return x * limit / n, y * limit / n
    return x, y


def control(
    setpoint: Setpoint,
    position_ned_m: Vec3,
    velocity_ned_m_s: Vec3,
    state: ControllerState,
    limits: ControlLimits,
    *,
    dt_s: float,
) -> tuple[Vec3, ControllerState]:
    """One controller step: the kinematic acceleration setpoint and the new integrator state.

    Examples
    --------
    >>> acc, _ = control(Setpoint(position_ned_m=(0.0, 0.0, -10.0)), (0.0, 0.0, -10.0),
    ...                  (0.0, 0.0, 0.0), ControllerState(), ControlLimits(), dt_s=0.004)
    >>> acc
    (0.0, 0.0, 0.0)
    """
    if setpoint.position_ned_m is None and setpoint.velocity_ned_m_s is None:
        acc = setpoint.acceleration_ned_m_s2 or ZERO3
        return acc, state
    vff = setpoint.velocity_ned_m_s or ZERO3
    if setpoint.position_ned_m is not None:
        sp = setpoint.position_ned_m
        vx = limits.xy_p * (sp[0] - position_ned_m[0]) + vff[0]
        vy = limits.xy_p * (sp[1] - position_ned_m[1]) + vff[1]
        vz = limits.z_p * (sp[2] - position_ned_m[2]) + vff[2]
    else:
        vx, vy, vz = vff
    vx, vy = _limit_xy(vx, vy, limits.xy_vel_max_m_s)
    vz = _clamp(vz, -limits.z_vel_max_up_m_s, limits.z_vel_max_dn_m_s)

    aff = setpoint.acceleration_ned_m_s2 or ZERO3
    ix0, iy0, iz0 = state.integral_ned_m_s2
    ex = vx - velocity_ned_m_s[0]
    ey = vy - velocity_ned_m_s[1]
    ez = vz - velocity_ned_m_s[2]
    ix = _clamp(ix0 + limits.xy_vel_i * ex * dt_s, -2.0, 2.0)
    iy = _clamp(iy0 + limits.xy_vel_i * ey * dt_s, -2.0, 2.0)
    iz = _clamp(iz0 + limits.z_vel_i * ez * dt_s, -3.0, 3.0)
    ax = limits.xy_vel_p * ex + aff[0] + ix
    ay = limits.xy_vel_p * ey + aff[1] + iy
    az = limits.z_vel_p * ez + aff[2] + iz
    # A feed-forward acceleration (offboard) may exceed the auto-mode limit; physics limits tilt.
    acc_limit = max(limits.acc_hor_m_s2, math.hypot(aff[0], aff[1]))
    if math.hypot(ax, ay) > acc_limit:
        ix, iy = ix0, iy0  # anti-windup: no integration while the output saturates
        ax, ay = _limit_xy(ax, ay, acc_limit)
    if not -limits.acc_up_m_s2 <= az <= limits.acc_down_m_s2:
        iz = iz0
        az = _clamp(az, -limits.acc_up_m_s2, limits.acc_down_m_s2)
    return (ax, ay, az), ControllerState((ix, iy, iz))
