"""PX4 flight modes and the vehicle's mode logic: arming, takeoff, hold, land, RTL, offboard.

Pure: each function takes the current :class:`ModeState`, what the vehicle knows now
(:class:`Inputs`) and the parameters, and returns a new state (plus a result or event texts).

PX4 encodes its mode in ``HEARTBEAT.custom_mode``: main mode in bits 16-23, sub mode in bits
24-31 (``px4_custom_mode.h``). Offboard rules follow PX4's commander (``offboardCheck.cpp``):
the offboard signal is good while the newest setpoint is younger than ``COM_OF_LOSS_T`` and
the states it controls are estimated (position / velocity setpoints need a valid local position,
acceleration setpoints do not). Switching into offboard also needs the documented >= 2 Hz
stream (newest setpoint younger than 0.5 s). In offboard, a lost signal triggers the
``COM_OBL_RC_ACT`` failsafe.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

from onboard_daemon.sim.control import Setpoint
from onboard_daemon.sim.params import px4_field
from onboard_daemon.sim.physics import Vec3

__all__ = [
    "PILOT_MODES",
    "CommandResult",
    "FlightMode",
    "Inputs",
    "ModeParams",
    "ModeState",
    "OffboardLossAction",
    "arm",
    "custom_mode",
    "disarm",
    "guidance",
    "land",
    "mode_from_custom",
    "on_setpoint",
    "reposition",
    "request_mode",
    "return_to_launch",
    "takeoff",
    "tick",
]

# PX4 main modes (px4_custom_mode.h).
_MAIN_MANUAL, _MAIN_ALTCTL, _MAIN_POSCTL, _MAIN_AUTO = 1, 2, 3, 4
_MAIN_ACRO, _MAIN_OFFBOARD, _MAIN_STABILIZED, _MAIN_RATTITUDE = 5, 6, 7, 8
# PX4 auto sub modes.
_SUB_READY, _SUB_TAKEOFF, _SUB_LOITER, _SUB_MISSION, _SUB_RTL, _SUB_LAND = 1, 2, 3, 4, 5, 6
_SUB_FOLLOW_TARGET = 8

SETPOINT_FRESH_S = 0.5  # PX4's documented contract: >= 2 Hz before it switches to offboard
LANDED_CONFIRM_S = 0.3


class FlightMode(enum.Enum):
    """The PX4 modes the simulator flies, valued by their ``(main, sub)`` mode pair.

    Every mode MAVSDK's telemetry can name is here, encoded as PX4 encodes it, so MAVSDK decodes
    the heartbeat to the same mode. With no sticks moving, the manual modes (manual, stabilized,
    acro, rattitude, altctl, posctl) hold where the pilot took over; follow-me without a target
    holds too, as PX4's does.
    """

    MANUAL = (_MAIN_MANUAL, 0)
    STABILIZED = (_MAIN_STABILIZED, 0)
    ACRO = (_MAIN_ACRO, 0)
    RATTITUDE = (_MAIN_RATTITUDE, 0)
    ALTCTL = (_MAIN_ALTCTL, 0)
    POSCTL = (_MAIN_POSCTL, 0)
    OFFBOARD = (_MAIN_OFFBOARD, 0)
    READY = (_MAIN_AUTO, _SUB_READY)
    TAKEOFF = (_MAIN_AUTO, _SUB_TAKEOFF)
    HOLD = (_MAIN_AUTO, _SUB_LOITER)
    MISSION = (_MAIN_AUTO, _SUB_MISSION)
    RTL = (_MAIN_AUTO, _SUB_RTL)
    LAND = (_MAIN_AUTO, _SUB_LAND)
    FOLLOW_ME = (_MAIN_AUTO, _SUB_FOLLOW_TARGET)


PILOT_MODES = frozenset(
    {
        FlightMode.MANUAL,
        FlightMode.STABILIZED,
        FlightMode.ACRO,
        FlightMode.RATTITUDE,
        FlightMode.ALTCTL,
        FlightMode.POSCTL,
    }
)
"""The modes a pilot selects on the RC switch (``pilot_takeover``)."""


class OffboardLossAction(enum.IntEnum):
    """``COM_OBL_RC_ACT`` values (PX4 commander parameter)."""

    POSITION = 0
    ALTITUDE = 1
    MANUAL = 2
    RETURN = 3
    LAND = 4
    HOLD = 5
    TERMINATE = 6
    DISARM = 7


class CommandResult(enum.IntEnum):
    """The ``MAV_RESULT`` values this logic answers with."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


