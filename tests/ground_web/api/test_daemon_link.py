"""The onboard daemon's own link client against the ground station: the two halves agree."""

from __future__ import annotations

import asyncio
import contextlib

from onboard_daemon.adapters.ground_link import GroundLink
from shared.messages import Ack, AckOf, AckResult, Command, EventLevel, Hello, Mission
from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, new_plan
from tests.support.bodies import event_body, hello_body


async def test_daemon_link_receives_and_acks_missions_and_commands(ground: Ground) -> None:
    held: list[Mission] = []
    commands: list[Command] = []

    def hello() -> Hello:
        return hello_body("uav1", VEHICLE_TOKEN, held[-1] if held else None, "link-test")

    def handle(body: Mission | Command) -> Ack:
        if isinstance(body, Mission):
            held.append(body)
            return Ack(of_type=AckOf.MISSION, ref_id=body.mission_id, version=body.version,
                       result=AckResult.ACCEPTED)  # fmt: skip
        commands.append(body)
        return Ack(of_type=AckOf.COMMAND, ref_id=body.command_id, result=AckResult.ACCEPTED)

    link = GroundLink(ground.ws_vehicle_url, hello, handle)
    task = asyncio.create_task(link.run())
    try:
        for _ in range(200):
            if link.connected:
                break
            await asyncio.sleep(0.05)
        assert link.connected
        async with ground.async_client() as api:
            plan = await new_plan(ground, api)
            response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan["id"]})
            assert response.status_code == 200, response.text
            assert held and held[-1].mission_id == response.json()["mission_id"]
            response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
            assert response.status_code == 200, response.text
            assert commands[-1].command_id == response.json()["command_id"]
            flight_id = (await api.get("/api/vehicles/uav1")).json()["flight_id"]
            # A vehicle event at error level is an alert: shown, acknowledged over REST, kept
            # in the flight record.
            link.send_event(
                event_body(
                    "uav1", "failsafe.battery", "battery critical: landing", EventLevel.ERROR
                )
            )
            for _ in range(200):
                alerts = (await api.get("/api/vehicles/uav1")).json()["alerts"]
                if alerts:
                    break
                await asyncio.sleep(0.05)
            (alert,) = alerts
            assert (alert["code"], alert["level"], alert["source"]) == (
                "failsafe.battery",
                "critical",
                "vehicle",
            )
            missing = await api.post("/api/vehicles/uav1/alerts/a-none/ack")
            assert missing.status_code == 404 and "no alert 'a-none'" in missing.text
            acked = await api.post(f"/api/vehicles/uav1/alerts/{alert['id']}/ack")
            assert acked.status_code == 200 and acked.json()[0]["state"] == "closed"
            assert (await api.get("/api/vehicles/uav1")).json()["alerts"] == []
            detail = (await api.get(f"/api/flights/{flight_id}")).json()
            assert [a["id"] for a in detail["alerts"]] == [alert["id"]]
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
