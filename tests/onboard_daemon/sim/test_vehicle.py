"""The simulated vehicle's MAVLink face, in process: commands, setpoints, params, faults."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from onboard_daemon.sim import wind
from onboard_daemon.sim.airframes import AIRFRAMES
from onboard_daemon.sim.modes import FlightMode
from onboard_daemon.sim.params import INT32, REAL32, encode_bytewise
from onboard_daemon.sim.sensors import SensorParams
from onboard_daemon.sim.vehicle import SimConfig, SimVehicle

GCS = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
PARSER = mavlink.MAVLink(None)
ACC_ONLY = 0b0000_1100_0011_1111  # MAVSDK's set_acceleration_ned mask: pos, vel, yaw, yaw rate off
VEL_ONLY = 0b0000_1101_1100_0111
POS_ONLY = 0b0000_1101_1111_1000


def wire(msg: Any) -> Any:
    """Through the wire and back, so the source ids are what a GCS would send."""
    out = PARSER.parse_buffer(msg.pack(GCS))
    assert out
    return out[0]


def run(v: SimVehicle, seconds: float) -> list[Any]:
    out: list[Any] = []
    for _ in range(round(seconds / v.config.dt_s)):
        out.extend(v.step())
    return out


def command(v: SimVehicle, cmd: int, *params: float) -> list[Any]:
    p = [*params, *([0.0] * (7 - len(params)))]
    return v.handle(wire(GCS.command_long_encode(1, 1, cmd, 0, *p)))


def ack_result(replies: list[Any]) -> int:
    acks = [m for m in replies if m.get_type() == "COMMAND_ACK"]
    assert len(acks) == 1, replies
    return int(acks[0].result)


Vec = tuple[float, float, float]


def setpoint(
    v: SimVehicle,
    mask: int,
    pos: Vec = (0.0, 0.0, 0.0),
    vel: Vec = (0.0, 0.0, 0.0),
    acc: Vec = (0.0, 0.0, 0.0),
) -> None:
    v.handle(
        wire(
            GCS.set_position_target_local_ned_encode(
                int(v.t_s * 1000),
                1,
                1,
                mavlink.MAV_FRAME_LOCAL_NED,
                mask,
                *pos,
                *vel,
                *acc,
                0.0,
                0.0,
            )
        )
    )


def set_mode(v: SimVehicle, mode: FlightMode) -> int:
    main, sub = mode.value
    return ack_result(
        command(
            v, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub
        )
    )


def airborne(**config: Any) -> SimVehicle:
    config.setdefault("sensors", SensorParams.noiseless())
    v = SimVehicle(SimConfig(**config))
    run(v, 0.5)
    assert ack_result(command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)) == 0
    assert ack_result(command(v, mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)) == 0
    run(v, 6.0)
    assert v.modes.mode is FlightMode.HOLD
    return v


def of_type(msgs: list[Any], kind: str) -> list[Any]:
    return [m for m in msgs if m.get_type() == kind]


def test_streams_heartbeat_as_px4_quadrotor_with_health() -> None:
    v = SimVehicle(SimConfig())
    msgs = run(v, 1.99)
    hb = of_type(msgs, "HEARTBEAT")
    assert len(hb) == 2
    assert hb[0].autopilot == mavlink.MAV_AUTOPILOT_PX4 and hb[0].type == mavlink.MAV_TYPE_QUADROTOR
    assert hb[0].custom_mode == 0x0304_0000  # AUTO / LOITER
    sys_status = of_type(msgs, "SYS_STATUS")[-1]
    gps, prearm = mavlink.MAV_SYS_STATUS_SENSOR_GPS, mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert sys_status.onboard_control_sensors_present & gps
    assert sys_status.onboard_control_sensors_health & gps
    assert sys_status.onboard_control_sensors_health & prearm
    assert len(of_type(msgs, "LOCAL_POSITION_NED")) == pytest.approx(60, abs=2)
    home = of_type(msgs, "HOME_POSITION")[0]
    assert home.latitude == round(v.config.home.lat_deg * 1e7)


def test_takeoff_reaches_mis_takeoff_alt_and_holds_in_wind_with_noisy_sensors() -> None:
    v = airborne(
        sensors=SensorParams(),
        wind=wind.WindParams(speed_m_s=5.0, from_deg=270.0, w20_m_s=7.7),
        seed=2,
    )
    before = v.state.position_ned_m
    run(v, 10.0)
    after = v.state.position_ned_m
    assert -after[2] == pytest.approx(2.5, abs=0.6)
    assert math.dist(before[:2], after[:2]) < 1.5


def test_ground_truth_is_deterministic_given_seed_and_inputs() -> None:
    def flight(seed: int) -> tuple[float, ...]:
        v = airborne(
            sensors=SensorParams(), seed=seed, wind=wind.wind_from_beaufort(4, from_deg=300.0)
        )
        setpoint(v, ACC_ONLY)
        set_mode(v, FlightMode.OFFBOARD)
        for _ in range(40):
            setpoint(v, ACC_ONLY, acc=(1.0, -0.5, 0.0))
            run(v, 0.05)
        return v.state.position_ned_m + v.state.velocity_ned_m_s

    assert flight(5) == flight(5)
    assert flight(5) != flight(6)


def test_acceleration_setpoints_fly_the_vehicle_in_offboard() -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    start = v.state.position_ned_m
    for _ in range(20):  # 1 s at 1 m/s^2 north, 20 Hz like MAVSDK
        setpoint(v, ACC_ONLY, acc=(1.0, 0.0, 0.0))
        run(v, 0.05)
    moved = v.state.position_ned_m[0] - start[0]
    assert 0.25 < moved < 0.5  # 0.5 a t^2 = 0.5 m, less the thrust lag and drag
    assert v.state.velocity_ned_m_s[0] == pytest.approx(0.85, abs=0.1)


@pytest.mark.parametrize(
    ("mask", "kwargs", "check"),
    [
        (
            VEL_ONLY,
            {"vel": (2.0, 0.0, 0.0)},
            lambda s: s.velocity_ned_m_s[0] == pytest.approx(2.0, abs=0.1),
        ),
        (
            POS_ONLY,
            {"pos": (5.0, -3.0, -4.0)},
            lambda s: s.position_ned_m == pytest.approx((5.0, -3.0, -4.0), abs=0.2),
        ),
        (
            0b0000_1100_0000_0000,
            {"pos": (3.0, 0.0, -3.0), "vel": (0.0, 0.0, 0.0), "acc": (0.0, 0.0, 0.0)},
            lambda s: s.position_ned_m == pytest.approx((3.0, 0.0, -3.0), abs=0.2),
        ),
    ],
)
def test_px4_type_masks_velocity_position_and_full_setpoints(
    mask: int, kwargs: dict[str, Any], check: Any
) -> None:
    v = airborne()
    setpoint(v, mask, **kwargs)
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(200):
        setpoint(v, mask, **kwargs)
        run(v, 0.05)
    assert check(v.state)


def test_force_setpoints_and_partial_masks_are_ignored() -> None:
    v = SimVehicle(SimConfig())
    setpoint(v, ACC_ONLY | (1 << 9))  # force, not acceleration: PX4 refuses it
    setpoint(v, 0b0000_1101_1111_1100)  # x only
    assert v.modes.last_setpoint_s is None


def test_offboard_switch_is_refused_without_setpoints() -> None:
    v = airborne()
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert v.modes.mode is FlightMode.HOLD


def test_fault_withhold_acks_runs_the_command_without_an_ack() -> None:
    v = SimVehicle(SimConfig())
    run(v, 0.2)
    assert v.control_request({"op": "withhold_acks"})["ok"]
    replies = command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert of_type(replies, "COMMAND_ACK") == []
    assert v.modes.armed


def test_fault_reject_offboard_denies_the_mode_switch() -> None:
    v = airborne()
    v.control_request({"op": "reject_offboard"})
    setpoint(v, ACC_ONLY)
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_DENIED
    v.control_request({"op": "reject_offboard", "enabled": False})
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED


def test_fault_pilot_takeover_switches_to_position_mode_and_holds() -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    set_mode(v, FlightMode.OFFBOARD)
    reply = v.control_request({"op": "pilot_takeover"})
    assert reply["ok"] and reply["mode"] == "POSCTL"
    hb = of_type(run(v, 1.0), "HEARTBEAT")[-1]
    assert (hb.custom_mode >> 16) & 0xFF == 3  # PX4 main mode POSCTL
    assert -v.state.position_ned_m[2] == pytest.approx(2.5, abs=0.3)


def test_fault_gps_loss_clears_health_stops_position_and_lands() -> None:
    v = airborne()
    v.control_request({"op": "gps_loss"})
    msgs = run(v, 1.0)
    assert of_type(msgs, "GLOBAL_POSITION_INT") == [] and of_type(msgs, "LOCAL_POSITION_NED") == []
    health = of_type(msgs, "SYS_STATUS")[-1].onboard_control_sensors_health
    assert not health & mavlink.MAV_SYS_STATUS_SENSOR_GPS
    assert not health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    assert of_type(msgs, "GPS_RAW_INT")[-1].fix_type == mavlink.GPS_FIX_TYPE_NO_FIX
    assert v.modes.mode is FlightMode.LAND

    ground = SimVehicle(SimConfig())
    ground.control_request({"op": "gps_loss"})
    run(ground, 0.2)
    assert (
        ack_result(command(ground, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0))
        == mavlink.MAV_RESULT_DENIED
    )


def test_fault_low_battery_reports_the_charge_and_lands_in_an_emergency() -> None:
    v = airborne()
    v.control_request({"op": "low_battery", "fraction": 0.12})
    msgs = run(v, 1.1)
    assert of_type(msgs, "BATTERY_STATUS")[-1].battery_remaining == 12
    assert of_type(msgs, "SYS_STATUS")[-1].battery_remaining == 12
    assert v.modes.mode.name == "HOLD"
    v.control_request({"op": "low_battery", "fraction": 0.04})
    run(v, 0.1)
    assert v.modes.mode.name == "LAND"


def test_fault_telemetry_dropout_and_link_settings_are_recorded() -> None:
    v = SimVehicle(SimConfig())
    run(v, 1.0)
    faults = v.control_request({"op": "telemetry_dropout", "duration_s": 2.0})["faults"]
    assert faults["telemetry_dropout_until_s"] == pytest.approx(3.0)
    assert v.faults.telemetry_dropped(2.9) and not v.faults.telemetry_dropped(3.0)
    link = v.control_request({"op": "link", "loss": 0.3, "latency_ms": 50, "jitter_ms": 10})
    assert link["faults"]["link"] == {"loss": 0.3, "latency_ms": 50.0, "jitter_ms": 10.0}
    bad = v.control_request({"op": "link", "loss": 2})
    assert not bad["ok"] and "'loss'" in bad["error"]
    assert v.control_request({"op": "clear"})["faults"]["link"]["loss"] == 0.0


def test_battery_drains_with_thrust() -> None:
    v = airborne()
    before = v.battery_fraction()
    run(v, 10.0)
    used = before - v.battery_fraction()
    # 18 A hover from 5 Ah: about 0.1 % a second.
    assert used == pytest.approx(10.0 * 18.6 / 3600.0 / 5.0, rel=0.1)


def test_set_message_interval_changes_a_stream_rate() -> None:
    v = SimVehicle(SimConfig())
    ack = ack_result(
        command(
            v,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
            100_000,
        )
    )
    assert ack == mavlink.MAV_RESULT_ACCEPTED
    assert len(of_type(run(v, 1.99), "LOCAL_POSITION_NED")) == 20
    command(v, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, -1)
    assert of_type(run(v, 1.0), "LOCAL_POSITION_NED") == []


def test_request_message_answers_with_ack_then_message() -> None:
    v = SimVehicle(SimConfig())
    replies = command(v, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert [m.get_type() for m in replies] == ["COMMAND_ACK", "AUTOPILOT_VERSION"]
    assert replies[1].capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert (
        ack_result(command(v, mavlink.MAV_CMD_REQUEST_MESSAGE, 9999))
        == mavlink.MAV_RESULT_UNSUPPORTED
    )


def test_parameters_use_px4_bytewise_encoding_and_check_types() -> None:
    v = SimVehicle(SimConfig())
    reply = v.handle(
        wire(GCS.param_set_encode(1, 1, b"COM_OBL_RC_ACT", encode_bytewise(INT32, 4), INT32))
    )
    assert reply[0].param_type == INT32
    assert reply[0].param_value == encode_bytewise(INT32, 4)
    assert v.mode_params.offboard_loss_action.name == "LAND"
    # A wrong type is refused: the reply still carries the unchanged value.
    reply = v.handle(wire(GCS.param_set_encode(1, 1, b"COM_OBL_RC_ACT", 5.0, REAL32)))
    assert reply[0].param_value == encode_bytewise(INT32, 4)
    reply = v.handle(wire(GCS.param_request_read_encode(1, 1, b"MIS_TAKEOFF_ALT", -1)))
    assert reply[0].param_value == pytest.approx(2.5)
    listing = v.handle(wire(GCS.param_request_list_encode(1, 1)))
    assert len(listing) == listing[0].param_count


def test_takeoff_altitude_parameter_is_used() -> None:
    v = SimVehicle(SimConfig(sensors=SensorParams.noiseless()))
    v.handle(wire(GCS.param_set_encode(1, 1, b"MIS_TAKEOFF_ALT", 6.0, REAL32)))
    command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    command(v, mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    run(v, 8.0)
    assert -v.state.position_ned_m[2] == pytest.approx(6.0, abs=0.2)
    landed = of_type(run(v, 0.5), "EXTENDED_SYS_STATE")[-1].landed_state
    assert landed == mavlink.MAV_LANDED_STATE_IN_AIR


def test_gps_global_origin_is_home() -> None:
    v = SimVehicle(SimConfig())
    replies = command(v, mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN)
    origin = of_type(replies, "GPS_GLOBAL_ORIGIN")[0]
    assert origin.latitude == round(v.config.home.lat_deg * 1e7)
    assert origin.altitude == round(v.config.home.alt_m * 1000)


@settings(deadline=None, max_examples=15)
@given(
    st.lists(
        st.tuples(
            st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.integers(1, 12)
        ),
        min_size=1,
        max_size=12,
    ),
    st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_any_acceleration_setpoints_keep_the_state_finite_and_the_tilt_limited(
    commands: list[tuple[float, float, float, int]], bad: float
) -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    tilt_max = math.radians(v.vehicle_params.tilt_max_deg)
    for ax, ay, az, steps in commands:
        setpoint(v, ACC_ONLY, acc=(ax, ay, az))
        setpoint(v, ACC_ONLY, acc=(bad, 0.0, 0.0))  # non-finite: ignored
        for _ in range(steps * 10):
            v.step()
            s = v.state
            assert all(math.isfinite(c) for c in (*s.position_ned_m, *s.velocity_ned_m_s))
            assert s.position_ned_m[2] <= 0.0  # never below the ground plane
            fx, fy, fz = s.thrust_ned_m_s2
            assert math.hypot(fx, fy, fz) <= v.vehicle_params.max_thrust_m_s2 + 1e-9
            assert math.atan2(math.hypot(fx, fy), -fz) <= tilt_max + 1e-9
        assert v.modes.offboard_setpoint is not None
        on_the_wire = tuple(float(np.float32(c)) for c in (ax, ay, az))  # MAVLink floats
        assert v.modes.offboard_setpoint.acceleration_ned_m_s2 == on_the_wire


def stream(v: SimVehicle, acc: Vec, seconds: float) -> list[Any]:
    """Acceleration setpoints at 20 Hz, as MAVSDK sends them."""
    out: list[Any] = []
    for _ in range(round(seconds / 0.05)):
        setpoint(v, ACC_ONLY, acc=acc)
        out.extend(run(v, 0.05))
    return out


def test_attitude_reports_the_tilt_of_the_thrust_and_its_rate() -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    set_mode(v, FlightMode.OFFBOARD)
    rising = of_type(stream(v, (2.0, 0.0, 0.0), 0.1), "ATTITUDE")[-1]  # north: nose down
    assert rising.pitchspeed < 0.0
    att = of_type(stream(v, (2.0, 0.0, 0.0), 1.0), "ATTITUDE")[-1]
    assert att.pitch == pytest.approx(-math.atan2(2.0, 9.80665), abs=0.02)
    assert abs(att.roll) < 1e-3 and abs(att.pitchspeed) < 0.01
    att = of_type(stream(v, (0.0, -2.0, 0.0), 1.5), "ATTITUDE")[-1]  # west: roll left
    assert att.roll == pytest.approx(-math.atan2(2.0, 9.80665), abs=0.02)
    assert v.modes.mode is FlightMode.OFFBOARD


def test_do_reposition_flies_to_the_point_in_hold_at_cruise_speed() -> None:
    v = airborne()
    goal = v.frame.point_from_ned(30.0, -10.0, 0.0)
    amsl = v.config.home.alt_m + 6.0
    msg = GCS.command_int_encode(
        1, 1, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0,
        -1.0, 1.0, 0.0, math.nan, round(goal.lat_deg * 1e7), round(goal.lon_deg * 1e7), amsl,
    )  # fmt: skip
    assert ack_result(v.handle(wire(msg))) == mavlink.MAV_RESULT_ACCEPTED
    assert v.modes.mode is FlightMode.HOLD
    peak = 0.0
    for _ in range(30):
        run(v, 1.0)
        peak = max(peak, math.hypot(*v.state.velocity_ned_m_s[:2]))
    assert v.state.position_ned_m == pytest.approx((30.0, -10.0, -6.0), abs=0.3)
    assert peak == pytest.approx(v.mode_params.cruise_speed_m_s, abs=0.5)


def test_do_reposition_is_refused_on_the_ground() -> None:
    v = SimVehicle(SimConfig())
    command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    replies = command(v, mavlink.MAV_CMD_DO_REPOSITION, -1.0, 1.0, 0.0, math.nan, 47.4, 8.5, 500.0)
    assert ack_result(replies) == mavlink.MAV_RESULT_DENIED


def test_pilot_launch_then_offboard_switch_as_in_the_paper() -> None:
    v = SimVehicle(SimConfig(sensors=SensorParams.noiseless()))
    run(v, 0.5)
    assert v.control_request({"op": "pilot_launch", "altitude_m": 4.0})["ok"]
    assert v.modes.armed and v.modes.mode.name == "TAKEOFF"
    run(v, 6.0)
    assert v.modes.mode.name == "POSCTL"  # the pilot holds it in Position mode
    assert -v.state.position_ned_m[2] == pytest.approx(4.0, abs=0.2)
    refused = v.control_request({"op": "pilot_offboard"})
    assert not refused["ok"] and "setpoint" in refused["error"]
    setpoint(v, ACC_ONLY)
    assert v.control_request({"op": "pilot_offboard"})["ok"]
    assert v.modes.mode is FlightMode.OFFBOARD


def test_pilot_launch_is_refused_without_gps() -> None:
    v = SimVehicle(SimConfig())
    v.control_request({"op": "gps_loss"})
    run(v, 0.2)
    reply = v.control_request({"op": "pilot_launch"})
    assert not reply["ok"] and "position" in reply["error"]
    assert not v.modes.armed


def test_failsafes_and_refusals_are_reported_as_warnings() -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    set_mode(v, FlightMode.OFFBOARD)
    texts = of_type(run(v, 1.5), "STATUSTEXT")  # no more setpoints: the failsafe fires
    lost = [t for t in texts if "offboard signal lost" in t.text]
    assert lost and lost[0].severity == mavlink.MAV_SEVERITY_WARNING
    command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)  # disarm in the air: denied
    texts = of_type(run(v, 0.1), "STATUSTEXT")
    assert texts[-1].severity == mavlink.MAV_SEVERITY_WARNING and "denied" in texts[-1].text


def test_the_px4_sih_airframe_answers_an_acceleration_step_after_its_latency() -> None:
    params = AIRFRAMES["px4-sih"]
    v = airborne(vehicle=params)
    setpoint(v, ACC_ONLY)
    assert set_mode(v, FlightMode.OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(20):  # 1 s of zero setpoints, at 20 Hz like MAVSDK
        setpoint(v, ACC_ONLY)
        run(v, 0.05)
    before = v.state.thrust_ned_m_s2[0]
    setpoint(v, ACC_ONLY, acc=(2.0, 0.0, 0.0))
    run(v, params.latency_s - 0.01)  # the command is still on its way
    assert v.state.thrust_ned_m_s2[0] == pytest.approx(before, abs=0.01)
    for _ in range(100):  # 5 s at 2 m/s^2 north against SIH's drag of 1 /s
        setpoint(v, ACC_ONLY, acc=(2.0, 0.0, 0.0))
        run(v, 0.05)
    assert v.state.velocity_ned_m_s[0] == pytest.approx(2.0 / params.drag_linear_1_s, abs=0.05)


@pytest.mark.parametrize("mode", ["manual", "stabilized", "acro", "rattitude", "altctl"])
def test_fault_pilot_takeover_in_another_manual_mode_reports_it_as_px4_does(mode: str) -> None:
    v = airborne()
    setpoint(v, ACC_ONLY)
    set_mode(v, FlightMode.OFFBOARD)
    reply = v.control_request({"op": "pilot_takeover", "mode": mode})
    assert reply["ok"] and reply["mode"] == mode.upper()
    hb = of_type(run(v, 1.0), "HEARTBEAT")[-1]
    main = (hb.custom_mode >> 16) & 0xFF
    assert main == {"manual": 1, "altctl": 2, "acro": 5, "stabilized": 7, "rattitude": 8}[mode]


def test_fault_pilot_takeover_refuses_a_mode_the_pilot_does_not_fly() -> None:
    reply = airborne().control_request({"op": "pilot_takeover", "mode": "hold"})
    assert not reply["ok"] and "'mode'='hold'" in reply["error"] and "stabilized" in reply["error"]


def test_fault_estimate_jump_moves_the_estimate_not_the_vehicle() -> None:
    v = airborne()
    before_true = v.state.position_ned_m
    before_est = v.estimate.position_ned_m
    assert v.control_request({"op": "estimate_jump", "north_m": 1e4, "down_m": -2.0})["ok"]
    est = v.estimate.position_ned_m
    assert est[0] - before_est[0] == pytest.approx(1e4, abs=1.0)
    assert est[2] - before_est[2] == pytest.approx(-2.0, abs=1.0)
    assert v.state.position_ned_m == before_true
    pos = of_type(run(v, 0.5), "LOCAL_POSITION_NED")[-1]
    assert pos.x == pytest.approx(before_true[0] + 1e4, abs=2.0)  # PX4 reports its estimate
    v.control_request({"op": "clear"})
    assert v.estimate.position_ned_m[0] == pytest.approx(v.state.position_ned_m[0], abs=2.0)
    bad = v.control_request({"op": "estimate_jump", "north_m": float("nan")})
    assert not bad["ok"] and "north_m" in bad["error"]
