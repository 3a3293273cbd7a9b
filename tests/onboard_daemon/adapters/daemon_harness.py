"""The whole onboard chain for system tests: simulator process, real MAVSDK, daemon, test ground.

The daemon runs in the test's event loop (so a test can block that loop on purpose); the
simulated PX4 runs in its own process on 127.0.0.1 and logs ground truth; the ground end is
:class:`TestGround`. Missions are flown on a small piece of a real field (Fields2Cover's
``test1`` parcel, BSD-3-Clause), planned by the project's own coverage planner.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import math
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import shapely

from ground_web.coverage import CoverageParams, Direction, plan_coverage
from ground_web.fences import fence_from_geojson
from onboard_daemon.core.phases import Phase
from onboard_daemon.daemon import Daemon
from onboard_daemon.settings import load_settings
from shared.geo import GeoPoint, LocalFrame
from shared.messages import (
    Ack,
    AckResult,
    Command,
    CommandKind,
    Event,
    LatLon,
    Mission,
    MissionLimits,
    Telemetry,
)
from tests.onboard_daemon.adapters.ground_server import TestGround
from tests.support.sim import RunningSim, running_sim

ROOT = Path(__file__).resolve().parents[3]
FIELD_FILE = ROOT / "tests" / "data" / "fields" / "fields2cover.geojson"
TOKEN = "vehicle-secret"
_ids = itertools.count(1)


@dataclass(frozen=True)
class FieldPiece:
    """A piece of a real field and a boustrophedon path over it, in WGS84."""

    turning_points: tuple[GeoPoint, ...]
    kinds: tuple[str, ...]
    fence: tuple[GeoPoint, ...]
    home: GeoPoint
    frame: LocalFrame

    def mission(
        self,
        *,
        mission_id: str = "field-piece",
        version: int = 1,
        points: int | None = None,
        altitude_m: float = 5.0,
        v_max_m_s: float = 4.0,
        a_max_m_s2: float = 2.0,
        end_behaviour: str = "hold",
        tracker: str = "improved",
        reverse: bool = False,
    ) -> Mission:
        pts = list(self.turning_points[: points or len(self.turning_points)])
        kinds = list(self.kinds[: len(pts) - 1])
        if reverse:
            pts.reverse()
            kinds.reverse()
        return Mission(
            mission_id=mission_id,
            version=version,
            turning_points=tuple(LatLon(lat=p.lat_deg, lon=p.lon_deg) for p in pts),
            segment_kinds=tuple(kinds),  # type: ignore[arg-type]
            altitude_m=altitude_m,
            limits=MissionLimits(v_max_m_s=v_max_m_s, a_max_m_s2=a_max_m_s2),
            tracker=tracker,  # type: ignore[arg-type]
            start_behaviour="arm_and_takeoff",  # type: ignore[arg-type]
            end_behaviour=end_behaviour,  # type: ignore[arg-type]
            fence=tuple(LatLon(lat=p.lat_deg, lon=p.lon_deg) for p in self.fence),
            fence_margin_m=3.0,
        )


def field_piece(width_m: float = 5.0, size_m: tuple[float, float] = (24.0, 16.0)) -> FieldPiece:
    """A ``size_m`` box of the real field around an interior point, covered east-west."""
    data = json.loads(FIELD_FILE.read_text(encoding="utf-8"))
    fence = fence_from_geojson(data, feature=0)
    polygon = fence.polygon_enu()
    centre = polygon.representative_point()
    half_x, half_y = size_m[0] / 2.0, size_m[1] / 2.0
    piece = polygon.intersection(
        shapely.box(centre.x - half_x, centre.y - half_y, centre.x + half_x, centre.y + half_y)
    )
    corner = (centre.x - half_x, centre.y - half_y)
    plan = plan_coverage(
        piece,
        CoverageParams(width_m=width_m, direction=Direction.bearing(90.0), start_enu_m=corner),
    )
    frame = fence.frame()

    def geo(xy: Sequence[tuple[float, float]]) -> tuple[GeoPoint, ...]:
        lat, lon = frame.to_geo([p[0] for p in xy], [p[1] for p in xy])
        return tuple(GeoPoint(float(a), float(b)) for a, b in zip(lat, lon, strict=True))

    ring = list(piece.exterior.coords)[:-1]
    home = geo([corner])[0]
    return FieldPiece(
        turning_points=geo(plan.turning_points_enu_m),
        kinds=tuple(s.kind for s in plan.segments),
        fence=geo(ring),
        home=GeoPoint(home.lat_deg, home.lon_deg, 10.0),
        frame=LocalFrame(GeoPoint(home.lat_deg, home.lon_deg)),
    )


@dataclass
class Harness:
    sim: RunningSim
    ground: TestGround
    daemon: Daemon
    task: asyncio.Task[None]
    piece: FieldPiece

    # -- talking to the daemon ----------------------------------------------------------------
    async def send_mission(self, mission: Mission, timeout_s: float = 10.0) -> Ack:
        seq = await self.ground.send(mission)
        return await self.ground.wait_ack(seq, timeout_s)

    async def start_mission(self, mission: Mission, timeout_s: float = 10.0) -> Mission:
        """Send ``mission`` and require the daemon to accept it.

        Parameters
        ----------
        mission
            The mission to fly.
        timeout_s
            How long to wait for the daemon's ack.

        Returns
        -------
        Mission
            ``mission`` itself, for the test to check the flight against.
        """
        ack = await self.send_mission(mission, timeout_s)
        # Not a test module, so pytest does not rewrite this assert: the message names the ack.
        assert ack.result is AckResult.ACCEPTED, f"mission not accepted: {ack}"
        return mission

    async def command(self, kind: CommandKind, **kw: Any) -> Ack:
        seq = await self.ground.send(Command(command_id=f"cmd-{next(_ids)}", kind=kind, **kw))
        return await self.ground.wait_ack(seq)

    # -- observing ----------------------------------------------------------------------------
    @property
    def phase(self) -> Phase:
        out = self.daemon.loop.last_output
        return out.phase if out is not None else self.daemon.executor.phase

    async def wait_until(self, predicate: Callable[[], object], timeout_s: float = 60.0) -> None:
        async def poll() -> None:
            while not predicate():  # noqa: ASYNC110 - state of another process and task
                await asyncio.sleep(0.05)

        await asyncio.wait_for(poll(), timeout_s)

    async def wait_phase(self, *phases: Phase, timeout_s: float = 60.0) -> None:
        await self.wait_until(lambda: self.phase in phases, timeout_s)

    async def wait_segment(self, index: int, timeout_s: float = 60.0) -> None:
        def reached() -> bool:
            out = self.daemon.loop.last_output
            return (
                out is not None
                and out.phase is Phase.COVERAGE
                and out.progress.segment_index >= index
            )

        await self.wait_until(reached, timeout_s)

    def telemetry(self) -> list[Telemetry]:
        return list(self.ground.bodies(Telemetry))

    def events(self) -> list[Event]:
        return list(self.ground.bodies(Event))

    def event_codes(self) -> list[str]:
        return [e.code for e in self.events()]

    async def status(self) -> dict[str, Any]:
        return await self.sim.control.arequest({"op": "status"})

    def truth(self) -> list[dict[str, float | str]]:
        """The simulator's ground-truth log rows, numbers parsed."""
        rows: list[dict[str, float | str]] = []
        for row in self.sim.read_log():
            parsed: dict[str, float | str] = {}
            for key, value in row.items():
                try:
                    parsed[key] = float(value)
                except (TypeError, ValueError):
                    parsed[key] = value
            rows.append(parsed)
        return rows

    def path_ned_m(self, mission: Mission) -> list[tuple[float, float]]:
        """The mission's turning points as (north, east) in the vehicle's local frame."""
        origin = self.daemon.vehicle.telemetry.snapshot().origin
        assert origin is not None
        frame = LocalFrame(origin)
        east, north = frame.to_enu(
            [p.lat for p in mission.turning_points], [p.lon for p in mission.turning_points]
        )
        return [(float(n), float(e)) for n, e in zip(north, east, strict=True)]


