"""``flight.py --vehicle px4``: the same field on real PX4 SITL and on the project simulator.

PX4 column: PX4 v1.16 SITL, the headless SIH quadrotor (drag 1 /s, offboard acceleration fed
forward open loop, 45 degree tilt limit), one fresh PX4 per flight, steady wind through
``SIH_WIND_N`` / ``SIH_WIND_E``. The home (``SIH_LOC_LAT0`` / ``LON0``) is the field piece's.
Simulator column: the same field piece, mission, limits and steady wind (no turbulence, no
gusts, estimate = truth) through ``onboard_daemon.sim`` with the ``px4-sih`` airframe (the
one fitted to PX4's recorded responses; ``--sim-airframe light`` for the demo's), and the daemon
given the same vehicle model as for PX4, so only the vehicle differs between the columns. Both are flown by the whole onboard
chain (daemon, executor, tracker, 50 Hz loop, real MAVSDK, a websocket ground end).

Figures are of the coverage phase only: path deviation is the distance of the vehicle's position
estimate from the planned path (PX4: EKF2's, which the daemon flies on; the simulator: its truth,
which is the estimate there with sensor noise off); tracking error is the daemon's own figure
(the distance of the estimate from the reference it flies); the top ground speed is the true one
on PX4 (SIH's ground-truth velocity, streamed as MAVLink HIL_STATE_QUATERNION on an extra link to
a recorder process) and the simulator's truth. On PX4 the distance of SIH's true position from the
path is printed beside the flight's figures (EKF2 fuses GNSS fixes with 0.2 m of noise each: the
true deviation is not the one the daemon can see or correct).

The daemon's vehicle model for PX4 comes from a step flight first (``--no-step-fit`` skips it
and uses ``--drag-per-s`` / ``--lag-s``): acceleration steps in offboard, and
:func:`fit_step_response` fits the response lag and the linear drag to the measured velocity.

    PX4_SITL_DIR=/root/px4-sitl .venv/bin/python benchmarks/flight.py --vehicle px4 --start-px4

Without ``--start-px4`` a PX4 must already be running on UDP 14540 with its home at the field
(only one flight per PX4 run is reliable, so pass one condition and one tracker); its wind is set
at run time with ``px4-param``.

Targets on PX4 (improved tracker, v 5 m/s, a 2.5 m/s^2): path deviation mean < 0.10 m and
max < 0.25 m in calm air and in 3 m/s wind; within 0.5 m and never above v_max in 5 m/s wind.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import math
import os
import statistics
import subprocess
import tempfile
import time
from collections.abc import AsyncIterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import _repo  # noqa: F401  (the repository on sys.path, for tests.support)
import numpy as np

from benchmarks._cli import add_flight_options, add_vehicle_model_options, run
from ground_web.demo_stack import SIM_VEHICLE_DRAG_PER_S, SIM_VEHICLE_RESPONSE_LAG_S
from onboard_daemon.adapters.mavsdk_vehicle import MavsdkVehicle
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.tracker import TrackerGains
from shared.messages import AckResult, Mission
from tests.onboard_daemon.adapters.daemon_harness import (
    TOKEN,
    FieldPiece,
    Harness,
    daemon_running,
    distance_to_path_m,
    field_piece,
    flying_chain,
)
from tests.onboard_daemon.adapters.ground_server import TestGround
from tests.support.sim import RunningSim

PX4_URL = "udpin://0.0.0.0:14540"
ALTITUDE_M = 10.0
WIND_FROM_DEG = 225.0  # from the south-west: the air moves north-east, SIH_WIND_N = SIH_WIND_E
#: The SIH quad: 4 x SIH_T_MAX 5 N on SIH_MASS 1 kg; MPC_TILTMAX_AIR 45 deg allows g tan 45.
PX4_THRUST_WEIGHT = 2.0
PX4_MAX_ACCELERATION_M_S2 = 9.0
#: PX4 targets, improved tracker: (mean, max) path deviation in m, and whether the true speed
#: must stay within v_max (the 5 m/s wind's target; the table shows the top speed of every row).
TARGETS = {"0": (0.10, 0.25, False), "3": (0.10, 0.25, False), "5": (None, 0.5, True)}
#: FLIGHT_DUMP=<csv>: the coverage phase tick by tick, columns t (s since coverage began), the
#: estimate's north, east, vn, ve, the reference's north, east, vn, ve (unscaled), the reference
#: clock's rate, the path deviation, the setpoint's north and east, the observer's disturbance
#: north and east, the tracker's velocity correction north and east, the GNSS Doppler speed.
DUMP: list[tuple[float, ...]] | None = [] if os.environ.get("FLIGHT_DUMP") else None


@dataclass(frozen=True)
class StepFit:
    response_lag_s: float
    drag_per_s: float
    rms_m_s: float


def fit_step_response(
    t_s: Sequence[float], a_cmd_m_s2: Sequence[float], v_m_s: Sequence[float]
) -> StepFit:
    """Fit ``dv/dt = a - k v + c``, ``da/dt = (a_cmd - a) / lag`` to a recorded step flight.

    For each lag on a 5 ms grid the lagged command is computed, then ``k`` and ``c`` by least
    squares on the velocity increments; the lag with the smallest residual wins. The lag found
    includes the telemetry's delay: it is the lag the tracker sees.

    Examples
    --------
    >>> dt, lag, k = 0.02, 0.12, 1.0
    >>> t = [i * dt for i in range(300)]
    >>> cmd = [2.0 if 1.0 <= x < 3.0 else (-2.0 if 3.0 <= x < 5.0 else 0.0) for x in t]
    >>> a = v = 0.0
    >>> vs = []
    >>> for c in cmd:
    ...     vs.append(v)
    ...     for _ in range(20):
    ...         a += (c - a) * (dt / 20) / lag
    ...         v += (a - k * v) * dt / 20
    >>> fit = fit_step_response(t, cmd, vs)
    >>> round(fit.response_lag_s, 2), round(fit.drag_per_s, 1)
    (0.12, 1.0)
    """
    t = np.asarray(t_s, dtype=float)
    cmd = np.asarray(a_cmd_m_s2, dtype=float)
    v = np.asarray(v_m_s, dtype=float)
    if len(t) < 20 or not (len(t) == len(cmd) == len(v)):
        raise ValueError(f"need >= 20 equal-length samples, got {len(t)}, {len(cmd)}, {len(v)}")
    dt = np.diff(t)
    best: StepFit | None = None
    for lag in np.arange(0.0, 0.5001, 0.005):
        a = np.zeros_like(cmd)
        for i in range(1, len(cmd)):
            k = 1.0 if lag == 0.0 else -math.expm1(-dt[i - 1] / lag)
            a[i] = a[i - 1] + k * (cmd[i - 1] - a[i - 1])
        # v[i+1] - v[i] = dt (a[i] - k v[i] + c): linear in (k, c).
        y = np.diff(v) / dt - a[:-1]
        design = np.column_stack([-v[:-1], np.ones_like(dt)])
        coef, *_ = np.linalg.lstsq(design, y, rcond=None)
        rms = float(np.sqrt(np.mean((design @ coef - y) ** 2)))
        if best is None or rms < best.rms_m_s:
            best = StepFit(float(lag), float(coef[0]), rms)
    assert best is not None
    return best


# --- PX4 SITL --------------------------------------------------------------------------------


def _sitl_dir() -> Path:
    return Path(os.environ.get("PX4_SITL_DIR", Path.home() / "px4-sitl"))


def _wind_ne(speed_m_s: float) -> tuple[float, float]:
    to = math.radians(WIND_FROM_DEG + 180.0)
    return (round(speed_m_s * math.cos(to), 3), round(speed_m_s * math.sin(to), 3))


TRUTH_UDP_PORT, TRUTH_REMOTE_PORT = 14590, 14591
_RECORDER = """
import sys, time
from pymavlink import mavutil
link = mavutil.mavlink_connection(sys.argv[1], source_system=250)
kinds = ["HIL_STATE_QUATERNION", "SYSTEM_TIME"]
with open(sys.argv[2], "w", buffering=1) as out, open(sys.argv[3], "w", buffering=1) as clock:
    while True:
        msg = link.recv_match(type=kinds, blocking=True, timeout=1.0)
        if msg is None:
            continue
        if msg.get_type() == "SYSTEM_TIME":
            clock.write(f"{time.monotonic():.4f},{msg.time_boot_ms}\\n")
        else:
            out.write(f"{time.monotonic():.4f},{msg.lat},{msg.lon},{msg.vx},{msg.vy}\\n")
