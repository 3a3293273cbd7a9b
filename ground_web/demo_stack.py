"""Run the whole system on one machine: simulated vehicle, onboard daemon, ground station.

:class:`Stack` starts the three programs as child processes (each in its own process group,
logging to ``DATA_DIR/logs``) and talks to the ground station's REST API; ``python -m ground_web
demo`` and the end-to-end tests drive it.

The processes talk over loopback only: MAVLink on a free UDP port, HTTP and the vehicle websocket
on ``--port``.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import httpx
import numpy as np
import shapely
from shapely import LineString

from ground_web.fences import Fence
from ground_web.flight_style import flown_path_latlon
from ground_web.track_coverage import TruthTrack, track_coverage_fraction
from shared.messages import FlightStyle

__all__ = [
    "ROOT",
    "DemoError",
    "ManagedProcess",
    "Stack",
    "StackConfig",
    "arrival_s",
    "free_port",
    "home_beside",
    "path_deviation_m",
    "truth_coverage",
    "truth_now_s",
]

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FIELD = ROOT / "tests" / "data" / "fields" / "fiboa_cli.geojson"
DEFAULT_FEATURE = "fiboa_at_97"


class DemoError(RuntimeError):
    """A part of the demo did not start or a request failed; the message says which."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A loopback port that was free a moment ago (TCP by default)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _raise_priority(pid: int) -> None:
    """A higher CPU priority for ``pid`` where allowed (root), else nothing.

    On the vehicle the flight controller and the onboard computer are machines of their own; on
    one shared machine the simulator and the daemon must not wait behind the ground station or a
    test runner, or their 50 Hz loops go late and the watchdog holds the vehicle.
    """
    with contextlib.suppress(OSError):
        os.setpriority(os.PRIO_PROCESS, pid, -10)


@dataclass
class ManagedProcess:
    """A child process in its own process group, so stopping it stops all it started."""

    name: str
    argv: list[str]
    env: Mapping[str, str]
    log_path: Path
    realtime: bool = False
    proc: subprocess.Popen[bytes] | None = None
    _log: IO[bytes] | None = None

    def start(self) -> None:
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = self.log_path.open("ab")
        self.proc = subprocess.Popen(
            self.argv,
            env={**os.environ, **self.env},
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            cwd=ROOT,
            start_new_session=True,
        )
        if self.realtime:
            _raise_priority(self.proc.pid)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self, grace_s: float = 5.0) -> int | None:
        """SIGTERM the group, then SIGKILL after ``grace_s``; returns the exit code."""
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=grace_s)
        if self._log is not None:
            self._log.close()
            self._log = None
        return self.proc.returncode

    def tail(self, lines: int = 20) -> str:
        try:
            text = self.log_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])


#: The simulated vehicle as the daemon's improved tracker models it, as a real vehicle is
#: calibrated: the response lag is the simulator's own (``--tau-s``); the linear drag is what
#: ``benchmarks/flight.py --calibrate`` fitted on a calm flight at 5 m/s (the simulator's drag
#: there is 0.08 + 0.015 x 5 = 0.155 /s).
SIM_VEHICLE_DRAG_PER_S = 0.153
SIM_VEHICLE_RESPONSE_LAG_S = 0.15
#: The tracker's gains for the simulated vehicle: stiffer than the defaults (which PX4 SITL's SIH
#: quad, 0.1 s slower to respond, flies best). A stop-free turn at 8 m/s reverses the velocity in
#: five seconds through Beaufort 3 gusts; on the simulator's closed loop these left the path by at
#: most 0.09-0.14 m where the defaults left it by 0.15-0.23 m (at the turns' slowest point). On
#: PX4 SITL they overshoot v_max by 9 % and leave the path farther (1.24 m against 0.84 m).
SIM_VEHICLE_TRACKER_GAINS = {"kp_per_s2": 2.5, "kv_per_s": 3.5, "observer_rad_s": 4.0}


@dataclass(frozen=True)
class StackConfig:
    """What to run and where. Secrets are kept in ``data_dir`` so a restart keeps them."""

    data_dir: Path
    http_port: int = 8000
    vehicle_id: str = "demo-uav"
    home_lat_deg: float | None = None
    home_lon_deg: float | None = None
    beaufort: int | None = None
    wind_m_s: float | None = None
    wind_from_deg: float = 270.0
    seed: int = 1
    extra_sim_args: tuple[str, ...] = ()
    extra_daemon_env: Mapping[str, str] = field(default_factory=dict)
    extra_ground_env: Mapping[str, str] = field(default_factory=dict)


