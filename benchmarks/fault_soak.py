"""Fault-injection soak: one real-time mission flown through random link, process and frame faults.

The whole system runs as in the demo (simulated PX4, onboard daemon, ground station, each its own
process on loopback), with one addition: the daemon reaches the ground station through a
websocket proxy in this process, which can cut the link, delay frames or send every frame twice.
While the mission flies, the soak injects faults at random (seeded):

    link_drop        the proxy closes the link and refuses it for 1-5 s
    frame_delay      every frame waits 0.2-1.5 s in the proxy, for 5 s
    frame_duplicate  every frame is sent twice, for 5 s
    ground_restart   the ground station is stopped (SIGTERM) and started again
    ground_freeze    the ground station is frozen (SIGSTOP) for 2-6 s
    daemon_kill      the daemon is killed (SIGKILL) and started again; the operator resumes
    daemon_freeze    the daemon is frozen for 1-3 s (PX4 holds); the operator resumes
    stale_command    the daemon is frozen past a command's lifetime while the operator sends
                     ``pause``; the command must never be acted on after it expired

and then measures on the simulator's ground truth and the station's records:

- every segment flown once: the true track passes within 1 m of at least 95 % of every planned
  segment's length, and the segment index the daemon reports never goes back within a version
  (segments flown while the station was down are never reported, so the count of reported
  segments is printed, not judged);
- no mission or command acted on after its expiry (the stale pauses);
- the setpoint stream never gapped while the ground link was down: PX4 never left offboard
  during a link fault (link drops, ground restarts and freezes, frame faults);
- no hold except the injected ones: every time PX4 left offboard in coverage lies within the
  window of a fault that stops the daemon's setpoints (kill, freeze, stale command).

    .venv/bin/python benchmarks/fault_soak.py                  # 100 faults, about 15-25 minutes
    .venv/bin/python benchmarks/fault_soak.py --faults 20 --seed 3
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import csv
import io
import os
import random
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import websockets
from _repo import ROOT  # the repository on sys.path, for tests.support
from websockets.asyncio.client import connect
from websockets.asyncio.server import ServerConnection, serve

from ground_web.demo_stack import (
    DemoError,
    Stack,
    StackConfig,
    free_port,
    home_beside,
    segments_flown_fraction,
    truth_coverage,
    truth_now_s,
)
from ground_web.fences import load_fence
from ground_web.track_coverage import TruthTrack, read_truth_log

FIELDS = ROOT / "tests" / "data" / "fields"
#: Faults that stop the daemon's setpoints: PX4 leaving offboard during one is expected.
HOLDING_FAULTS = frozenset({"daemon_kill", "daemon_freeze", "stale_command"})
#: Faults of the ground side and the link: PX4 must stay in offboard through each.
LINK_FAULTS = frozenset(
    {"link_drop", "frame_delay", "frame_duplicate", "ground_restart", "ground_freeze"}
)
#: Share of a planned segment's length the true track must pass within 1 m of.
SEGMENT_FLOWN_FRACTION = 0.95
WEIGHTS = {
    "link_drop": 3,
    "frame_delay": 2,
    "frame_duplicate": 2,
    "ground_restart": 2,
    "ground_freeze": 2,
    "daemon_kill": 1,
    "daemon_freeze": 1,
    "stale_command": 1,
}


# -- the link proxy -------------------------------------------------------------------------------


@dataclass
class ProxyFaults:
    """What the proxy does to frames now (set from the soak's thread, read by the proxy's loop)."""

    refuse: bool = False
    delay_s: tuple[float, float] | None = None
    duplicate: bool = False
    generation: int = 0  # bumped to cut every open link
    frames: int = 0
    duplicated: int = 0
    delayed: int = 0


class LinkProxy:
    """A websocket relay, one frame at a time, between the daemon and the ground station."""

    def __init__(self, upstream_url: str) -> None:
        self.upstream_url = upstream_url
        self.port = free_port()
        self.faults = ProxyFaults()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name="link-proxy", daemon=True)
        self._stopped = asyncio.Event()
        self._ready = threading.Event()

    @property
    def url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/ws/vehicle"

    def start(self) -> None:
        self._thread.start()
        if not self._ready.wait(10):
            raise DemoError("the link proxy did not start")

    def stop(self) -> None:
        self._loop.call_soon_threadsafe(self._stopped.set)
        self._thread.join(10)

    def cut(self) -> None:
        self.faults.generation += 1

    def _run(self) -> None:
        self._loop.run_until_complete(self._serve())

    async def _serve(self) -> None:
        async with serve(self._relay, "127.0.0.1", self.port, compression=None, max_size=None):
            self._ready.set()
            await self._stopped.wait()

    async def _relay(self, downstream: ServerConnection) -> None:
        if self.faults.refuse:
            await downstream.close(1013, "link down (injected)")
            return
        generation = self.faults.generation
        try:
            async with connect(self.upstream_url, compression=None, max_size=None) as upstream:
                pumps = [
                    asyncio.create_task(self._pump(downstream, upstream, generation)),
                    asyncio.create_task(self._pump(upstream, downstream, generation)),
                    asyncio.create_task(self._watch(generation)),
                ]
                await asyncio.wait(pumps, return_when=asyncio.FIRST_COMPLETED)
                for task in pumps:
                    task.cancel()
        except (OSError, websockets.WebSocketException):
            pass
        with contextlib.suppress(websockets.WebSocketException):
            await downstream.close(1012, "link cut")

    async def _watch(self, generation: int) -> None:
        # The soak's thread flips these plain fields; polling them is simpler than a
        # thread-safe event per link.
        while self.faults.generation == generation and not self.faults.refuse:  # noqa: ASYNC110
            await asyncio.sleep(0.05)

    async def _pump(self, source: Any, sink: Any, generation: int) -> None:
        # One queue per direction keeps the frames in order however long each waits.
        queue: asyncio.Queue[tuple[float, str | bytes]] = asyncio.Queue()

        async def forward() -> None:
            while True:
                due_s, frame = await queue.get()
                await asyncio.sleep(max(0.0, due_s - time.monotonic()))
                if self.faults.generation != generation:
                    return
                await sink.send(frame)
                if self.faults.duplicate:
                    self.faults.duplicated += 1
                    await sink.send(frame)

        sender = asyncio.create_task(forward())
        try:
            async for frame in source:
                self.faults.frames += 1
                delay = self.faults.delay_s
                wait_s = random.uniform(*delay) if delay else 0.0
                if wait_s:
                    self.faults.delayed += 1
                await queue.put((time.monotonic() + wait_s, frame))
        finally:
            sender.cancel()


# -- the soak -------------------------------------------------------------------------------------


@dataclass
class Fault:
    kind: str
    start_s: float  # simulator time (its ground-truth clock)
    end_s: float = 0.0
    note: str = ""


# Phases of a resumed mission (it re-arms, climbs and flies back to the line), and its end.
OVER = frozenset({"ending", "done"})
RESUMED = frozenset({"arming", "taking_off", "transit", "coverage"}) | OVER


# Station and daemon share this machine's clock: the daemon's skew allowance is set this small,
# so "acted after its expiry" is measured to within it.
STALE_SKEW_S = 0.5


class TelemetryPoller:
    """Samples the station's view of the vehicle five times a second, in a thread of its own."""

    def __init__(self, url: str, token: str, vehicle_id: str) -> None:
        self._client = httpx.Client(
            base_url=url, headers={"Authorization": f"Bearer {token}"}, timeout=2.0
        )
        self._path = f"/api/vehicles/{vehicle_id}"
        self.latest: dict[str, Any] = {}
        self.connected = False
        self.samples: list[Sample] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="poller", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self._client.close()

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            with contextlib.suppress(httpx.HTTPError, ValueError):
                view = self._client.get(self._path).json()
                self.connected = bool(view.get("connected"))
                telemetry = view.get("telemetry") or {}
                self.latest = telemetry
                sample = _sample(telemetry)
                if sample is not None:
                    self.samples.append(sample)