def custom_mode(mode: FlightMode) -> int:
    """PX4's ``custom_mode`` word for a mode.

    Examples
    --------
    >>> hex(custom_mode(FlightMode.HOLD))
    '0x3040000'
    >>> custom_mode(FlightMode.OFFBOARD) == 6 << 16
    True
    """
    main, sub = mode.value
    return (main << 16) | (sub << 24)


def mode_from_custom(main_mode: int, sub_mode: int) -> FlightMode | None:
    """The mode of a ``DO_SET_MODE`` (main, sub) pair; ``None`` if the simulator lacks it.

    A bare AUTO main mode means Hold, as PX4 treats it.

    Examples
    --------
    >>> mode_from_custom(4, 3)
    <FlightMode.HOLD: (4, 3)>
    >>> mode_from_custom(6, 0)
    <FlightMode.OFFBOARD: (6, 0)>
    """
    if main_mode == _MAIN_AUTO and sub_mode == 0:
        return FlightMode.HOLD
    if main_mode != _MAIN_AUTO:
        sub_mode = 0
    for mode in FlightMode:
        if mode.value == (main_mode, sub_mode):
            return mode
    return None


@dataclass(frozen=True, slots=True)
class ModeParams:
    """Parameters the mode logic reads (defaults are PX4's)."""

    takeoff_alt_m: float = px4_field("MIS_TAKEOFF_ALT")
    offboard_loss_timeout_s: float = px4_field("COM_OF_LOSS_T")
    offboard_loss_action: OffboardLossAction = OffboardLossAction.POSITION  # COM_OBL_RC_ACT
    disarm_land_s: float = px4_field("COM_DISARM_LAND")
    disarm_preflight_s: float = px4_field("COM_DISARM_PRFLT")
    rtl_return_alt_m: float = px4_field("RTL_RETURN_ALT")
    takeoff_speed_m_s: float = px4_field("MPC_TKO_SPEED")
    land_speed_m_s: float = px4_field("MPC_LAND_SPEED")
    cruise_speed_m_s: float = px4_field("MPC_XY_CRUISE")
    # The stopping point of Hold.
    hold_brake_m_s2: float = px4_field("MPC_ACC_HOR")
    battery_emergency_fraction: float = px4_field("BAT_EMERGEN_THR")


@dataclass(frozen=True, slots=True)
class Inputs:
    """What the autopilot knows at time ``t_s`` (estimated, not true, state)."""

    t_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    on_ground: bool
    position_valid: bool = True
    battery_fraction: float = 1.0


@dataclass(frozen=True, slots=True)
class ModeState:
    """Mode, arming and the targets of the current mode."""

    mode: FlightMode = FlightMode.HOLD
    armed: bool = False
    landed: bool = True
    armed_at_s: float | None = None
    ground_since_s: float | None = 0.0
    target_ned_m: Vec3 | None = None
    rtl_phase: str = ""
    hold_speed_m_s: float | None = None
    after_takeoff: FlightMode = FlightMode.HOLD
    offboard_setpoint: Setpoint | None = None
    last_setpoint_s: float | None = None
    offboard_rejected: bool = False


def _stopping_point(inputs: Inputs, params: ModeParams) -> Vec3:
    p, v = inputs.position_ned_m, inputs.velocity_ned_m_s
    speed = math.hypot(v[0], v[1])
    d = speed / (2.0 * params.hold_brake_m_s2)  # v^2 / 2a along the unit velocity
    return (p[0] + v[0] * d, p[1] + v[1] * d, p[2])


def _enter(state: ModeState, mode: FlightMode, inputs: Inputs, params: ModeParams) -> ModeState:
    target: Vec3 = _stopping_point(inputs, params)
    phase = ""
    if mode is FlightMode.RTL:
        phase = "climb"
        p = inputs.position_ned_m
        target = (p[0], p[1], min(p[2], -params.rtl_return_alt_m))
    elif mode is FlightMode.LAND:
        target = (target[0], target[1], 0.0)
    return replace(state, mode=mode, target_ned_m=target, rtl_phase=phase, hold_speed_m_s=None)


def _setpoint_fresh(state: ModeState, t_s: float, params: ModeParams | None = None) -> bool:
    window = SETPOINT_FRESH_S
    if params is not None:
        window = min(window, params.offboard_loss_timeout_s)
    return state.last_setpoint_s is not None and t_s - state.last_setpoint_s <= window


