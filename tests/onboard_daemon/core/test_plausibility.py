"""Plausibility guards: an implausible estimate is never flown, missions beyond the bounds are
refused, and plausible flights never trip a guard."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from onboard_daemon.core.executor import (
    ExecutorConfig,
    ExecutorOutput,
    MissionExecutor,
    RequestKind,
)
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.safety import Guard, PlausibilityLimits
from shared.messages import AckResult, CommandKind, EventLevel
from tests.support.executor_harness import (
    Flight,
    PerfectVehicle,
    fly_to_coverage,
    mission_from_ned,
)

DT = 0.02
LINES = [(10.0, 0.0), (120.0, 0.0), (120.0, 6.0), (10.0, 6.0), (10.0, 12.0), (120.0, 12.0)]
FENCE = [(5.0, -5.0), (125.0, -5.0), (125.0, 17.0), (5.0, 17.0)]
GUARD_CODES = {g.value for g in Guard}


@dataclass
class RunawayVehicle(PerfectVehicle):
    """Flies the references until ``runaway`` is set, then accelerates on its own."""

    runaway_m_s2: tuple[float, float, float] | None = None

    def apply(self, out: ExecutorOutput, dt_s: float) -> None:
        if self.runaway_m_s2 is None or self.flight_mode != "offboard":
            super().apply(out, dt_s)
            return
        p, v, a = self.position_ned_m, self.velocity_ned_m_s, self.runaway_m_s2
        self.velocity_ned_m_s = (v[0] + a[0] * dt_s, v[1] + a[1] * dt_s, v[2] + a[2] * dt_s)
        w = self.velocity_ned_m_s
        self.position_ned_m = tuple(p[i] + 0.5 * (v[i] + w[i]) * dt_s for i in range(3))  # type: ignore[assignment]
        for request in out.requests:
            self.requests.append(request)
            if request.kind is RequestKind.HOLD:
                self.flight_mode = "hold"


def _flight(**plausibility: Any) -> Flight:
    config = ExecutorConfig(vehicle_id="uav-1", plausibility=PlausibilityLimits(**plausibility))
    return Flight(MissionExecutor(config), RunawayVehicle(), dt_s=DT)


def _mission(**kw: Any) -> Any:
    kw.setdefault("start_behaviour", "arm_and_takeoff")
    kw.setdefault("v_max", 8.0)
    return mission_from_ned(LINES, fence_ne=FENCE, **kw)


def _assert_held_by_a_guard(flight: Flight, since: int, expected: set[str]) -> ExecutorOutput:
    """The first guard trip after record ``since``: a hold request and an error event."""
    for record in flight.records[since:]:
        out = record.out
        trips = [e for e in out.events if e.code in GUARD_CODES]
        if trips:
            assert trips[0].code in expected, trips[0].text
            assert trips[0].level is EventLevel.ERROR
            assert RequestKind.HOLD in [r.kind for r in out.requests]
            assert out.phase is Phase.FAILSAFE_HOLD and out.reference is None
            return out
    raise AssertionError(f"no guard fired; phase {flight.executor.phase}")


def _first_hold_code(flight: Flight, since: int) -> str:
    codes = [e.code for r in flight.records[since:] for e in r.out.events]
    return next(c for c in codes if c in GUARD_CODES or c == "fence.breach")


def _assert_references_finite(flight: Flight) -> None:
    for record in flight.records:
        ref = record.out.reference
        if ref is not None:
            values = (*ref.position_ned_m, *ref.velocity_ned_m_s, *ref.acceleration_ned_m_s2)
            assert all(math.isfinite(c) for c in values), ref


_unit = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda u: math.hypot(*u) > 0.1
)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(
    fly_s=st.floats(0.0, 20.0),
    direction=_unit,
    size_m=st.floats(11.0, 1e11),
)
def test_an_estimate_jump_holds_at_once(
    fly_s: float, direction: tuple[float, float, float], size_m: float
) -> None:
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(fly_s)
    n = math.hypot(*direction)
    p = flight.vehicle.position_ned_m
    flight.vehicle.position_ned_m = tuple(p[i] + direction[i] / n * size_m for i in range(3))  # type: ignore[assignment]
    since = len(flight.records)
    out = flight.step()
    assert _assert_held_by_a_guard(flight, since, {Guard.ESTIMATE_JUMP.value}) is out
    trip = next(e for e in out.events if e.code == Guard.ESTIMATE_JUMP.value)
    assert f"{size_m:.4g}"[:3] in trip.text  # the measured jump is named
    flight.run_for(5.0)
    assert all(r.out.reference is None for r in flight.records[since:])
    _assert_references_finite(flight)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(
    fly_s=st.floats(0.0, 20.0),
    component=st.integers(0, 5),
    value=st.sampled_from([math.nan, math.inf, -math.inf]),
)
def test_a_non_finite_estimate_holds_and_no_setpoint_is_non_finite(
    fly_s: float, component: int, value: float
) -> None:
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(fly_s)
    state = [*flight.vehicle.position_ned_m, *flight.vehicle.velocity_ned_m_s]
    state[component] = value
    flight.vehicle.position_ned_m = (state[0], state[1], state[2])
    flight.vehicle.velocity_ned_m_s = (state[3], state[4], state[5])
    since = len(flight.records)
    flight.step()
    _assert_held_by_a_guard(flight, since, {Guard.NON_FINITE.value})
    # A mission or a resume from that estimate is refused, and nothing non-finite is flown.
    flight.vehicle.position_ned_m = (state[0], state[1], state[2])  # the estimate stays bad
    flight.vehicle.velocity_ned_m_s = (state[3], state[4], state[5])
    flight.vehicle.apply = lambda out, dt_s: None  # type: ignore[method-assign]
    refused = flight.mission(_mission(mission_id="m-2"))
    assert refused.acks[0].result is AckResult.REFUSED
    assert "not finite" in (refused.acks[0].error or "")
    resumed = flight.command(CommandKind.RESUME, "r")
    assert resumed.acks[0].result is AckResult.REFUSED
    flight.run_for(2.0)
    _assert_references_finite(flight)


@settings(deadline=None, max_examples=25, suppress_health_check=[HealthCheck.too_slow])
@given(
    fly_s=st.floats(0.0, 10.0),
    direction=st.floats(0.0, 2.0 * math.pi),
    accel=st.floats(0.3, 19.0),
)
def test_a_vehicle_running_away_holds_before_it_gets_far(
    fly_s: float, direction: float, accel: float
) -> None:
    limits = PlausibilityLimits()
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(fly_s)
    since = len(flight.records)
    flight.vehicle.runaway_m_s2 = (accel * math.cos(direction), accel * math.sin(direction), 0.0)
    flight.run(lambda out: out.phase is Phase.FAILSAFE_HOLD, max_s=120.0)
    # The fence may catch a runaway first: a hold all the same.
    if _first_hold_code(flight, since) != "fence.breach":
        _assert_held_by_a_guard(flight, since, {Guard.OVER_SPEED.value, Guard.TRACKING_ERROR.value})
    # Held by the time it strays past the bound (one tick of slack at the fastest).
    last = [r.out.reference for r in flight.records if r.out.reference is not None][-1]
    assert last is not None
    strayed_m = math.dist(last.position_ned_m, flight.vehicle.position_ned_m)
    assert strayed_m <= limits.max_tracking_error_m + 1.0
    _assert_references_finite(flight)


@settings(deadline=None, max_examples=10, suppress_health_check=[HealthCheck.too_slow])
@given(climb_m_s=st.floats(0.2, 4.0), fly_s=st.floats(0.0, 10.0))
def test_climbing_over_the_ceiling_holds(climb_m_s: float, fly_s: float) -> None:
    flight = _flight(ceiling_m=40.0)
    fly_to_coverage(flight, _mission(altitude_m=38.0))
    flight.run_for(fly_s)
    since = len(flight.records)
    v = flight.vehicle.velocity_ned_m_s
    flight.vehicle.velocity_ned_m_s = (v[0], v[1], -climb_m_s)
    flight.vehicle.runaway_m_s2 = (0.0, 0.0, 0.0)
    flight.run(lambda out: out.phase is Phase.FAILSAFE_HOLD, max_s=60.0)
    expected = {Guard.CEILING.value, Guard.OVER_SPEED.value, Guard.TRACKING_ERROR.value}
    if _first_hold_code(flight, since) != "fence.breach":  # flying on straight out of the field
        out = _assert_held_by_a_guard(flight, since, expected)
        trip = next(e for e in out.events if e.code in GUARD_CODES)
        if trip.code == Guard.CEILING.value:
            assert "over the ceiling of 40 m" in trip.text
    assert -flight.vehicle.position_ned_m[2] <= 43.0 + climb_m_s * DT * 2
    _assert_references_finite(flight)


def test_a_reported_runaway_is_held_with_the_guard_and_value_named() -> None:
    """17.4 m/s against an 8 m/s limit: over_speed names both."""
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(3.0)
    since = len(flight.records)
    flight.vehicle.runaway_m_s2 = (15.0, 0.0, 0.0)
    flight.run(lambda out: out.phase is Phase.FAILSAFE_HOLD, max_s=10.0)
    out = _assert_held_by_a_guard(flight, since, {Guard.OVER_SPEED.value})
    text = next(e.text for e in out.events if e.code == Guard.OVER_SPEED.value)
    assert "over the limit 8.0 m/s + 3.0 m/s" in text


# --- missions refused --------------------------------------------------------------------


def test_a_mission_above_the_ceiling_is_refused_naming_value_and_limit() -> None:
    flight = _flight()
    out = flight.mission(_mission(altitude_m=999.0))
    assert out.acks[0].result is AckResult.REFUSED
    assert (
        out.acks[0].error == "mission altitude 999.0 m is above the ceiling of 120.0 m above home"
    )
    assert out.requests == () and out.phase is Phase.IDLE


def test_a_mission_far_from_the_vehicle_is_refused_naming_value_and_limit() -> None:
    flight = _flight()
    flight.vehicle.position_ned_m = (-1500.0, 0.0, 0.0)
    out = flight.mission(_mission())
    assert out.acks[0].result is AckResult.REFUSED
    assert "1505 m from the field (at most 1000 m)" in (out.acks[0].error or "")


def test_a_mission_after_an_estimate_jump_in_flight_is_refused() -> None:
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(2.0)
    p = flight.vehicle.position_ned_m
    flight.vehicle.position_ned_m = (p[0] + 3.7e10, p[1], p[2])
    flight.step()
    assert flight.executor.phase is Phase.FAILSAFE_HOLD
    out = flight.mission(_mission(mission_id="m-2"))
    assert out.acks[0].result is AckResult.REFUSED
    assert "from the field" in (out.acks[0].error or "")
    assert out.reference is None


@pytest.mark.parametrize("start_north_m", [-990.0, -400.0])
def test_transit_from_within_the_bound_and_takeoff_trip_no_guard(start_north_m: float) -> None:
    """The vehicle starts away from the field (within the bound): no far-from-mission hold."""
    flight = _flight()
    flight.vehicle.position_ned_m = (start_north_m + 5.0, 0.0, 0.0)
    out = flight.mission(_mission())
    assert out.acks[0].result is AckResult.ACCEPTED
    flight.until_phase(Phase.DONE, max_s=900.0)
    assert not GUARD_CODES & set(flight.event_codes())


def test_a_slower_mission_mid_line_brakes_without_an_over_speed_hold() -> None:
    flight = _flight()
    fly_to_coverage(flight, _mission())
    flight.run_for(8.0)  # at 8 m/s on the first line
    out = flight.mission(_mission(mission_id="m-2", v_max=2.0))
    assert out.acks[0].result is AckResult.ACCEPTED
    flight.until_phase(Phase.DONE, max_s=900.0)
    assert not GUARD_CODES & set(flight.event_codes())
