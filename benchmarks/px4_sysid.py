"""Record how PX4 answers offboard acceleration setpoints: steps, ramps and sine sweeps per axis.

Drives a PX4 vehicle (SITL, or anything MAVSDK reaches) through the daemon's own MAVSDK adapter:
arm, take off, offboard, then a programme of open-loop excitations on one axis at a time, from
hover and at cruise, each followed by a position hold (PD with an integral for the wind, the
acceleration limited) so that the vehicle never runs away. The other axes stay under the hold
while one is excited; an excitation is cut short if the vehicle strays more than ``MAX_STRAY_M``
from its anchor or goes faster than ``MAX_SPEED_M_S``.

Every row is one telemetry sample (position and velocity NED, attitude) beside the setpoint sent
right after it; that setpoint holds until the next row. The recordings feed
``benchmarks/px4_fit.py`` and the replay test.

    # PX4 v1.16.0 SITL (SIH quadrotor), started and stopped by the script, instance 1:
    python benchmarks/px4_sysid.py --start-sitl ~/px4-sitl --instance 1 \
        --session hover --out tests/data/px4/hover_calm.csv
    python benchmarks/px4_sysid.py --start-sitl ~/px4-sitl --instance 1 --wind-n 2 --wind-e -2 \
        --session hover --out tests/data/px4/hover_wind.csv
    python benchmarks/px4_sysid.py --start-sitl ~/px4-sitl --instance 1 \
        --session cruise --out tests/data/px4/cruise_calm.csv
    python benchmarks/px4_sysid.py --start-sitl ~/px4-sitl --instance 1 --wind-n 2 --wind-e -2 \
        --session cruise --out tests/data/px4/cruise_wind.csv

Each session takes about four minutes (PX4 runs in real time). Without ``--start-sitl`` the
script flies whatever autopilot ``--url`` reaches; restart PX4 between sessions.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import csv
import logging
import math
import subprocess
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from onboard_daemon.adapters.mavsdk_vehicle import MavsdkVehicle
from onboard_daemon.adapters.vehicle_port import FlightMode

log = logging.getLogger("px4_sysid")
Vec3 = tuple[float, float, float]

ALTITUDE_M = 15.0
MAX_STRAY_M = 25.0
MAX_SPEED_M_S = 9.0
HOLD_KP, HOLD_KD, HOLD_KI = 1.5, 2.0, 0.4  # per s^2, per s, per s^3
HOLD_ACC_MAX_XY, HOLD_ACC_MAX_Z = 4.0, 3.0
#: Telemetry rate asked of the autopilot; one row per sample.
RATE_HZ = 50.0
COLUMNS = (
    "t_s",
    "segment",
    "excited",
    "acc_sp_n",
    "acc_sp_e",
    "acc_sp_d",
    "pos_n",
    "pos_e",
    "pos_d",
    "vel_n",
    "vel_e",
    "vel_d",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "sih_wind_n",
    "sih_wind_e",
)
#: Rows kept around each excitation (the holds in between are only the safety loop).
KEEP_BEFORE_S, KEEP_AFTER_S = 1.0, 3.0


# --------------------------------------------------------------------------- excitations
Signal = Callable[[float], float]


@dataclass(frozen=True)
class Excitation:
    """An open-loop acceleration added on one axis (0 N, 1 E, 2 D) for ``duration_s``."""

    name: str
    axis: int
    duration_s: float
    signal: Signal
    cruise_m_s: float = 0.0  # reference speed north that the hold flies meanwhile


def doublet(amplitude: float, width_s: float) -> Signal:
    """+a for ``width_s``, -a for ``width_s``, then 0: returns to rest near where it began."""
    return lambda t: amplitude if t < width_s else (-amplitude if t < 2 * width_s else 0.0)


def ramp(peak: float, rise_s: float) -> Signal:
    """Up to ``peak`` and down again, then the mirror image."""

    def f(t: float) -> float:
        phase = t / rise_s
        if phase < 1.0:
            return peak * phase
        if phase < 2.0:
            return peak * (2.0 - phase)
        if phase < 3.0:
            return -peak * (phase - 2.0)
        if phase < 4.0:
            return -peak * (4.0 - phase)
        return 0.0

    return f


def chirp(amplitude: float, f0_hz: float, f1_hz: float, duration_s: float) -> Signal:
    """Linear sine sweep from ``f0_hz`` to ``f1_hz``."""
    k = (f1_hz - f0_hz) / duration_s
    return lambda t: amplitude * math.sin(2.0 * math.pi * (f0_hz * t + 0.5 * k * t * t))


def programme(session: str) -> list[Excitation]:
    """The manoeuvres of one session."""
    if session == "hover":
        out: list[Excitation] = []
        for axis, label in ((0, "n"), (1, "e")):
            out += [
                Excitation(f"{label}_step2", axis, 5.0, doublet(2.0, 1.5)),
                Excitation(f"{label}_ramp", axis, 5.0, ramp(3.0, 1.0)),
                Excitation(f"{label}_chirp", axis, 12.0, chirp(2.0, 0.1, 2.0, 12.0)),
                Excitation(f"{label}_tilt", axis, 3.0, doublet(14.0, 0.7)),
            ]
        out += [
            Excitation("d_step", 2, 4.0, doublet(2.0, 1.0)),
            Excitation("d_ramp", 2, 4.0, ramp(2.0, 0.8)),
            Excitation("d_chirp", 2, 10.0, chirp(1.5, 0.2, 2.0, 10.0)),
        ]
        return out
    if session == "cruise":
        v = 4.0
        return [
            Excitation("cruise_e_step", 1, 5.0, doublet(2.5, 1.5), v),
            Excitation("cruise_e_chirp", 1, 10.0, chirp(2.0, 0.1, 2.0, 10.0), v),
            Excitation("cruise_n_step", 0, 5.0, doublet(2.5, 1.5), v),
            Excitation("cruise_e_tilt", 1, 3.0, doublet(14.0, 0.7), v),
            Excitation("cruise_n_ramp", 0, 5.0, ramp(3.0, 1.0), v),
        ]
    raise ValueError(f"unknown session {session!r} (hover or cruise)")


# --------------------------------------------------------------------------- hold
@dataclass
class Hold:
    """Position hold with an integral (the wind) and a moving anchor for cruise."""

    anchor_ned_m: Vec3
    integral: list[float]
    cruise_m_s: float = 0.0

    def reference(self, dt_s: float) -> tuple[Vec3, Vec3]:
        n, e, d = self.anchor_ned_m
        self.anchor_ned_m = (n + self.cruise_m_s * dt_s, e, d)
        return self.anchor_ned_m, (self.cruise_m_s, 0.0, 0.0)

    def command(self, p: Vec3, v: Vec3, dt_s: float, *, integrate: bool = True) -> list[float]:
        ref_p, ref_v = self.reference(dt_s)
        out = []
        for i in range(3):
            err = ref_p[i] - p[i]
            if integrate:
                self.integral[i] = max(-6.0, min(6.0, self.integral[i] + HOLD_KI * err * dt_s))
            out.append(HOLD_KP * err + HOLD_KD * (ref_v[i] - v[i]) + self.integral[i])
        # Feed forward the cruise's drag (SIH: 1 per s) so the integral does not have to.
        out[0] += 1.0 * self.cruise_m_s
        h = math.hypot(out[0], out[1])
        if h > HOLD_ACC_MAX_XY:
            out[0], out[1] = out[0] * HOLD_ACC_MAX_XY / h, out[1] * HOLD_ACC_MAX_XY / h
        out[2] = max(-HOLD_ACC_MAX_Z, min(HOLD_ACC_MAX_Z, out[2]))
        return out


# --------------------------------------------------------------------------- the flight
class Recorder:
    def __init__(
        self, vehicle: MavsdkVehicle, path: Path, wind_ne_m_s: tuple[float, float]
    ) -> None:
        self.vehicle = vehicle
        self.wind = [f"{c:g}" for c in wind_ne_m_s]
        self.attitude_deg: Vec3 = (math.nan, math.nan, math.nan)
        self._file = path.open("w", newline="")
        self._csv = csv.writer(self._file)
        self._csv.writerow(COLUMNS)
        self._t0: float | None = None
        self._last_t: float | None = None

    def close(self) -> None:
        self._file.close()

    async def next_sample(self, timeout_s: float = 1.0) -> tuple[float, Vec3, Vec3]:
        """Wait for a new position/velocity sample; returns (t, p, v)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            snap = self.vehicle.telemetry.snapshot()
            t = snap.position_t_s
            if t is not None and t != self._last_t and snap.position_ned_m is not None:
                assert snap.velocity_ned_m_s is not None
                self._last_t = t
                return t, snap.position_ned_m, snap.velocity_ned_m_s
            await asyncio.sleep(0.002)
        raise RuntimeError(f"no position sample within {timeout_s} s")

    def row(
        self, t: float, segment: str, *, excited: int, acc: list[float], p: Vec3, v: Vec3
    ) -> None:
        if self._t0 is None:
            self._t0 = t
        att = self.attitude_deg
        self._csv.writerow(
            [f"{t - self._t0:.4f}", segment, excited]
            + [f"{c:.4f}" for c in (*acc, *p, *v)]
            + [f"{c:.2f}" for c in att]
            + self.wind
        )


