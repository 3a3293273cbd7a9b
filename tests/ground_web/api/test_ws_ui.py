"""``/ws/ui``: auth, the initial vehicle frames, live telemetry / mission frames, slow readers."""

from __future__ import annotations

import asyncio
import json
from typing import Any

from websockets.asyncio.client import ClientConnection, connect

from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, new_plan
from tests.support.scripted_daemon import DaemonScript, ScriptedDaemon


async def _next(ws: ClientConnection, kind: str, timeout_s: float = 10.0) -> dict[str, Any]:
    async def find() -> dict[str, Any]:
        while True:
            frame: dict[str, Any] = json.loads(await ws.recv())
            if frame["type"] == kind:
                return frame

    return await asyncio.wait_for(find(), timeout_s)


async def test_ui_requires_the_operator_token(ground: Ground) -> None:
    for url in (ground.ws_ui_url.split("?")[0], ground.ws_ui_url.replace("token=", "token=x")):
        async with connect(url, proxy=None) as ws:
            await ws.wait_closed()
            assert ws.close_code == 4401


async def test_ui_gets_vehicles_then_live_frames(ground: Ground) -> None:
    async with ground.async_client() as api:
        plan = await new_plan(ground, api)
        async with connect(ground.ws_ui_url, proxy=None) as ws:
            first = await _next(ws, "vehicle")
            assert first["vehicle"]["id"] == "uav1" and first["vehicle"]["connected"] is False
            script = DaemonScript(speed_m_s=10.0)
            async with ScriptedDaemon(ground.ws_vehicle_url, "uav1", VEHICLE_TOKEN, script) as d:
                await d.wait_connected()
                online = await _next(ws, "vehicle")
                assert online["vehicle"]["connected"] is True
                telemetry = await _next(ws, "telemetry")
                assert telemetry["vehicle_id"] == "uav1" and "lat" in telemetry["telemetry"]
                response = await api.post(
                    "/api/vehicles/uav1/mission", json={"plan_id": plan["id"]}
                )
                assert response.status_code == 200
                mission = await _next(ws, "mission")
                assert mission["plan"]["id"] == plan["id"]
                assert mission["mission"]["mission_id"] == response.json()["mission_id"]
                await api.post("/api/vehicles/uav1/commands", json={"kind": "abort"})
                event = await _next(ws, "event")
                assert event["event"]["code"] == "command.abort"


async def test_a_reader_that_never_reads_does_not_slow_the_link(ground: Ground) -> None:
    """A browser that stops reading: the vehicle link and REST keep working."""
    async with ground.async_client() as api:
        stalled = await connect(ground.ws_ui_url, proxy=None, max_queue=1)
        try:
            script = DaemonScript(telemetry_hz=200.0)
            async with ScriptedDaemon(ground.ws_vehicle_url, "uav1", VEHICLE_TOKEN, script) as d:
                await d.wait_connected()
                await asyncio.sleep(2.0)  # hundreds of frames for a reader that reads none
                response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
                assert response.status_code == 200, response.text
                vehicle = (await api.get("/api/vehicles/uav1")).json()
                assert vehicle["connected"] is True
        finally:
            await stalled.close()