"""


@contextlib.contextmanager
def truth_recorder(csv_path: Path) -> Any:
    """SIH's ground truth at 50 Hz on an extra MAVLink link, written to ``csv_path``.

    Rows: monotonic time, lat and lon (1e-7 deg), north and east velocity (cm/s). The time is
    this machine's monotonic clock, the one the daemon's loop runs on. PX4's own clock goes
    to :func:`clock_path` beside it.
    """
    d = _sitl_dir()
    bin_dir = d / "px4" / "build" / "px4_sitl_default" / "bin"
    for cmd in (
        [
            *("start", "-u", str(TRUTH_UDP_PORT), "-o", str(TRUTH_REMOTE_PORT)),
            *("-t", "127.0.0.1", "-m", "custom", "-r", "100000"),
        ],
        ["stream", "-u", str(TRUTH_UDP_PORT), "-s", "HIL_STATE_QUATERNION", "-r", "50"],
        ["stream", "-u", str(TRUTH_UDP_PORT), "-s", "SYSTEM_TIME", "-r", "10"],
    ):
        subprocess.run(
            [str(bin_dir / "px4-mavlink"), "--instance", "0", *cmd],
            capture_output=True,
            timeout=10,
            check=False,
        )
    proc = subprocess.Popen(
        [
            *(str(d / "venv" / "bin" / "python"), "-c", _RECORDER),
            *(f"udpin:127.0.0.1:{TRUTH_REMOTE_PORT}", str(csv_path), str(clock_path(csv_path))),
        ]
    )
    try:
        yield csv_path
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def clock_path(csv_path: Path) -> Path:
    """Where :func:`truth_recorder` writes PX4's clock beside the truth: rows of monotonic
    time and PX4's boot time (ms)."""
    return csv_path.with_name(csv_path.stem + "-clock.csv")


