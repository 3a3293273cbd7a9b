"""What the simulated PX4 sends: stream rates, health bits and the outgoing messages.

Each builder reads the vehicle's state (the estimate, not the truth, where PX4 would report its
estimate) and returns a pymavlink message, or ``None`` when PX4 would send nothing (no position
messages without a valid estimate).

This module owns the MAVLink constants the vehicle shares with it (stream rates, the type-mask
bits of position targets) and reads the vehicle through :class:`VehicleView`, the part of
:class:`onboard_daemon.sim.vehicle.SimVehicle` it needs; it does not import the vehicle.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from pymavlink.dialects.v20 import common as mavlink

from onboard_daemon.sim import modes
from onboard_daemon.sim.battery import BatteryParams, BatteryState
from onboard_daemon.sim.control import Setpoint
from onboard_daemon.sim.faults import Faults
from onboard_daemon.sim.modes import FlightMode, ModeParams, ModeState
from onboard_daemon.sim.physics import GRAVITY_M_S2, Vec3, VehicleState
from onboard_daemon.sim.sensors import Estimate
from onboard_daemon.sim.wind import WindState
from shared.geo import GeoPoint, LocalFrame

__all__ = [
    "ACC_BITS",
    "DEFAULT_RATES_HZ",
    "FORCE_BIT",
    "POS_BITS",
    "REQUESTABLE",
    "VEL_BITS",
    "YAW_BIT",
    "YAW_RATE_BIT",
    "VehicleView",
    "attitude_from_thrust",
    "build",
    "heartbeat",
    "quaternion",
    "time_boot_ms",
]

Message = Any  # a pymavlink MAVLink_message

# Streams at PX4's onboard-link rates (mavlink_main.cpp, MAVLINK_MODE_ONBOARD), in Hz.
DEFAULT_RATES_HZ: dict[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: 5.0,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: 50.0,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
}
REQUESTABLE = set(DEFAULT_RATES_HZ) | {
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
    mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN,
}

_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)
_PX4_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255  # v1.15.0 official

# SET_POSITION_TARGET_*.type_mask bits (POSITION_TARGET_TYPEMASK).
POS_BITS, VEL_BITS, ACC_BITS = 0b111, 0b111 << 3, 0b111 << 6
FORCE_BIT, YAW_BIT, YAW_RATE_BIT = 1 << 9, 1 << 10, 1 << 11


def attitude_from_thrust(thrust_ned_m_s2: Vec3, yaw_rad: float) -> Vec3:
    """(roll, pitch, yaw) of an airframe whose thrust points along ``-thrust_ned_m_s2``.

    Examples
    --------
    >>> [round(a, 3) + 0.0 for a in attitude_from_thrust((1.0, 0.0, -1.0), 0.0)]  # north
    [0.0, -0.785, 0.0]
    """
    f = thrust_ned_m_s2
    n = math.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
    if n < 1e-6:
        return 0.0, 0.0, yaw_rad
    # The body z axis points down through the belly, against the thrust.
    zx, zy, zz = -f[0] / n, -f[1] / n, -f[2] / n
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    bx, by = c * zx + s * zy, -s * zx + c * zy
    roll = math.asin(max(-1.0, min(1.0, -by)))
    pitch = math.atan2(bx, zz)  # accelerating north tilts the nose down: pitch < 0
    return roll, pitch, yaw_rad


class ConfigView(Protocol):
    """The parts of the vehicle's configuration the messages carry."""

    @property
    def home(self) -> GeoPoint: ...
    @property
    def battery(self) -> BatteryParams: ...
    @property
    def system_id(self) -> int: ...


class VehicleView(Protocol):
    """What the builders read from the vehicle (SimVehicle provides it)."""

    @property
    def mav(self) -> Any: ...
    @property
    def config(self) -> ConfigView: ...
    @property
    def frame(self) -> LocalFrame: ...
    @property
    def t_s(self) -> float: ...
    @property
    def state(self) -> VehicleState: ...
    @property
    def wind_state(self) -> WindState: ...
    @property
    def battery_state(self) -> BatteryState: ...
    @property
    def estimate(self) -> Estimate: ...
    @property
    def modes(self) -> ModeState: ...
    @property
    def mode_params(self) -> ModeParams: ...
    @property
    def faults(self) -> Faults: ...
    @property
    def last_guidance(self) -> Setpoint | None: ...
    @property
    def attitude_rad(self) -> Vec3: ...
    @property
    def rates_rad_s(self) -> Vec3: ...
    @property
    def yaw_rad(self) -> float: ...

    def battery_fraction(self) -> float: ...


