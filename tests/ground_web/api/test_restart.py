"""Restarting the service keeps fences, plans, vehicles, missions and flights."""

from __future__ import annotations

import asyncio

from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, upload_fence
from tests.support.scripted_daemon import DaemonScript, ScriptedDaemon


async def test_restart_keeps_everything_and_sends_nothing_old(ground: Ground) -> None:
    fence = await asyncio.to_thread(upload_fence, ground.client())
    async with ground.async_client() as api:
        plan = (
            await api.post("/api/plans", json={"fence_id": fence["id"], "width_m": 20.0})
        ).json()
        script = DaemonScript(speed_m_s=5.0)
        async with ScriptedDaemon(ground.ws_vehicle_url, "uav1", VEHICLE_TOKEN, script) as d:
            await d.wait_connected()
            started = (
                await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan["id"]})
            ).json()
            await d.wait_for(lambda: d._s_m > 5.0)
    await asyncio.to_thread(ground.restart)
    async with ground.async_client() as api:
        assert (await api.get(f"/api/fences/{fence['id']}")).json()["id"] == fence["id"]
        assert (await api.get(f"/api/plans/{plan['id']}")).json() == plan
        vehicle = (await api.get("/api/vehicles/uav1")).json()
        assert vehicle["connected"] is False
        assert vehicle["mission"] == {
            "id": started["mission_id"],
            "version": 1,
            "plan_id": plan["id"],
            "acked": True,
        }
        assert vehicle["flight_id"] == started["flight_id"]
        flight = (await api.get(f"/api/flights/{started['flight_id']}")).json()
        assert flight["ended_at"] is None and flight["stats"]["samples"] >= 1

        # A vehicle that lost its mission while the ground was down is not sent the old one
        # again: an acknowledged mission flies only once.
        fresh = ScriptedDaemon(ground.ws_vehicle_url, "uav1", VEHICLE_TOKEN)
        async with fresh:
            await fresh.wait_connected()
            await asyncio.sleep(0.5)  # more than two resend intervals
            assert fresh.mission is None and not fresh.received