def clock_rate(csv_path: Path, t0_s: float, t1_s: float) -> float:
    """How fast PX4's clock ran against this machine's monotonic one in ``[t0_s, t1_s]``.

    PX4 SITL's SIH runs in lockstep and paces itself with a sleep per step that overruns a
    little, so its simulated time falls behind the wall clock (a few per cent on a busy
    machine). The daemon's reference runs on the wall clock: a reference at 4.85 m/s is then
    flown at 4.85 / rate m/s of SIH's own time. NaN without clock rows.
    """
    path = clock_path(csv_path)
    if not path.exists() or path.stat().st_size == 0:
        return math.nan
    rows = np.loadtxt(path, delimiter=",", ndmin=2)
    rows = rows[(rows[:, 0] >= t0_s) & (rows[:, 0] <= t1_s)]
    if len(rows) < 10 or rows[-1, 0] - rows[0, 0] < 5.0:
        return math.nan
    slope = np.polyfit(rows[:, 0], rows[:, 1] * 1e-3, 1)[0]
    return float(slope)


def read_truth(csv_path: Path, t0_s: float, t1_s: float, origin: Any) -> np.ndarray:
    """Truth rows in ``[t0_s, t1_s]`` as columns (t, north, east, vn, ve) in the daemon's frame."""
    from shared.geo import LocalFrame

    if not csv_path.exists() or csv_path.stat().st_size == 0:
        return np.empty((0, 5))
    rows = np.loadtxt(csv_path, delimiter=",", ndmin=2)
    rows = rows[(rows[:, 0] >= t0_s) & (rows[:, 0] <= t1_s)]
    if len(rows) == 0:
        return np.empty((0, 5))
    east, north = LocalFrame(origin).to_enu(list(rows[:, 1] * 1e-7), list(rows[:, 2] * 1e-7))
    return np.column_stack([rows[:, 0], north, east, rows[:, 3] / 100.0, rows[:, 4] / 100.0])