def time_boot_ms(sim: VehicleView) -> int:
    return int(sim.t_s * 1000.0) & 0xFFFFFFFF


def build(sim: VehicleView, msg_id: int) -> Message | None:
    """The message ``msg_id`` as the vehicle would send it now (``None``: nothing to send)."""
    m = sim.mav
    est = sim.estimate
    if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
        return heartbeat(sim)
    if msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
        health = _SENSORS
        if not est.valid:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        if sim.battery_fraction() <= sim.mode_params.battery_emergency_fraction:
            health &= ~(mavlink.MAV_SYS_STATUS_SENSOR_BATTERY | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
        b = sim.battery_state
        return m.sys_status_encode(
            _SENSORS,
            _SENSORS,
            health,
            250,
            int(b.voltage_v * 1000),
            int(b.current_a * 100),
            round(sim.battery_fraction() * 100),
            0,
            0,
            0,
            0,
            0,
            0,
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
        if sim.modes.landed or not sim.modes.armed:
            landed = mavlink.MAV_LANDED_STATE_ON_GROUND
        elif sim.modes.mode is FlightMode.TAKEOFF:
            landed = mavlink.MAV_LANDED_STATE_TAKEOFF
        elif sim.modes.mode is FlightMode.LAND or sim.modes.rtl_phase == "land":
            landed = mavlink.MAV_LANDED_STATE_LANDING
        else:
            landed = mavlink.MAV_LANDED_STATE_IN_AIR
        return m.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
    if msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
        if not est.valid:
            return None
        p, v = est.position_ned_m, est.velocity_ned_m_s
        return m.local_position_ned_encode(time_boot_ms(sim), *p, *v)
    if msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
        if not est.valid:
            return None
        p, v = est.position_ned_m, est.velocity_ned_m_s
        geo = sim.frame.point_from_ned(*p)
        heading = round(math.degrees(sim.yaw_rad) % 360.0 * 100) % 36000
        return m.global_position_int_encode(
            time_boot_ms(sim),
            round(geo.lat_deg * 1e7),
            round(geo.lon_deg * 1e7),
            round(geo.alt_m * 1000),
            round(-p[2] * 1000),
            round(v[0] * 100),
            round(v[1] * 100),
            round(v[2] * 100),
            heading,
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
        return m.attitude_encode(time_boot_ms(sim), *sim.attitude_rad, *sim.rates_rad_s)
    if msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
        q = quaternion(*sim.attitude_rad)
        return m.attitude_quaternion_encode(time_boot_ms(sim), *q, *sim.rates_rad_s)
    if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
        h = sim.config.home
        return m.home_position_encode(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(sim.t_s * 1e6),
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_BATTERY_STATUS:
        b = sim.battery_state
        cells = sim.config.battery.cells
        cell_mv = int(b.voltage_v / cells * 1000)
        voltages = [cell_mv] * cells + [65535] * (10 - cells)
        return m.battery_status_encode(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            voltages,
            int(b.current_a * 100),
            int(b.consumed_ah * 1000),
            -1,
            round(sim.battery_fraction() * 100),
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_GPS_RAW_INT:
        geo = sim.frame.point_from_ned(*sim.state.position_ned_m)
        fix = mavlink.GPS_FIX_TYPE_NO_FIX if sim.faults.gps_lost else mavlink.GPS_FIX_TYPE_3D_FIX
        sats = 0 if sim.faults.gps_lost else 14
        v = sim.state.velocity_ned_m_s
        return m.gps_raw_int_encode(
            int(sim.t_s * 1e6),
            fix,
            round(geo.lat_deg * 1e7),
            round(geo.lon_deg * 1e7),
            round(geo.alt_m * 1000),
            80,
            110,
            int(math.hypot(v[0], v[1]) * 100),
            65535,
            sats,
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_VFR_HUD:
        v = est.velocity_ned_m_s
        air = math.dist(sim.state.velocity_ned_m_s, sim.wind_state.wind_ned_m_s)
        throttle = int(
            min(
                100.0,
                50.0 * math.sqrt(sum(c * c for c in sim.state.thrust_ned_m_s2)) / GRAVITY_M_S2,
            )
        )
        heading = int(math.degrees(sim.yaw_rad) % 360.0)
        alt = sim.config.home.alt_m - est.position_ned_m[2]
        return m.vfr_hud_encode(air, math.hypot(v[0], v[1]), heading, throttle, alt, -v[2])
    if msg_id == mavlink.MAVLINK_MSG_ID_SYSTEM_TIME:
        return None
    if msg_id == mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED:
        sp = sim.last_guidance
        if sp is None:
            return None
        mask = 0
        pos = sp.position_ned_m or (0.0, 0.0, 0.0)
        vel = sp.velocity_ned_m_s or (0.0, 0.0, 0.0)
        acc = sp.acceleration_ned_m_s2 or (0.0, 0.0, 0.0)
        mask |= 0 if sp.position_ned_m else POS_BITS
        mask |= 0 if sp.velocity_ned_m_s else VEL_BITS
        mask |= 0 if sp.acceleration_ned_m_s2 else ACC_BITS
        return m.position_target_local_ned_encode(
            time_boot_ms(sim),
            mavlink.MAV_FRAME_LOCAL_NED,
            mask | YAW_RATE_BIT,
            *pos,
            *vel,
            *acc,
            sim.yaw_rad,
            0.0,
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN:
        # The local NED origin: the EKF starts where the vehicle boots, at home.
        h = sim.config.home
        return m.gps_global_origin_encode(
            round(h.lat_deg * 1e7), round(h.lon_deg * 1e7), round(h.alt_m * 1000), 0
        )
    if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
        return m.autopilot_version_encode(
            _CAPABILITIES,
            _PX4_VERSION,
            0,
            0,
            0,
            b"\0" * 8,
            b"\0" * 8,
            b"\0" * 8,
            0,
            0,
            0x5349_4D00 + sim.config.system_id,
            [0] * 18,
        )
    return None


# Modes that fly on rates alone: PX4 sets no attitude control, so no STABILIZE flag.
_RATE_MODES = frozenset({FlightMode.MANUAL, FlightMode.ACRO})


def base_mode_flags(mode: FlightMode, *, armed: bool) -> int:
    """HEARTBEAT ``base_mode`` as PX4 v1.16 builds it from the vehicle control mode.

    PX4 (``streams/HEARTBEAT.hpp`` over ``ModeUtil/control_mode.cpp``): MANUAL_INPUT in every
    mode a pilot flies (the simulator's :data:`~onboard_daemon.sim.modes.PILOT_MODES`),
    STABILIZE wherever attitude is controlled, AUTO | GUIDED in the auto modes; offboard is
    none of manual or auto.

    Examples
    --------
    >>> flags = base_mode_flags(FlightMode.ACRO, armed=True)
    >>> bool(flags & mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
    True
    >>> bool(base_mode_flags(FlightMode.OFFBOARD, armed=True) & mavlink.MAV_MODE_FLAG_AUTO_ENABLED)
    False
    """
    base: int = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if mode in modes.PILOT_MODES:
        base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if mode not in _RATE_MODES:
        base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if mode not in modes.PILOT_MODES and mode is not FlightMode.OFFBOARD:
        base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return base


def heartbeat(sim: VehicleView) -> Message:
    """HEARTBEAT as a PX4 quadrotor: custom mode word, armed flag, system state."""
    mode = sim.modes.mode
    base = base_mode_flags(mode, armed=sim.modes.armed)
    status = mavlink.MAV_STATE_ACTIVE if sim.modes.armed else mavlink.MAV_STATE_STANDBY
    return sim.mav.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        base,
        modes.custom_mode(mode),
        status,
    )


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """ZYX Euler angles to a (w, x, y, z) quaternion."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )
