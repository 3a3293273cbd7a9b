"""The executor flies whole missions on a perfect simulated vehicle, without an event loop."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Any

import pytest

from onboard_daemon.core.executor import (
    EVENT_CODES,
    ExecutorConfig,
    MissionExecutor,
    RequestKind,
)
from onboard_daemon.core.executor_io import ExecutorOutput
from onboard_daemon.core.phases import (
    TRANSITIONS,
    IllegalTransitionError,
    Phase,
    Trigger,
    next_phase,
)
from shared.geo import GeoPoint
from shared.messages import AckResult, CommandKind, EventLevel, MissionLimits
from tests.support.executor_harness import (
    ZIGZAG,
    Flight,
    PerfectVehicle,
    fly_to_coverage,
    mission_from_ned,
    real_field_mission,
)

DT = 0.02  # the daemon's 50 Hz


def _flight(origin: GeoPoint | None = None, **config: Any) -> Flight:
    vehicle = PerfectVehicle() if origin is None else PerfectVehicle(origin=origin)
    return Flight(MissionExecutor(ExecutorConfig(vehicle_id="uav-1", **config)), vehicle, dt_s=DT)


FENCE = [(5.0, -5.0), (65.0, -5.0), (65.0, 17.0), (5.0, 17.0)]


def test_whole_mission_on_a_real_field_arm_takeoff_land() -> None:
    mission, origin = real_field_mission(start_behaviour="arm_and_takeoff", end_behaviour="land")
    flight = _flight(origin)
    ack = flight.mission(mission).acks[0]
    assert ack.result is AckResult.ACCEPTED and ack.version == 1
    flight.until_phase(Phase.DONE, max_s=1200.0)

    assert flight.phases() == [
        Phase.ARMING,
        Phase.TAKING_OFF,
        Phase.TRANSIT,
        Phase.COVERAGE,
        Phase.ENDING,
        Phase.DONE,
    ]
    kinds = [r.kind for r in flight.vehicle.requests]
    assert kinds == [
        RequestKind.ARM,
        RequestKind.TAKEOFF,
        RequestKind.START_OFFBOARD,
        RequestKind.LAND,
    ]
    assert not flight.vehicle.in_air and not flight.vehicle.armed

    plan = flight.executor.plan
    assert plan is not None
    coverage = [
        (t, out)
        for t, out in flight.references()
        if out.phase is Phase.COVERAGE or out.progress.segment_index > 0
    ]
    # Every turning point is reached (the paper's segments end at rest on the point).
    positions = flight.positions()
    for i, (n, e) in enumerate(plan.points_xy_m):
        closest = min(math.hypot(p[0] - n, p[1] - e) for p in positions)
        assert closest < 1e-3, f"turning point {i} missed by {closest:.3f} m"
    # Altitude is the mission's throughout coverage; speed and acceleration within the limits.
    for _, out in coverage:
        ref = out.reference
        assert ref is not None
        assert ref.position_ned_m[2] == pytest.approx(-mission.altitude_m)
        assert math.hypot(*ref.velocity_ned_m_s[:2]) <= mission.limits.v_max_m_s + 1e-9
        assert math.hypot(*ref.acceleration_ned_m_s2[:2]) <= mission.limits.a_max_m_s2 + 1e-6
        assert plan.fence is not None and plan.fence.reference_ok(ref.position_ned_m[:2])
    # Coverage takes exactly the planned time (within a tick).
    t_start = next(t for t, out in flight.references() if out.phase is Phase.COVERAGE)
    t_end = next(r.t_s for r in flight.records if r.out.phase is Phase.ENDING)
    assert t_end - t_start == pytest.approx(plan.remaining_duration_s[0], abs=2 * DT)


def test_references_are_continuous_across_segment_switches() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.until_phase(Phase.DONE, max_s=300.0)
    refs = [out.reference for _, out in flight.references() if out.phase is Phase.COVERAGE]
    for a, b in itertools.pairwise(refs):
        assert a is not None and b is not None
        jump = math.dist(a.position_ned_m, b.position_ned_m)
        dv = math.dist(a.velocity_ned_m_s, b.velocity_ned_m_s)
        assert jump <= 5.0 * DT + 1e-9  # v_max * dt
        assert dv <= 3.0 * DT + 1e-6  # a_max * dt


def test_progress_is_monotonic_and_eta_counts_down() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    start = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    during = [r for r in flight.records[start:] if r.out.phase is Phase.COVERAGE]
    fractions = [r.out.progress.progress_fraction for r in during]
    assert fractions == sorted(fractions)
    assert fractions[0] < 0.05 and fractions[-1] > 0.99
    etas = [(r.t_s, r.out.progress.eta_s) for r in during]
    (t0, eta0), (t1, eta1) = etas[0], etas[-1]
    assert eta0 is not None and eta1 is not None
    assert eta0 - eta1 == pytest.approx(t1 - t0, abs=1e-6)  # ETA falls one second per second
    indices = [r.out.progress.segment_index for r in during]
    assert indices == sorted(indices) and set(indices) == set(range(len(ZIGZAG) - 1))
    final = flight.records[-1].out.progress
    assert final.progress_fraction == 1.0 and final.segment_index == final.segment_count


def test_tracking_error_compares_with_the_reference_when_the_position_was_measured() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.run_for(4.0)  # into the cruise of the first line
    executor, vehicle = flight.executor, flight.vehicle
    t_meas = flight.t_s
    measured = executor.tick(t_meas, vehicle.snapshot(t_meas)).reference
    assert measured is not None
    # The same measurement arriving 60 ms later: no error is delay alone.
    vehicle.position_ned_m = measured.position_ned_m
    late = vehicle.snapshot(t_meas)
    out = executor.tick(t_meas + 0.06, late)
    assert out.reference is not None and math.hypot(*out.reference.velocity_ned_m_s[:2]) > 4.0
    assert out.progress.tracking_error_m == pytest.approx(0.0, abs=1e-9)
    # A vehicle 0.3 m behind at that time is 0.3 m off.
    n, e, d = measured.position_ned_m
    vehicle.position_ned_m = (n - 0.3, e, d)
    out = executor.tick(t_meas + 0.08, vehicle.snapshot(t_meas))
    assert out.progress.tracking_error_m == pytest.approx(0.3, abs=1e-9)


def test_wait_for_pilot_as_in_the_paper() -> None:
    flight = _flight()
    out = flight.mission(mission_from_ned(ZIGZAG))  # default: wait_for_pilot
    assert out.phase is Phase.WAITING_FOR_PILOT and out.requests == ()
    assert flight.run_for(1.0).reference is None  # on the ground: nothing to stream
    flight.vehicle.pilot_takes_off(altitude_m=4.0)
    out = flight.step()
    # A keep-alive setpoint at the vehicle's position, so PX4 accepts the pilot's switch.
    assert out.reference is not None and out.phase is Phase.WAITING_FOR_PILOT
    assert out.reference.position_ned_m == flight.vehicle.position_ned_m
    assert out.reference.velocity_ned_m_s == (0.0, 0.0, 0.0)
    flight.run_for(2.0)
    flight.vehicle.flight_mode = "offboard"  # the pilot flips the switch
    out = flight.step()
    assert out.phase is Phase.TRANSIT and out.reset_tracker
    flight.until_phase(Phase.DONE, max_s=300.0)
    # The executor never asked for arming, takeoff or offboard: the pilot did all three.
    assert [r.kind for r in flight.vehicle.requests] == [RequestKind.HOLD]


def test_transit_climbs_from_the_pilots_altitude_to_the_mission_altitude() -> None:
    flight = _flight()
    flight.mission(mission_from_ned(ZIGZAG, altitude_m=12.0))
    flight.vehicle.pilot_takes_off(altitude_m=3.0)
    flight.vehicle.flight_mode = "offboard"
    flight.until_phase(Phase.COVERAGE, max_s=120.0)
    assert flight.vehicle.position_ned_m[2] == pytest.approx(-12.0)
    downs = [p[2] for p in flight.positions()]
    assert downs == sorted(downs, reverse=True)  # climbs monotonically, no overshoot


def test_pause_holds_on_the_line_and_resume_continues_the_same_segment() -> None:
    flight = _flight()
    mission = mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff")
    fly_to_coverage(flight, mission)
    flight.run_for(4.0)  # cruising along segment 0 (north)
    before = flight.records[-1].out
    assert before.progress.segment_index == 0
    out = flight.command(CommandKind.PAUSE, "c-pause")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.PAUSED
    flight.run_for(6.0)
    held = flight.records[-1].out.reference
    assert held is not None and held.velocity_ned_m_s == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    pause_start = len(flight.records)
    flight.run_for(5.0)
    for _, o in flight.references(pause_start):
        assert o.reference is not None and o.reference.position_ned_m == held.position_ned_m
    # Stopped on segment 0's line (east = 0) and short of its end.
    assert held.position_ned_m[1] == pytest.approx(0.0, abs=1e-9)
    assert 10.0 < held.position_ned_m[0] < 60.0
    # The brake respected the limits.
    for _, o in flight.references(pause_start - int(6.0 / DT)):
        assert o.reference is not None
        assert math.hypot(*o.reference.acceleration_ned_m_s2[:2]) <= 3.0 + 1e-6

    out = flight.command(CommandKind.RESUME, "c-resume")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.COVERAGE
    assert out.progress.segment_index == 0
    resumed = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    after = [o.progress.segment_index for _, o in flight.references(resumed)]
    assert after[0] == 0 and sorted(set(after)) == list(range(5))
    # Segment 0 was finished on its line, to its end, not skipped or restarted.
    seg0 = [
        o.reference.position_ned_m
        for _, o in flight.references(resumed)
        if o.reference is not None and o.progress.segment_index == 0
    ]
    assert all(abs(p[1]) < 1e-9 for p in seg0)
    assert min(p[0] for p in seg0) >= held.position_ned_m[0] - 1e-9
    assert max(p[0] for p in seg0) == pytest.approx(60.0, abs=1e-3)


def test_pause_during_transit_then_resume_reaches_the_first_point() -> None:
    flight = _flight()
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.until_phase(Phase.TRANSIT)
    flight.run_for(1.5)
    assert flight.command(CommandKind.PAUSE, "p1").phase is Phase.PAUSED
    flight.run_for(5.0)
    assert flight.command(CommandKind.RESUME, "r1").phase is Phase.TRANSIT
    out = flight.until_phase(Phase.COVERAGE, max_s=60.0)
    assert out.reference is not None
    assert out.reference.position_ned_m[:2] == pytest.approx((10.0, 0.0), abs=1e-3)


@pytest.mark.parametrize(
    ("kind", "fragment"),
    [
        (CommandKind.PAUSE, "cannot pause in phase idle"),
        (CommandKind.RESUME, "cannot resume in phase idle"),
        (CommandKind.ABORT, "cannot abort in phase idle"),
        (CommandKind.LAND, "not in the air"),
        (CommandKind.RETURN, "not in the air"),
    ],
)
def test_commands_that_make_no_sense_are_refused_with_the_phase(
    kind: CommandKind, fragment: str
) -> None:
    flight = _flight()
    out = flight.command(kind, "c-1")
    ack = out.acks[0]
    assert ack.result is AckResult.REFUSED and ack.ref_id == "c-1"
    assert ack.error is not None and fragment in ack.error
    assert out.phase is Phase.IDLE and out.requests == ()


def test_change_limits_without_a_mission_is_refused() -> None:
    flight = _flight()
    out = flight.command(
        CommandKind.CHANGE_LIMITS, "c-lim", MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0)
    )
    assert out.acks[0].result is AckResult.REFUSED
    assert "no mission" in (out.acks[0].error or "")


def test_pause_while_paused_is_refused_but_a_repeated_command_id_is_a_duplicate() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    assert flight.command(CommandKind.PAUSE, "p1").acks[0].result is AckResult.ACCEPTED
    events_before = len(flight.events())
    again = flight.command(CommandKind.PAUSE, "p1")
    assert again.acks[0].result is AckResult.DUPLICATE and again.phase is Phase.PAUSED
    assert len(flight.events()) == events_before  # nothing ran twice
    other = flight.command(CommandKind.PAUSE, "p2")
    assert other.acks[0].result is AckResult.REFUSED
    assert "phase paused" in (other.acks[0].error or "")
    # A refused command id sent again gets the same refusal, not a second evaluation.
    assert flight.command(CommandKind.PAUSE, "p2").acks[0].result is AckResult.REFUSED


def test_abort_holds_and_ends_the_mission() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    out = flight.command(CommandKind.ABORT, "a1")
    assert out.phase is Phase.DONE and out.reference is None
    assert [r.kind for r in out.requests] == [RequestKind.HOLD]
    assert flight.command(CommandKind.RESUME, "r1").acks[0].result is AckResult.REFUSED


def test_land_command_mid_mission_then_resume_from_the_ground() -> None:
    flight = _flight()
    mission = mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff")
    fly_to_coverage(flight, mission)
    flight.until_phase(Phase.COVERAGE)
    flight.run(lambda o: o.progress.segment_index == 2, max_s=120.0)
    flight.run_for(2.0)
    stopped = flight.records[-1].out.progress
    out = flight.command(CommandKind.LAND, "l1")
    assert out.phase is Phase.ENDING and [r.kind for r in out.requests] == [RequestKind.LAND]
    out = flight.until_phase(Phase.IDLE, max_s=60.0)
    assert not flight.vehicle.in_air
    assert out.progress.segment_index == 2
    assert out.progress.distance_along_m == pytest.approx(stopped.distance_along_m, abs=0.5)
    out = flight.command(CommandKind.RESUME, "r1")
    assert out.phase is Phase.ARMING
    out = flight.until_phase(Phase.COVERAGE, max_s=120.0)
    assert out.progress.segment_index == 2
    assert out.progress.distance_along_m == pytest.approx(stopped.distance_along_m, abs=0.5)
    flight.until_phase(Phase.DONE, max_s=120.0)


def test_offboard_refused_by_the_vehicle_holds() -> None:
    flight = _flight(offboard_timeout_s=1.0)
    flight.vehicle.obey_offboard = False
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    out = flight.until_phase(Phase.FAILSAFE_HOLD, max_s=30.0)
    assert out.reference is None
    assert "offboard.refused" in flight.event_codes()
    assert flight.vehicle.requests[-1].kind is RequestKind.HOLD


def test_offboard_refused_while_the_pilot_flies_requests_nothing() -> None:
    flight = _flight(offboard_timeout_s=1.0)
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.vehicle.flight_mode = "posctl"
    assert flight.step().phase is Phase.PILOT_CONTROL
    flight.vehicle.obey_offboard = False  # the pilot's switch keeps position mode
    out = flight.command(CommandKind.RESUME, "r1")
    assert [r.kind for r in out.requests] == [RequestKind.START_OFFBOARD]
    out = flight.until_phase(Phase.PILOT_CONTROL, max_s=5.0)
    assert out.requests == () and out.reference is None
    assert {"offboard.refused", "pilot.takeover"} <= {e.code for e in out.events}


def test_arming_timeout_returns_to_idle_with_the_mission_kept() -> None:
    flight = _flight(arm_timeout_s=2.0)
    flight.vehicle.apply = lambda out, dt_s: None  # type: ignore[method-assign]  # never arms
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    out = flight.until_phase(Phase.IDLE, max_s=10.0)
    assert "arm.timeout" in flight.event_codes()
    assert out.progress.mission_id == "m-1"


def test_events_name_the_vehicle_and_the_mission() -> None:
    flight = _flight()
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.until_phase(Phase.COVERAGE, max_s=60.0)
    for event in flight.events():
        assert event.vehicle_id == "uav-1" and event.mission_id == "m-1"
        assert event.t_s >= 1.7e9 and event.level in EventLevel


def test_illegal_transition_names_phase_and_trigger() -> None:
    with pytest.raises(IllegalTransitionError, match="phase 'done' on 'pause'"):
        next_phase(Phase.DONE, Trigger.PAUSE)


def test_every_phase_is_reachable_and_left_in_the_table() -> None:
    targets = {to for to in TRANSITIONS.values()}
    sources = {frm for frm, _ in TRANSITIONS}
    assert set(Phase) - {Phase.IDLE} <= targets
    assert set(Phase) <= sources


@pytest.mark.parametrize(
    ("width_m", "flight_s", "rate_ha_h"), [(4.0, 87.4, 5.44), (6.0, 62.7, 7.58)]
)
def test_table_1_field_is_flown_in_the_planned_time(
    width_m: float, flight_s: float, rate_ha_h: float
) -> None:
    # The paper's 24 m x 55 m field, lines along the 55 m side (Eq. 3/4, shortened by dm / 2).
    n = int(24.0 // width_m) + 1
    dm = 24.0 / n
    points: list[tuple[float, float]] = []
    for k in range(n):
        east = dm / 2 + k * dm
        ends = [(dm / 2, east), (55.0 - dm / 2, east)]
        points.extend(ends if k % 2 == 0 else ends[::-1])
    mission = mission_from_ned(
        points, v_max=8.0, a_max=3.0, start_behaviour="arm_and_takeoff", end_behaviour="hold"
    )
    flight = _flight()
    fly_to_coverage(flight, mission)
    t_start = flight.t_s
    flight.until_phase(Phase.DONE, max_s=300.0)
    coverage_s = flight.t_s - t_start
    assert coverage_s == pytest.approx(flight_s, abs=0.05 + DT)
    assert 24.0 * 55.0 / 1e4 / (coverage_s / 3600.0) == pytest.approx(rate_ha_h, abs=0.02)


def test_every_event_code_in_the_source_is_documented() -> None:
    import ast
    import inspect

    import onboard_daemon.core.executor as module
    from onboard_daemon.core import safety

    # The executor's own events, and the failsafes the safety module decides on.
    nodes = [*ast.walk(ast.parse(inspect.getsource(module)))]
    nodes += [*ast.walk(ast.parse(inspect.getsource(safety)))]
    codes = set()
    for node in nodes:
        if isinstance(node, ast.Call) and (
            (isinstance(node.func, ast.Attribute) and node.func.attr in ("_event", "_failsafe"))
            or (isinstance(node.func, ast.Name) and node.func.id == "Failsafe")
        ):
            for arg in node.args:
                if (
                    isinstance(arg, ast.Constant)
                    and isinstance(arg.value, str)
                    and "." in arg.value
                ):
                    codes.add(arg.value)
    assert len(codes) >= 15
    assert codes <= set(EVENT_CODES), codes - set(EVENT_CODES)


def test_completion_is_a_field_of_the_output_set_once_with_its_event() -> None:
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    flight.until_phase(Phase.DONE, max_s=300.0)
    completed = [r.out for r in flight.records if r.out.mission_completed]
    assert len(completed) == 1
    assert "mission.completed" in [e.code for e in completed[0].events]
    assert flight.event_codes().count("mission.completed") == 1


@dataclass
class _AutoDisarmingVehicle(PerfectVehicle):
    """Disarms instead of taking off, the first ``takeoffs_dropped`` times: PX4's auto-disarm
    a moment after a landing, or a pilot's disarm switch."""

    takeoffs_dropped: int = 1

    def apply(self, out: ExecutorOutput, dt_s: float) -> None:
        takeoff = [r for r in out.requests if r.kind is RequestKind.TAKEOFF]
        if takeoff and self.takeoffs_dropped > 0:
            self.takeoffs_dropped -= 1
            self.armed = False
            kept = tuple(r for r in out.requests if r.kind is not RequestKind.TAKEOFF)
            out = replace(out, requests=kept)
        super().apply(out, dt_s)


