"""Safety: pilot takeover, low battery, link loss, geofence, the acceleration clamp."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.executor import RequestKind
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.safety import (
    FailsafePolicy,
    FenceGuard,
    Latches,
    LinkLossAction,
    SafetyError,
    clamp_acceleration,
    failsafe_due,
    link_loss_due,
)
from shared.messages import AckResult, CommandKind, EndBehaviour, EventLevel, MissionLimits
from tests.support.executor_harness import (
    flight_in_coverage,
    fly_to_coverage,
    zigzag_flight,
    zigzag_mission,
)

DT = 0.02
FENCE = [(5.0, -5.0), (65.0, -5.0), (65.0, 17.0), (5.0, 17.0)]


def _m(**kw: Any) -> Any:
    return zigzag_mission(fence_ne=FENCE, **kw)


# --- pilot takeover ----------------------------------------------------------------------


def test_pilot_takeover_stops_commanding_and_never_fights() -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(4.0)
    interrupted = flight.records[-1].out.progress
    flight.vehicle.flight_mode = "posctl"  # the pilot flips the switch
    out = flight.step()
    assert out.phase is Phase.PILOT_CONTROL and out.reference is None and out.requests == ()
    takeover = [e for e in out.events if e.code == "pilot.takeover"]
    assert takeover and takeover[0].level is EventLevel.WARNING
    n_requests = len(flight.vehicle.requests)
    flight.vehicle.position_ned_m = (30.0, -20.0, -7.0)  # the pilot flies somewhere else
    flight.run_for(10.0)
    assert all(r.out.reference is None for r in flight.records[-int(10.0 / DT) :])
    assert len(flight.vehicle.requests) == n_requests  # no mode requests while the pilot flies
    refused = flight.command(CommandKind.RETURN, "rtl")
    assert refused.acks[0].result is AckResult.REFUSED
    assert "pilot has control" in (refused.acks[0].error or "")

    # The operator resumes: offboard again, from the measured state back to where it stopped.
    out = flight.command(CommandKind.RESUME, "go")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.TRANSIT
    assert out.reset_tracker and [r.kind for r in out.requests] == [RequestKind.START_OFFBOARD]
    assert out.reference is not None
    assert out.reference.position_ned_m == pytest.approx((30.0, -20.0, -7.0))
    out = flight.until_phase(Phase.COVERAGE, max_s=60.0)
    assert out.progress.segment_index == interrupted.segment_index
    assert out.progress.distance_along_m == pytest.approx(interrupted.distance_along_m, abs=0.3)
    flight.until_phase(Phase.DONE, max_s=300.0)


@pytest.mark.parametrize("mode", ["hold", "return", "land", "unknown"])
def test_px4_leaving_offboard_by_itself_is_not_overridden(mode: str) -> None:
    flight = flight_in_coverage(_m())
    flight.vehicle.flight_mode = mode  # a PX4 failsafe or the watchdog's hold
    out = flight.step()
    assert out.phase is Phase.FAILSAFE_HOLD and out.reference is None
    assert out.requests == ()  # PX4's choice stands
    assert "offboard.lost" in [e.code for e in out.events]
    assert "pilot.takeover" not in flight.event_codes()


def test_pilot_takeover_during_takeoff() -> None:
    flight = zigzag_flight()
    flight.mission(_m())
    flight.until_phase(Phase.TAKING_OFF)
    flight.step()  # PX4 reports its takeoff mode
    flight.vehicle.flight_mode = "altctl"
    out = flight.step()
    assert out.phase is Phase.PILOT_CONTROL and out.reference is None


def test_position_mode_on_the_ground_is_not_a_takeover() -> None:
    """With an RC switch in position mode, PX4 reports posctl on the ground and until its
    takeoff mode begins; arm-and-takeoff must not mistake that for the pilot."""
    flight = zigzag_flight()
    flight.vehicle.flight_mode = "posctl"
    real_apply = flight.vehicle.apply
    delayed: list[Any] = []

    def slow_takeoff(out: Any, dt_s: float) -> None:
        # The takeoff mode shows up three ticks after the request.
        if any(r.kind is RequestKind.TAKEOFF for r in out.requests):
            delayed.append(3)
            flight.vehicle.armed = True
            flight.vehicle.requests.extend(out.requests)
            return
        if delayed:
            delayed[0] -= 1
            if delayed[0] == 0:
                delayed.clear()
                flight.vehicle.in_air, flight.vehicle.flight_mode = True, "takeoff"
                flight.vehicle.takeoff_target_m = 10.0
        real_apply(out, dt_s)

    flight.vehicle.apply = slow_takeoff  # type: ignore[method-assign]
    flight.mission(_m())
    out = flight.until_phase(Phase.COVERAGE, max_s=60.0)
    assert "pilot.takeover" not in flight.event_codes()
    assert Phase.PILOT_CONTROL not in flight.phases()
    assert out.reference is not None


def test_landing_under_pilot_control_keeps_the_mission_resumable() -> None:
    flight = flight_in_coverage(_m())
    flight.vehicle.flight_mode = "posctl"
    flight.step()
    flight.vehicle.in_air = flight.vehicle.armed = False
    out = flight.step()
    assert out.phase is Phase.IDLE
    out = flight.command(CommandKind.RESUME, "again")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.ARMING


# --- low battery -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("action", "phase", "request_kind"),
    [
        (EndBehaviour.RETURN, Phase.ENDING, RequestKind.RETURN),
        (EndBehaviour.LAND, Phase.ENDING, RequestKind.LAND),
        (EndBehaviour.HOLD, Phase.FAILSAFE_HOLD, RequestKind.HOLD),
    ],
)
def test_low_battery_runs_the_configured_action_once(
    action: EndBehaviour, phase: Phase, request_kind: RequestKind
) -> None:
    flight = flight_in_coverage(_m(), low_battery_fraction=0.25, low_battery_action=action)
    flight.run_for(2.0)
    flight.vehicle.battery_fraction = 0.24
    out = flight.step()
    assert out.phase is phase and out.reference is None
    assert [r.kind for r in out.requests] == [request_kind]
    assert any(e.code == "battery.low" for e in out.events)
    flight.run_for(1.0)
    assert sum(e.code == "battery.low" for e in flight.events()) == 1


def test_low_battery_return_then_resume_after_a_battery_swap() -> None:
    flight = flight_in_coverage(_m(), low_battery_fraction=0.25)
    flight.run(lambda o: o.progress.segment_index == 2, max_s=120.0)
    flight.run_for(3.0)
    where = flight.records[-1].out.progress
    flight.vehicle.battery_fraction = 0.2
    flight.step()
    out = flight.until_phase(Phase.IDLE, max_s=120.0)  # returned home and landed
    assert flight.vehicle.position_ned_m[:2] == pytest.approx((0.0, 0.0), abs=1e-6)
    assert out.progress.segment_index == where.segment_index
    flight.vehicle.battery_fraction = 1.0
    flight.command(CommandKind.RESUME, "after-swap")
    out = flight.until_phase(Phase.COVERAGE, max_s=120.0)
    assert out.progress.segment_index == where.segment_index
    assert out.progress.distance_along_m == pytest.approx(where.distance_along_m, abs=0.5)


# --- ground link loss --------------------------------------------------------------------


def test_link_loss_with_continue_keeps_flying_the_stored_mission() -> None:
    flight = flight_in_coverage(
        _m(), link_loss_action=LinkLossAction.CONTINUE, link_loss_timeout_s=5.0
    )
    flight.vehicle.link_up = False
    out = flight.until_phase(Phase.DONE, max_s=300.0)
    assert out.progress.progress_fraction == 1.0
    codes = flight.event_codes()
    assert codes.count("link.lost") == 1 and "link.lost_hold" not in codes
    flight.vehicle.link_up = True
    flight.step()
    assert flight.event_codes()[-1] == "link.restored"


def test_link_loss_hold_after_the_timeout() -> None:
    flight = flight_in_coverage(_m(), link_loss_action=LinkLossAction.HOLD, link_loss_timeout_s=5.0)
    flight.vehicle.link_up = False
    lost_at = flight.t_s
    out = flight.until_phase(Phase.FAILSAFE_HOLD, max_s=30.0)
    assert flight.t_s - lost_at == pytest.approx(5.0, abs=2 * DT)
    assert [r.kind for r in out.requests] == [RequestKind.HOLD]
    # Link back: still held until the operator resumes.
    flight.vehicle.link_up = True
    assert flight.run_for(2.0).phase is Phase.FAILSAFE_HOLD
    assert flight.command(CommandKind.RESUME, "r").phase is Phase.TRANSIT


def test_link_loss_shorter_than_the_timeout_changes_nothing() -> None:
    flight = flight_in_coverage(
        _m(), link_loss_action=LinkLossAction.RETURN, link_loss_timeout_s=5.0
    )
    flight.vehicle.link_up = False
    flight.run_for(4.0)
    flight.vehicle.link_up = True
    flight.run_for(4.0)
    flight.vehicle.link_up = False
    out = flight.run_for(4.0)
    assert out.phase is Phase.COVERAGE


def test_link_loss_return_after_the_timeout() -> None:
    flight = flight_in_coverage(
        _m(), link_loss_action=LinkLossAction.RETURN, link_loss_timeout_s=3.0
    )
    flight.vehicle.link_up = False
    out = flight.until_phase(Phase.ENDING, max_s=10.0)
    assert [r.kind for r in out.requests] == [RequestKind.RETURN]


# --- geofence ----------------------------------------------------------------------------


def test_measured_breach_holds() -> None:
    flight = flight_in_coverage(_m(fence_margin_m=2.0), fence_tolerance_m=1.0)
    flight.run_for(2.0)
    n, _, d = flight.vehicle.position_ned_m
    flight.vehicle.position_ned_m = (n, -8.5, d)  # 3.5 m outside: beyond margin + tolerance
    out = flight.step()
    assert out.phase is Phase.FAILSAFE_HOLD and out.reference is None
    assert [r.kind for r in out.requests] == [RequestKind.HOLD]
    breach = [e for e in out.events if e.code == "fence.breach"]
    assert breach and "3.5 m outside" in breach[0].text


def test_small_excursions_within_margin_and_tolerance_are_fine() -> None:
    flight = flight_in_coverage(_m(fence_margin_m=2.0), fence_tolerance_m=1.0)
    n, _, d = flight.vehicle.position_ned_m
    flight.vehicle.position_ned_m = (n, -7.5, d)  # 2.5 m outside, allowed 3.0
    assert flight.step().phase is Phase.COVERAGE


def test_the_fence_is_not_checked_on_the_transit_from_outside() -> None:
    flight = zigzag_flight()
    flight.vehicle.position_ned_m = (-40.0, -40.0, 0.0)  # takes off outside the field
    fly_to_coverage(flight, _m())
    assert "fence.breach" not in flight.event_codes()


def test_fence_guard_rejects_a_self_crossing_ring() -> None:
    with pytest.raises(SafetyError, match="not a simple polygon"):
        FenceGuard.from_ring([(0, 0), (10, 10), (10, 0), (0, 10)], margin_m=1.0)
    with pytest.raises(SafetyError, match="at least 3"):
        FenceGuard.from_ring([(0, 0), (10, 10), (0, 0)], margin_m=1.0)
    with pytest.raises(SafetyError, match="margin_m"):
        FenceGuard.from_ring([(0, 0), (10, 0), (0, 10)], margin_m=-1.0)


@settings(deadline=None, max_examples=100)
@given(
    x=st.floats(-50, 50),
    y=st.floats(-50, 50),
    margin=st.floats(0, 5),
)
def test_fence_guard_matches_the_distance_to_the_field(x: float, y: float, margin: float) -> None:
    guard = FenceGuard.from_ring([(0, 0), (20, 0), (20, 10), (0, 10)], margin_m=margin)
    outside = guard.outside_by_m((x, y))
    expected = math.hypot(max(0.0, -x, x - 20.0), max(0.0, -y, y - 10.0))
    assert outside == pytest.approx(expected, abs=1e-9)
    if outside < margin - 1e-6:
        assert guard.reference_ok((x, y))
    if outside > margin + 0.1:  # the buffer's polygonal arcs are within 0.1 m here
        assert not guard.reference_ok((x, y))


# --- clamp and policy helpers ------------------------------------------------------------


@settings(deadline=None, max_examples=200)
@given(
    acc=st.tuples(
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(allow_nan=True, allow_infinity=True),
    ),
    h=st.floats(0.1, 20),
    v=st.floats(0.1, 20),
)
def test_clamp_is_finite_and_within_limits(
    acc: tuple[float, float, float], h: float, v: float
) -> None:
    (n, e, d), changed = clamp_acceleration(acc, h, v)
    assert all(math.isfinite(c) for c in (n, e, d))
    assert math.hypot(n, e) <= h * (1 + 1e-12) and abs(d) <= v
    if all(math.isfinite(c) for c in acc) and math.hypot(acc[0], acc[1]) <= h and abs(acc[2]) <= v:
        assert not changed and (n, e, d) == tuple(acc)


def test_clamp_keeps_the_horizontal_direction() -> None:
    (n, e, _), changed = clamp_acceleration((6.0, 8.0, 0.0), 5.0, 3.0)
    assert changed and (n, e) == pytest.approx((3.0, 4.0))


def test_clamp_refuses_non_positive_limits() -> None:
    with pytest.raises(SafetyError):
        clamp_acceleration((0.0, 0.0, 0.0), 0.0, 1.0)


def test_link_loss_due_boundaries() -> None:
    assert link_loss_due(0.0, 30.0, LinkLossAction.RETURN, 30.0)
    assert not link_loss_due(0.0, 29.99, LinkLossAction.RETURN, 30.0)


def test_a_limit_change_that_would_overshoot_the_fence_is_refused() -> None:
    flight = flight_in_coverage(_m(fence_margin_m=2.0))
    flight.run(lambda o: o.progress.distance_along_m > 25.0, max_s=30.0)  # cruising, 25 m to go
    gentle = MissionLimits(v_max_m_s=5.0, a_max_m_s2=0.3)  # would need ~68 m to stop
    out = flight.command(CommandKind.CHANGE_LIMITS, "too-gentle", gentle)
    ack = out.acks[0]
    assert ack.result is AckResult.REFUSED and "beyond the fence margin" in (ack.error or "")
    assert out.phase is Phase.COVERAGE and flight.executor.plan is not None
    assert flight.executor.plan.limits.a_max_m_s2 == 3.0
    # At a turning point (at rest) the same change is fine.
    flight.run(lambda o: o.progress.segment_index == 1, max_s=30.0)
    flight.run_for(0.02)
    assert flight.command(CommandKind.CHANGE_LIMITS, "later", gentle).acks[0].result is (
        AckResult.ACCEPTED
    )
    flight.until_phase(Phase.DONE, max_s=600.0)
    assert "fence.reference" not in flight.event_codes()


def test_failsafe_decisions_come_in_order_and_each_acts_once() -> None:
    policy = FailsafePolicy(0.2, EndBehaviour.LAND, LinkLossAction.RETURN, 30.0)
    fence = FenceGuard.from_ring([(0.0, 0.0), (100.0, 0.0), (100.0, 100.0), (0.0, 100.0)], 5.0)
    outside = (-20.0, 50.0)
    down = Latches(fence_armed=True, link_down_since_s=0.0)

    def due(latches: Latches, xy: tuple[float, float], battery: float | None, t_s: float = 40.0):
        return failsafe_due(
            latches, policy, now_s=t_s, fence=fence, position_xy_m=xy, battery_fraction=battery
        )

    # Outside the fence, low battery, link down past its timeout: the breach first, latches kept.
    latches, first = due(down, outside, 0.1)
    assert first is not None and (first.code, first.action) == ("fence.breach", EndBehaviour.HOLD)
    assert latches == down
    # A transit (fence not armed) from outside: the battery is next, then the link.
    latches, second = due(replace(down, fence_armed=False), outside, 0.1)
    assert second is not None and (second.code, second.action) == ("battery.low", EndBehaviour.LAND)
    latches, third = due(latches, outside, 0.1)
    assert third is not None and (third.code, third.action) == (
        "link.lost_return",
        EndBehaviour.RETURN,
    )
    assert due(latches, outside, 0.1)[1] is None  # each acted once
    # Before the timeout, or with the link up, nothing.
    assert due(Latches(link_down_since_s=20.0), (50.0, 50.0), None)[1] is None
    assert due(Latches(), (50.0, 50.0), 0.5)[1] is None
