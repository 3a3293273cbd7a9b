"""A transit that stops hands over to the line once the vehicle is there (core/arrival.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_daemon.core.arrival import ArrivalPolicy
from onboard_daemon.core.executor import ExecutorConfig, ExecutorOutput, MissionExecutor
from onboard_daemon.core.phases import Phase
from tests.support.executor_harness import ZIGZAG, Flight, PerfectVehicle, zigzag_mission

LINE_START = ZIGZAG[0]


@dataclass
class LaggingVehicle(PerfectVehicle):
    """Follows the reference with a first-order lag of ``lag_s``, ``offset_m`` east of it."""

    lag_s: float = 0.5
    offset_m: float = 0.0

    def apply(self, out: ExecutorOutput, dt_s: float) -> None:
        before = self.position_ned_m
        super().apply(out, dt_s)  # modes, requests; in offboard it jumps onto the reference
        if out.reference is not None and self.flight_mode == "offboard":
            n, e, d = out.reference.position_ned_m
            k = 1.0 - math.exp(-dt_s / self.lag_s)
            self.position_ned_m = (
                before[0] + k * (n - before[0]),
                before[1] + k * (e + self.offset_m - before[1]),
                d,
            )


@dataclass
class DriftingVehicle(PerfectVehicle):
    """On its reference, but moving ``drift_m_s`` east of the reference's velocity."""

    drift_m_s: float = 0.2

    def apply(self, out: ExecutorOutput, dt_s: float) -> None:
        super().apply(out, dt_s)
        if out.reference is not None and self.flight_mode == "offboard":
            vn, ve, vd = out.reference.velocity_ned_m_s
            self.velocity_ned_m_s = (vn, ve + self.drift_m_s, vd)


def _fly(vehicle: PerfectVehicle) -> tuple[Flight, float]:
    """Fly to coverage; return the flight and how long the transit's reference stood at its end
    (the ticks it repeated itself, as a clamped leg does once its time is over)."""
    flight = Flight(MissionExecutor(ExecutorConfig(vehicle_id="uav-1")), vehicle, dt_s=0.02)
    flight.mission(zigzag_mission())
    flight.until_phase(Phase.TRANSIT, max_s=120.0)
    last, held = None, 0
    while True:
        out = flight.step()
        if out.phase is Phase.COVERAGE:
            return flight, held * flight.dt_s
        ref = out.reference
        assert ref is not None and flight.t_s < 300.0
        held += ref.position_ned_m == last
        last = ref.position_ned_m


def test_a_vehicle_that_tracks_exactly_starts_the_line_as_its_reference_arrives() -> None:
    _, waited_s = _fly(PerfectVehicle())
    assert waited_s == 0.0


def test_a_lagging_vehicle_starts_the_line_once_it_is_there() -> None:
    policy = ArrivalPolicy()
    flight, waited_s = _fly(LaggingVehicle(lag_s=0.5))
    # A 0.5 s lag is still tenths of a metre behind as its reference arrives: it hovers on.
    assert policy.window_s < waited_s < policy.timeout_s
    n, e, _ = flight.records[-2].out.reference.position_ned_m  # type: ignore[union-attr]
    assert math.dist((n, e), LINE_START) < 1e-6  # the reference waited at the line's start
    # When the line starts the vehicle is within the tolerance, and the line's reference starts
    # at its beginning, not as far along as the wait lasted.
    assert math.dist(flight.vehicle.position_ned_m[:2], LINE_START) <= policy.tolerance_m
    first = flight.records[-1].out.reference
    assert first is not None and math.dist(first.position_ned_m[:2], LINE_START) < 0.01


def test_a_vehicle_that_cannot_settle_starts_the_line_after_the_timeout() -> None:
    policy = ArrivalPolicy()
    _, waited_s = _fly(LaggingVehicle(lag_s=0.05, offset_m=0.3))
    assert abs(waited_s - policy.timeout_s) <= 0.02 + 1e-9


def test_a_vehicle_on_the_spot_but_still_drifting_waits_and_a_slight_drift_does_not() -> None:
    policy = ArrivalPolicy()
    _, waited_s = _fly(DriftingVehicle(drift_m_s=2.0 * policy.speed_tolerance_m_s))
    assert abs(waited_s - policy.timeout_s) <= 0.02 + 1e-9
    _, waited_s = _fly(DriftingVehicle(drift_m_s=0.5 * policy.speed_tolerance_m_s))
    assert waited_s == 0.0