def distance_to_path_m(point: tuple[float, float], path: Sequence[tuple[float, float]]) -> float:
    """Horizontal distance from a point to a polyline."""
    best = math.inf
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        dx, dy = bx - ax, by - ay
        length2 = dx * dx + dy * dy
        u = (
            0.0
            if length2 == 0
            else max(0.0, min(1.0, ((point[0] - ax) * dx + (point[1] - ay) * dy) / length2))
        )
        best = min(best, math.hypot(point[0] - (ax + u * dx), point[1] - (ay + u * dy)))
    return best


@contextlib.asynccontextmanager
async def flying_chain(
    tmp_path: Path,
    *sim_args: str,
    piece: FieldPiece | None = None,
    state_dir: Path | None = None,
    ground: TestGround | None = None,
    sensor_noise: bool = False,
    seed: int = 0,
    **settings: Any,
) -> AsyncIterator[Harness]:
    """Simulator + daemon (real MAVSDK) + test ground, all on 127.0.0.1, for one test."""
    piece = piece or field_piece()
    home = f"{piece.home.lat_deg},{piece.home.lon_deg},{piece.home.alt_m}"
    log_dir = tmp_path / f"sim-{next(_ids)}"
    log_dir.mkdir()
    noise = () if sensor_noise else ("--no-sensor-noise",)
    with running_sim("--home", home, *noise, *sim_args, seed=seed, log_dir=log_dir) as sim:
        async with contextlib.AsyncExitStack() as stack:
            if ground is None:
                ground = await stack.enter_async_context(TestGround(token=TOKEN))
            async with daemon_running(sim, ground, state_dir or tmp_path / "state", **settings) as (
                daemon,
                task,
            ):
                yield Harness(sim, ground, daemon, task, piece)


@contextlib.asynccontextmanager
async def daemon_running(
    sim: RunningSim, ground: TestGround, state_dir: Path, **settings: Any
) -> AsyncIterator[tuple[Daemon, asyncio.Task[None]]]:
    """One daemon run against ``sim`` and ``ground``; stops it (gracefully) on exit."""
    # The machines that run the suite are shared: unless a test is about the watchdog, give it
    # slack so a loaded CI box does not trip it (the watchdog tests use the defaults).
    settings.setdefault("setpoint_timeout_s", 0.5)
    settings.setdefault("telemetry_timeout_s", 0.6)
    config = load_settings(
        vehicle_url=sim.mavlink_url,
        ground_url=ground.url,
        vehicle_id="uav-test",
        vehicle_token=TOKEN,
        state_dir=state_dir,
        reconnect_initial_s=0.1,
        reconnect_max_s=0.5,
        connect_timeout_s=20.0,
        **settings,
    )
    daemon = Daemon(config)
    task = asyncio.create_task(daemon.run())
    try:
        hellos = len(ground.hellos)
        await ground.wait_for(lambda: len(ground.hellos) > hellos and daemon.link.connected, 30.0)

        async def ready() -> None:
            while daemon.loop.snapshot() is None or not daemon.restored.is_set():  # noqa: ASYNC110
                await asyncio.sleep(0.05)

        await asyncio.wait_for(ready(), 30.0)
        yield daemon, task
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
