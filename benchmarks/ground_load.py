"""Can a cheap client stall the ground station? Command round trips and loop stalls under load.

Runs a ground station on 127.0.0.1 (uvicorn in a thread of this process, as the API tests do),
a scripted vehicle on its link, and measures, each beside its baseline from the same run:

1. the operator's command round trip (POST /api/vehicles/uav1/commands -> vehicle ack) alone,
   during a pre-authentication flood of 4 MiB hellos from another process (with this server's
   websocket options), and during the same flood against a server that negotiates
   permessage-deflate (uvicorn's default: the hellos then cost 4 KB each on the wire);
2. the event-loop stall (the longest gap of a 5 ms ticker on the server's loop) and the command
   round trip while a 60,000-sample flight is read: the old way (whole track decoded, statistics
   point by point and the response validated, all on the loop, reimplemented here) against
   the endpoints (GET /api/flights/{id}, full and default-thinned, track.geojson, track.csv,
   plot.png);
3. planning: the 19,000-vertex saw-tooth fence at 5 m (refused), a 2,000-vertex one within the
   bound (stopped at the CPU-time limit), and four abandoned re-plans (stopped, not stored).

    .venv/bin/python benchmarks/ground_load.py [--flood-s 8] [--samples 60000] [--cpu-limit-s 10]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import multiprocessing
import os
import statistics
import tempfile
import threading
import time
import zlib
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import _repo  # noqa: F401  (the repository on sys.path, for tests.support)
import httpx
import uvicorn
from shapely import LineString, Point
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from ground_web.api.app import create_app
from ground_web.api.schemas import FlightOut
from ground_web.api.ws import uvicorn_ws_options
from ground_web.flight_report import (
    TrackPoint,
    _enu,
    _frame,
    _paths,
    track_geojson,
)
from ground_web.settings import GroundSettings
from ground_web.store import Store
from shared.messages import MAX_MESSAGE_BYTES, Hello, make_envelope
from tests.support.load import add_long_flight, jagged_fence_geojson
from tests.support.scripted_daemon import ScriptedDaemon

OPERATOR = "operator-token-for-benchmark-0123456789"
VEHICLE = "vehicle-token-for-benchmark-0123456789"


class Ground:
    """uvicorn in a thread; exposes its event loop so that the loop can be probed."""

    def __init__(self, data_dir: Path, deflate: bool, cpu_limit_s: int) -> None:
        settings = GroundSettings(
            data_dir=data_dir,
            operator_token=OPERATOR,
            vehicle_tokens={"uav1": VEHICLE},
            plan_cpu_limit_s=cpu_limit_s,
            telemetry_flush_interval_s=0.1,
        )
        self.app = create_app(settings)
        options = {**uvicorn_ws_options(), "ws_per_message_deflate": deflate}
        config = uvicorn.Config(
            self.app, host="127.0.0.1", port=0, log_level="error", lifespan="on", **options
        )
        self.server = uvicorn.Server(config)
        self.loop: asyncio.AbstractEventLoop | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        async def main() -> None:
            self.loop = asyncio.get_running_loop()
            await self.server.serve()

        asyncio.run(main())

    def __enter__(self) -> Ground:
        self.thread.start()
        for _ in range(500):
            if self.server.started:
                break
            time.sleep(0.02)
        else:
            raise RuntimeError("the ground station did not start")
        self.port = self.server.servers[0].sockets[0].getsockname()[1]
        return self

    def __exit__(self, *exc: object) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=30)

    @property
    def store(self) -> Store:
        store: Store = self.app.state.store
        return store

    def client(self, timeout_s: float = 120.0) -> httpx.AsyncClient:
        return httpx.AsyncClient(
            base_url=f"http://127.0.0.1:{self.port}",
            headers={"Authorization": f"Bearer {OPERATOR}"},
            timeout=timeout_s,
            trust_env=False,
        )


# -- probes ----------------------------------------------------------------------------------


class LoopProbe:
    """A 5 ms ticker on the server's loop; records the longest gap while running."""

    def __init__(self, ground: Ground) -> None:
        assert ground.loop is not None
        self.loop = ground.loop
        self.stop = threading.Event()
        self.worst_s = 0.0

    async def _tick(self) -> None:
        while not self.stop.is_set():
            t = self.loop.time()
            await asyncio.sleep(0.005)
            self.worst_s = max(self.worst_s, self.loop.time() - t - 0.005)

    def __enter__(self) -> LoopProbe:
        self.future = asyncio.run_coroutine_threadsafe(self._tick(), self.loop)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.future.result(timeout=60)


