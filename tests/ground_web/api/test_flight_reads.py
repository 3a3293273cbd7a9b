"""Long flights are read, thinned and exported without stalling the event loop.

Over real sockets on 127.0.0.1; no assertion on wall-clock time: each test checks the behaviour
that keeps the event loop free (``benchmarks/ground_load.py`` measures the times).
"""

from __future__ import annotations

import asyncio
import csv
import io
import json
from collections.abc import Iterator

import httpx
import pytest

from ground_web.api.routes_flights import DEFAULT_MAX_POINTS, _feature_bytes
from ground_web.flight_report import TrackPoint, track_geojson
from tests.ground_web.api.conftest import Ground
from tests.support.load import add_long_flight

# -- long flights ----------------------------------------------------------------------------


@pytest.fixture
def long_flight(ground: Ground) -> Iterator[tuple[str, int]]:
    samples = 60_000
    yield add_long_flight(ground.store, samples), samples


async def test_long_flight_is_thinned_for_the_views_with_statistics_of_every_sample(
    ground: Ground, api: httpx.AsyncClient, long_flight: tuple[str, int]
) -> None:
    flight_id, samples = long_flight
    body = (await api.get(f"/api/flights/{flight_id}")).json()
    coords = body["flown_track"]["geometry"]["coordinates"]
    assert len(coords) <= DEFAULT_MAX_POINTS < samples
    assert body["flown_track"]["properties"]["samples"] == samples
    assert body["stats"]["samples"] == samples
    assert body["stats"]["max_path_deviation_m"] == pytest.approx(0.5, abs=0.05)
    # Full resolution on request, and in the download.
    full = (await api.get(f"/api/flights/{flight_id}?max_points={samples}")).json()
    assert len(full["flown_track"]["geometry"]["coordinates"]) == samples
    geojson = (await api.get(f"/api/flights/{flight_id}/track.geojson")).json()
    assert len(geojson["geometry"]["coordinates"]) == samples
    assert (await api.get(f"/api/flights/{flight_id}?max_points=1")).status_code == 422


async def test_track_csv_is_streamed_in_order_at_full_resolution(
    ground: Ground, api: httpx.AsyncClient, long_flight: tuple[str, int]
) -> None:
    flight_id, samples = long_flight
    async with api.stream("GET", f"/api/flights/{flight_id}/track.csv") as response:
        assert response.status_code == 200
        assert "content-length" not in response.headers  # sent page by page
        text = (await response.aread()).decode()
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == samples
    times = [float(r["t_s"]) for r in rows]
    assert times == sorted(times) and len(set(times)) == samples
    thinned = (await api.get(f"/api/flights/{flight_id}/track.csv?max_points=100")).text
    assert 2 <= len(thinned.splitlines()) - 1 <= 100


@pytest.mark.parametrize("read", ["flight", "track.geojson", "plot.png"])
async def test_the_loop_answers_others_while_a_long_flight_is_read(
    ground: Ground, long_flight: tuple[str, int], read: str
) -> None:
    """Other requests are answered while the whole track is read and processed.

    Counted, not timed: how many /healthz round trips complete before the heavy answer's
    headers arrive. With the work on the event loop, one or two can (those that reach the
    server before the heavy request); with it in a thread, dozens.
    """
    flight_id, samples = long_flight
    path = {
        "flight": f"/api/flights/{flight_id}?max_points={samples}",
        "track.geojson": f"/api/flights/{flight_id}/track.geojson",
        "plot.png": f"/api/flights/{flight_id}/plot.png",
    }[read]
    started = asyncio.Event()
    async with ground.async_client() as heavy_client, ground.async_client() as client:
        for c in (heavy_client, client):  # both connections open, so both start at once
            assert (await c.get("/healthz")).status_code == 200

        async def heavy() -> None:
            async with heavy_client.stream("GET", path) as response:
                started.set()
                assert response.status_code == 200
                await response.aread()

        task = asyncio.create_task(heavy())
        answered = 0
        for _ in range(10_000):  # bounded; ends when the heavy answer starts
            if started.is_set():
                break
            assert (await client.get("/healthz")).status_code == 200
            answered += 1
        await task
    assert answered >= 10, f"only {answered} requests answered while {read} was prepared"


@pytest.mark.parametrize("samples", [0, 1, 4999, 5000, 12_345])
@pytest.mark.parametrize("extra", [{}, {"samples": 7}])
def test_sliced_track_json_equals_the_plain_encoding(samples: int, extra: dict[str, int]) -> None:
    track = [TrackPoint(0.1 * i, 52.0 + 1e-6 * i, 5.0, 20.0 + i % 3, None) for i in range(samples)]
    feature = track_geojson(track)
    feature["properties"].update(extra)
    assert json.loads(_feature_bytes(feature)) == feature
