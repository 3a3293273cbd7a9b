"""A vehicle that never reads: its outgoing queue stays bounded and its link is dropped."""

from __future__ import annotations

import asyncio
import socket

from websockets.asyncio.client import connect

from ground_web.link import MAX_OUTBOX_FRAMES, VehicleSession
from shared.messages import Hello, make_envelope
from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground


def test_a_full_outbox_closes_the_session_instead_of_growing() -> None:
    async def run() -> None:
        session = VehicleSession("uav1")
        accepted = sum(session.offer(f"frame {i}") for i in range(MAX_OUTBOX_FRAMES + 50))
        assert accepted == MAX_OUTBOX_FRAMES
        assert session.closed and session.closing.is_set() and session.close_code == 1008
        assert session.outbox.qsize() == MAX_OUTBOX_FRAMES + 1  # the frames, then the close
        assert not session.offer("later")

    asyncio.run(run())


async def test_a_vehicle_that_never_reads_is_disconnected(ground: Ground) -> None:
    # A small receive buffer, and the client stops reading after one queued frame.
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", ground.port))
    hello = Hello(vehicle_id="uav1", token=VEHICLE_TOKEN, software_version="x", state="idle")
    async with ground.async_client() as api:
        ws = await connect(ground.ws_vehicle_url, sock=sock, proxy=None, max_queue=1)
        try:
            await ws.send(make_envelope(hello, seq=1, sent_at_s=0.0).to_json())
            await asyncio.sleep(0.2)
            assert (await api.get("/api/vehicles/uav1")).json()["connected"] is True
            # Every bad frame earns an error frame back, which this vehicle never reads.
            for batch in range(200):  # noqa: B007 (read after the loop)  bounded: at most 200 x 500 frames
                for _ in range(500):
                    await ws.send("not json")
                vehicle = (await api.get("/api/vehicles/uav1")).json()
                if not vehicle["connected"]:
                    break
            else:
                raise AssertionError("the station kept the link of a vehicle that never reads")
            assert batch >= 1  # it took more than a first burst: the queue absorbs short stalls
        finally:
            ws.transport.abort()
        # The station itself is fine.
        assert (await api.get("/api/vehicles/uav1")).status_code == 200
        assert (await api.get("/healthz")).json()["status"] == "ok"