async def command_rtts_ms(api: httpx.AsyncClient, count: int) -> list[float]:
    out = []
    for _ in range(count):
        t = time.perf_counter()
        response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
        assert response.status_code == 200, response.text
        out.append((time.perf_counter() - t) * 1e3)
        await asyncio.sleep(0.02)
    return out


def summary_ms(values: list[float]) -> str:
    values = sorted(values)
    p95 = values[min(len(values) - 1, int(0.95 * len(values)))]
    return f"median {statistics.median(values):7.1f}  p95 {p95:7.1f}  max {values[-1]:7.1f} ms"


# -- 1. pre-authentication flood -------------------------------------------------------------


def _big_hello() -> str:
    envelope = json.loads(
        make_envelope(
            Hello(vehicle_id="intruder", token="x" * 16, software_version="x", state="x"),
            seq=0,
            sent_at_s=0.0,
        ).to_json()
    )
    envelope["body"]["padding"] = ""
    room = MAX_MESSAGE_BYTES - len(json.dumps(envelope)) - 16
    envelope["body"]["padding"] = "x" * room
    return json.dumps(envelope)


def _flood(url: str, seconds: float, connections: int, result: Any) -> None:
    frame = _big_hello()

    async def one(deadline: float, counts: list[int]) -> None:
        while time.monotonic() < deadline:
            try:
                async with connect(url, proxy=None, max_size=None, open_timeout=10) as ws:
                    deflate = "permessage-deflate" in (
                        ws.response.headers.get("Sec-WebSocket-Extensions", "")
                        if ws.response
                        else ""
                    )
                    await ws.send(frame)
                    counts[0] += 1
                    counts[1] += deflate
                    with_close = ws.recv()
                    await asyncio.wait_for(with_close, 10)
            except (ConnectionClosed, OSError, TimeoutError):
                pass

    async def main() -> list[int]:
        counts = [0, 0]
        deadline = time.monotonic() + seconds
        await asyncio.gather(*(one(deadline, counts) for _ in range(connections)))
        return counts

    result.put(asyncio.run(main()))


async def flood_case(ground: Ground, seconds: float, rtt_count: int) -> tuple[list[float], str]:
    ctx = multiprocessing.get_context("spawn")
    result = ctx.Queue()
    url = f"ws://127.0.0.1:{ground.port}/ws/vehicle"
    flood = ctx.Process(target=_flood, args=(url, seconds, 4, result), daemon=True)
    flood.start()
    await asyncio.sleep(1.5)  # the flood process imports and connects
    async with ground.client() as api:
        rtts = await command_rtts_ms(api, rtt_count)
    frames, deflated = await asyncio.to_thread(result.get, True, seconds + 60)
    await asyncio.to_thread(flood.join, 30)
    frame = _big_hello().encode()
    wire = len(zlib.compress(frame, 6)) if deflated else len(frame)
    rate = frames * wire / seconds
    note = (
        f"{frames} hellos of 4 MiB in {seconds:.0f} s, "
        f"{'deflated' if deflated else 'not compressed'}: ~{rate / 1e3:,.0f} KB/s on the wire"
    )
    return rtts, note


# -- 2. a long flight ------------------------------------------------------------------------


