"""Before its hello is authenticated, a vehicle link costs the ground station next to nothing.

Over real sockets on 127.0.0.1; no assertion on wall-clock time: each test checks the behaviour
that keeps the event loop free (``benchmarks/ground_load.py`` measures the times).
"""

from __future__ import annotations

import asyncio
import json
import time

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosedError

from ground_web.api.ws import HELLO_MAX_BYTES, MESSAGE_TOO_BIG
from shared.messages import Hello, Telemetry, make_envelope
from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground


def _hello(token: str = VEHICLE_TOKEN) -> str:
    body = Hello(vehicle_id="uav1", token=token, software_version="t", state="idle")
    return make_envelope(body, seq=1, sent_at_s=time.time()).to_json()


# -- the vehicle link before authentication --------------------------------------------------


async def test_vehicle_link_negotiates_no_compression(ground: Ground) -> None:
    # The client offers permessage-deflate (the websockets default); the server declines it.
    async with connect(ground.ws_vehicle_url, proxy=None) as ws:
        assert ws.response is not None
        assert "Sec-WebSocket-Extensions" not in ws.response.headers
        await ws.send(_hello())
        assert json.loads(await ws.recv())["body"]["type"] == "welcome"


@pytest.mark.parametrize("kind", ["junk", "padded hello", "binary"])
async def test_oversized_first_frame_is_refused_before_parsing(ground: Ground, kind: str) -> None:
    hello = json.loads(_hello())
    hello["body"]["padding"] = "x" * (2 * HELLO_MAX_BYTES)  # a hello ignores unknown fields
    frames: dict[str, str | bytes] = {
        "junk": "{" * (HELLO_MAX_BYTES + 1),
        "padded hello": json.dumps(hello),
        "binary": json.dumps(hello).encode(),
    }
    frame = frames[kind]
    async with connect(ground.ws_vehicle_url, proxy=None) as ws:
        await ws.send(frame)
        # Closed without an answer: the frame was never parsed, not even the valid token.
        with pytest.raises(ConnectionClosedError):
            await ws.recv()
        assert ws.close_code == MESSAGE_TOO_BIG
        assert f"exceeds {HELLO_MAX_BYTES} bytes before authentication" in (ws.close_reason or "")
    assert ground.store.count("telemetry") == 0


async def test_large_frames_are_accepted_after_authentication(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    telemetry = Telemetry(
        vehicle_id="uav1", t_s=time.time(), lat=52.0, lon=5.0, alt_m=0.0,
        velocity_ned_m_s=(0.0, 0.0, 0.0), heading_deg=0.0, mode="hold", armed=False,
        in_air=False, phase="idle",
    )  # fmt: skip
    frame = json.loads(make_envelope(telemetry, seq=2, sent_at_s=time.time()).to_json())
    frame["body"]["padding"] = "x" * 2**20  # an informational body ignores unknown fields
    async with connect(ground.ws_vehicle_url, proxy=None, max_size=None) as ws:
        await ws.send(_hello())
        assert json.loads(await ws.recv())["body"]["type"] == "welcome"
        await ws.send(json.dumps(frame))
        for _ in range(200):  # bounded: the hub records it within a few loop turns
            vehicle = (await api.get("/api/vehicles/uav1")).json()
            if vehicle["telemetry"] is not None:
                break
            await asyncio.sleep(0.05)
        assert vehicle["connected"] and vehicle["telemetry"]["lat"] == 52.0