def _disarming_flight(*, armed: bool, takeoffs_dropped: int) -> Flight:
    vehicle = _AutoDisarmingVehicle(armed=armed, takeoffs_dropped=takeoffs_dropped)
    return Flight(MissionExecutor(ExecutorConfig(vehicle_id="uav-1")), vehicle, dt_s=DT)


def _arms(flight: Flight) -> int:
    return sum(r.kind is RequestKind.ARM for r in flight.vehicle.requests)


def test_a_takeoff_lost_to_px4_s_auto_disarm_after_a_landing_arms_again_and_flies() -> None:
    # Still armed from the last landing when the mission starts.
    flight = _disarming_flight(armed=True, takeoffs_dropped=1)
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    # Well inside the 60 s takeoff timeout: the disarm is seen on the next tick.
    flight.until_phase(Phase.COVERAGE, max_s=30.0)
    assert flight.phases()[:5] == [
        Phase.ARMING,
        Phase.TAKING_OFF,
        Phase.ARMING,
        Phase.TAKING_OFF,
        Phase.TRANSIT,
    ]
    assert flight.event_codes().count("takeoff.disarmed") == 1
    # The vehicle keeps the requests it acted on (the dropped takeoff is not one).
    kinds = [r.kind for r in flight.vehicle.requests]
    assert kinds[:3] == [RequestKind.ARM, RequestKind.ARM, RequestKind.TAKEOFF]


@pytest.mark.parametrize("armed_at_start", [True, False])
def test_a_disarm_before_takeoff_is_never_answered_by_arming_twice_or_against_the_pilot(
    armed_at_start: bool,
) -> None:
    # Armed at the start: one more arm, then no more. Armed by the executor itself: the disarm
    # may be the pilot's, so none at all, and no mode is asked for either.
    flight = _disarming_flight(armed=armed_at_start, takeoffs_dropped=100)
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    out = flight.run(lambda o: o.phase is Phase.IDLE, max_s=10.0)
    expected_arms = 2 if armed_at_start else 1
    assert _arms(flight) == expected_arms
    given_up = [e for e in flight.events() if e.level is EventLevel.ERROR]
    assert [e.code for e in given_up] == ["takeoff.disarmed"], given_up
    assert "send resume" in given_up[0].text
    assert out.phase is Phase.IDLE and not flight.vehicle.in_air
    assert RequestKind.HOLD not in [r.kind for r in flight.vehicle.requests]
    flight.run_for(5.0)
    assert _arms(flight) == expected_arms  # no more tries of its own
