"""Vehicle link tokens: rotate, revoke, and tokens that leave the environment, over real sockets."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path

import httpx

from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, make_settings
from tests.support.scripted_daemon import ScriptedDaemon


async def _refused(ground: Ground, vehicle_id: str, token: str) -> bool:
    daemon = ScriptedDaemon(ground.ws_vehicle_url, vehicle_id, token)
    async with daemon:
        await daemon.wait_for(lambda: len(daemon.close_codes) >= 1 or daemon.welcomes >= 1)
    return daemon.welcomes == 0 and daemon.close_codes[0] == 4401


@contextlib.asynccontextmanager
async def _linked(ground: Ground, vehicle_id: str, token: str) -> AsyncIterator[ScriptedDaemon]:
    """A scripted vehicle of ``vehicle_id``, connected and welcomed."""
    async with ScriptedDaemon(ground.ws_vehicle_url, vehicle_id, token) as daemon:
        await daemon.wait_connected()
        yield daemon


async def _welcomed(ground: Ground, vehicle_id: str, token: str) -> bool:
    async with _linked(ground, vehicle_id, token) as daemon:
        return daemon.welcomes >= 1


async def _restart_with_tokens(ground: Ground, tokens: dict[str, str]) -> None:
    """Restart the station as if its environment now held the vehicle tokens ``tokens``."""
    ground.settings = make_settings(ground.data_dir, vehicle_tokens=tokens)
    await asyncio.to_thread(ground.restart)


async def test_rotate_closes_the_link_and_only_the_new_token_works(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    async with _linked(ground, "uav1", VEHICLE_TOKEN) as daemon:
        response = await api.post("/api/vehicles/uav1/token")
        assert response.status_code == 201, response.text
        new_token = response.json()["token"]
        assert len(new_token) >= 16 and new_token != VEHICLE_TOKEN
        await daemon.wait_for(lambda: 4401 in daemon.close_codes)
    assert await _refused(ground, "uav1", VEHICLE_TOKEN)
    assert await _welcomed(ground, "uav1", new_token)
    assert (await api.post("/api/vehicles/nope/token")).status_code == 404


async def test_revoke_closes_the_link_and_refuses_every_token(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    async with _linked(ground, "uav1", VEHICLE_TOKEN) as daemon:
        assert (await api.delete("/api/vehicles/uav1/token")).status_code == 204
        await daemon.wait_for(lambda: 4401 in daemon.close_codes)
    assert await _refused(ground, "uav1", VEHICLE_TOKEN)
    # The vehicle stays registered (its flights stay), and a rotation lets it back in.
    assert (await api.get("/api/vehicles/uav1")).status_code == 200
    token = (await api.post("/api/vehicles/uav1/token")).json()["token"]
    assert await _welcomed(ground, "uav1", token)
    assert (await api.delete("/api/vehicles/nope/token")).status_code == 404
    assert (
        await api.delete("/api/vehicles/uav1/token", headers={"authorization": ""})
    ).status_code == 401


async def test_a_token_removed_from_the_environment_is_revoked_at_restart(tmp_path: Path) -> None:
    env_token = "token-from-the-environment-0123"
    ground = Ground(
        tmp_path, make_settings(tmp_path, vehicle_tokens={"uav1": VEHICLE_TOKEN, "uav9": env_token})
    )
    await asyncio.to_thread(ground.start)
    try:
        assert await _welcomed(ground, "uav9", env_token)
        await _restart_with_tokens(ground, {"uav1": VEHICLE_TOKEN})
        assert await _refused(ground, "uav9", env_token)
        assert await _welcomed(ground, "uav1", VEHICLE_TOKEN)
    finally:
        await asyncio.to_thread(ground.stop)


async def test_a_rotated_environment_token_stays_rotated_at_restart(tmp_path: Path) -> None:
    ground = Ground(tmp_path, make_settings(tmp_path))
    await asyncio.to_thread(ground.start)
    try:
        async with ground.async_client() as api:
            new_token = (await api.post("/api/vehicles/uav1/token")).json()["token"]
        await asyncio.to_thread(ground.restart)  # the environment still holds the old token
        assert await _refused(ground, "uav1", VEHICLE_TOKEN)
        assert await _welcomed(ground, "uav1", new_token)
        # A new token in the environment is the operator's latest word: it applies.
        changed = "a-changed-environment-token-0123"
        await _restart_with_tokens(ground, {"uav1": changed})
        assert await _welcomed(ground, "uav1", changed)
        assert await _refused(ground, "uav1", new_token)
    finally:
        await asyncio.to_thread(ground.stop)