def old_flight_read(store: Store, flight_id: str) -> int:
    """GET /api/flights/{id} as it was: everything decoded and computed per point, validated."""
    rows = store.track(flight_id)
    track = [
        TrackPoint(r.t_s, r.lat, r.lon, r.alt_m, r.tracking_error_m, r.mission_version)
        for r in rows
    ]
    missions = store.missions_of_flight(flight_id)
    planned = {
        m.version: [(p["lat"], p["lon"]) for p in m.body["turning_points"]] for m in missions
    }
    frame = _frame(planned, track)
    paths = _paths(frame, planned)
    newest = paths[max(paths)]
    flown = _enu(frame, [p.lat for p in track], [p.lon for p in track])
    deviations = []
    for p, xy in zip(track, flown, strict=True):
        path = paths.get(p.mission_version, newest) if p.mission_version is not None else newest
        deviations.append(float(path.distance(Point(xy))))
    body = {
        "id": flight_id, "vehicle_id": "uav1", "mission_id": "m", "versions": [],
        "started_at": None, "ended_at": None, "end_reason": None,
        "planned_path": {"type": "FeatureCollection", "features": []},
        "flown_track": track_geojson(track),
        "stats": {"samples": len(track), "max_path_deviation_m": max(deviations),
                  "planned_length_m": LineString(newest).length},
        "events": store.events(flight_id),
    }  # fmt: skip
    validated = FlightOut.model_validate(body).model_dump(mode="json")
    return len(json.dumps(validated))


async def stall_while(
    ground: Ground, work: Callable[[], Awaitable[object]], rtt_count: int
) -> tuple[float, list[float]]:
    """Longest loop gap and command round trips while ``work`` runs again and again."""
    stop = asyncio.Event()

    async def repeat() -> None:
        while not stop.is_set():
            await work()

    with LoopProbe(ground) as probe:
        runner = asyncio.create_task(repeat())
        await asyncio.sleep(0.2)
        async with ground.client() as api:
            rtts = await command_rtts_ms(api, rtt_count)
        stop.set()
        await runner
    return probe.worst_s * 1e3, rtts


# -- 3. planning -----------------------------------------------------------------------------


async def upload(api: httpx.AsyncClient, feature: dict[str, Any]) -> str:
    files = {"file": ("f.geojson", json.dumps(feature).encode(), "application/geo+json")}
    response = await api.post("/api/fences", files=files)
    assert response.status_code == 201, response.text
    fence_id: str = response.json()["id"]
    return fence_id


async def timed_plan(api: httpx.AsyncClient, fence_id: str) -> tuple[float, int, str]:
    t = time.perf_counter()
    response = await api.post("/api/plans", json={"fence_id": fence_id, "width_m": 5.0})
    detail = response.json().get("detail", "") if response.status_code != 201 else "planned"
    return time.perf_counter() - t, response.status_code, detail


def children_cpu_s() -> float:
    times = os.times()
    return times.children_user + times.children_system


