"""Request lifetimes over real sockets: the real app on 127.0.0.1 and the scripted vehicle.

The scenario these guard against: the daemon freezes (a hung process, a half-open radio link),
the operator's mission and abort time out, and minutes later a restarted daemon must not be
handed the old "fly" by the ground station.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from shared.messages import Command, Mission
from tests.ground_web.api.conftest import (
    VEHICLE_TOKEN,
    Ground,
    make_settings,
    new_plan,
)
from tests.support.scripted_daemon import DaemonScript, ScriptedDaemon

LIFETIME_S = 1.5


@pytest.fixture
async def ground(tmp_path: Path) -> AsyncIterator[Ground]:
    """The station of these tests: requests live ``LIFETIME_S``, acks are waited for 0.4 s."""
    ground = Ground(
        tmp_path,
        make_settings(
            tmp_path, ack_timeout_s=0.4, mission_ttl_s=LIFETIME_S, command_ttl_s=LIFETIME_S
        ),
    )
    await asyncio.to_thread(ground.start)
    yield ground
    await asyncio.to_thread(ground.stop)


def _daemon(ground: Ground, **script: object) -> ScriptedDaemon:
    return ScriptedDaemon(ground.ws_vehicle_url, "uav1", VEHICLE_TOKEN, DaemonScript(**script))  # type: ignore[arg-type]


@contextlib.asynccontextmanager
async def _linked(ground: Ground, **script: object) -> AsyncIterator[ScriptedDaemon]:
    """The scripted ``uav1``, connected and welcomed."""
    async with _daemon(ground, **script) as daemon:
        await daemon.wait_connected()
        yield daemon


async def _plan_id(ground: Ground, api: httpx.AsyncClient) -> str:
    plan_id: str = (await new_plan(ground, api))["id"]
    return plan_id


async def _until_withdrawn(api: httpx.AsyncClient, count: int) -> dict[str, Any]:
    for _ in range(200):  # bounded: 10 s
        vehicle = (await api.get("/api/vehicles/uav1")).json()
        if not vehicle["queue"] and len(vehicle["withdrawn"]) >= count:
            return vehicle  # type: ignore[no-any-return]
        await asyncio.sleep(0.05)
    raise AssertionError(f"not withdrawn in time: {vehicle}")


async def test_frozen_daemon_restarted_after_the_lifetime_flies_nothing(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    plan_id = await _plan_id(ground, api)
    async with _linked(ground, ignore_missions=1000, ignore_commands=True) as frozen:
        response = await api.post(
            "/api/vehicles/uav1/mission",
            json={"plan_id": plan_id, "start_behaviour": "arm_and_takeoff"},
        )
        assert response.status_code == 504, response.text
        detail = response.json()["detail"]
        assert "withdrawn at" in detail and "DELETE /api/vehicles/uav1/mission" in detail
        abort = await api.post("/api/vehicles/uav1/commands", json={"kind": "abort"})
        assert abort.status_code == 504, abort.text
        assert "withdrawn at" in abort.json()["detail"]
        # The abort superseded the mission: it is no longer offered, the abort is.
        queue = (await api.get("/api/vehicles/uav1")).json()["queue"]
        assert [item["kind"] for item in queue] == ["command"]
        assert queue[0]["command"] == "abort"
        vehicle = await _until_withdrawn(api, 2)
    reasons = [item["reason"] for item in vehicle["withdrawn"]]
    assert any("superseded by abort" in r for r in reasons), reasons
    assert any("lifetime" in r for r in reasons), reasons
    sent = [type(b).__name__ for b in frozen.received]
    assert "Mission" in sent and "Command" in sent

    # The daemon restarts with nothing stored: the ground must hand it nothing to fly.
    async with _linked(ground) as restarted:
        await asyncio.sleep(1.0)  # five resend intervals
        assert restarted.mission is None
        assert not [b for b in restarted.received if isinstance(b, Mission | Command)]
    assert (await api.get("/api/vehicles/uav1")).json()["mission"] is None


async def test_nothing_is_resent_after_a_ground_restart_past_the_lifetime(ground: Ground) -> None:
    async with ground.async_client() as api:
        plan_id = await _plan_id(ground, api)
        async with _linked(ground, ignore_missions=1000):
            response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
            assert response.status_code == 504
    await asyncio.to_thread(ground.stop)
    await asyncio.sleep(LIFETIME_S + 0.2)
    await asyncio.to_thread(ground.start)
    async with ground.async_client() as api:
        vehicle = (await api.get("/api/vehicles/uav1")).json()
        assert vehicle["mission"] is None and vehicle["queue"] == []
        assert "ground station was down" in vehicle["withdrawn"][0]["reason"]
        async with _linked(ground) as fresh:
            await asyncio.sleep(1.0)
            assert fresh.mission is None and not fresh.received


async def test_an_unanswered_command_stays_queued_and_can_be_cancelled(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    async with _linked(ground, ignore_commands=True) as daemon:
        response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
        assert response.status_code == 504
        queue = (await api.get("/api/vehicles/uav1")).json()["queue"]
        assert [item["command"] for item in queue] == ["pause"]
        command_id = queue[0]["id"]
        response = await api.delete(f"/api/vehicles/uav1/commands/{command_id}")
        assert response.status_code == 200, response.text
        assert response.json()["state"] == "cancelled"
        again = await api.delete(f"/api/vehicles/uav1/commands/{command_id}")
        assert again.status_code == 409 and "cancelled" in again.json()["detail"]
        nothing = await api.delete("/api/vehicles/uav1/mission")
        assert nothing.status_code == 409 and "no mission" in nothing.json()["detail"]
        copies = len(daemon.received)
        await asyncio.sleep(0.6)  # three resend intervals
        assert len(daemon.received) == copies


async def test_a_mission_waits_for_the_vehicles_home_and_is_sent_when_ready(
    tmp_path: Path,
) -> None:
    ground = Ground(tmp_path, make_settings(tmp_path, ack_timeout_s=0.4, mission_ttl_s=30.0))
    await asyncio.to_thread(ground.start)
    try:
        async with ground.async_client() as api:
            plan_id = await _plan_id(ground, api)
            waiting = "waiting for the vehicle's home: its position is not known yet"
            async with _linked(ground, not_ready=waiting) as daemon:
                response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
                assert response.status_code == 504, response.text
                assert waiting in response.json()["detail"]
                (queued,) = (await api.get("/api/vehicles/uav1")).json()["queue"]
                assert queued["state"] == "waiting" and queued["note"] == waiting
                daemon.script.not_ready = None  # the home is known now
                await daemon.wait_for(lambda: daemon.mission is not None)
                for _ in range(100):  # bounded: 5 s
                    vehicle = (await api.get("/api/vehicles/uav1")).json()
                    if vehicle["mission"]["acked"]:
                        break
                    await asyncio.sleep(0.05)
                assert vehicle["mission"]["acked"] and vehicle["queue"] == []
    finally:
        await asyncio.to_thread(ground.stop)


async def test_the_real_daemon_restarted_after_a_freeze_does_not_arm(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    """Frozen vehicle, 504s, lifetime over; then the real daemon (fake vehicle) connects."""
    from onboard_daemon.adapters.fake_vehicle import FakeVehicle
    from onboard_daemon.daemon import Daemon
    from onboard_daemon.settings import load_settings

    plan_id = await _plan_id(ground, api)
    async with _linked(ground, ignore_missions=1000):
        response = await api.post(
            "/api/vehicles/uav1/mission",
            json={"plan_id": plan_id, "start_behaviour": "arm_and_takeoff"},
        )
        assert response.status_code == 504
    await asyncio.sleep(LIFETIME_S)
    settings = load_settings(
        ground_url=ground.ws_vehicle_url,
        vehicle_token=VEHICLE_TOKEN,
        vehicle_id="uav1",
        state_dir=ground.data_dir / "daemon-state",
        reconnect_initial_s=0.05,
        reconnect_max_s=0.2,
        setpoint_timeout_s=0.5,
        telemetry_timeout_s=0.6,
    )
    vehicle = FakeVehicle()
    daemon = Daemon(settings, vehicle)
    task = asyncio.create_task(daemon.run())
    try:
        for _ in range(200):  # bounded: 10 s
            if daemon.link.connected and daemon.restored.is_set():
                break
            await asyncio.sleep(0.05)
        assert daemon.link.connected
        await asyncio.sleep(1.0)  # five resend intervals
        assert daemon.executor.mission_id is None and vehicle.setpoint_count == 0
        assert not vehicle.telemetry.snapshot().armed
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
    assert (await api.get("/api/vehicles/uav1")).json()["mission"] is None
