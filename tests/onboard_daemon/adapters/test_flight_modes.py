"""Every flight mode MAVSDK can report reaches the executor as a mode its takeover rule handles.

PX4's manual modes (the pilot flies with the sticks) must hand over and never be answered with a
Hold request; its autopilot modes are PX4's own choice and stand.
"""

from __future__ import annotations

import pytest
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavFlightMode

from onboard_daemon.adapters.mavsdk_vehicle import flight_mode_from_mavsdk
from onboard_daemon.core.executor import ExecutorConfig, MissionExecutor, RequestKind
from onboard_daemon.core.phases import Phase
from tests.support.executor_harness import (
    Flight,
    PerfectVehicle,
    fly_to_coverage,
    mission_from_ned,
)

# PX4's manual modes (docs.px4.io, "Flight Modes": the pilot's sticks command the vehicle).
PILOT_MAV_MODES = {
    MavFlightMode.MANUAL,
    MavFlightMode.ALTCTL,
    MavFlightMode.POSCTL,
    MavFlightMode.ACRO,
    MavFlightMode.STABILIZED,
    MavFlightMode.RATTITUDE,
}
ZIGZAG = [(10.0, 0.0), (60.0, 0.0), (60.0, 6.0), (10.0, 6.0)]


def _flight() -> Flight:
    return Flight(MissionExecutor(ExecutorConfig(vehicle_id="uav-1")), PerfectVehicle(), dt_s=0.02)


def test_every_mavsdk_mode_has_its_own_core_mode() -> None:
    mapped = {mav: flight_mode_from_mavsdk(mav) for mav in MavFlightMode}
    assert len(set(mapped.values())) == len(mapped), mapped  # no two MAVSDK modes merged
    for mav, mode in mapped.items():
        assert (mode.value == "unknown") == (mav is MavFlightMode.UNKNOWN), (mav, mode)
        assert mode.pilot_flying == (mav in PILOT_MAV_MODES), (mav, mode)


@pytest.mark.parametrize(
    "mav", sorted(PILOT_MAV_MODES, key=lambda m: m.value), ids=lambda m: m.name
)
def test_a_pilot_mode_while_offboard_is_pending_hands_over_without_hold(
    mav: MavFlightMode,
) -> None:
    flight = _flight()
    flight.vehicle.pilot_takes_off()
    flight.vehicle.obey_offboard = False  # the pilot's switch wins over the offboard request
    flight.mission(mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    assert flight.executor.phase is Phase.TRANSIT
    flight.vehicle.flight_mode = flight_mode_from_mavsdk(mav)
    flight.run_for(10.0)  # past the offboard timeout
    assert flight.executor.phase is Phase.PILOT_CONTROL
    kinds = [r.kind for r in flight.vehicle.requests]
    assert RequestKind.HOLD not in kinds, kinds
    assert "pilot.takeover" in flight.event_codes()


@pytest.mark.parametrize("mav", list(MavFlightMode), ids=lambda m: m.name)
def test_leaving_offboard_for_any_mavsdk_mode_never_requests_a_hold(mav: MavFlightMode) -> None:
    if mav is MavFlightMode.OFFBOARD:
        pytest.skip("not leaving offboard")
    flight = _flight()
    fly_to_coverage(flight, mission_from_ned(ZIGZAG, start_behaviour="arm_and_takeoff"))
    before = len(flight.vehicle.requests)
    flight.vehicle.flight_mode = flight_mode_from_mavsdk(mav)
    flight.run_for(5.0)
    expected = Phase.PILOT_CONTROL if mav in PILOT_MAV_MODES else Phase.FAILSAFE_HOLD
    assert flight.executor.phase is expected
    assert flight.vehicle.requests[before:] == []  # whoever flies it now, it is not fought