@contextlib.contextmanager
def px4_running(
    piece: FieldPiece, wind_m_s: float, *, start: bool, speed_factor: float = 1.0
) -> Any:
    """A PX4 SITL for one flight (started here and stopped after, or the one already running),
    with its ground truth recorded; yields the truth CSV's path. ``speed_factor`` is SIH's
    ``PX4_SIM_SPEED_FACTOR`` for a PX4 started here (:class:`Pace`)."""
    wn, we = _wind_ne(wind_m_s)
    d = _sitl_dir()
    csv_dir = Path(tempfile.mkdtemp(prefix="px4-truth-"))
    if not start:
        param = d / "px4" / "build" / "px4_sitl_default" / "bin" / "px4-param"
        for name, value in (("SIH_WIND_N", wn), ("SIH_WIND_E", we)):
            subprocess.run(
                [str(param), "--instance", "0", "set", name, str(value)], check=True, timeout=10
            )
        with truth_recorder(csv_dir / "truth.csv") as csv_path:
            yield csv_path
        return
    home = piece.home
    cmd = [
        str(d / "start_sitl.sh"),
        "--wait-ready",
        "--param",
        "COM_OBL_RC_ACT=5",
        "--param",
        f"SIH_LOC_LAT0={home.lat_deg:.7f}",
        "--param",
        f"SIH_LOC_LON0={home.lon_deg:.7f}",
        "--wind-n",
        str(wn),
        "--wind-e",
        str(we),
    ]
    env = {**os.environ, "PX4_SIM_SPEED_FACTOR": f"{speed_factor:.4f}"}
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False, env=env)
    if done.returncode != 0:
        raise RuntimeError(f"start_sitl.sh failed: {done.stderr[-800:]}")
    pid = done.stdout.strip()
    try:
        with truth_recorder(csv_dir / "truth.csv") as csv_path:
            yield csv_path
    finally:
        subprocess.run(
            [str(d / "stop_sitl.sh"), pid, "--clean"], capture_output=True, timeout=30, check=False
        )


@dataclass
class _Px4Link:
    """What the daemon harness reads from a simulator: only where to connect."""

    mavlink_url: str


@contextlib.asynccontextmanager
async def px4_chain(tmp: Path, piece: FieldPiece, **settings: Any) -> AsyncIterator[Harness]:
    """Daemon (real MAVSDK) + test ground against the PX4 on UDP 14540."""
    link = cast(RunningSim, _Px4Link(PX4_URL))
    async with (
        TestGround(token=TOKEN) as ground,
        daemon_running(link, ground, tmp / "state", **settings) as (daemon, task),
    ):
        yield Harness(link, ground, daemon, task, piece)


@dataclass
class Pace:
    """How fast SIH is asked to run (``PX4_SIM_SPEED_FACTOR``) so that its clock keeps up with
    the wall clock the daemon flies on (:func:`clock_rate`).

    Each flight's measured rate corrects the factor of the next: ``factor / rate``. Off
    (``adjust`` False) the factor stays as given.
    """

    factor: float = 1.0
    adjust: bool = True

    def learn(self, rate: float) -> None:
        if self.adjust and math.isfinite(rate) and 0.5 < rate < 2.0:
            self.factor = min(max(self.factor / rate, 0.8), 1.25)


async def step_flight(
    piece: FieldPiece, *, start: bool, pace: Pace, step_m_s2: float = 2.0
) -> StepFit:
    """Take off, then fly acceleration steps north in offboard; fit lag and drag to them."""
    with px4_running(piece, 0.0, start=start, speed_factor=pace.factor) as truth:
        t_start = time.monotonic()
        vehicle = MavsdkVehicle(PX4_URL, connect_timeout_s=30.0, position_rate_hz=50.0)
        await vehicle.connect()
        try:
            await vehicle.arm()
            await vehicle.takeoff(ALTITUDE_M)
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline:
                tel = vehicle.telemetry.snapshot()
                if tel.position_ned_m is not None and -tel.position_ned_m[2] > ALTITUDE_M - 0.5:
                    break
                await asyncio.sleep(0.1)
            await asyncio.sleep(3.0)
            tel = vehicle.telemetry.snapshot()
            assert tel.position_ned_m is not None
            hold = tel.position_ned_m
            plan = [(2.0, 0.0), (2.0, step_m_s2), (2.0, -step_m_s2), (2.0, 0.0)]
            times, cmds, vels = [], [], []
            await vehicle.set_acceleration_ned(0.0, 0.0, 0.0)
            await vehicle.start_offboard()
            t0 = time.monotonic()
            last_t: float | None = None
            for duration, a_n in plan:
                end = time.monotonic() + duration
                while time.monotonic() < end:
                    tel = vehicle.telemetry.snapshot()
                    p, v = tel.position_ned_m, tel.velocity_ned_m_s
                    assert p is not None and v is not None
                    # East and down held by a PD; north is the open-loop step being measured.
                    a_e = 2.0 * (hold[1] - p[1]) - 2.5 * v[1]
                    a_d = 1.0 * (hold[2] - p[2]) - 2.0 * v[2]
                    await vehicle.set_acceleration_ned(a_n, a_e, a_d)
                    if tel.position_t_s is not None and tel.position_t_s != last_t:
                        # Each estimate once, at its own time, with the command then in force.
                        last_t = tel.position_t_s
                        times.append(tel.position_t_s - t0)
                        cmds.append(a_n)
                        vels.append(v[0])
                    await asyncio.sleep(0.02)
            await vehicle.hold()
        finally:
            await vehicle.close()
        rate = clock_rate(truth, t_start, time.monotonic())
    print(f"  PX4's clock ran at {rate:.4f} of the wall clock (speed factor {pace.factor:.4f})")
    pace.learn(rate)
    return fit_step_response(times, cmds, vels)


