"""A scripted vehicle for tests: speaks the real link protocol over a real websocket.

It connects to ``/ws/vehicle``, sends a hello with the mission version it holds, acks missions
and commands (or refuses / ignores them as scripted), and streams telemetry while moving along
the received turning points at a fixed speed. Passing each of the mission's photos it reports a
``camera.captured`` event (where it is then, camera pointing down along its heading), except the
photos the script skips or fails. It has no flight dynamics: positions follow the
path exactly, plus a small deterministic sideways offset that it reports as its tracking error.

Use it in-process (``async with ScriptedDaemon(...) as daemon``) or as a process::

    python -m tests.support.scripted_daemon --url ws://127.0.0.1:8000/ws/vehicle \\
        --vehicle uav1 --token <token> --max-seconds 120
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import math
import time
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake

from onboard_daemon.ticker import every
from shared.geo import GeoPoint, LocalFrame, bearing_deg_from_enu
from shared.messages import (
    CAMERA_CAPTURED,
    MISSION_COMPLETED,
    Ack,
    AckOf,
    AckResult,
    Capture,
    Command,
    CommandKind,
    Event,
    EventLevel,
    Hello,
    Mission,
    StartBehaviour,
    Telemetry,
    Welcome,
    make_envelope,
    parse_envelope,
)

__all__ = ["DaemonScript", "ScriptedDaemon"]


@dataclass
class DaemonScript:
    """What the scripted vehicle does; change fields while it runs."""

    speed_m_s: float = 30.0
    telemetry_hz: float = 20.0
    start: tuple[float, float] = (52.0, 5.0)  # (lat, lon) before any mission
    ignore_missions: int = 0  # do not answer the first N mission frames (tests redelivery)
    ignore_commands: bool = False  # never answer commands (tests timeouts)
    refuse_missions: str | None = None  # refuse every mission with this reason
    refuse_commands: str | None = None
    offset_amplitude_m: float = 0.4
    finish: bool = True  # report phase "done" after the last turning point
    not_ready: str | None = None  # refuse everything with retry_later and this reason
    # Honour start_behaviour "wait_for_pilot" as the daemon does (there is no pilot here): stay
    # in phase "waiting_for_pilot", also when a new version arrives, until an abort.
    waits_for_pilot: bool = False
    # Battery used per second of coverage (from 0.9): a low-battery alert without waiting long.
    battery_drain_per_s: float = 0.0
    # The wind estimate (north, east, m/s) to report while flying a mission, as the daemon does.
    wind_ned_m_s: tuple[float, float] | None = None
    # Photos (indices into Mission.photos) never reported, and reported as failed.
    skip_photos: frozenset[int] = frozenset()
    fail_photos: frozenset[int] = frozenset()


@dataclass
class _Route:
    frame: LocalFrame
    points_enu: list[tuple[float, float]]
    cumulative_m: list[float]
    segment_count: int

    @classmethod
    def through(cls, points: list[tuple[float, float]], segment_count: int) -> _Route:
        frame = LocalFrame.centred_on([GeoPoint(lat, lon) for lat, lon in points])
        east, north = frame.to_enu([p[0] for p in points], [p[1] for p in points])
        enu = list(zip(east.tolist(), north.tolist(), strict=True))
        cumulative = [0.0]
        for a, b in itertools.pairwise(enu):
            cumulative.append(cumulative[-1] + math.dist(a, b))
        return cls(frame, enu, cumulative, segment_count)

    @property
    def length_m(self) -> float:
        return self.cumulative_m[-1]

    def at(self, s_m: float) -> tuple[tuple[float, float], tuple[float, float], int]:
        """Position, unit direction and segment index at distance ``s_m`` along the route."""
        s_m = min(max(s_m, 0.0), self.length_m)
        for i in range(len(self.points_enu) - 1):
            if s_m <= self.cumulative_m[i + 1] or i == len(self.points_enu) - 2:
                (x0, y0), (x1, y1) = self.points_enu[i], self.points_enu[i + 1]
                seg = max(self.cumulative_m[i + 1] - self.cumulative_m[i], 1e-9)
                u = (s_m - self.cumulative_m[i]) / seg
                return (
                    (x0 + u * (x1 - x0), y0 + u * (y1 - y0)),
                    ((x1 - x0) / seg, (y1 - y0) / seg),
                    i,
                )
        return self.points_enu[0], (0.0, 1.0), 0


@dataclass
class ScriptedDaemon:
    """The scripted vehicle. ``received`` records every mission and command body it got."""

    url: str
    vehicle_id: str
    token: str
    script: DaemonScript = field(default_factory=DaemonScript)
    received: list[Mission | Command] = field(default_factory=list)
    welcomes: int = 0
    close_codes: list[int | None] = field(default_factory=list)
    mission: Mission | None = None
    phase: str = "idle"
    acks_sent: int = 0
    _route: _Route | None = None
    _s_m: float = 0.0
    _paused: bool = False
    _battery: float = 0.9
    _seq: int = 0
    _ws: ClientConnection | None = None
    _task: asyncio.Task[None] | None = None
    _stop: asyncio.Event = field(default_factory=asyncio.Event)
    _ignored: int = 0
    _photos_s_m: list[float] = field(default_factory=list)  # each photo's distance on the route
    _next_photo: int = 0
    _captures: list[Capture] = field(default_factory=list)  # taken, not yet reported
    position: tuple[float, float] = (0.0, 0.0)
    _connected: asyncio.Event = field(default_factory=asyncio.Event)

    def __post_init__(self) -> None:
        self.position = self.script.start

    async def __aenter__(self) -> ScriptedDaemon:
        self.start()
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.stop()

    def start(self) -> None:
        self._task = asyncio.create_task(self._run(), name=f"scripted-{self.vehicle_id}")

    async def stop(self) -> None:
        self._stop.set()
        if self._ws is not None:
            with contextlib.suppress(Exception):
                await self._ws.close()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def wait_connected(self, timeout_s: float = 10.0) -> None:
        await asyncio.wait_for(self._connected.wait(), timeout_s)

    async def drop_link(self) -> None:
        """Close the socket; the daemon reconnects by itself."""
        ws = self._ws
        if ws is not None:
            self._connected.clear()
            await ws.close()

    async def wait_for(self, predicate: Any, timeout_s: float = 10.0) -> None:
        """Poll ``predicate()`` until true (bounded)."""
        deadline = asyncio.get_running_loop().time() + timeout_s
        while not predicate():
            if asyncio.get_running_loop().time() > deadline:
                raise TimeoutError("condition not reached")
            await asyncio.sleep(0.02)

    # -- the link ----------------------------------------------------------------------------

    async def _send(self, body: Any, ack_of: int | None = None) -> None:
        if self._ws is None:
            return
        self._seq += 1
        envelope = make_envelope(body, seq=self._seq, sent_at_s=time.time(), ack_of=ack_of)
        await self._ws.send(envelope.to_json())

    async def _run(self) -> None:
        while not self._stop.is_set():
            try:
                async with connect(self.url, proxy=None, open_timeout=5, max_size=2**23) as ws:
                    self._ws = ws
                    await self._session(ws)
            except (OSError, InvalidHandshake, ConnectionClosed, TimeoutError):
                pass
            finally:
                self._ws = None
                self._connected.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._stop.wait(), 0.2)

    async def _session(self, ws: ClientConnection) -> None:
        await self._send(
            Hello(
                vehicle_id=self.vehicle_id,
                token=self.token,
                software_version="scripted-1",
                mission_id=self.mission.mission_id if self.mission else None,
                mission_version=self.mission.version if self.mission else None,
                state=self.phase,
            )
        )
        telemetry = asyncio.create_task(self._telemetry_loop())
        try:
            async for text in ws:
                envelope = parse_envelope(text)
                body = envelope.body
                if isinstance(body, Welcome):
                    self.welcomes += 1
                    self._connected.set()
                elif isinstance(body, Mission):
                    await self._on_mission(body, envelope.seq)
                elif isinstance(body, Command):
                    await self._on_command(body, envelope.seq)
        except ConnectionClosed:
            pass
        finally:
            self.close_codes.append(ws.close_code)
            telemetry.cancel()
            with contextlib.suppress(asyncio.CancelledError, ConnectionClosed):
                await telemetry

    async def _ack(self, seq: int, ack: Ack) -> None:
        await self._send(ack, ack_of=seq)
        self.acks_sent += 1

    async def _on_mission(self, mission: Mission, seq: int) -> None:
        self.received.append(mission)
        if self._ignored < self.script.ignore_missions:
            self._ignored += 1
            return
        if self.script.not_ready is not None:
            await self._ack(seq, Ack(of_type=AckOf.MISSION, ref_id=mission.mission_id,
                                     version=mission.version, result=AckResult.REFUSED,
                                     error=self.script.not_ready, retry_later=True))  # fmt: skip
            return
        if self.script.refuse_missions is not None:
            await self._ack(seq, self._mission_ack(mission, AckResult.REFUSED,
                                                   self.script.refuse_missions))  # fmt: skip
            return
        current = self.mission
        if current is not None and (current.mission_id, current.version) == (
            mission.mission_id,
            mission.version,
        ):
            await self._ack(seq, self._mission_ack(mission, AckResult.DUPLICATE))
            return
        points = [(p.lat, p.lon) for p in mission.turning_points]
        first = 0  # the route's segment where the mission's first segment starts
        if current is not None and current.mission_id == mission.mission_id:
            # A new version in flight: continue from where we are.
            points, first = [self.position, *points], 1
        self.mission = mission
        self._route = route = _Route.through(points, len(mission.segment_kinds))
        # Each photo's distance along the route, within its segment (along_m is rounded).
        ends = route.cumulative_m
        self._photos_s_m = [
            min(ends[first + p.segment] + p.along_m, ends[first + p.segment + 1])
            for p in mission.photos
        ]
        self._next_photo = 0
        self._s_m = 0.0
        self._paused = False
        waiting = self.phase == "waiting_for_pilot" or (
            mission.start_behaviour is StartBehaviour.WAIT_FOR_PILOT
        )
        self.phase = "waiting_for_pilot" if self.script.waits_for_pilot and waiting else "coverage"
        await self._ack(seq, self._mission_ack(mission, AckResult.ACCEPTED))

    @staticmethod
    def _mission_ack(mission: Mission, result: AckResult, error: str | None = None) -> Ack:
        return Ack(of_type=AckOf.MISSION, ref_id=mission.mission_id, version=mission.version,
                   result=result, error=error)  # fmt: skip

    async def _on_command(self, command: Command, seq: int) -> None:
        self.received.append(command)
        if self.script.ignore_commands:
            return
        if self.script.refuse_commands is not None:
            await self._ack(seq, Ack(of_type=AckOf.COMMAND, ref_id=command.command_id,
                                     result=AckResult.REFUSED, error=self.script.refuse_commands))  # fmt: skip
            return
        if command.kind is CommandKind.PAUSE:
            self._paused, self.phase = True, "paused"
        elif command.kind is CommandKind.RESUME:
            self._paused, self.phase = False, "coverage"
        elif command.kind in (CommandKind.ABORT, CommandKind.RETURN, CommandKind.LAND):
            self._paused, self.phase = True, "done"
        await self._ack(
            seq, Ack(of_type=AckOf.COMMAND, ref_id=command.command_id, result=AckResult.ACCEPTED)
        )
        if self.phase == "done":
            # As the executor does: the command's event, and the phase done ends the flight.
            await self._event(
                f"command.{command.kind.value}", f"{command.kind.value} by the operator"
            )

    async def _event(self, code: str, text: str, capture: Capture | None = None) -> None:
        await self._send(
            Event(
                vehicle_id=self.vehicle_id,
                t_s=time.time(),
                level=EventLevel.INFO,
                code=code,
                text=text,
                mission_id=self.mission.mission_id if self.mission else None,
                mission_version=self.mission.version if self.mission else None,
                capture=capture,
            )
        )

    async def _telemetry_loop(self) -> None:
        period_s = 1.0 / self.script.telemetry_hz
        async for _ in every(period_s):
            was = self.phase
            body = self._step(period_s)
            captures, self._captures = self._captures, []
            for capture in captures:
                await self._event(CAMERA_CAPTURED, f"photo {capture.index}", capture)
            if was != "done" and self.phase == "done" and not self._paused:
                # As the executor does: the completion event, then the phase.
                await self._event(MISSION_COMPLETED, "the last segment was flown")
            await self._send(body)

    def _step(self, dt_s: float) -> Telemetry:
        route, mission = self._route, self.mission
        velocity = (0.0, 0.0, 0.0)
        heading_deg, error_m, segment, reference = 0.0, None, 0, None
        if route is not None and mission is not None:
            moving = self.phase == "coverage" and not self._paused
            if moving:
                self._s_m = min(self._s_m + self.script.speed_m_s * dt_s, route.length_m)
                self._battery = max(0.0, self._battery - self.script.battery_drain_per_s * dt_s)
            if moving:
                self._take_photos(route, mission)
            (x, y), (ux, uy), segment = route.at(self._s_m)
            offset = self.script.offset_amplitude_m * math.sin(self._s_m / 7.0)
            reference = route.frame.point_from_enu(x, y)
            here = route.frame.point_from_enu(x - uy * offset, y + ux * offset)
            self.position = (here.lat_deg, here.lon_deg)
            error_m = abs(offset)
            heading_deg = bearing_deg_from_enu(ux, uy) if (ux or uy) else 0.0
            if moving:
                speed = self.script.speed_m_s
                velocity = (uy * speed, ux * speed, 0.0)
            if moving and self._s_m >= route.length_m and self.script.finish:
                self.phase = "done"
        progress = self._s_m / route.length_m if route and route.length_m > 0 else 0.0
        remaining = (route.length_m - self._s_m) if route else 0.0
        return Telemetry(
            vehicle_id=self.vehicle_id,
            t_s=time.time(),
            lat=self.position[0],
            lon=self.position[1],
            alt_m=mission.altitude_m if mission else 0.0,
            velocity_ned_m_s=velocity,
            heading_deg=heading_deg,
            mode="offboard" if route else "hold",
            armed=route is not None,
            in_air=route is not None,
            battery_fraction=round(self._battery, 4),
            mission_id=mission.mission_id if mission else None,
            mission_version=mission.version if mission else None,
            phase=self.phase,
            segment_index=segment,
            segment_count=route.segment_count if route else 0,
            distance_along_m=self._s_m,
            progress_fraction=min(1.0, progress),
            eta_s=remaining / self.script.speed_m_s
            if route and self.script.speed_m_s > 0
            else None,
            tracking_error_m=error_m,
            reference_lat=reference.lat_deg if reference else None,
            reference_lon=reference.lon_deg if reference else None,
            wind_ned_m_s=self.script.wind_ned_m_s if route else None,
            # In flight, the sortie of the segment flown (a scripted vehicle never lands).
            sortie_index=(1 + sum(1 for s in mission.sortie_starts if s <= segment))
            if mission and mission.sortie_starts
            else None,
            sortie_count=len(mission.sortie_starts) + 1
            if mission and mission.sortie_starts
            else None,
        )

    def _take_photos(self, route: _Route, mission: Mission) -> None:
        """The photos passed up to the vehicle's distance along the route, where it was then."""
        while self._next_photo < len(self._photos_s_m):
            s_m = self._photos_s_m[self._next_photo]
            if s_m > self._s_m + 1e-6:
                return
            index, self._next_photo = self._next_photo, self._next_photo + 1
            if index in self.script.skip_photos:
                continue
            (x, y), (ux, uy), _ = route.at(s_m)
            offset = self.script.offset_amplitude_m * math.sin(s_m / 7.0)
            here = route.frame.point_from_enu(x - uy * offset, y + ux * offset)
            self._captures.append(
                Capture(
                    index=index,
                    taken_at_s=time.time(),
                    lat=here.lat_deg,
                    lon=here.lon_deg,
                    alt_m=mission.altitude_m,
                    roll_deg=0.0,
                    pitch_deg=-90.0,
                    yaw_deg=bearing_deg_from_enu(ux, uy) if (ux or uy) else 0.0,
                    success=index not in self.script.fail_photos,
                )
            )