async def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood-s", type=float, default=8.0)
    parser.add_argument("--rtts", type=int, default=40, help="command round trips per case")
    parser.add_argument("--samples", type=int, default=60_000)
    parser.add_argument("--cpu-limit-s", type=int, default=10)
    args = parser.parse_args()
    # Every refused flood connection would print a warning.
    logging.getLogger("ground_web").setLevel(logging.ERROR)

    print("1. Operator command round trip (POST command -> vehicle ack)")
    with tempfile.TemporaryDirectory() as tmp:
        for deflate in (False, True):
            with Ground(Path(tmp) / f"d{deflate}", deflate, args.cpu_limit_s) as ground:
                async with ScriptedDaemon(
                    f"ws://127.0.0.1:{ground.port}/ws/vehicle", "uav1", VEHICLE
                ) as daemon:
                    await daemon.wait_connected()
                    label = "deflate negotiated (uvicorn default)" if deflate else "this server"
                    if not deflate:
                        async with ground.client() as api:
                            base = await command_rtts_ms(api, args.rtts)
                        print(f"   no flood                       {summary_ms(base)}")
                    rtts, note = await flood_case(ground, args.flood_s, args.rtts)
                    print(f"   pre-auth flood, {label:<14} {summary_ms(rtts)}")
                    print(f"      ({note})")

    print(f"\n2. A flight of {args.samples:,} samples: loop stall and command round trip")
    with tempfile.TemporaryDirectory() as tmp, Ground(Path(tmp), False, args.cpu_limit_s) as ground:
        flight_id = await asyncio.to_thread(add_long_flight, ground.store, args.samples)
        async with ScriptedDaemon(
            f"ws://127.0.0.1:{ground.port}/ws/vehicle", "uav1", VEHICLE
        ) as daemon:
            await daemon.wait_connected()

            async def idle() -> None:
                await asyncio.sleep(0.05)

            stall, rtts = await stall_while(ground, idle, args.rtts // 2)
            print(f"   {'idle':<36} stall {stall:7.1f} ms   rtt {summary_ms(rtts)}")
            assert ground.loop is not None
            loop = ground.loop

            async def old_way() -> None:
                async def on_loop() -> int:
                    return old_flight_read(ground.store, flight_id)

                future = asyncio.run_coroutine_threadsafe(on_loop(), loop)
                await asyncio.wrap_future(future)

            # Each of these round trips waits for a whole read: a few are enough.
            stall, rtts = await stall_while(ground, old_way, 5)
            print(
                f"   old way: full read on the loop       stall {stall:7.1f} ms   rtt {summary_ms(rtts)}"
            )
            async with ground.client() as reader:
                for path in (
                    f"/api/flights/{flight_id}",
                    f"/api/flights/{flight_id}?max_points={args.samples}",
                    f"/api/flights/{flight_id}/track.geojson",
                    f"/api/flights/{flight_id}/track.csv",
                    f"/api/flights/{flight_id}/plot.png",
                ):
                    sizes: list[int] = []

                    async def get(path: str = path, sizes: list[int] = sizes) -> None:
                        response = await reader.get(path)
                        assert response.status_code == 200, response.text
                        sizes.append(len(response.content))

                    stall, rtts = await stall_while(ground, get, args.rtts // 2)
                    shown = path.replace(f"/api/flights/{flight_id}", "GET …")
                    print(f"   {shown:<36} stall {stall:7.1f} ms   rtt {summary_ms(rtts)}"
                          f"   ({sizes[0] / 1e6:.1f} MB)")  # fmt: skip

    print(f"\n3. Planning at 5 m (CPU-time limit {args.cpu_limit_s} s, 2 workers)")
    with tempfile.TemporaryDirectory() as tmp, Ground(Path(tmp), False, args.cpu_limit_s) as ground:
        async with ground.client(timeout_s=600.0) as api:
            for vertices in (19_000, 2_000):
                fence_id = await upload(api, jagged_fence_geojson(vertices, 300.0))
                elapsed, status, detail = await timed_plan(api, fence_id)
                why = detail.split("': ", 1)[-1]
                print(f"   {vertices:>6}-vertex saw-tooth: {status} after {elapsed:6.2f} s: {why}")
            heavy = await upload(api, jagged_fence_geojson(500, 300.0))
            pool = ground.app.state.plan_pool
            killed, cpu0 = pool.killed, children_cpu_s()
            for _ in range(4):  # as the UI re-plans while you type: each abandons the last
                async with ground.client(timeout_s=0.5) as impatient:
                    with contextlib.suppress(httpx.TimeoutException):
                        await impatient.post("/api/plans", json={"fence_id": heavy, "width_m": 5.0})
            for _ in range(100):
                if pool.killed - killed >= 4:
                    break
                await asyncio.sleep(0.05)
            print(f"   4 abandoned re-plans of a 500-vertex saw-tooth: {pool.killed - killed} "
                  f"workers stopped, {ground.store.count('plans')} plans stored, "
                  f"{children_cpu_s() - cpu0:.1f} s of worker CPU")  # fmt: skip
            elapsed, status, detail = await timed_plan(api, heavy)
            print(f"   the same fence planned to the end: {status} after {elapsed:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(asyncio.run(main()))