# --- one flight ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Figures:
    column: str  # "PX4 SITL" or "simulator"
    wind_m_s: str
    tracker: str
    path_mean_m: float
    path_max_m: float
    tracking_mean_m: float
    tracking_max_m: float
    top_speed_m_s: float
    coverage_s: float
    slowed_events: int
    clock_rate: float = math.nan  # PX4's clock against the wall clock (PX4 column only)


async def _measure(  # noqa: PLR0917 (the flight's description, in its natural order)
    h: Harness, mission: Any, column: str, wind: str, tracker: str, truth: Path | None = None
) -> Figures:
    ack = await h.send_mission(mission)
    if ack.result is not AckResult.ACCEPTED:
        raise RuntimeError(f"mission refused: {ack.error}")
    await h.wait_phase(Phase.COVERAGE, timeout_s=180)
    path = h.path_ned_m(mission)
    plan = h.daemon.executor.plan
    if plan is not None and plan.flight is not None:  # stop-free: the trajectory, turns and all
        flight = plan.flight  # run-up and run-out included: coverage flies them too
        start, end = 0.0, flight.duration_s
        steps = max(int((end - start) / 0.05), 1)
        path = [
            flight.sample(start + (end - start) * k / steps).position_xy_m for k in range(steps + 1)
        ]
    deviation: list[float] = []
    tracking: list[float] = []
    speeds: list[float] = []
    t0 = time.monotonic()
    last_t: float | None = None
    while h.phase is Phase.COVERAGE:
        tel = h.daemon.vehicle.telemetry.snapshot()
        out = h.daemon.loop.last_output
        if tel.position_t_s != last_t and tel.position_ned_m is not None:
            last_t = tel.position_t_s
            p, v = tel.position_ned_m, tel.velocity_ned_m_s
            deviation.append(distance_to_path_m((p[0], p[1]), path))
            if v is not None:
                speeds.append(math.hypot(v[0], v[1]))
            if out is not None and out.progress.tracking_error_m is not None:
                tracking.append(out.progress.tracking_error_m)
            if DUMP is not None and out is not None and v is not None:
                ref = out.reference
                sp = h.daemon.loop.last_setpoint_ned_m_s2 or (0.0, 0.0, 0.0)
                DUMP.append(
                    (
                        time.monotonic() - t0,
                        p[0],
                        p[1],
                        v[0],
                        v[1],
                        *(ref.position_ned_m[:2] if ref else (math.nan, math.nan)),
                        *(ref.velocity_ned_m_s[:2] if ref else (math.nan, math.nan)),
                        h.daemon.executor.reference_clock.rate,
                        deviation[-1],
                        sp[0],
                        sp[1],
                        *h.daemon.loop.tracker.disturbance_ned_m_s2[:2],
                        *h.daemon.loop.tracker.velocity_correction_ne_m_s,
                        math.nan if tel.gnss_speed_m_s is None else tel.gnss_speed_m_s,
                    )
                )
        if time.monotonic() - t0 > 400:
            raise TimeoutError("coverage did not end within 400 s")
        await asyncio.sleep(0.02)
    elapsed = time.monotonic() - t0
    await h.wait_phase(Phase.DONE, Phase.FAILSAFE_HOLD, Phase.PILOT_CONTROL, timeout_s=60)
    if h.phase is not Phase.DONE or not deviation:
        raise RuntimeError(f"flight ended in phase {h.phase.value}: {h.event_codes()[-8:]}")
    rate = math.nan
    if truth is not None:
        origin = h.daemon.vehicle.telemetry.snapshot().origin
        rows = read_truth(truth, t0, t0 + elapsed, origin)
        if len(rows) < 10:
            raise RuntimeError(f"no ground truth recorded in {truth}")
        # The deviation stays on EKF2's estimate (the daemon's view, the stored track); the
        # truth gives the speed, in SIH's own time.
        rate = clock_rate(truth, t0, t0 + elapsed)
        true_dev = [distance_to_path_m((r[1], r[2]), path) for r in rows]
        print(
            f"  top ground speed: true {max(math.hypot(r[3], r[4]) for r in rows):.2f} m/s,"
            f" EKF2 estimate {max(speeds):.2f} m/s; PX4's clock at {rate:.4f} of the wall clock;"
            f" true path deviation mean {statistics.fmean(true_dev):.3f} max {max(true_dev):.3f} m",
            flush=True,
        )
        speeds = [float(math.hypot(r[3], r[4])) for r in rows]
    return Figures(
        column,
        wind,
        tracker,
        statistics.fmean(deviation),
        max(deviation),
        statistics.fmean(tracking) if tracking else math.nan,
        max(tracking, default=math.nan),
        max(speeds, default=math.nan),
        elapsed,
        h.event_codes().count("tracker.slowed"),
        rate,
    )