def _secret(path: Path) -> str:
    """A token stored in ``path`` (created with mode 0600 on first use)."""
    if path.exists():
        return path.read_text(encoding="utf-8").strip()
    path.parent.mkdir(parents=True, exist_ok=True)
    token = secrets.token_urlsafe(24)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(token + "\n")
    return token


class Stack:
    """The three processes and a REST client for the ground station."""

    def __init__(self, config: StackConfig) -> None:
        self.config = config
        self.data_dir = config.data_dir.resolve()
        self.logs = self.data_dir / "logs"
        self.operator_token = _secret(self.data_dir / "operator_token")
        self.vehicle_token = _secret(self.data_dir / "vehicle_token")
        self.mavlink_port = free_port(socket.SOCK_DGRAM)
        self.control_port = free_port(socket.SOCK_DGRAM)
        self.url = f"http://127.0.0.1:{config.http_port}"
        stamp = time.strftime("%Y%m%d-%H%M%S")
        self.truth_log = self.logs / f"truth-{stamp}.csv"
        self.processes: dict[str, ManagedProcess] = {}
        self.client = httpx.Client(
            base_url=self.url,
            headers={"Authorization": f"Bearer {self.operator_token}"},
            timeout=30.0,
        )

    # -- processes --------------------------------------------------------------------------

    def _spawn(
        self, name: str, argv: list[str], env: Mapping[str, str], *, realtime: bool = False
    ) -> ManagedProcess:
        process = ManagedProcess(
            name, [sys.executable, *argv], env, self.logs / f"{name}.log", realtime=realtime
        )
        process.start()
        self.processes[name] = process
        return process

    def start_sim(self, home: tuple[float, float]) -> None:
        argv = [
            "-m", "onboard_daemon.sim",
            "--mavlink", f"udpout://127.0.0.1:{self.mavlink_port}",
            "--home", f"{home[0]:.7f},{home[1]:.7f}",
            "--control", f"127.0.0.1:{self.control_port}",
            "--seed", str(self.config.seed),
            "--log", str(self.truth_log),
        ]  # fmt: skip
        if self.config.beaufort is not None:
            argv += ["--beaufort", str(self.config.beaufort)]
        if self.config.wind_m_s is not None:
            argv += ["--wind-m-s", str(self.config.wind_m_s)]
        argv += ["--wind-from-deg", str(self.config.wind_from_deg), *self.config.extra_sim_args]
        self._spawn("sim", argv, {}, realtime=True)

    def start_ground(self) -> None:
        env = {
            "FIELD_GROUND_OPERATOR_TOKEN": self.operator_token,
            "FIELD_GROUND_VEHICLE_TOKENS": json.dumps({self.config.vehicle_id: self.vehicle_token}),
            **self.config.extra_ground_env,
        }
        argv = [
            "-m", "ground_web", "serve",
            "--host", "127.0.0.1",
            "--port", str(self.config.http_port),
            "--data-dir", str(self.data_dir / "ground"),
            "--log-level", "warning",
        ]  # fmt: skip
        self._spawn("ground", argv, env)
        self.wait_http()

    def start_daemon(self) -> None:
        env = {
            "FIELD_DAEMON_VEHICLE_URL": f"udpin://127.0.0.1:{self.mavlink_port}",
            "FIELD_DAEMON_GROUND_URL": f"ws://127.0.0.1:{self.config.http_port}/ws/vehicle",
            "FIELD_DAEMON_VEHICLE_ID": self.config.vehicle_id,
            "FIELD_DAEMON_VEHICLE_TOKEN": self.vehicle_token,
            "FIELD_DAEMON_STATE_DIR": str(self.data_dir / "daemon"),
            # The vehicle's 200 ms / 300 ms watchdog limits assume a dedicated onboard computer.
            # Here the simulator, the daemon and the ground station share one (virtual) machine
            # whose scheduler stalls every process now and then for 100-300 ms, which would hold
            # the simulated vehicle mid-mission; the demo allows half a second.
            "FIELD_DAEMON_SETPOINT_TIMEOUT_S": "0.5",
            "FIELD_DAEMON_TELEMETRY_TIMEOUT_S": "0.6",
            "FIELD_DAEMON_VEHICLE_DRAG_PER_S": str(SIM_VEHICLE_DRAG_PER_S),
            "FIELD_DAEMON_VEHICLE_RESPONSE_LAG_S": str(SIM_VEHICLE_RESPONSE_LAG_S),
            **{
                f"FIELD_DAEMON_TRACKER_{name.upper()}": str(value)
                for name, value in SIM_VEHICLE_TRACKER_GAINS.items()
            },
            **self.config.extra_daemon_env,
        }
        self._spawn("daemon", ["-m", "onboard_daemon", "run"], env, realtime=True)

    def stop(self, name: str) -> None:
        process = self.processes.pop(name, None)
        if process is not None:
            process.stop()

    def stop_all(self) -> None:
        # Ground first (it stops sending), then the daemon (it holds), the vehicle last.
        for name in ("ground", "daemon", "sim"):
            self.stop(name)
        self.client.close()

    def check_alive(self) -> None:
        for process in self.processes.values():
            if not process.alive():
                raise DemoError(
                    f"{process.name} exited ({process.proc.returncode if process.proc else '?'});"
                    f" last lines of {process.log_path}:\n{process.tail()}"
                )

    def wait_http(self, timeout_s: float = 30.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive()
            with contextlib.suppress(httpx.HTTPError):
                if self.client.get("/healthz", timeout=2.0).status_code == 200:
                    return
            time.sleep(0.2)
        raise DemoError(f"the ground station did not answer on {self.url} in {timeout_s:.0f} s")

    def wait_for(self, what: str, check: Callable[[], Any], timeout_s: float) -> Any:
        """Poll ``check`` every half second until it returns something true, and return that;
        :class:`DemoError` after ``timeout_s`` or as soon as a process of the stack dies."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive()
            value = check()
            if value:
                return value
            time.sleep(0.5)
        raise DemoError(f"timed out after {timeout_s:.0f} s waiting for {what}")

    def wait_vehicle(self, timeout_s: float = 60.0) -> dict[str, Any]:
        """Wait until the daemon is linked and reports a position."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.check_alive()
            with contextlib.suppress(httpx.HTTPError):
                response = self.client.get(f"/api/vehicles/{self.config.vehicle_id}")
                if response.status_code == 200:
                    view: dict[str, Any] = response.json()
                    if view.get("connected") and view.get("telemetry"):
                        return view
            time.sleep(0.5)
        raise DemoError(f"vehicle {self.config.vehicle_id} did not connect in {timeout_s:.0f} s")

    # -- REST helpers -----------------------------------------------------------------------

    def request(self, method: str, path: str, **kwargs: Any) -> Any:
        response = self.client.request(method, path, **kwargs)
        if response.status_code >= 400:
            raise DemoError(f"{method} {path}: {response.status_code} {response.text[:500]}")
        return response.json() if response.content else None

    def send_mission(
        self,
        plan_id: str,
        *,
        start_behaviour: str = "arm_and_takeoff",
        end_behaviour: str = "land",
        **options: Any,
    ) -> dict[str, Any]:
        """Send a stored plan to the stack's vehicle (``POST /api/vehicles/{id}/mission``);
        ``options`` are the request's other fields (``tracker``, ...). Returns the answer, with
        ``flight_id`` and ``version``."""
        body = {"plan_id": plan_id, "start_behaviour": start_behaviour,
                "end_behaviour": end_behaviour, **options}  # fmt: skip
        started: dict[str, Any] = self.request(
            "POST", f"/api/vehicles/{self.config.vehicle_id}/mission", json=body
        )
        return started

    def upload_fence(self, path: Path, feature: str | None) -> dict[str, Any]:
        data = {"feature": feature} if feature else {}
        with path.open("rb") as f:
            result: dict[str, Any] = self.request(
                "POST", "/api/fences", files={"file": (path.name, f)}, data=data
            )
        return result

    @contextlib.contextmanager
    def running(self, home: tuple[float, float]) -> Iterator[Stack]:
        try:
            self.start_sim(home)
            self.start_ground()
            self.start_daemon()
            yield self
        finally:
            self.stop_all()


def home_beside(fence: Fence, offset_m: float = 15.0) -> tuple[float, float]:
    """A take-off point ``offset_m`` outside the field, beside its south-westernmost corner.

    The corner is the boundary vertex nearest the south-west corner of the field's bounding
    box; the point lies ``offset_m`` from it towards that box corner (south-west for a field
    whose corner is the box's own). On a field that lies across its box, the box corner itself
    can be far from the field (76 m for the 0.36 ha ``isoxml_blt``), and every flight would
    begin and end with that transit. Should that point come closer to the field than half of
    ``offset_m`` (a concave boundary), it is the box corner moved ``offset_m`` south and west.
    """
    polygon = fence.polygon_enu()
    min_e, min_n, _, _ = polygon.bounds
    vertices = list(polygon.exterior.coords)[:-1]
    east, north = min(vertices, key=lambda v: math.dist(v, (min_e, min_n)))
    away_m = math.dist((east, north), (min_e, min_n))
    if away_m > 1e-6:
        unit = ((min_e - east) / away_m, (min_n - north) / away_m)
    else:
        unit = (-math.sqrt(0.5), -math.sqrt(0.5))
    home = (east + offset_m * unit[0], north + offset_m * unit[1])
    if polygon.distance(shapely.Point(home)) < 0.5 * offset_m:
        home = (min_e - offset_m, min_n - offset_m)
    point = fence.frame().point_from_enu(*home)
    return point.lat_deg, point.lon_deg


def truth_coverage(fence: Fence, truth: TruthTrack, width_m: float, altitude_m: float) -> float:
    """Fraction of the field covered by the flown ground-truth track at mission altitude."""
    return track_coverage_fraction(fence, truth, width_m, min_altitude_m=0.8 * altitude_m)


def _truth_at_height_enu(
    fence: Fence,
    truth: TruthTrack,
    altitude_m: float,
    t_range_s: tuple[float, float] | None = None,
    *,
    offboard_only: bool = True,
) -> np.ndarray:
    """East/north (m, fence frame) of the truth samples within 2 m of ``altitude_m`` (in
    offboard only, unless ``offboard_only`` is false)."""
    t_east, t_north = fence.frame().to_enu(np.array(truth.lat_deg), np.array(truth.lon_deg))
    t_s = np.array(truth.t_s)
    keep = np.abs(np.array(truth.height_m) - altitude_m) < 2.0
    if offboard_only:
        keep &= np.array(truth.mode) == "OFFBOARD"
    if t_range_s is not None:
        keep &= (t_s >= t_range_s[0]) & (t_s <= t_range_s[1])
    return np.column_stack([t_east[keep], t_north[keep]])


def _planned_enu(fence: Fence, plan: Mapping[str, Any]) -> np.ndarray:
    points = plan["turning_points"]
    east, north = fence.frame().to_enu([p["lat"] for p in points], [p["lon"] for p in points])
    return np.column_stack([east, north])


def _flown_path_enu(fence: Fence, plan: Mapping[str, Any]) -> np.ndarray:
    """The path the plan is flown along: its turning points, or for a stop-free plan (a plan
    view with its ``params``) the whole stop-free trajectory, run-up and run-out included."""
    points = plan["turning_points"]
    if plan.get("flight_style") == FlightStyle.STOP_FREE.value:
        params = plan["params"]
        body = {
            "turning_points": points,
            "segment_kinds": [s["kind"] for s in plan["segments"]],
            "limits": {"v_max_m_s": params["v_max_m_s"], "a_max_m_s2": params["a_max_m_s2"]},
            "flight_style": plan["flight_style"],
            "point_speeds_m_s": plan.get("point_speeds_m_s"),
        }
        latlon = flown_path_latlon(body, 0.02, whole=True)
        east, north = fence.frame().to_enu([p[0] for p in latlon], [p[1] for p in latlon])
        return np.column_stack([east, north])
    return _planned_enu(fence, plan)


def path_deviation_m(
    fence: Fence,
    truth: TruthTrack,
    plan: Mapping[str, Any],
    altitude_m: float,
    t_range_s: tuple[float, float] | None = None,
) -> tuple[float, float]:
    """Mean and max horizontal distance of the true track from the planned path (Fig. 7 error):
    the turning points' polyline, or the stop-free trajectory of a stop-free plan.

    Only offboard samples at mission height (within 2 m) count, so take-off and landing do not;
    ``t_range_s`` (simulator time) narrows it to one mission version.
    """
    flown = _truth_at_height_enu(fence, truth, altitude_m, t_range_s)
    if not len(flown):
        return math.nan, math.nan
    planned = LineString(_flown_path_enu(fence, plan))
    distances = shapely.distance(planned, shapely.points(flown))
    return float(np.mean(distances)), float(np.max(distances))


def segments_flown_fraction(
    fence: Fence,
    truth: TruthTrack,
    plan: Mapping[str, Any],
    altitude_m: float,
    *,
    within_m: float = 1.0,
    step_m: float = 0.5,
) -> list[float]:
    """Per planned segment, the share of its length the true track passed within ``within_m``.

    The segment is sampled every ``step_m``; a sample counts as flown when a truth sample at
    mission height, in any flight mode, lies within ``within_m`` of it: where the vehicle was,
    not who flew it (a stretch PX4 braked along in a failsafe is covered) and not what it
    reported (a segment flown while the ground link was down counts).
    """
    flown = _truth_at_height_enu(fence, truth, altitude_m, offboard_only=False)
    planned = _planned_enu(fence, plan)
    if not len(flown):
        return [0.0] * (len(planned) - 1)
    # The truth samples are dense (the simulator logs at its own rate), so the distance from a
    # point on the segment to the nearest sample is close to the distance to the flown line.
    samples = shapely.points(flown)
    tree = shapely.STRtree(samples)
    fractions: list[float] = []
    for a, b in itertools.pairwise(planned):
        n = max(2, math.ceil(float(np.hypot(*(b - a))) / step_m) + 1)
        along = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        hit = tree.query(shapely.points(along), predicate="dwithin", distance=within_m)
        fractions.append(len(np.unique(hit[0])) / n)
    return fractions


def planned_length_m(fence: Fence, plan: Mapping[str, Any]) -> float:
    """Horizontal length of the path the plan is flown along (see :func:`path_deviation_m`)."""
    planned = _flown_path_enu(fence, plan)
    return float(np.hypot(*np.diff(planned, axis=0).T).sum())


def flown_length_m(
    fence: Fence, truth: TruthTrack, altitude_m: float, t_range_s: tuple[float, float]
) -> float:
    """Horizontal length of the true track at mission height, offboard, within ``t_range_s``."""
    flown = _truth_at_height_enu(fence, truth, altitude_m, t_range_s)
    if len(flown) < 2:
        return 0.0
    return float(np.hypot(*np.diff(flown, axis=0).T).sum())


def truth_between(truth: TruthTrack, t0_s: float, t1_s: float = math.inf) -> TruthTrack:
    """The ground truth in simulator time ``[t0_s, t1_s]``."""
    t_s = np.array(truth.t_s)
    a = int(np.searchsorted(t_s, t0_s, side="left"))
    b = int(np.searchsorted(t_s, t1_s, side="right"))
    return TruthTrack(
        truth.t_s[a:b], truth.lat_deg[a:b], truth.lon_deg[a:b], truth.height_m[a:b],
        truth.mode[a:b],
    )  # fmt: skip


def arrival_s(
    fence: Fence,
    truth: TruthTrack,
    point: Mapping[str, float],
    after_s: float,
    before_s: float = math.inf,
) -> float:
    """Simulator time of the true track's closest pass of ``point`` in ``(after_s, before_s]``.

    For the last turning point of a plan this is the end of coverage: the vehicle comes to rest
    there, and what it does next (land, hold in the wind) is no longer tracking the path.
    """
    frame = fence.frame()
    t_s = np.array(truth.t_s)
    east, north = frame.to_enu(np.array(truth.lat_deg), np.array(truth.lon_deg))
    p_east, p_north = frame.to_enu([point["lat"]], [point["lon"]])
    later = (t_s > after_s) & (t_s <= before_s)
    if not later.any():
        raise DemoError(f"no ground truth in t = ({after_s:.1f}, {before_s:.1f}] s")
    distance = np.hypot(east[later] - p_east[0], north[later] - p_north[0])
    return float(t_s[later][int(np.argmin(distance))])


def truth_now_s(truth_log: Path) -> float:
    """The simulator time of the newest complete row of its ground-truth log."""
    with truth_log.open("rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 4096))
        lines = f.read().decode("utf-8", errors="replace").splitlines()
    for line in reversed(lines[1:-1] if len(lines) > 2 else lines):
        with contextlib.suppress(ValueError, IndexError):
            return float(line.split(",")[0])
    raise DemoError(f"no complete row in {truth_log}")
