"""PX4 mode logic: custom mode encoding, arming rules, offboard entry and the offboard-loss failsafe."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from onboard_daemon.sim import modes
from onboard_daemon.sim.control import Setpoint
from onboard_daemon.sim.modes import (
    CommandResult,
    FlightMode,
    Inputs,
    ModeParams,
    ModeState,
    OffboardLossAction,
)

ACC = Setpoint(acceleration_ned_m_s2=(0.0, 0.0, 0.0))


def at(
    t_s: float,
    *,
    down_m: float = -10.0,
    on_ground: bool = False,
    valid: bool = True,
    battery: float = 1.0,
) -> Inputs:
    return Inputs(t_s, (0.0, 0.0, down_m), (0.0, 0.0, 0.0), on_ground, valid, battery)


def flying(mode: FlightMode = FlightMode.HOLD) -> ModeState:
    return ModeState(
        mode=mode,
        armed=True,
        landed=False,
        armed_at_s=0.0,
        ground_since_s=None,
        target_ned_m=(0.0, 0.0, -10.0),
    )


def in_offboard(t_s: float = 10.0) -> ModeState:
    state = modes.on_setpoint(flying(), ACC, t_s)
    state, result, _ = modes.request_mode(state, FlightMode.OFFBOARD, at(t_s), ModeParams())
    assert result is CommandResult.ACCEPTED
    return state


@pytest.mark.parametrize("mode", list(FlightMode))
def test_px4_custom_mode_round_trips(mode: FlightMode) -> None:
    word = modes.custom_mode(mode)
    main, sub = (word >> 16) & 0xFF, (word >> 24) & 0xFF
    assert modes.mode_from_custom(main, sub) is mode


def test_offboard_needs_a_live_setpoint_stream() -> None:
    params = ModeParams()
    state = flying()
    _, result, text = modes.request_mode(state, FlightMode.OFFBOARD, at(5.0), params)
    assert result is CommandResult.TEMPORARILY_REJECTED and "setpoint" in text
    stale = modes.on_setpoint(state, ACC, 4.0)  # 1 s old: slower than 2 Hz
    _, result, _ = modes.request_mode(stale, FlightMode.OFFBOARD, at(5.0), params)
    assert result is CommandResult.TEMPORARILY_REJECTED
    fresh = modes.on_setpoint(state, ACC, 4.7)
    new, result, _ = modes.request_mode(fresh, FlightMode.OFFBOARD, at(5.0), params)
    assert result is CommandResult.ACCEPTED and new.mode is FlightMode.OFFBOARD


def test_offboard_rejected_fault_denies_the_switch() -> None:
    state = replace(modes.on_setpoint(flying(), ACC, 5.0), offboard_rejected=True)
    new, result, _ = modes.request_mode(state, FlightMode.OFFBOARD, at(5.0), ModeParams())
    assert result is CommandResult.DENIED and new.mode is FlightMode.HOLD


@pytest.mark.parametrize(
    ("action", "expected"),
    [
        (OffboardLossAction.POSITION, FlightMode.POSCTL),
        (OffboardLossAction.RETURN, FlightMode.RTL),
        (OffboardLossAction.LAND, FlightMode.LAND),
        (OffboardLossAction.HOLD, FlightMode.HOLD),
    ],
)
@pytest.mark.parametrize("timeout_s", [0.5, 1.0, 3.0])
def test_offboard_loss_fails_over_after_com_of_loss_t(
    action: OffboardLossAction, expected: FlightMode, timeout_s: float
) -> None:
    params = ModeParams(offboard_loss_timeout_s=timeout_s, offboard_loss_action=action)
    state = in_offboard(10.0)
    still, events = modes.tick(state, at(10.0 + timeout_s - 0.01), params)
    assert still.mode is FlightMode.OFFBOARD and not events
    lost, events = modes.tick(state, at(10.0 + timeout_s + 0.01), params)
    assert lost.mode is expected
    assert any("offboard signal lost" in e for e in events)


def test_setpoints_keep_offboard_alive() -> None:
    params = ModeParams()
    state = in_offboard(10.0)
    for k in range(1, 100):
        t = 10.0 + 0.05 * k
        state = modes.on_setpoint(state, ACC, t)
        state, _ = modes.tick(state, at(t), params)
    assert state.mode is FlightMode.OFFBOARD


def test_offboard_loss_without_position_lands() -> None:
    state = in_offboard(10.0)
    lost, _ = modes.tick(state, at(12.0, valid=False), ModeParams())
    assert lost.mode is FlightMode.LAND


def test_arming_is_refused_without_position_or_battery() -> None:
    params = ModeParams()
    _, result, text = modes.arm(
        ModeState(), at(0.0, down_m=0.0, on_ground=True, valid=False), params
    )
    assert result is CommandResult.DENIED and "position" in text
    _, result, text = modes.arm(ModeState(), at(0.0, on_ground=True, battery=0.03), params)
    assert result is CommandResult.DENIED and "battery" in text


def test_disarm_in_the_air_needs_force() -> None:
    state = flying()
    _, result, _ = modes.disarm(state, at(5.0))
    assert result is CommandResult.DENIED
    new, result, _ = modes.disarm(state, at(5.0), force=True)
    assert result is CommandResult.ACCEPTED and not new.armed


def test_takeoff_climbs_to_mis_takeoff_alt_then_holds() -> None:
    params = ModeParams(takeoff_alt_m=4.0)
    ground = at(0.0, down_m=0.0, on_ground=True)
    state, _, _ = modes.arm(ModeState(), ground, params)
    _, result, _ = modes.takeoff(ModeState(), ground, params)
    assert result is CommandResult.DENIED  # disarmed
    state, result, _ = modes.takeoff(state, ground, params)
    assert result is CommandResult.ACCEPTED and state.target_ned_m == (0.0, 0.0, -4.0)
    setpoint, max_up, _ = modes.guidance(state, ground, params)
    assert setpoint is not None and setpoint.position_ned_m == (0.0, 0.0, -4.0)
    assert max_up == params.takeoff_speed_m_s
    state, events = modes.tick(state, at(3.0, down_m=-3.95), params)
    assert state.mode is FlightMode.HOLD and events == ["Takeoff complete: HOLD"]


def test_landing_disarms_after_com_disarm_land() -> None:
    params = ModeParams(disarm_land_s=2.0)
    state, _, _ = modes.land(flying(), at(20.0), params)
    assert state.mode is FlightMode.LAND
    state, _ = modes.tick(state, at(30.0, down_m=0.0, on_ground=True), params)
    assert state.armed and not state.landed  # the land detector confirms after a moment
    state, _ = modes.tick(
        state, at(30.0 + modes.LANDED_CONFIRM_S, down_m=0.0, on_ground=True), params
    )
    assert state.armed and state.landed
    state, _ = modes.tick(state, at(31.9, down_m=0.0, on_ground=True), params)
    assert state.armed
    state, events = modes.tick(state, at(32.1, down_m=0.0, on_ground=True), params)
    assert not state.armed and "disarmed" in events[0]


def test_armed_on_the_ground_disarms_after_com_disarm_prflt() -> None:
    params = ModeParams(disarm_preflight_s=10.0)
    state, _, _ = modes.arm(ModeState(), at(1.0, down_m=0.0, on_ground=True), params)
    state, _ = modes.tick(state, at(10.9, down_m=0.0, on_ground=True), params)
    assert state.armed
    state, _ = modes.tick(state, at(11.1, down_m=0.0, on_ground=True), params)
    assert not state.armed


def test_rtl_climbs_returns_and_lands() -> None:
    params = ModeParams(rtl_return_alt_m=30.0)
    start = Inputs(0.0, (50.0, 20.0, -10.0), (0.0, 0.0, 0.0), False)
    state, result, _ = modes.return_to_launch(flying(), start, params)
    assert result is CommandResult.ACCEPTED and state.rtl_phase == "climb"
    assert state.target_ned_m == (50.0, 20.0, -30.0)
    state, _ = modes.tick(state, Inputs(5.0, (50.0, 20.0, -29.8), (0.0, 0.0, 0.0), False), params)
    assert state.rtl_phase == "return" and state.target_ned_m == (0.0, 0.0, -30.0)
    state, events = modes.tick(
        state, Inputs(20.0, (0.3, 0.2, -30.0), (0.0, 0.0, 0.0), False), params
    )
    assert state.rtl_phase == "land" and "landing" in events[0]


def test_gps_loss_in_a_position_mode_lands_and_battery_emergency_lands() -> None:
    params = ModeParams()
    state, events = modes.tick(flying(FlightMode.POSCTL), at(5.0, valid=False), params)
    assert state.mode is FlightMode.LAND and "position" in events[0]
    state, events = modes.tick(flying(), at(5.0, battery=0.04), params)
    assert state.mode is FlightMode.LAND and "battery" in events[0]


def test_mission_mode_is_refused_without_a_mission() -> None:
    _, result, _ = modes.request_mode(flying(), FlightMode.MISSION, at(1.0), ModeParams())
    assert result is CommandResult.DENIED


def test_offboard_acceleration_survives_gps_loss_but_position_setpoints_fail_over() -> None:
    # PX4's offboard check: acceleration needs only attitude; position needs a position estimate.
    params = ModeParams(offboard_loss_action=OffboardLossAction.HOLD)
    state = in_offboard(10.0)
    state = modes.on_setpoint(state, ACC, 10.1)
    kept, _ = modes.tick(state, at(10.2, valid=False), params)
    assert kept.mode is FlightMode.OFFBOARD
    pos = modes.on_setpoint(state, Setpoint(position_ned_m=(0.0, 0.0, -10.0)), 10.1)
    lost, events = modes.tick(pos, at(10.2, valid=False), params)
    assert lost.mode is FlightMode.LAND  # Hold needs a position too
    assert "offboard signal lost" in events[0]


def test_offboard_entry_with_a_velocity_setpoint_needs_a_position_estimate() -> None:
    state = modes.on_setpoint(flying(), Setpoint(velocity_ned_m_s=(1.0, 0.0, 0.0)), 5.0)
    _, result, _ = modes.request_mode(
        state, FlightMode.OFFBOARD, at(5.1, valid=False), ModeParams()
    )
    assert result is CommandResult.DENIED
    state = modes.on_setpoint(flying(), ACC, 5.0)
    new, result, _ = modes.request_mode(
        state, FlightMode.OFFBOARD, at(5.1, valid=False), ModeParams()
    )
    assert result is CommandResult.ACCEPTED and new.mode is FlightMode.OFFBOARD


def test_a_short_com_of_loss_t_also_shortens_the_entry_window() -> None:
    params = ModeParams(offboard_loss_timeout_s=0.2)
    state = modes.on_setpoint(flying(), ACC, 5.0)
    _, result, _ = modes.request_mode(state, FlightMode.OFFBOARD, at(5.3), params)
    assert result is CommandResult.TEMPORARILY_REJECTED
    _, result, _ = modes.request_mode(state, FlightMode.OFFBOARD, at(5.15), params)
    assert result is CommandResult.ACCEPTED


EVENTS = st.sampled_from(
    ["arm", "disarm", "takeoff", "land", "rtl", "offboard", "hold", "posctl", "setpoint", "wait"]
)


@settings(deadline=None, max_examples=300)
@example(  # the canonical loss: stream, switch, then silence
    [
        ("arm", 0.1, True, True),
        ("setpoint", 0.1, False, True),
        ("offboard", 0.1, False, True),
        ("wait", 2.0, False, True),
    ],
    1.0,
)
@given(
    st.lists(st.tuples(EVENTS, st.floats(0.0, 2.0), st.booleans(), st.booleans()), max_size=40),
    st.floats(0.1, 3.0),
)
def test_no_event_sequence_leaves_offboard_without_a_live_signal_or_flies_disarmed(
    events: list[tuple[str, float, bool, bool]], loss_timeout_s: float
) -> None:
    params = ModeParams(offboard_loss_timeout_s=loss_timeout_s)
    state = ModeState()
    t = 0.0
    for event, dt, on_ground, valid in events:
        t += dt
        inputs = at(t, down_m=0.0 if on_ground else -5.0, on_ground=on_ground, valid=valid)
        if event == "arm":
            state, _, _ = modes.arm(state, inputs, params)
        elif event == "disarm":
            state, _, _ = modes.disarm(state, inputs)
        elif event == "takeoff":
            state, _, _ = modes.takeoff(state, inputs, params)
        elif event == "land":
            state, _, _ = modes.land(state, inputs, params)
        elif event == "rtl":
            state, _, _ = modes.return_to_launch(state, inputs, params)
        elif event == "setpoint":
            state = modes.on_setpoint(state, ACC, t)
        elif event in ("offboard", "hold", "posctl"):
            mode = {
                "offboard": FlightMode.OFFBOARD,
                "hold": FlightMode.HOLD,
                "posctl": FlightMode.POSCTL,
            }[event]
            state, _, _ = modes.request_mode(state, mode, inputs, params)
        state, _ = modes.tick(state, inputs, params)
        if state.mode is FlightMode.OFFBOARD and state.armed:
            assert state.last_setpoint_s is not None
            assert t - state.last_setpoint_s <= loss_timeout_s
        setpoint, _, _ = modes.guidance(state, inputs, params)
        if not state.armed:
            assert setpoint is None


# How MAVSDK decodes a PX4 heartbeat's custom mode (MAVSDK core, flight_mode.cpp,
# to_flight_mode_from_px4_mode): the main mode, and for AUTO the sub mode.
_MAVSDK_PX4_DECODING = {
    (1, 0): "MANUAL",
    (2, 0): "ALTCTL",
    (3, 0): "POSCTL",
    (4, 1): "READY",
    (4, 2): "TAKEOFF",
    (4, 3): "HOLD",
    (4, 4): "MISSION",
    (4, 5): "RETURN_TO_LAUNCH",
    (4, 6): "LAND",
    (4, 8): "FOLLOW_ME",
    (5, 0): "ACRO",
    (6, 0): "OFFBOARD",
    (7, 0): "STABILIZED",
    (8, 0): "RATTITUDE",
}


def test_every_mavsdk_flight_mode_has_a_simulator_mode_encoded_as_px4_does() -> None:
    from mavsdk.asyncio.plugins.telemetry import FlightMode as MavFlightMode

    reported = {}
    for mode in FlightMode:
        word = modes.custom_mode(mode)
        reported[mode] = _MAVSDK_PX4_DECODING[((word >> 16) & 0xFF, (word >> 24) & 0xFF)]
    names = {m.name for m in MavFlightMode} - {"UNKNOWN"}
    assert sorted(reported.values()) == sorted(names)  # each exactly once


@pytest.mark.parametrize("mode", sorted(modes.PILOT_MODES, key=lambda m: m.name))
def test_a_pilot_mode_holds_where_the_pilot_took_over(mode: FlightMode) -> None:
    state = in_offboard()
    state, result, _ = modes.request_mode(state, mode, at(10.1), ModeParams())
    assert result is CommandResult.ACCEPTED and state.mode is mode
    state, _ = modes.tick(state, at(10.2), ModeParams())
    setpoint, _, _ = modes.guidance(state, at(10.2), ModeParams())
    assert state.mode is mode and setpoint is not None and setpoint.position_ned_m is not None


@pytest.mark.parametrize("mode", list(FlightMode), ids=lambda m: m.name)
def test_the_simulator_and_the_daemon_agree_on_who_flies_in_each_mode(mode: FlightMode) -> None:
    # Through the wire as MAVSDK decodes it, into the daemon's core mode: the simulator's pilot
    # modes are exactly the modes in which the daemon hands over to the pilot, and the heartbeat
    # flags them as PX4 does (MANUAL_INPUT in a pilot mode only).
    from mavsdk.asyncio.plugins.telemetry import FlightMode as MavFlightMode
    from pymavlink.dialects.v20 import common as mavlink

    from onboard_daemon.adapters.mavsdk_vehicle import flight_mode_from_mavsdk
    from onboard_daemon.sim.telemetry import base_mode_flags

    word = modes.custom_mode(mode)
    name = _MAVSDK_PX4_DECODING[((word >> 16) & 0xFF, (word >> 24) & 0xFF)]
    core = flight_mode_from_mavsdk(MavFlightMode[name])
    pilot = mode in modes.PILOT_MODES
    assert core.pilot_flying is pilot
    manual_input = base_mode_flags(mode, armed=True) & mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    assert bool(manual_input) is pilot