@dataclass
class Soak:
    stack: Stack
    proxy: LinkProxy
    poller: TelemetryPoller
    rng: random.Random
    command_ttl_s: float
    faults: list[Fault] = field(default_factory=list)
    stale_acted: int = 0
    stale_sent: int = 0
    resumes: int = 0
    flight_id: str = ""

    @property
    def vehicle(self) -> str:
        return self.stack.config.vehicle_id

    def now_s(self) -> float:
        return truth_now_s(self.stack.truth_log)

    def wait(self, what: str, check: Callable[[], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if check():
                return True
            time.sleep(0.25)
        print(f"  (gave up waiting for {what} after {timeout_s:.0f} s)", flush=True)
        return False

    def phase(self) -> str:
        return str(self.poller.latest.get("phase", ""))

    def known_phase(self) -> str:
        """The vehicle's phase, waiting while the station has none to show (just restarted)."""
        self.wait("a phase from the vehicle", lambda: self.phase() != "", 30)
        return self.phase()

    def pauses_acted(self) -> int:
        """How many pause commands the daemon reported as accepted in this flight."""
        with contextlib.suppress(httpx.HTTPError, ValueError):
            flight = self.stack.client.get(f"/api/flights/{self.flight_id}", timeout=10.0).json()
            return sum(1 for e in flight.get("events", []) if e.get("code") == "command.pause")
        return -1

    def command(self, kind: str, timeout_s: float = 10.0) -> int:
        with contextlib.suppress(httpx.HTTPError):
            response = self.stack.client.post(
                f"/api/vehicles/{self.vehicle}/commands", json={"kind": kind}, timeout=timeout_s
            )
            return response.status_code
        return 0

    def resume_until_flying(self) -> None:
        """The operator's part after the daemon was stopped: resume until the phase moves on."""
        self.wait("the vehicle link", lambda: self.poller.connected, 60)
        for _ in range(10):
            if self.phase() in RESUMED:
                break
            if self.command("resume") == 200:
                self.resumes += 1
            time.sleep(2.0)
        # A resume re-arms and flies back to the line: the next fault is for the coverage.
        self.wait("coverage again", lambda: self.phase() in {"coverage", "ending", "done"}, 120)

    def inject(self, kind: str) -> Fault:
        fault = Fault(kind, self.now_s())
        p, s = self.proxy.faults, self.stack
        if kind == "link_drop":
            p.refuse = True
            time.sleep(self.rng.uniform(1.0, 5.0))
            p.refuse = False
        elif kind == "frame_delay":
            p.delay_s = (0.2, 1.5)
            time.sleep(5.0)
            p.delay_s = None
        elif kind == "frame_duplicate":
            p.duplicate = True
            time.sleep(5.0)
            p.duplicate = False
        elif kind == "ground_restart":
            s.stop("ground")
            time.sleep(self.rng.uniform(0.5, 3.0))
            s.start_ground()
        elif kind == "ground_freeze":
            self._signal("ground", signal.SIGSTOP)
            time.sleep(self.rng.uniform(2.0, 6.0))
            self._signal("ground", signal.SIGCONT)
        elif kind == "daemon_kill":
            self._signal("daemon", signal.SIGKILL)
            s.processes["daemon"].proc.wait(10)  # type: ignore[union-attr]
            s.processes.pop("daemon")
            s.start_daemon()
            # The station shows the killed daemon's last telemetry (coverage) until the new one's
            # arrives: judged too early, the restored mission would never be resumed.
            self.wait("the restarted daemon's telemetry", lambda: self.phase() != "coverage", 10)
            self.resume_until_flying()
        elif kind == "daemon_freeze":
            self._signal("daemon", signal.SIGSTOP)
            time.sleep(self.rng.uniform(1.0, 3.0))
            self._signal("daemon", signal.SIGCONT)
            time.sleep(2.0)
            self.resume_until_flying()
        elif kind == "stale_command":
            self._stale_pause(fault)
        fault.end_s = self.now_s()
        return fault

    def _stale_pause(self, fault: Fault) -> None:
        before = self.pauses_acted()
        self._signal("daemon", signal.SIGSTOP)
        self.stale_sent += 1
        status = self.command("pause", timeout_s=self.command_ttl_s + 10)
        # Past the command's lifetime and the daemon's clock-skew allowance (the station's own
        # timeout answers first); the pause frame waits in the frozen daemon's socket.
        time.sleep(STALE_SKEW_S + 2.0)
        self._signal("daemon", signal.SIGCONT)
        # Its events reach the station within a second or two; the phase alone could hide an
        # acted pause behind the hold that the freeze itself causes.
        time.sleep(6.0)
        acted = self.pauses_acted() - before
        fault.note = f"REST {status}, acted={acted}"
        if acted != 0:
            self.stale_acted += 1
        self.resume_until_flying()

    def _signal(self, name: str, sig: signal.Signals) -> None:
        proc = self.stack.processes[name].proc
        assert proc is not None
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)


#: (vehicle time s, phase, mission version, segment index) of one telemetry report.
Sample = tuple[float, str, int, int]
#: Reports further apart than this are not one stretch of flight (the station was down).
RUN_GAP_S = 1.5


def _sample(telemetry: dict[str, Any]) -> Sample | None:
    try:
        return (
            float(telemetry["t_s"]),
            str(telemetry["phase"]),
            int(telemetry.get("mission_version") or 0),
            int(telemetry.get("segment_index") or 0),
        )
    except (KeyError, TypeError, ValueError):
        return None


def _stored_samples(track_csv: str) -> list[Sample]:
    """The stored telemetry rows of the flight, in order."""
    samples = (_sample(row) for row in csv.DictReader(io.StringIO(track_csv)))
    return [s for s in samples if s is not None]


def _segments_flown_once(
    sources: list[list[Sample]], segment_count: int, flown_fraction: list[float]
) -> tuple[bool, str]:
    """The true track flew every segment, and within one uninterrupted stretch of coverage the
    reported segment never goes back.

    A resume (after a hold, a takeover or a restart) may rightly go back to where the vehicle
    stopped: the reference had run on without it. So a stretch ends at any other phase and at
    a gap in the reports.
    """
    seen: set[int] = set()
    backwards = 0
    for samples in sources:
        last: tuple[float, int, int] | None = None  # time, version, index
        for t_s, phase, version, index in samples:
            if phase != "coverage" or version == 0:
                last = None
                continue
            seen.add(index)
            if last is not None and t_s - last[0] <= RUN_GAP_S and version == last[1]:
                backwards += index < last[2]
            last = (t_s, version, index)
    # Coverage starts at the first segment after the transit.
    first = min(seen, default=0)
    unreported = sorted(set(range(first, segment_count)) - seen)
    short = [i for i, f in enumerate(flown_fraction) if f < SEGMENT_FLOWN_FRACTION]
    worst = min(flown_fraction, default=0.0)
    ok = backwards == 0 and not short and bool(flown_fraction)
    text = (
        f"{len(flown_fraction) - len(short)} of {len(flown_fraction)} planned segments flown"
        f" (>= {SEGMENT_FLOWN_FRACTION:.0%} within 1 m of the true track; worst {worst:.1%}),"
        f" {backwards} steps back within a stretch of coverage; {len(unreported)} segments"
        f" never reported to the station{' ' + str(unreported) if unreported else ''}"
    )
    return ok, text


def _offboard_exits(truth: TruthTrack, altitude_m: float, until_s: float) -> list[float]:
    """Simulator times at which PX4 left offboard at mission height, before ``until_s``."""
    exits: list[float] = []
    for i in range(1, len(truth)):
        left = truth.mode[i - 1] == "OFFBOARD" and truth.mode[i] != "OFFBOARD"
        if left and truth.t_s[i] < until_s and abs(truth.height_m[i] - altitude_m) < 3.0:
            exits.append(truth.t_s[i])
    return exits


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faults", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--field", type=Path, default=FIELDS / "fiboa_cli.geojson")
    parser.add_argument("--feature", default="fiboa_at_97")
    parser.add_argument("--width-m", type=float, default=6.0)
    parser.add_argument("--altitude-m", type=float, default=12.0)
    parser.add_argument("--command-ttl-s", type=float, default=10.0)
    parser.add_argument("--gap-s", type=float, nargs=2, default=(1.0, 4.0))
    parser.add_argument("--data-dir", type=Path, default=None)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    random.seed(args.seed)
    data_dir = args.data_dir or Path(tempfile.mkdtemp(prefix="fault-soak-"))

    fence = load_fence(args.field.read_bytes(), args.field.name, feature=args.feature)
    port = free_port()
    proxy = LinkProxy(f"ws://127.0.0.1:{port}/ws/vehicle")
    config = StackConfig(
        data_dir=data_dir,
        http_port=port,
        beaufort=3,
        seed=args.seed,
        # Resumes after kills and freezes fly parts again: the mission outlasts one 16-minute
        # battery, and a low-battery return would end it (sorties are another matter).
        extra_sim_args=("--gnss", "rtk", "--battery-ah", "30"),
        extra_daemon_env={
            "FIELD_DAEMON_GROUND_URL": proxy.url,
            "FIELD_DAEMON_MAX_CLOCK_SKEW_S": str(STALE_SKEW_S),
        },
    )
    # The ground station's child process inherits these: a command lives --command-ttl-s, and
    # its REST call waits as long for the ack.
    os.environ["FIELD_GROUND_COMMAND_TTL_S"] = str(args.command_ttl_s)
    os.environ["FIELD_GROUND_ACK_TIMEOUT_S"] = str(args.command_ttl_s)
    stack = Stack(config)
    poller = TelemetryPoller(stack.url, stack.operator_token, config.vehicle_id)
    proxy.start()
    soak = Soak(stack, proxy, poller, rng, args.command_ttl_s)
    print(f"fault soak: seed {args.seed}, {args.faults} faults, data in {data_dir}", flush=True)
    with stack.running(home_beside(fence)):
        with args.field.open("rb") as f:
            fence_json = stack.request(
                "POST", "/api/fences", files={"file": (args.field.name, f)},
                data={"feature": args.feature},
            )  # fmt: skip
        stack.wait_vehicle()
        poller.start()
        plan = stack.request(
            "POST", "/api/plans",
            json={"fence_id": fence_json["id"], "width_m": args.width_m, "bearing_deg": "auto",
                  "v_max_m_s": 5.0, "a_max_m_s2": 3.0, "altitude_m": args.altitude_m,
                  "vehicle_id": config.vehicle_id},
        )  # fmt: skip
        started = stack.send_mission(plan["id"])
        flight_id = soak.flight_id = started["flight_id"]
        soak.wait("coverage", lambda: soak.phase() == "coverage", 120)
        kinds, weights = zip(*WEIGHTS.items(), strict=True)
        while len(soak.faults) < args.faults and soak.known_phase() == "coverage":
            time.sleep(rng.uniform(*args.gap_s))
            kind = rng.choices(kinds, weights)[0]
            fault = soak.inject(kind)
            soak.faults.append(fault)
            print(
                f"  fault {len(soak.faults):3d}: {kind:16s} {fault.end_s - fault.start_s:5.1f} s"
                f" {fault.note}",
                flush=True,
            )
        soak.wait("the end of coverage", lambda: soak.known_phase() not in RESUMED - OVER, 1800)
        soak.wait("the end of the mission", lambda: soak.phase() == "done", 300)
        flight = stack.request("GET", f"/api/flights/{flight_id}")
        # Every telemetry row the station stored; the 5 Hz poller alone misses short segments.
        track_csv = stack.client.get(f"/api/flights/{flight_id}/track.csv", timeout=120.0).text
        truth = read_truth_log(stack.truth_log)
        coverage = truth_coverage(fence, truth, args.width_m, args.altitude_m)
        # The end of coverage is PX4's last sample in offboard: the end action (land) follows.
        end_of_coverage_s = max(
            (t for t, mode in zip(truth.t_s, truth.mode, strict=True) if mode == "OFFBOARD"),
            default=0.0,
        )
        exits = _offboard_exits(truth, args.altitude_m, end_of_coverage_s)
        segment_count = int(poller.latest.get("segment_count") or 0)
        flown_fraction = segments_flown_fraction(fence, truth, plan, args.altitude_m)
    poller.stop()
    proxy.stop()

    segments_ok, segments_text = _segments_flown_once(
        [poller.samples, _stored_samples(track_csv)], segment_count, flown_fraction
    )
    margin_s = 5.0
    injected = [f for f in soak.faults if f.kind in HOLDING_FAULTS]
    uninjected_holds = [
        t for t in exits if not any(f.start_s - 1 <= t <= f.end_s + margin_s for f in injected)
    ]
    link_gaps = [
        t for t in exits for f in soak.faults if f.kind in LINK_FAULTS and f.start_s <= t <= f.end_s
    ]
    completed = any(e.get("code") == "mission.completed" for e in flight.get("events", []))
    counts = {k: sum(f.kind == k for f in soak.faults) for k in WEIGHTS}
    print()
    print(
        f"faults injected: {len(soak.faults)}  " + ", ".join(f"{k} {n}" for k, n in counts.items())
    )
    print(f"frames relayed {proxy.faults.frames}, duplicated {proxy.faults.duplicated},"
          f" delayed {proxy.faults.delayed}; operator resumes {soak.resumes}")  # fmt: skip
    print(f"mission completed: {completed}; field coverage by the true track {coverage:.3f}")
    print(f"every segment flown once: {segments_ok} ({segments_text})")
    print(f"stale commands acted on after expiry: {soak.stale_acted} of {soak.stale_sent}")
    print(f"PX4 left offboard during a link fault (setpoint gap): {len(link_gaps)}")
    print(f"PX4 left offboard: {len(exits)} times, {len(uninjected_holds)} outside injected faults")
    for t in uninjected_holds:
        nearest = min(soak.faults, key=lambda f: min(abs(t - f.start_s), abs(t - f.end_s)))
        print(f"  at {t:.1f} s (simulator time); nearest fault {nearest.kind}"
              f" {nearest.start_s:.1f}-{nearest.end_s:.1f} s")  # fmt: skip
    ok = (
        completed
        and segments_ok
        and soak.stale_acted == 0
        and not link_gaps
        and not uninjected_holds
        and coverage >= 0.97
    )
    print("soak: PASS" if ok else "soak: FAIL")
    print(f"(data kept in {data_dir}; flight {flight_id})")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