async def _attitude(vehicle: MavsdkVehicle, rec: Recorder) -> None:
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    tel = TelemetryAsync(vehicle._system)  # the adapter streams no attitude
    with contextlib.suppress(Exception):
        await tel.set_rate_attitude_euler(RATE_HZ)
    async for att in tel.subscribe_attitude_euler():
        rec.attitude_deg = (float(att.roll_deg), float(att.pitch_deg), float(att.yaw_deg))


def _speed(v: Vec3) -> float:
    return math.sqrt(sum(c * c for c in v))


async def fly(url: str, session: str, out: Path, wind_ne_m_s: tuple[float, float]) -> None:
    vehicle = MavsdkVehicle(url, position_rate_hz=RATE_HZ)
    await vehicle.connect()
    rec = Recorder(vehicle, out, wind_ne_m_s)
    att_task = asyncio.create_task(_attitude(vehicle, rec))
    try:
        for _ in range(300):
            snap = vehicle.telemetry.snapshot()
            if snap.health_ok and snap.armable:
                break
            await asyncio.sleep(0.1)
        await vehicle.arm()
        await vehicle.takeoff(ALTITUDE_M)
        for _ in range(600):
            snap = vehicle.telemetry.snapshot()
            p = snap.position_ned_m
            if p is not None and -p[2] > ALTITUDE_M - 0.5 and snap.flight_mode is FlightMode.HOLD:
                break
            await asyncio.sleep(0.05)
        t, p, v = await rec.next_sample()
        hold = Hold(p, [0.0, 0.0, 0.0])
        await vehicle.set_acceleration_ned(0.0, 0.0, 0.0)
        await vehicle.start_offboard()
        dt = 1.0 / RATE_HZ

        async def hold_until_settled(segment: str, min_s: float, max_s: float) -> None:
            start = None
            while True:
                t, p, v = await rec.next_sample()
                start = t if start is None else start
                acc = hold.command(p, v, dt)
                await vehicle.set_acceleration_ned(*acc)
                rec.row(t, segment, excited=0, acc=acc, p=p, v=v)
                ref_p, ref_v = hold.anchor_ned_m, (hold.cruise_m_s, 0.0, 0.0)
                settled = math.dist(p, ref_p) < 0.5 and math.dist(v, ref_v) < 0.2
                if t - start >= max_s or (t - start >= min_s and settled):
                    return

        await hold_until_settled("hold", 5.0, 15.0)
        for ex in programme(session):
            if ex.cruise_m_s != hold.cruise_m_s:
                hold.cruise_m_s = ex.cruise_m_s
                await hold_until_settled("hold", 6.0, 15.0)
            t, p, v = await rec.next_sample()
            bias = hold.command(p, v, dt, integrate=False)[ex.axis]
            start = t
            log.info("%s", ex.name)
            while t - start < ex.duration_s:
                acc = hold.command(p, v, dt, integrate=False)
                # The excited axis: open loop, the hold's output at the start plus the signal.
                acc[ex.axis] = bias + ex.signal(t - start)
                await vehicle.set_acceleration_ned(*acc)
                rec.row(t, ex.name, excited=1 + ex.axis, acc=acc, p=p, v=v)
                ref_v = (hold.cruise_m_s, 0.0, 0.0)
                if math.dist(p, hold.anchor_ned_m) > MAX_STRAY_M or (
                    math.dist(v, ref_v) > MAX_SPEED_M_S
                ):
                    log.warning("%s cut short: strayed", ex.name)
                    break
                t, p, v = await rec.next_sample()
            await hold_until_settled("hold", 3.0, 12.0)
        hold.cruise_m_s = 0.0
        await hold_until_settled("hold", 4.0, 15.0)
        await vehicle.land()
        for _ in range(400):
            if not vehicle.telemetry.snapshot().in_air:
                break
            await asyncio.sleep(0.1)
    finally:
        rec.close()
        att_task.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await att_task
        await vehicle.close()