def _mission(piece: FieldPiece, mission_id: str, tracker: str, args: argparse.Namespace) -> Mission:
    """The same mission for both vehicles: the field piece at the benchmark's limits."""
    mission = piece.mission(
        mission_id=mission_id,
        tracker=tracker,
        v_max_m_s=args.v_max,
        a_max_m_s2=args.a_max,
        altitude_m=ALTITUDE_M,
    )
    if args.flight == "stop-free":
        body = mission.model_dump()
        body.update(flight_style="stop-free", turn_margin_m=args.turn_margin_m)
        mission = Mission.model_validate(body)
    return mission


def _gain_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The daemon settings for ``--kp`` / ``--kv`` / ``--cruise-margin-m-s`` where given (else
    the daemon's defaults)."""
    given = {
        "tracker_kp_per_s2": args.kp,
        "tracker_kv_per_s": args.kv,
        "cruise_margin_m_s": args.cruise_margin_m_s,
        "tracker_speed_margin_m_s": args.speed_margin_m_s,
    }
    return {name: value for name, value in given.items() if value is not None}


async def fly_px4(  # noqa: PLR0917 (the flight's description, in its natural order)
    wind: str, tracker: str, piece: FieldPiece, args: argparse.Namespace, fit: StepFit, pace: Pace
) -> Figures:
    mission = _mission(piece, f"px4w{wind}{tracker}", tracker, args)
    with (
        px4_running(piece, float(wind), start=args.start_px4, speed_factor=pace.factor) as truth,
        tempfile.TemporaryDirectory(prefix="flight-px4-") as tmp,
    ):
        async with px4_chain(
            Path(tmp),
            piece,
            vehicle_drag_per_s=fit.drag_per_s,
            vehicle_response_lag_s=fit.response_lag_s,
            thrust_weight=PX4_THRUST_WEIGHT,
            max_acceleration_m_s2=PX4_MAX_ACCELERATION_M_S2,
            tracker_velocity_blend_rad_s=args.velocity_blend_rad_s,
            **_gain_settings(args),
        ) as h:
            if args.ki > 0.0:
                # No daemon setting for it: the loop's config is swapped before the flight.
                cfg = h.daemon.loop.config
                gains = dataclasses.replace(cfg.tracker_gains, ki_per_s3=args.ki)
                h.daemon.loop.config = dataclasses.replace(cfg, tracker_gains=gains)
            figures = await _measure(h, mission, "PX4 SITL", wind, tracker, truth)
    pace.learn(figures.clock_rate)
    return figures


async def fly_sim(
    wind: str, tracker: str, piece: FieldPiece, args: argparse.Namespace, fit: StepFit
) -> Figures:
    mission = _mission(piece, f"simw{wind}{tracker}", tracker, args)
    wind_args = (
        ("--wind-m-s", wind, "--wind-from-deg", str(WIND_FROM_DEG)) if float(wind) > 0 else ()
    )
    # The daemon flies the simulated airframe with the vehicle model and the limits it flies PX4
    # with when the airframe is the one fitted to PX4: then only the vehicle differs between the
    # columns. (With the daemon's default clamp, 6 m/s^2, a 5 m/s wind, 5 m/s^2 of drag, leaves
    # the SIH quad too little to fly v_max into it, and the reference slows to a crawl.)
    fitted = args.sim_airframe == "px4-sih"
    limits = (
        {"thrust_weight": PX4_THRUST_WEIGHT, "max_acceleration_m_s2": PX4_MAX_ACCELERATION_M_S2}
        if fitted
        else {}
    )
    with tempfile.TemporaryDirectory(prefix="flight-sim-") as tmp:
        async with flying_chain(
            Path(tmp),
            "--airframe",
            args.sim_airframe,
            *wind_args,
            piece=piece,
            sensor_noise=False,
            seed=args.seed,
            vehicle_drag_per_s=fit.drag_per_s if fitted else SIM_VEHICLE_DRAG_PER_S,
            vehicle_response_lag_s=fit.response_lag_s if fitted else SIM_VEHICLE_RESPONSE_LAG_S,
            tracker_velocity_blend_rad_s=args.velocity_blend_rad_s,
            **limits,
            **_gain_settings(args),
        ) as h:
            return await _measure(h, mission, "simulator", wind, tracker)


def _verdict(px4: Figures | None, v_max: float) -> str:
    if px4 is None or px4.tracker != "improved":
        return ""
    mean_t, max_t, speed_t = TARGETS[px4.wind_m_s]
    ok = px4.path_max_m < max_t and (mean_t is None or px4.path_mean_m < mean_t)
    if speed_t:
        # The top speed is SIH's true one: no allowance for estimate noise.
        ok = ok and px4.top_speed_m_s <= v_max
    want = f"max<{max_t}" + ("" if mean_t is None else f", mean<{mean_t}")
    want += f", v<={v_max:g}" if speed_t else ""
    return f"{'PASS' if ok else 'FAIL'} ({want})"


def print_table(
    results: dict[tuple[str, str, str], Figures | None], args: argparse.Namespace
) -> None:
    def cell(key: tuple[str, str, str]) -> str:
        if key not in results:
            return f"{'not flown':>40}"
        f = results[key]
        if f is None:
            return f"{'failed':>40}"
        return (
            f"{f.path_mean_m:5.3f} {f.path_max_m:5.3f} | {f.tracking_mean_m:5.2f} "
            f"{f.tracking_max_m:5.2f} | {f.top_speed_m_s:4.2f} {f.coverage_s:5.1f} {f.slowed_events:2d}"
        )

    print(
        "\nCoverage phase only. Per column: path deviation mean / max (m) | tracking error mean /"
        " max (m) | top ground speed (m/s), coverage time (s), tracker.slowed events"
    )
    head = f"{'wind':>5} {'tracker':>9}  {'PX4 SITL (SIH quad)':^40}  {'project simulator':^40}  PX4 target"
    print(head)
    print("-" * len(head))
    for wind in args.winds:
        for tracker in args.trackers:
            px4 = results.get(("px4", wind, tracker))
            print(
                f"{wind + ' m/s':>5} {tracker:>9}  {cell(('px4', wind, tracker))}"
                f"  {cell(('sim', wind, tracker))}  {_verdict(px4, args.v_max)}"
            )


async def main_async(args: argparse.Namespace) -> int:
    piece = field_piece(width_m=args.width_m, size_m=(args.length_m, args.depth_m))
    given = args.px4_speed_factor
    pace = Pace(1.0 if given is None else given, adjust=given is None)
    if args.no_step_fit:
        fit = StepFit(args.lag_s, args.drag_per_s, math.nan)
        print(f"PX4 vehicle model (given): lag {fit.response_lag_s} s, drag {fit.drag_per_s} /s")
    else:
        print("step flight on PX4 SITL (acceleration steps of 2 m/s^2 north) ...", flush=True)
        fit = await step_flight(piece, start=args.start_px4, pace=pace)
        print(
            f"  fitted response lag {fit.response_lag_s:.3f} s, drag {fit.drag_per_s:.3f} /s"
            f" (rms {fit.rms_m_s:.3f} m/s^2); the PX4 flights use them",
            flush=True,
        )
    results: dict[tuple[str, str, str], Figures | None] = {}
    for wind in args.winds:
        for tracker in args.trackers:
            for column in args.columns:
                print(f"flying {column}, wind {wind} m/s, {tracker} tracker ...", flush=True)
                try:
                    if column == "px4":
                        f = await fly_px4(wind, tracker, piece, args, fit, pace)
                    else:
                        f = await fly_sim(wind, tracker, piece, args, fit)
                except (RuntimeError, TimeoutError, AssertionError, OSError) as exc:
                    print(f"  failed: {type(exc).__name__}: {exc}", flush=True)
                    results[(column, wind, tracker)] = None
                    continue
                results[(column, wind, tracker)] = f
                print(
                    f"  path mean {f.path_mean_m:.3f} max {f.path_max_m:.3f} m, tracking mean"
                    f" {f.tracking_mean_m:.2f} max {f.tracking_max_m:.2f} m, top speed"
                    f" {f.top_speed_m_s:.2f} m/s, {f.coverage_s:.0f} s",
                    flush=True,
                )
    print_table(results, args)
    rates = [
        f"{f.wind_m_s}/{f.tracker} {f.clock_rate:.3f}"
        for f in results.values()
        if f and f.column == "PX4 SITL"
    ]
    print(
        "PX4's clock against the wall clock (SIH's truth speeds are in PX4's time): "
        + ", ".join(rates)
    )
    if DUMP is not None:
        np.savetxt(os.environ["FLIGHT_DUMP"], np.array(DUMP), fmt="%.4f", delimiter=",")
    n = len(piece.turning_points)
    print(
        f"\nField: Fields2Cover test1 parcel, a {args.length_m:g} x {args.depth_m:g} m piece"
        f" ({n - 1} segments, width {args.width_m:g} m); v_max {args.v_max:g} m/s, a_max"
        f" {args.a_max:g} m/s^2, {ALTITUDE_M:g} m altitude; steady wind from {WIND_FROM_DEG:g} deg."
    )
    fitted = args.sim_airframe == "px4-sih"
    sim_drag = fit.drag_per_s if fitted else SIM_VEHICLE_DRAG_PER_S
    sim_lag = fit.response_lag_s if fitted else SIM_VEHICLE_RESPONSE_LAG_S
    print(
        f"PX4 column: daemon drag {fit.drag_per_s:.3f} /s, lag {fit.response_lag_s:.3f} s,"
        f" clamp {PX4_MAX_ACCELERATION_M_S2} m/s^2; simulator column: airframe"
        f" {args.sim_airframe}, daemon drag {sim_drag:.3f} /s, lag {sim_lag:.3f} s,"
        f" clamp {PX4_MAX_ACCELERATION_M_S2 if fitted else 'the daemon default'} m/s^2, steady"
        " wind only (no turbulence, no gusts, no sensor noise)."
    )
    return 0 if all(r is not None for r in results.values()) else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="flight.py --vehicle px4", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("--start-px4", action="store_true", help="start a PX4 per flight")
    parser.add_argument("--winds", nargs="+", default=["0", "3", "5"], choices=["0", "3", "5"])
    add_flight_options(parser, v_max_m_s=5.0, a_max_m_s2=2.5, length_m=40.0, depth_m=20.0)
    parser.add_argument("--columns", nargs="+", default=["px4", "sim"], choices=["px4", "sim"])
    parser.add_argument(
        "--flight",
        choices=["rest-to-rest", "stop-free"],
        default="rest-to-rest",
        help="flight style of the mission",
    )
    parser.add_argument(
        "--turn-margin-m",
        type=float,
        default=10.0,
        help="stop-free: how far beyond the field piece's fence the turns may reach",
    )
    parser.add_argument(
        "--sim-airframe",
        default="px4-sih",
        help="the simulator column's airframe (default px4-sih, the one fitted to PX4)",
    )
    parser.add_argument(
        "--px4-speed-factor",
        type=float,
        help="SIH's PX4_SIM_SPEED_FACTOR (with --start-px4); default: learnt flight by flight"
        " so that PX4's clock keeps up with the wall clock",
    )
    parser.add_argument("--no-step-fit", action="store_true", help="use --lag-s / --drag-per-s")
    add_vehicle_model_options(
        parser,
        drag_per_s=1.0,
        lag_s=0.1,
        defaults="used with --no-step-fit, else the step flight's fit",
    )
    parser.add_argument(
        "--ki", type=float, default=0.0, help="improved tracker's position integral (1/s^3)"
    )
    parser.add_argument("--kp", type=float, help="trackers' position gain (1/s^2)")
    parser.add_argument("--kv", type=float, help="trackers' velocity gain (1/s)")
    parser.add_argument(
        "--cruise-margin-m-s",
        type=float,
        help="how far under v_max the daemon plans the path (default: the daemon's, 0.15)",
    )
    parser.add_argument(
        "--speed-margin-m-s",
        type=float,
        help="how far under v_max the improved tracker's speed cap holds (default: the daemon's)",
    )
    parser.add_argument(
        "--velocity-blend-rad-s",
        type=float,
        default=TrackerGains().velocity_blend_rad_s,
        help="improved tracker: how fast its velocity's slow part comes from the position"
        " (0: the estimate's velocity as it is; default %(default)s)",
    )
    return run(parser, argv, main_async)


if __name__ == "__main__":
    raise SystemExit(main())
