"""The simulated PX4 vehicle: physics, estimator, modes and its MAVLink face, without I/O.

:class:`SimVehicle` is driven by its owner: :meth:`step` advances time by a fixed ``dt`` and
returns the MAVLink messages due (streams at their rates), :meth:`handle` takes one decoded
incoming message and returns the replies. The owner moves bytes and keeps wall-clock time.
Given the same seed and the same inputs at the same steps, the ground truth is the same.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from onboard_daemon.sim import battery, modes, physics, sensors, telemetry, wind
from onboard_daemon.sim.control import ControllerState, ControlLimits, Setpoint, control
from onboard_daemon.sim.faults import Action, FaultError, Faults, apply_request
from onboard_daemon.sim.modes import CommandResult, FlightMode, Inputs, ModeParams, ModeState
from onboard_daemon.sim.params import ParamError, ParamTable, encode_bytewise, px4_values
from onboard_daemon.sim.physics import GRAVITY_M_S2, Vec3, VehicleParams, VehicleState
from onboard_daemon.sim.telemetry import (
    ACC_BITS,
    DEFAULT_RATES_HZ,
    FORCE_BIT,
    POS_BITS,
    REQUESTABLE,
    VEL_BITS,
    YAW_BIT,
)
from shared.geo import GeoError, GeoPoint, LocalFrame

__all__ = ["SimConfig", "SimVehicle", "TruthRow"]

Message = Any  # a pymavlink MAVLink_message

_FORCE_MAGIC = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in the air


@dataclass(frozen=True)
class SimConfig:
    """Everything that defines one simulated flight (apart from the inputs)."""

    home: GeoPoint = field(default_factory=lambda: GeoPoint(47.397742, 8.545594, 488.0))
    seed: int = 0
    dt_s: float = 0.004
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    wind: wind.WindParams = field(default_factory=wind.WindParams)
    sensors: sensors.SensorParams = field(default_factory=sensors.SensorParams)
    battery: battery.BatteryParams = field(default_factory=battery.BatteryParams)
    system_id: int = 1
    component_id: int = 1


@dataclass(frozen=True, slots=True)
class TruthRow:
    """One ground-truth sample for the log."""

    t_s: float
    lat_deg: float
    lon_deg: float
    alt_m: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    wind_ned_m_s: Vec3
    estimate_ned_m: Vec3
    mode: str
    armed: bool
    battery_fraction: float
    attitude_rad: Vec3 = (0.0, 0.0, 0.0)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


class SimVehicle:
    """A PX4 quadrotor on a MAVLink link; see the module docstring."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self.frame = LocalFrame(config.home)
        seeds = np.random.SeedSequence(config.seed).spawn(3)
        self._wind_rng = np.random.default_rng(seeds[0])
        self._sensor_rng = np.random.default_rng(seeds[1])
        self.link_rng = np.random.default_rng(seeds[2])
        self.mav = mavlink.MAVLink(
            None, srcSystem=config.system_id, srcComponent=config.component_id
        )
        self.params = ParamTable.defaults()
        self.vehicle_params = config.vehicle
        self.wind_params = config.wind
        self.t_s = 0.0
        self.state = VehicleState(thrust_ned_m_s2=(0.0, 0.0, 0.0))
        self.wind_state = wind.WindState()
        self.sensor_state = sensors.SensorState()
        self.battery_state = battery.BatteryState()
        self.controller = ControllerState()
        self.modes = ModeState()
        self.faults = Faults()
        self.yaw_rad = 0.0
        self.yaw_setpoint_rad: float | None = None
        self.last_guidance: Setpoint | None = None
        self.attitude_rad: Vec3 = (0.0, 0.0, 0.0)
        self.rates_rad_s: Vec3 = (0.0, 0.0, 0.0)
        self.status_texts: list[str] = []
        self._intervals_s: dict[int, float] = {k: 1.0 / v for k, v in DEFAULT_RATES_HZ.items()}
        self._next_due_s: dict[int, float] = dict.fromkeys(self._intervals_s, 0.0)
        self._step_count = 0
        # Thrust commands on their way through the airframe's latency: (due time, command).
        self._pending: deque[tuple[float, Vec3]] = deque()
        self._applied: Vec3 = (0.0, 0.0, 0.0)
        self._apply_params()

    # ------------------------------------------------------------------ parameters
    def _apply_params(self) -> None:
        p = self.params.values
        action = int(p["COM_OBL_RC_ACT"])
        self.mode_params = ModeParams(
            **px4_values(ModeParams, p),
            offboard_loss_action=modes.OffboardLossAction(action)
            if 0 <= action <= 7
            else modes.OffboardLossAction.POSITION,
        )
        self.limits = ControlLimits(**px4_values(ControlLimits, p))
        tilt = min(max(p["MPC_TILTMAX_AIR"], 1.0), 89.0)
        self.vehicle_params = replace(self.vehicle_params, tilt_max_deg=tilt)

    # ------------------------------------------------------------------ state views
    @property
    def estimate(self) -> sensors.Estimate:
        """The autopilot's current estimate (shifted by an ``estimate_jump`` fault)."""
        est = self.sensor_state.estimate
        offset = self.faults.estimate_offset_ned_m
        if offset == (0.0, 0.0, 0.0):
            return est
        p = est.position_ned_m
        return replace(est, position_ned_m=(p[0] + offset[0], p[1] + offset[1], p[2] + offset[2]))

    def battery_fraction(self) -> float:
        """Remaining charge (a low-battery fault overrides the model)."""
        if self.faults.battery_fraction is not None:
            return self.faults.battery_fraction
        return self.battery_state.remaining_fraction(self.config.battery)

    def inputs(self) -> Inputs:
        """What the mode logic sees now."""
        est = self.estimate
        return Inputs(
            t_s=self.t_s,
            position_ned_m=est.position_ned_m,
            velocity_ned_m_s=est.velocity_ned_m_s,
            on_ground=self.state.on_ground,
            position_valid=est.valid,
            battery_fraction=self.battery_fraction(),
        )

    def truth(self) -> TruthRow:
        """The ground-truth sample now."""
        p = self.state.position_ned_m
        geo = self.frame.point_from_ned(p[0], p[1], p[2])
        return TruthRow(
            t_s=self.t_s,
            lat_deg=geo.lat_deg,
            lon_deg=geo.lon_deg,
            alt_m=geo.alt_m,
            position_ned_m=p,
            velocity_ned_m_s=self.state.velocity_ned_m_s,
            wind_ned_m_s=self.wind_state.wind_ned_m_s,
            estimate_ned_m=self.estimate.position_ned_m,
            mode=self.modes.mode.name,
            armed=self.modes.armed,
            battery_fraction=self.battery_fraction(),
            attitude_rad=self.attitude_rad,
        )

    # ------------------------------------------------------------------ simulation
    def step(self) -> list[Message]:
        """Advance by one ``dt``; return the stream messages that fell due."""
        dt = self.config.dt_s
        self._step_count += 1
        self.t_s = self._step_count * dt
        s = self.state
        v = s.velocity_ned_m_s
        w = self.wind_state.wind_ned_m_s
        airspeed = math.dist(v, w)
        self.wind_state = wind.step(
            self.wind_state,
            self.wind_params,
            -s.position_ned_m[2],
            airspeed,
            dt_s=dt,
            rng=self._wind_rng,
        )
        self.sensor_state = sensors.step(
            self.sensor_state,
            s.position_ned_m,
            s.velocity_ned_m_s,
            self.config.sensors,
            dt_s=dt,
            rng=self._sensor_rng,
            gps_ok=not self.faults.gps_lost,
        )
        inputs = self.inputs()
        self.modes, events = modes.tick(self.modes, inputs, self.mode_params)
        for text in events:
            self.status_texts.append(text)
        setpoint, max_up, max_xy = modes.guidance(self.modes, inputs, self.mode_params)
        self.last_guidance = setpoint
        if setpoint is None:
            self.controller = ControllerState()
            thrust_cmd: Vec3 = (
                (0.0, 0.0, -0.05 * GRAVITY_M_S2) if self.modes.armed else (0.0, 0.0, 0.0)
            )
        else:
            limits = replace(
                self.limits,
                z_vel_max_up_m_s=min(self.limits.z_vel_max_up_m_s, max_up),
                xy_vel_max_m_s=min(self.limits.xy_vel_max_m_s, max_xy),
            )
            acc, self.controller = control(
                setpoint,
                inputs.position_ned_m,
                inputs.velocity_ned_m_s,
                self.controller,
                limits,
                dt_s=dt,
            )
            thrust_cmd = physics.specific_thrust_command(acc, self.vehicle_params)
        self.state = physics.step(
            s,
            self._delayed(thrust_cmd),
            self.wind_state.wind_ned_m_s,
            self.vehicle_params,
            dt,
            armed=self.modes.armed,
        )
        hover = math.sqrt(sum(c * c for c in self.state.thrust_ned_m_s2)) / GRAVITY_M_S2
        self.battery_state = battery.step(
            self.battery_state, hover if self.modes.armed else 0.0, self.config.battery, dt
        )
        self._update_yaw(dt)
        # Euler-angle rates by differences: close to body rates at the small tilts flown here.
        att = telemetry.attitude_from_thrust(self.state.thrust_ned_m_s2, self.yaw_rad)
        prev = self.attitude_rad
        dyaw = (att[2] - prev[2] + math.pi) % (2.0 * math.pi) - math.pi
        self.rates_rad_s = ((att[0] - prev[0]) / dt, (att[1] - prev[1]) / dt, dyaw / dt)
        self.attitude_rad = att
        return self._due_messages()

    def _delayed(self, thrust_cmd: Vec3) -> Vec3:
        """The command as the airframe's latency lets it through (the newest one that is due)."""
        latency = self.vehicle_params.latency_s
        if latency <= 0.0:
            return thrust_cmd
        self._pending.append((self.t_s + latency, thrust_cmd))
        while self._pending and self._pending[0][0] <= self.t_s + 1e-9:
            self._applied = self._pending.popleft()[1]
        return self._applied

    def _update_yaw(self, dt: float) -> None:
        if self.yaw_setpoint_rad is None or self.modes.mode is not FlightMode.OFFBOARD:
            return
        err = (self.yaw_setpoint_rad - self.yaw_rad + math.pi) % (2.0 * math.pi) - math.pi
        rate = math.radians(60.0)
        self.yaw_rad += max(-rate * dt, min(rate * dt, err))

    def _due_messages(self) -> list[Message]:
        out: list[Message] = []
        for msg_id, interval in self._intervals_s.items():
            if interval <= 0.0:
                continue
            if self.t_s + 1e-9 >= self._next_due_s[msg_id]:
                self._next_due_s[msg_id] = max(self._next_due_s[msg_id] + interval, self.t_s)
                msg = telemetry.build(self, msg_id)
                if msg is not None:
                    out.append(msg)
        while self.status_texts:
            text = self.status_texts.pop(0)
            # Failsafes and refusals are warnings, as PX4 reports them; the rest is information.
            warn = text.startswith("Failsafe") or "denied" in text.lower()
            severity = mavlink.MAV_SEVERITY_WARNING if warn else mavlink.MAV_SEVERITY_INFO
            out.append(self.mav.statustext_encode(severity, text[:50].encode()))
        return out

    # ------------------------------------------------------------------ incoming messages
    def handle(self, msg: Message) -> list[Message]:
        """Process one incoming message; return the replies (acks are withheld on that fault)."""
        kind = msg.get_type()
        target = getattr(msg, "target_system", self.config.system_id)
        if target not in (0, self.config.system_id):
            return []
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            # PX4's MavlinkReceiver::evaluate_target_ok: a command for another component of
            # the system (the camera) is not the autopilot's to run or to ack.
            component = int(msg.target_component)
            if component not in (0, self.config.component_id) and int(msg.command) not in (
                mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION,
            ):
                return []
            return self._command(msg)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._setpoint_local(msg)
        elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
            self._setpoint_global(msg)
        elif kind == "PARAM_REQUEST_READ":
            return self._param_read(msg)
        elif kind == "PARAM_REQUEST_LIST":
            return [self._param_value(i) for i in range(len(self.params.names))]
        elif kind == "PARAM_SET":
            return self._param_set(msg)
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            return [self.mav.timesync_encode(int(self.t_s * 1e9), msg.ts1)]
        elif kind == "MISSION_REQUEST_LIST":
            return [
                self.mav.mission_count_encode(
                    msg.get_srcSystem(), msg.get_srcComponent(), 0, getattr(msg, "mission_type", 0)
                )
            ]
        return []

    def _ack(self, msg: Message, result: int) -> list[Message]:
        if self.faults.withhold_acks:
            return []
        return [
            self.mav.command_ack_encode(
                msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        ]

    def _command(self, msg: Message) -> list[Message]:
        cmd = msg.command
        p1, p2, p3 = msg.param1, msg.param2, msg.param3
        inputs = self.inputs()
        result = CommandResult.UNSUPPORTED
        extra: list[Message] = []
        text = ""
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if p1 >= 0.5:
                self.modes, result, text = modes.arm(self.modes, inputs, self.mode_params)
            else:
                self.modes, result, text = modes.disarm(
                    self.modes, inputs, force=p2 == _FORCE_MAGIC
                )
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            alt = msg.param7 if msg.get_type() == "COMMAND_LONG" else msg.z
            rel = alt - self.config.home.alt_m if _finite(alt) else None
            self.modes, result, text = modes.takeoff(self.modes, inputs, self.mode_params, rel)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self.modes, result, text = modes.land(self.modes, inputs, self.mode_params)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.modes, result, text = modes.return_to_launch(self.modes, inputs, self.mode_params)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            result, text = self._set_mode(int(p1), int(p2), int(p3), inputs)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(int(p1), p2)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p1)
            reply = telemetry.build(self, msg_id) if msg_id in REQUESTABLE else None
            result = CommandResult.ACCEPTED if reply is not None else CommandResult.UNSUPPORTED
            if reply is not None:
                extra.append(reply)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            extra.append(telemetry.build(self, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
            result = CommandResult.ACCEPTED
        elif cmd == mavlink.MAV_CMD_DO_REPOSITION:
            target = self._reposition_target(msg, inputs)
            speed = p1 if _finite(p1) and p1 > 0.0 else None
            if target is None:
                result, text = CommandResult.DENIED, "Reposition denied: bad coordinates"
            else:
                self.modes, result, text = modes.reposition(
                    self.modes, target, inputs, self.mode_params, speed
                )
        elif cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            result = CommandResult.ACCEPTED
        if text and result is not CommandResult.ACCEPTED:
            self.status_texts.append(text)
        # The ack goes first: PX4 answers a REQUEST_MESSAGE with the ack, then the message.
        return self._ack(msg, int(result)) + extra

    def _reposition_target(self, msg: Message, inputs: Inputs) -> Vec3 | None:
        """DO_REPOSITION's point in local NED; NaN parts keep the current position."""
        here = inputs.position_ned_m
        if msg.get_type() == "COMMAND_INT":
            has_xy = msg.x != 0 or msg.y != 0
            lat, lon, alt = msg.x * 1e-7, msg.y * 1e-7, msg.z
            relative = (
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            )
            if int(msg.frame) in relative and _finite(alt):
                alt = alt + self.config.home.alt_m
        else:
            lat, lon, alt = msg.param5, msg.param6, msg.param7
            has_xy = _finite(lat, lon)
        down = here[2] if not _finite(alt) else self.config.home.alt_m - alt
        if not has_xy:
            return (here[0], here[1], down)
        try:
            north, east, _ = self.frame.point_to_ned(GeoPoint(lat, lon, 0.0))
        except GeoError:
            return None
        return (north, east, down)

    def _set_mode(
        self, base: int, main: int, sub: int, inputs: Inputs
    ) -> tuple[CommandResult, str]:
        if not base & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandResult.UNSUPPORTED, "only custom modes are supported"
        mode = modes.mode_from_custom(main, sub)
        if mode is None:
            return CommandResult.UNSUPPORTED, f"mode {main}/{sub} not supported"
        ms = replace(self.modes, offboard_rejected=self.faults.reject_offboard)
        self.modes, result, text = modes.request_mode(ms, mode, inputs, self.mode_params)
        return result, text

    def _set_interval(self, msg_id: int, interval_us: float) -> CommandResult:
        if msg_id not in DEFAULT_RATES_HZ:
            return CommandResult.UNSUPPORTED
        if interval_us == 0:
            self._intervals_s[msg_id] = 1.0 / DEFAULT_RATES_HZ[msg_id]
        elif interval_us < 0:
            self._intervals_s[msg_id] = 0.0
        else:
            self._intervals_s[msg_id] = max(interval_us * 1e-6, self.config.dt_s)
        self._next_due_s[msg_id] = self.t_s
        return CommandResult.ACCEPTED

    def _setpoint_local(self, msg: Message) -> None:
        mask = int(msg.type_mask)
        if mask & FORCE_BIT:
            return
        frame = int(msg.coordinate_frame)
        if frame not in (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_NED):
            return
        groups: list[Vec3 | None] = []
        for bits, vec in (
            (POS_BITS, (msg.x, msg.y, msg.z)),
            (VEL_BITS, (msg.vx, msg.vy, msg.vz)),
            (ACC_BITS, (msg.afx, msg.afy, msg.afz)),
        ):
            used = mask & bits
            if used == bits:
                groups.append(None)
            elif used == 0 and _finite(*vec):
                groups.append((float(vec[0]), float(vec[1]), float(vec[2])))
            else:
                return  # partly masked or non-finite: PX4 would not fly this either
        pos, vel, acc = groups
        if pos is None and vel is None and acc is None:
            return
        if frame == mavlink.MAV_FRAME_BODY_NED:
            c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
            vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]) if vel else None
            acc = (c * acc[0] - s * acc[1], s * acc[0] + c * acc[1], acc[2]) if acc else None
            pos = None
        if not mask & YAW_BIT and _finite(msg.yaw):
            self.yaw_setpoint_rad = float(msg.yaw)
        self.modes = modes.on_setpoint(self.modes, Setpoint(pos, vel, acc), self.t_s)

    def _setpoint_global(self, msg: Message) -> None:
        mask = int(msg.type_mask)
        if mask & FORCE_BIT or mask & POS_BITS:
            return
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and _finite(msg.alt)):
            return
        relative = int(msg.coordinate_frame) != mavlink.MAV_FRAME_GLOBAL_INT
        alt = self.config.home.alt_m + msg.alt if relative else msg.alt
        n, e, d = self.frame.point_to_ned(GeoPoint(lat, lon, alt))
        vel = None if mask & VEL_BITS else (float(msg.vx), float(msg.vy), float(msg.vz))
        if not mask & YAW_BIT and _finite(msg.yaw):
            self.yaw_setpoint_rad = float(msg.yaw)
        self.modes = modes.on_setpoint(self.modes, Setpoint((n, e, d), vel, None), self.t_s)

    def _param_value(self, index: int) -> Message:
        name = self.params.names[index]
        ptype = self.params.type_of(name)
        wire = encode_bytewise(ptype, self.params.values[name])
        return self.mav.param_value_encode(
            name.encode(), wire, ptype, len(self.params.names), index
        )

    def _param_read(self, msg: Message) -> list[Message]:
        names = self.params.names
        if msg.param_index >= 0:
            return [self._param_value(msg.param_index)] if msg.param_index < len(names) else []
        name = _param_name(msg.param_id)
        return [self._param_value(names.index(name))] if name in names else []

    def _param_set(self, msg: Message) -> list[Message]:
        name = _param_name(msg.param_id)
        if name not in self.params.names:
            return []
        try:
            self.params.set(name, msg.param_value, msg.param_type)
        except ParamError as exc:
            self.status_texts.append(str(exc))
        self._apply_params()
        return [self._param_value(self.params.names.index(name))]

    # ------------------------------------------------------------------ faults
    def _pilot_action(self, action: Action, request: dict[str, Any]) -> str:
        """A pilot's launch or offboard switch; returns why PX4 refused it ('' if it did not)."""
        inputs = self.inputs()
        if action is Action.PILOT_LAUNCH:
            if not self.modes.armed:
                self.modes, result, text = modes.arm(self.modes, inputs, self.mode_params)
                if result is not CommandResult.ACCEPTED:
                    return text
            altitude = float(request.get("altitude_m", self.mode_params.takeoff_alt_m))
            self.modes, result, text = modes.takeoff(
                self.modes, inputs, self.mode_params, altitude, then=FlightMode.POSCTL
            )
            if result is not CommandResult.ACCEPTED:
                return text
            self.status_texts.append(f"Pilot launch to {altitude:.1f} m")
        elif action is Action.PILOT_OFFBOARD:
            ms = replace(self.modes, offboard_rejected=self.faults.reject_offboard)
            self.modes, result, text = modes.request_mode(
                ms, FlightMode.OFFBOARD, inputs, self.mode_params
            )
            if result is not CommandResult.ACCEPTED:
                return text
        return ""

    def control_request(self, request: object) -> dict[str, Any]:
        """Apply one control-endpoint request; returns the JSON reply."""
        try:
            self.faults, action = apply_request(self.faults, request, self.t_s)
        except FaultError as exc:
            return {"ok": False, "error": str(exc)}
        assert isinstance(request, dict)
        if action is Action.PILOT_TAKEOVER and self.modes.armed:
            mode = FlightMode[str(request.get("mode", "posctl")).upper()]
            ms = replace(self.modes, offboard_rejected=False)
            self.modes, _, _ = modes.request_mode(ms, mode, self.inputs(), self.mode_params)
            self.status_texts.append(f"Pilot took over: {mode.name} mode")
        refused = self._pilot_action(action, request) or self._battery_swap(action)
        if refused:
            return {"ok": False, "error": refused}
        if action is Action.SET_WIND:
            self.wind_params = replace(
                self.wind_params,
                speed_m_s=float(request["speed_m_s"]),
                from_deg=float(request.get("from_deg", self.wind_params.from_deg)),
            )
        return {
            "ok": True,
            "t_s": self.t_s,
            "faults": self.faults.to_json_dict(),
            "mode": self.modes.mode.name,
            "armed": self.modes.armed,
            "position_ned_m": list(self.state.position_ned_m),
            "battery_fraction": self.battery_fraction(),
        }

    def _battery_swap(self, action: Action) -> str:
        """A full pack in place of the used one; returns why not ('' if it was swapped)."""
        if action is not Action.BATTERY_SWAP:
            return ""
        if self.modes.armed or not self.state.on_ground:
            where = "armed" if self.modes.armed else "in the air"
            return f"battery_swap refused: the vehicle is {where}; land and disarm first"
        self.battery_state = battery.BatteryState()
        self.faults = replace(self.faults, battery_fraction=None)  # the new pack reads its charge
        self.status_texts.append("Battery swapped: full pack")
        return ""


def _param_name(raw: str | bytes) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\0", 1)[0]
