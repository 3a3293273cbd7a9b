"""The real MAVSDK (asyncio API) flies the simulated PX4 vehicle over 127.0.0.1."""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any, TypeVar

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, System
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.action import ActionError
from mavsdk.plugins.offboard import AccelerationNed, OffboardError
from mavsdk.plugins.telemetry import FlightMode

from tests.support.sim import RunningSim, running_sim

pytestmark = [pytest.mark.system, pytest.mark.timeout(120)]

T = TypeVar("T")


async def first(stream: AsyncIterator[T], pred: Callable[[T], bool], timeout_s: float) -> T:
    """The first item of a MAVSDK subscription that satisfies ``pred`` (then unsubscribe)."""
    try:
        async with asyncio.timeout(timeout_s):
            async for item in stream:
                if pred(item):
                    return item
    finally:
        await stream.aclose()  # type: ignore[attr-defined]
    raise AssertionError("subscription ended")


class Drone:
    """The MAVSDK plugins of one connected system."""

    def __init__(self, system: System) -> None:
        self.system = system
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)

    async def wait_healthy(self) -> None:
        await first(
            self.telemetry.subscribe_health(),
            lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
            15.0,
        )

    async def relative_altitude_m(self) -> float:
        pos = await first(self.telemetry.subscribe_position(), lambda _: True, 5.0)
        return float(pos.relative_altitude_m)

    async def take_off(self, altitude_m: float) -> None:
        await self.action.set_takeoff_altitude(altitude_m)
        await self.action.arm()
        await self.action.takeoff()
        await first(
            self.telemetry.subscribe_position(),
            lambda p: p.relative_altitude_m > altitude_m - 0.3,
            30.0,
        )
        await first(self.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 10.0)


@asynccontextmanager
async def connected(sim: RunningSim) -> AsyncIterator[Drone]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(sim.mavlink_url)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "no autopilot discovered"
        yield Drone(system)


def truth(sim: RunningSim) -> dict[str, Any]:
    return sim.control.status()


async def test_mavsdk_arms_takes_off_flies_offboard_acceleration_holds_and_lands() -> None:
    with running_sim("--hover-thrust-error", "0.01") as sim:
        async with connected(sim) as drone:
            await drone.wait_healthy()
            assert await drone.action.get_takeoff_altitude() == pytest.approx(2.5)
            await drone.take_off(5.0)
            start = truth(sim)["position_ned_m"]
            assert -start[2] == pytest.approx(5.0, abs=0.6)

            # Offboard with acceleration setpoints: a PD loop on MAVSDK's own telemetry that
            # flies 8 m north and stops, the way the mission daemon closes its loop.
            await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
            await drone.offboard.start()
            assert await drone.offboard.is_active()
            goal_n, goal_d = start[0] + 8.0, start[2]
            loop = asyncio.get_running_loop()
            t_end = loop.time() + 12.0
            stream = drone.telemetry.subscribe_position_velocity_ned()
            try:
                async for pv in stream:
                    p, v = pv.position, pv.velocity
                    an = 1.2 * (goal_n - p.north_m) - 2.0 * v.north_m_s
                    ae = -1.2 * p.east_m - 2.0 * v.east_m_s
                    ad = 2.0 * (goal_d - p.down_m) - 2.5 * v.down_m_s
                    an = max(-3.0, min(3.0, an))
                    await drone.offboard.set_acceleration_ned(AccelerationNed(an, ae, ad))
                    if loop.time() > t_end:
                        break
            finally:
                await stream.aclose()
            flown = truth(sim)
            assert flown["mode"] == "OFFBOARD"
            assert flown["position_ned_m"][0] - start[0] == pytest.approx(8.0, abs=1.0)
            assert flown["position_ned_m"][2] == pytest.approx(goal_d, abs=1.0)

            await drone.offboard.stop()  # MAVSDK switches to Hold
            await first(
                drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5.0
            )
            held_a = truth(sim)["position_ned_m"]
            await asyncio.sleep(2.0)
            held_b = truth(sim)["position_ned_m"]
            assert math.dist(held_a, held_b) < 1.0

            await drone.action.land()
            await first(drone.telemetry.subscribe_in_air(), lambda in_air: not in_air, 30.0)
            await first(drone.telemetry.subscribe_armed(), lambda armed: not armed, 10.0)
        rows = sim.read_log()
        assert rows, "no ground truth logged"
        assert float(rows[-1]["down_m"]) == pytest.approx(0.0, abs=0.05)
        assert max(-float(r["down_m"]) for r in rows) > 4.5
        assert {"HOLD", "TAKEOFF", "OFFBOARD", "LAND"} <= {r["mode"] for r in rows}