def trim(path: Path) -> None:
    """Keep the rows from KEEP_BEFORE_S before to KEEP_AFTER_S after each excitation."""
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    t = [float(r[0]) for r in body]
    spans: list[tuple[float, float]] = []
    for k, r in enumerate(body):
        if r[2] != "0":
            if spans and t[k] - spans[-1][1] < 0.1:
                spans[-1] = (spans[-1][0], t[k])
            else:
                spans.append((t[k], t[k]))
    kept = [
        r
        for k, r in enumerate(body)
        if any(lo - KEEP_BEFORE_S <= t[k] <= hi + KEEP_AFTER_S for lo, hi in spans)
    ]
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([header, *kept])


@contextlib.contextmanager
def sitl(directory: Path | None, instance: int, wind_n: float, wind_e: float) -> Iterator[None]:
    """Start a fresh PX4 SITL for this session (if asked to) and stop it afterwards."""
    if directory is None:
        yield
        return
    cmd = [str(directory / "start_sitl.sh"), "--wait-ready", "--instance", str(instance)]
    cmd += ["--param", "COM_OBL_RC_ACT=5", "--wind-n", str(wind_n), "--wind-e", str(wind_e)]
    pid = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout.strip()
    log.info("PX4 SITL pid %s: %s", pid, " ".join(cmd))
    try:
        yield
    finally:
        subprocess.run([str(directory / "stop_sitl.sh"), pid], check=False)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--session", choices=("hover", "cruise"), default="hover")
    p.add_argument("--out", type=Path, required=True, help="CSV file to write")
    p.add_argument("--url", default=None, help="MAVSDK URL (default udpin://0.0.0.0:14540+N)")
    p.add_argument("--instance", type=int, default=1, help="PX4 SITL instance (default 1)")
    p.add_argument("--start-sitl", type=Path, default=None, help="PX4 SITL kit directory")
    p.add_argument("--wind-n", type=float, default=0.0, help="SIH wind north, m/s")
    p.add_argument("--wind-e", type=float, default=0.0, help="SIH wind east, m/s")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    url = args.url or f"udpin://0.0.0.0:{14540 + args.instance}"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with sitl(args.start_sitl, args.instance, args.wind_n, args.wind_e):
        asyncio.run(fly(url, args.session, args.out, (args.wind_n, args.wind_e)))
    trim(args.out)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