async def _main(args: argparse.Namespace) -> int:
    script = DaemonScript(
        speed_m_s=args.speed,
        start=(args.lat, args.lon),
        ignore_commands=args.ignore_commands,
        waits_for_pilot=args.waits_for_pilot,
        battery_drain_per_s=args.battery_drain,
        wind_ned_m_s=args.wind,
        skip_photos=frozenset(args.skip_photos),
    )
    async with ScriptedDaemon(args.url, args.vehicle, args.token, script):
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(asyncio.Event().wait(), args.max_seconds)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="a scripted vehicle for tests")
    parser.add_argument("--url", required=True)
    parser.add_argument("--vehicle", required=True)
    parser.add_argument("--token", required=True)
    parser.add_argument("--speed", type=float, default=10.0)
    parser.add_argument("--lat", type=float, default=52.0)
    parser.add_argument("--lon", type=float, default=5.0)
    parser.add_argument("--max-seconds", type=float, default=120.0)
    parser.add_argument(
        "--ignore-commands", action="store_true", help="never answer commands (a frozen vehicle)"
    )
    parser.add_argument("--waits-for-pilot", action="store_true")
    parser.add_argument(
        "--battery-drain", type=float, default=0.0, help="battery fraction used per second flown"
    )
    parser.add_argument(
        "--wind",
        type=_north_east,
        default=None,
        metavar="NORTH,EAST",
        help="wind estimate to report while flying, m/s (the air's velocity)",
    )
    parser.add_argument(
        "--skip-photos",
        type=_indices,
        default=frozenset(),
        metavar="I,J,...",
        help="indices of the mission's photos not to take (tests missing photos)",
    )
    return asyncio.run(_main(parser.parse_args(argv)))


def _indices(text: str) -> frozenset[int]:
    return frozenset(int(part) for part in text.split(",") if part.strip())


def _north_east(text: str) -> tuple[float, float]:
    north, east = (float(part) for part in text.split(","))
    return north, east


if __name__ == "__main__":
    raise SystemExit(main())