def _offboard_signal_ok(state: ModeState, inputs: Inputs, params: ModeParams) -> bool:
    """PX4's offboard check: a recent setpoint whose controlled states are estimated.

    Recent means within COM_OF_LOSS_T; position and velocity setpoints need a valid local
    position (velocity) estimate, an acceleration setpoint only the attitude.
    """
    last, sp = state.last_setpoint_s, state.offboard_setpoint
    if last is None or sp is None or inputs.t_s - last > params.offboard_loss_timeout_s:
        return False
    needs_estimate = sp.position_ned_m is not None or sp.velocity_ned_m_s is not None
    return inputs.position_valid or not needs_estimate


def arm(
    state: ModeState, inputs: Inputs, params: ModeParams
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_COMPONENT_ARM_DISARM`` with param1 = 1.

    Examples
    --------
    >>> still = Inputs(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), on_ground=True)
    >>> s, r, _ = arm(ModeState(), still, ModeParams())
    >>> s.armed, r.name
    (True, 'ACCEPTED')
    """
    if state.armed:
        return state, CommandResult.ACCEPTED, "already armed"
    if not inputs.position_valid:
        return state, CommandResult.DENIED, "Arming denied: no valid position estimate"
    if inputs.battery_fraction <= params.battery_emergency_fraction:
        return state, CommandResult.DENIED, "Arming denied: battery critically low"
    if state.mode in (FlightMode.MISSION, FlightMode.RTL, FlightMode.LAND):
        return state, CommandResult.DENIED, f"Arming denied: not possible in {state.mode.name}"
    if state.mode is FlightMode.OFFBOARD and not _setpoint_fresh(state, inputs.t_s, params):
        return state, CommandResult.DENIED, "Arming denied: no offboard setpoints"
    new = replace(state, armed=True, armed_at_s=inputs.t_s, landed=inputs.on_ground)
    return new, CommandResult.ACCEPTED, "Armed"


def disarm(
    state: ModeState, inputs: Inputs, *, force: bool = False
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_COMPONENT_ARM_DISARM`` with param1 = 0 (param2 = 21196 forces it in the air)."""
    if not state.armed:
        return state, CommandResult.ACCEPTED, "already disarmed"
    if not state.landed and not force:
        return state, CommandResult.DENIED, "Disarming denied: not landed"
    return replace(state, armed=False, armed_at_s=None), CommandResult.ACCEPTED, "Disarmed"


