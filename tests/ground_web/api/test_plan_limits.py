"""Planning is bounded: a complexity limit, a CPU-time limit, cancellation, clean shutdown.

Over real sockets on 127.0.0.1; no assertion on wall-clock time: each test checks the behaviour
that keeps the event loop free (``benchmarks/ground_load.py`` measures the times).
"""

from __future__ import annotations

import asyncio
import json
import os
from pathlib import Path

import httpx
import pytest

from ground_web.planning import MAX_BOUNDARY_CROSSINGS
from tests.ground_web.api.conftest import Ground, make_settings, upload_fence
from tests.support.load import jagged_fence_geojson

# Plans for over a second of CPU within the complexity bound (about 4,500 crossings at 5 m).
HEAVY_FENCE = jagged_fence_geojson(500, 300.0)


def _upload(ground: Ground, feature: dict[str, object]) -> str:
    response = ground.client().post(
        "/api/fences",
        files={"file": ("jagged.geojson", json.dumps(feature).encode(), "application/geo+json")},
    )
    assert response.status_code == 201, response.text
    fence_id: str = response.json()["id"]
    return fence_id


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


# -- planning --------------------------------------------------------------------------------


async def test_fence_beyond_the_complexity_bound_is_refused_with_422(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    fence_id = await asyncio.to_thread(_upload, ground, jagged_fence_geojson(19_000, 300.0))
    response = await api.post("/api/plans", json={"fence_id": fence_id, "width_m": 5.0})
    assert response.status_code == 422
    detail = response.json()["detail"]
    assert "too complex" in detail and str(MAX_BOUNDARY_CROSSINGS) in detail
    assert "19000 vertices" in detail and "simplify" in detail
    assert ground.store.count("plans") == 0


async def test_plan_over_the_cpu_limit_is_stopped_and_refused(tmp_path: Path) -> None:
    g = Ground(tmp_path, make_settings(tmp_path, plan_cpu_limit_s=1, plan_workers=1))
    await asyncio.to_thread(g.start)
    try:
        heavy = await asyncio.to_thread(_upload, g, HEAVY_FENCE)
        async with g.async_client() as api:
            response = await api.post("/api/plans", json={"fence_id": heavy, "width_m": 5.0})
            assert response.status_code == 422, response.text
            assert "CPU-time limit of 1 s" in response.json()["detail"]
            assert g.store.count("plans") == 0
            # The pool recovers: the next plan is planned and stored.
            fence = await asyncio.to_thread(upload_fence, g.client())
            response = await api.post("/api/plans", json={"fence_id": fence["id"], "width_m": 20.0})
            assert response.status_code == 201, response.text
            assert g.store.count("plans") == 1
    finally:
        await asyncio.to_thread(g.stop)


async def test_abandoned_plan_is_stopped_and_not_stored(ground: Ground) -> None:
    assert ground.server is not None
    pool = ground.server.app.state.plan_pool
    heavy = await asyncio.to_thread(_upload, ground, HEAVY_FENCE)
    fence = await asyncio.to_thread(upload_fence, ground.client())
    async with ground.async_client() as api:
        # Warm the pool, so that the abandoned plan is certainly running when the client goes.
        response = await api.post("/api/plans", json={"fence_id": fence["id"], "width_m": 20.0})
        assert response.status_code == 201
        (worker,) = pool.pids()
    async with ground.async_client() as impatient:
        with pytest.raises(httpx.ReadTimeout):
            await impatient.post(
                "/api/plans", json={"fence_id": heavy, "width_m": 5.0}, timeout=1.0
            )
    for _ in range(200):  # bounded: the disconnect is noticed at once
        if pool.killed == 1:
            break
        await asyncio.sleep(0.05)
    assert pool.killed == 1 and not _alive(worker)
    assert ground.store.count("plans") == 1  # only the first


async def test_stopping_the_server_ends_the_planning_workers(tmp_path: Path) -> None:
    g = Ground(tmp_path, make_settings(tmp_path))
    await asyncio.to_thread(g.start)
    try:
        fence = await asyncio.to_thread(upload_fence, g.client())
        async with g.async_client() as api:
            for _ in range(2):
                body = {"fence_id": fence["id"], "width_m": 20.0}
                assert (await api.post("/api/plans", json=body)).status_code == 201
        assert g.server is not None
        pids = g.server.app.state.plan_pool.pids()
        assert pids and all(_alive(pid) for pid in pids)
    finally:
        await asyncio.to_thread(g.stop)
    assert not any(_alive(pid) for pid in pids)