async def test_mavsdk_sees_offboard_refusal_withheld_acks_and_pilot_takeover() -> None:
    with running_sim() as sim:
        async with connected(sim) as drone:
            await drone.wait_healthy()
            # Parameters round-trip through PX4's bytewise encoding (INT32 and REAL32).
            await drone.param.set_param_int("COM_OBL_RC_ACT", 5)
            assert await drone.param.get_param_int("COM_OBL_RC_ACT") == 5
            assert await drone.param.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)

            await drone.take_off(3.0)
            # goto_location: Hold, then DO_REPOSITION (COMMAND_INT) to a point 6 m north.
            here = await first(drone.telemetry.subscribe_position(), lambda _: True, 5.0)
            north_deg = 6.0 / 111_200.0
            await drone.action.goto_location(
                here.latitude_deg + north_deg, here.longitude_deg, here.absolute_altitude_m, 0.0
            )
            start_n = truth(sim)["position_ned_m"][0]
            await first(
                drone.telemetry.subscribe_position_velocity_ned(),
                lambda pv: (
                    abs(pv.position.north_m - start_n - 6.0) < 0.5
                    and abs(pv.velocity.north_m_s) < 0.2
                ),
                20.0,
            )
            assert truth(sim)["position_ned_m"][0] - start_n == pytest.approx(6.0, abs=1.0)
            assert truth(sim)["mode"] == "HOLD"
            assert sim.control.request({"op": "reject_offboard"})["ok"]
            await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
            with pytest.raises(OffboardError):
                await drone.offboard.start()
            assert truth(sim)["mode"] == "HOLD"
            sim.control.request({"op": "reject_offboard", "enabled": False})
            await drone.offboard.start()
            assert truth(sim)["mode"] == "OFFBOARD"

            sim.control.request({"op": "pilot_takeover"})
            await first(
                drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.POSCTL, 5.0
            )
            await drone.offboard.stop()

            # Acks withheld: the command still runs, MAVSDK times out waiting for the ack.
            sim.control.request({"op": "withhold_acks"})
            with pytest.raises(ActionError):
                await drone.action.land()
            assert truth(sim)["mode"] == "LAND"
            sim.control.request({"op": "clear"})
            await first(drone.telemetry.subscribe_armed(), lambda armed: not armed, 30.0)


async def test_mavsdk_sees_offboard_loss_failsafe_gps_loss_and_low_battery() -> None:
    with running_sim() as sim:
        async with connected(sim) as drone:
            await drone.wait_healthy()
            await drone.param.set_param_int("COM_OBL_RC_ACT", 5)  # Hold
            await drone.take_off(3.0)
            await drone.offboard.set_acceleration_ned(AccelerationNed(0.0, 0.0, 0.0))
            await drone.offboard.start()
            altitude_before = -truth(sim)["position_ned_m"][2]

            # Every packet lost for longer than COM_OF_LOSS_T (1 s): no setpoints arrive.
            sim.control.request({"op": "link", "loss": 1.0})
            await asyncio.sleep(2.0)
            sim.control.request({"op": "clear"})
            assert truth(sim)["mode"] == "HOLD"
            await first(
                drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5.0
            )
            assert -truth(sim)["position_ned_m"][2] == pytest.approx(altitude_before, abs=1.0)
            await drone.offboard.stop()

            sim.control.request({"op": "low_battery", "fraction": 0.12})
            battery = await first(
                drone.telemetry.subscribe_battery(), lambda b: b.remaining_percent < 50.0, 5.0
            )
            assert battery.remaining_percent == pytest.approx(12.0)

            sim.control.request({"op": "gps_loss"})
            health = await first(
                drone.telemetry.subscribe_health(), lambda h: not h.is_global_position_ok, 5.0
            )
            assert not health.is_armable
            await first(
                drone.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND, 5.0
            )
            await first(drone.telemetry.subscribe_in_air(), lambda in_air: not in_air, 30.0)


async def test_mavsdk_reports_every_manual_mode_the_pilot_selects() -> None:
    with running_sim() as sim:
        async with connected(sim) as drone:
            await drone.wait_healthy()
            await drone.take_off(3.0)
            for name in ("manual", "stabilized", "acro", "rattitude", "altctl", "posctl"):
                assert sim.control.request({"op": "pilot_takeover", "mode": name})["ok"]
                expected = FlightMode[name.upper()]
                await first(
                    drone.telemetry.subscribe_flight_mode(), lambda m, e=expected: m == e, 5.0
                )
            await drone.action.land()
            await first(drone.telemetry.subscribe_armed(), lambda armed: not armed, 30.0)