def takeoff(
    state: ModeState,
    inputs: Inputs,
    params: ModeParams,
    altitude_m: float | None = None,
    *,
    then: FlightMode = FlightMode.HOLD,
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_NAV_TAKEOFF``: climb to ``altitude_m`` above home (default MIS_TAKEOFF_ALT).

    ``then`` is the mode at the top: Hold for the command; Position when a pilot launches.
    """
    if not state.armed:
        return state, CommandResult.DENIED, "Takeoff denied: disarmed"
    if not inputs.position_valid:
        return state, CommandResult.DENIED, "Takeoff denied: no valid position estimate"
    alt = (
        params.takeoff_alt_m if altitude_m is None or not math.isfinite(altitude_m) else altitude_m
    )
    p = inputs.position_ned_m
    target = (p[0], p[1], min(-alt, p[2]))
    new = replace(
        state, mode=FlightMode.TAKEOFF, target_ned_m=target, rtl_phase="", after_takeoff=then
    )
    return new, CommandResult.ACCEPTED, f"Takeoff to {alt:.1f} m"


def land(
    state: ModeState, inputs: Inputs, params: ModeParams
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_NAV_LAND``: descend at MPC_LAND_SPEED where the vehicle is."""
    return _enter(state, FlightMode.LAND, inputs, params), CommandResult.ACCEPTED, "Landing"


def return_to_launch(
    state: ModeState, inputs: Inputs, params: ModeParams
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_NAV_RETURN_TO_LAUNCH``: climb to RTL_RETURN_ALT, fly home, land."""
    if not inputs.position_valid:
        return state, CommandResult.DENIED, "RTL denied: no valid position estimate"
    return _enter(state, FlightMode.RTL, inputs, params), CommandResult.ACCEPTED, "Returning"


def request_mode(
    state: ModeState, mode: FlightMode, inputs: Inputs, params: ModeParams
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_DO_SET_MODE`` (or the same request from a pilot)."""
    if mode is state.mode:
        return state, CommandResult.ACCEPTED, f"already in {mode.name}"
    if mode is FlightMode.OFFBOARD:
        if state.offboard_rejected:
            return state, CommandResult.DENIED, "Offboard denied"
        if not _setpoint_fresh(state, inputs.t_s, params):
            return state, CommandResult.TEMPORARILY_REJECTED, "Offboard denied: no setpoint stream"
        if not _offboard_signal_ok(state, inputs, params):
            return (
                state,
                CommandResult.DENIED,
                "Offboard denied: setpoint needs a position estimate",
            )
    if mode is FlightMode.MISSION:
        return state, CommandResult.DENIED, "Mission denied: no mission uploaded"
    if mode is FlightMode.TAKEOFF:
        return takeoff(state, inputs, params)
    if mode is FlightMode.RTL:
        return return_to_launch(state, inputs, params)
    if mode in (FlightMode.POSCTL, FlightMode.HOLD) and not inputs.position_valid:
        return state, CommandResult.DENIED, f"{mode.name} denied: no valid position estimate"
    return _enter(state, mode, inputs, params), CommandResult.ACCEPTED, f"Mode {mode.name}"


def reposition(
    state: ModeState,
    target_ned_m: Vec3,
    inputs: Inputs,
    params: ModeParams,
    speed_m_s: float | None = None,
) -> tuple[ModeState, CommandResult, str]:
    """``MAV_CMD_DO_REPOSITION``: fly to a point in Hold (at MPC_XY_CRUISE unless a speed is given).

    Examples
    --------
    >>> air = Inputs(0.0, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), on_ground=False)
    >>> s = ModeState(armed=True, landed=False)
    >>> s, r, _ = reposition(s, (20.0, 0.0, -5.0), air, ModeParams())
    >>> s.mode.name, s.target_ned_m, s.hold_speed_m_s
    ('HOLD', (20.0, 0.0, -5.0), 5.0)
    """
    if not state.armed or state.landed:
        return state, CommandResult.DENIED, "Reposition denied: not flying"
    if not inputs.position_valid:
        return state, CommandResult.DENIED, "Reposition denied: no valid position estimate"
    speed = speed_m_s if speed_m_s is not None and speed_m_s > 0.0 else params.cruise_speed_m_s
    new = replace(
        state, mode=FlightMode.HOLD, target_ned_m=target_ned_m, rtl_phase="", hold_speed_m_s=speed
    )
    return new, CommandResult.ACCEPTED, "Repositioning"


def on_setpoint(state: ModeState, setpoint: Setpoint, t_s: float) -> ModeState:
    """An offboard setpoint arrived (accepted in any mode; used in offboard)."""
    return replace(state, offboard_setpoint=setpoint, last_setpoint_s=t_s)


def _failsafe_mode(action: OffboardLossAction) -> FlightMode | None:
    return {
        OffboardLossAction.POSITION: FlightMode.POSCTL,
        OffboardLossAction.ALTITUDE: FlightMode.ALTCTL,
        OffboardLossAction.MANUAL: FlightMode.POSCTL,  # no sticks: behaves like Position
        OffboardLossAction.RETURN: FlightMode.RTL,
        OffboardLossAction.LAND: FlightMode.LAND,
        OffboardLossAction.HOLD: FlightMode.HOLD,
    }.get(action)


def tick(state: ModeState, inputs: Inputs, params: ModeParams) -> tuple[ModeState, list[str]]:
    """Time passes: land detection, auto-disarm, mode completion and failsafes.

    Returns the new state and the texts of what happened (for STATUSTEXT and the log).
    """
    events: list[str] = []
    t = inputs.t_s
    ground_since = state.ground_since_s
    ground_since = (t if ground_since is None else ground_since) if inputs.on_ground else None
    landed = ground_since is not None and t - ground_since >= LANDED_CONFIRM_S
    taking_off = state.mode is FlightMode.TAKEOFF or state.mode is FlightMode.OFFBOARD
    if taking_off and not inputs.on_ground:
        landed = False
    s = replace(state, ground_since_s=ground_since, landed=landed)

    if s.armed and landed and ground_since is not None:
        on_ground_s = t - ground_since
        armed_s = t - (s.armed_at_s if s.armed_at_s is not None else t)
        was_flying = s.armed_at_s is not None and ground_since > s.armed_at_s
        if was_flying and on_ground_s >= params.disarm_land_s and s.mode is not FlightMode.OFFBOARD:
            s = replace(s, armed=False, armed_at_s=None, mode=FlightMode.HOLD, target_ned_m=None)
            events.append("Landing detected: disarmed")
        elif (
            not was_flying
            and armed_s >= params.disarm_preflight_s
            and s.mode is not FlightMode.TAKEOFF
        ):
            s = replace(s, armed=False, armed_at_s=None)
            events.append("Disarmed: no takeoff within COM_DISARM_PRFLT")

    if not s.armed:
        return s, events

    if s.mode is FlightMode.OFFBOARD and not _offboard_signal_ok(s, inputs, params):
        action = params.offboard_loss_action
        events.append(f"Failsafe: offboard signal lost, action {action.name}")
        if action in (OffboardLossAction.TERMINATE, OffboardLossAction.DISARM):
            return replace(s, armed=False, armed_at_s=None), events
        target = _failsafe_mode(action) or FlightMode.HOLD
        if not inputs.position_valid:
            target = FlightMode.LAND
        s = _enter(s, target, inputs, params)

    # Offboard is left to the offboard check above: acceleration setpoints need no position.
    needs_position = s.mode not in (
        FlightMode.OFFBOARD,
        FlightMode.LAND,
        FlightMode.ALTCTL,
        FlightMode.MANUAL,
        FlightMode.STABILIZED,
        FlightMode.ACRO,
        FlightMode.RATTITUDE,
    )
    if needs_position and not inputs.position_valid and not landed:
        events.append("Failsafe: no valid position estimate, landing")
        s = _enter(s, FlightMode.LAND, inputs, params)
    if (
        inputs.battery_fraction <= params.battery_emergency_fraction
        and s.mode is not FlightMode.LAND
        and not landed
    ):
        events.append("Failsafe: battery emergency, landing")
        s = _enter(s, FlightMode.LAND, inputs, params)

    p = inputs.position_ned_m
    goal = s.target_ned_m
    if (
        s.mode is FlightMode.TAKEOFF
        and goal is not None
        and abs(p[2] - goal[2]) < 0.2
        and abs(inputs.velocity_ned_m_s[2]) < 0.3
    ):
        s = replace(s, mode=s.after_takeoff, after_takeoff=FlightMode.HOLD)
        events.append(f"Takeoff complete: {s.mode.name}")
    if s.mode is FlightMode.RTL and s.target_ned_m is not None:
        tx, ty, tz = s.target_ned_m
        if s.rtl_phase == "climb" and abs(p[2] - tz) < 0.5:
            s = replace(s, rtl_phase="return", target_ned_m=(0.0, 0.0, tz))
        elif s.rtl_phase == "return" and math.hypot(p[0] - tx, p[1] - ty) < 1.0:
            s = replace(s, rtl_phase="land", target_ned_m=(0.0, 0.0, 0.0))
            events.append("RTL: home reached, landing")
    return s, events


def guidance(
    state: ModeState, inputs: Inputs, params: ModeParams
) -> tuple[Setpoint | None, float, float]:
    """What the position controller should track in the current mode.

    Returns ``(setpoint, max_up_m_s, max_xy_m_s)``; the setpoint is ``None`` when the motors
    should idle (disarmed, or armed and resting on the ground in a mode that does not climb).
    """
    if not state.armed:
        return None, 0.0, 0.0
    p = inputs.position_ned_m
    up, xy = 3.0, 12.0
    mode = state.mode
    if mode is FlightMode.OFFBOARD:
        return state.offboard_setpoint, up, xy
    if state.landed and mode is not FlightMode.TAKEOFF:
        return None, up, xy
    target = state.target_ned_m or (p[0], p[1], p[2])
    if mode is FlightMode.TAKEOFF:
        return Setpoint(position_ned_m=target), params.takeoff_speed_m_s, xy
    if mode is FlightMode.LAND or (mode is FlightMode.RTL and state.rtl_phase == "land"):
        # Hold the horizontal position, descend at the land speed.
        sp = Setpoint(
            position_ned_m=(target[0], target[1], p[2]),
            velocity_ned_m_s=(0.0, 0.0, params.land_speed_m_s),
        )
        return sp, up, xy
    if mode is FlightMode.HOLD and state.hold_speed_m_s is not None:
        return Setpoint(position_ned_m=target), up, state.hold_speed_m_s
    if mode is FlightMode.RTL and state.rtl_phase == "return":
        return Setpoint(position_ned_m=target), up, params.cruise_speed_m_s
    return Setpoint(position_ned_m=target), up, xy
