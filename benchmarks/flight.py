"""Fly the same field in the simulator at Beaufort 0, 3 and 5-6 with both trackers, in one run.

Every flight is the whole onboard chain: the daemon (its executor, tracker and 50 Hz loop) in this
process, real MAVSDK, the simulated PX4 in its own process with wind, turbulence, gusts and sensor
noise, and a websocket ground end sending the mission. Tracking error is measured against the
simulator's ground truth (not the vehicle's estimate), as the horizontal distance from the planned
path while the daemon flies the coverage phase.

    .venv/bin/python benchmarks/flight.py                 # 6 flights, about 6 minutes
    .venv/bin/python benchmarks/flight.py --conditions 3 --trackers improved
    .venv/bin/python benchmarks/flight.py --calibrate     # fit the drag on a calm flight first

The daemon's vehicle model (``--drag-per-s``, ``--lag-s``) defaults to the simulated vehicle's
calibration, as the demo flies it; ``--drag-per-s 0`` leaves all drag to the observer.

Targets (improved tracker): mean < 0.10 m and max < 0.25 m at Beaufort 3, max < 0.40 m at
Beaufort 5-6; loop period jitter p99 <= 2 ms. The paper's real flights: mean < 0.2 m, max ~0.4 m.

``--vehicle px4`` flies real PX4 v1.16 SITL (the headless SIH quadrotor, see
benchmarks/flight_px4.py) in calm air and steady 3 and 5 m/s wind, both trackers, and the same
field, wind and limits through the project simulator in the same run, side by side.
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import _repo  # noqa: F401  (the repository on sys.path, for tests.support)

from benchmarks._cli import add_flight_options, add_vehicle_model_options, run
from ground_web.demo_stack import SIM_VEHICLE_DRAG_PER_S, SIM_VEHICLE_RESPONSE_LAG_S
from onboard_daemon.core.phases import Phase
from onboard_daemon.loop_timing import TimingSummary
from shared.messages import AckResult
from tests.onboard_daemon.adapters.daemon_harness import (
    FieldPiece,
    distance_to_path_m,
    field_piece,
    flying_chain,
)

CONDITIONS: dict[str, tuple[str, ...]] = {
    "0": ("--beaufort", "0"),
    "3": ("--beaufort", "3"),
    # Beaufort 5 turbulence and gusts, steady wind at the 5/6 boundary.
    "5-6": ("--beaufort", "5", "--wind-m-s", "10.8"),
}
TARGETS = {("3", "improved"): (0.10, 0.25), ("5-6", "improved"): (None, 0.40)}
JITTER_P99_TARGET_MS = 2.0


@dataclass(frozen=True)
class FlightResult:
    condition: str
    tracker: str
    mean_error_m: float
    max_error_m: float
    p95_error_m: float
    mission_time_s: float
    planned_time_s: float
    timing: TimingSummary  # the control loop's, over the mission
    watchdog_trips: int
    drag_fit_per_s: float | None  # what the daemon fitted in cruise (improved tracker)


async def fly(
    condition: str,
    tracker: str,
    piece: FieldPiece,
    *,
    seed: int,
    v_max: float,
    a_max: float,
    sensor_noise: bool = True,
    gnss: str = "rtk",
    vehicle: dict[str, Any] | None = None,
) -> FlightResult:
    with tempfile.TemporaryDirectory(prefix="flight-bench-") as tmp:
        async with flying_chain(
            Path(tmp),
            *CONDITIONS[condition],
            *(("--gnss", gnss) if sensor_noise else ()),
            piece=piece,
            sensor_noise=sensor_noise,
            seed=seed,
            **(vehicle or {}),
        ) as h:
            mission = piece.mission(
                mission_id=f"bench-{condition}-{tracker}".replace("-", "").replace(".", ""),
                tracker=tracker,
                v_max_m_s=v_max,
                a_max_m_s2=a_max,
            )
            ack = await h.send_mission(mission)
            if ack.result is not AckResult.ACCEPTED:
                raise RuntimeError(f"mission refused: {ack.error}")
            await h.wait_phase(Phase.COVERAGE, timeout_s=120)
            t0_sim = float((await h.status())["t_s"])
            t0 = time.monotonic()
            h.daemon.loop.stats.reset()
            await h.wait_phase(Phase.DONE, Phase.FAILSAFE_HOLD, Phase.PILOT_CONTROL, timeout_s=300)
            elapsed = time.monotonic() - t0
            t1_sim = float((await h.status())["t_s"])
            timing = h.daemon.loop.stats.summary()
            plan = h.daemon.executor.plan
            assert plan is not None
            path = h.path_ned_m(mission)
            rows = [r for r in h.truth() if t0_sim <= float(r["t_s"]) <= t1_sim]
            errors = [
                distance_to_path_m((float(r["north_m"]), float(r["east_m"])), path) for r in rows
            ]
            trips = h.event_codes().count("watchdog.hold")
            fit = h.daemon.loop.last_drag_fit
            if h.phase is not Phase.DONE:
                raise RuntimeError(f"flight ended in phase {h.phase.value}: {h.event_codes()}")
    errors.sort()
    return FlightResult(
        condition=condition,
        tracker=tracker,
        mean_error_m=statistics.fmean(errors),
        max_error_m=errors[-1],
        p95_error_m=errors[int(0.95 * (len(errors) - 1))],
        mission_time_s=elapsed,
        planned_time_s=plan.remaining_duration_s[0],
        timing=timing,
        watchdog_trips=trips,
        drag_fit_per_s=None if fit is None else fit.drag_per_s,
    )


def _verdict(result: FlightResult) -> str:
    target = TARGETS.get((result.condition, result.tracker))
    if target is None:
        return ""
    mean_t, max_t = target
    ok = result.max_error_m < max_t and (mean_t is None or result.mean_error_m < mean_t)
    want = f"max<{max_t}" + ("" if mean_t is None else f", mean<{mean_t}")
    return f"{'PASS' if ok else 'FAIL'} ({want})"


def print_table(results: list[FlightResult], piece: FieldPiece) -> None:
    n = len(piece.turning_points)
    print(
        f"\nField: Fields2Cover test1 parcel, a {n - 1}-segment piece; ground truth from the simulator"
    )
    header = (
        f"{'Beaufort':>8} {'tracker':>9} {'mean m':>7} {'p95 m':>6} {'max m':>6} "
        f"{'time s':>7} {'plan s':>7} {'jit p50':>7} {'jit p99':>7} {'late p99':>8} "
        f"{'cpu p99':>7} {'skip':>4} {'wd':>2}  target"
    )
    print(header)
    print("-" * len(header))
    for r in results:
        t = r.timing
        print(
            f"{r.condition:>8} {r.tracker:>9} {r.mean_error_m:7.3f} {r.p95_error_m:6.3f} "
            f"{r.max_error_m:6.3f} {r.mission_time_s:7.1f} {r.planned_time_s:7.1f} "
            f"{t.period_error_p50_ms:7.2f} {t.period_error_p99_ms:7.2f} {t.lateness_p99_ms:8.2f} "
            f"{t.compute_p99_ms:7.2f} {t.skipped:4d} {r.watchdog_trips:2d}  {_verdict(r)}"
        )
    worst = max((r.timing.period_error_p99_ms for r in results), default=math.nan)
    print(
        f"\nloop period jitter p99 (worst flight) {worst:.2f} ms: "
        f"{'PASS' if worst <= JITTER_P99_TARGET_MS else 'FAIL'} (<= {JITTER_P99_TARGET_MS} ms); "
        "times in ms are |period - 20 ms| (jit), wake-up minus deadline (late), tick compute (cpu)"
    )
    print("paper's real flights (Beaufort ~3): mean < 0.2 m, max about 0.4 m")


async def baseline_lateness_ms(seconds: float = 5.0) -> tuple[float, float]:
    """p50 / p99 wake-up lateness of a bare 50 Hz asyncio loop in this process, right now.

    The daemon cannot be steadier than the machine it runs on: on a shared or throttled machine
    this baseline shows how much of the loop's jitter is the machine's.
    """
    loop = asyncio.get_running_loop()
    start = loop.time()
    late = []
    for k in range(1, int(seconds * 50) + 1):
        deadline = start + k * 0.02
        await asyncio.sleep(max(deadline - loop.time(), 0.0))
        late.append((loop.time() - deadline) * 1e3)
    late.sort()
    return late[len(late) // 2], late[int(0.99 * (len(late) - 1))]


async def fly_or_report(
    condition: str,
    tracker: str,
    piece: FieldPiece,
    args: argparse.Namespace,
    *,
    drag_per_s: float,
) -> FlightResult | None:
    """One flight with the command line's settings; None (said on stdout) if it failed."""
    try:
        return await fly(
            condition,
            tracker,
            piece,
            seed=args.seed,
            v_max=args.v_max,
            a_max=args.a_max,
            sensor_noise=not args.no_sensor_noise,
            gnss=args.gnss,
            vehicle={"vehicle_drag_per_s": drag_per_s, "vehicle_response_lag_s": args.lag_s},
        )
    except (RuntimeError, TimeoutError) as exc:
        print(f"  failed: {type(exc).__name__}: {exc}", flush=True)
        return None


#: The calibration flight's piece: lines long enough for several seconds of settled cruise each.
CALIBRATION_SIZE_M = (60.0, 20.0)


async def calibrate(args: argparse.Namespace) -> float | None:
    """Fly a long-lined piece in calm air with no drag model; the daemon's drag fit, or None."""
    length_m, depth_m = CALIBRATION_SIZE_M
    print(
        f"calibration flight: {length_m:.0f} x {depth_m:.0f} m piece, Beaufort 0, improved"
        f" tracker, v_max {args.v_max} m/s, vehicle_drag_per_s 0 ...",
        flush=True,
    )
    piece = field_piece(width_m=args.width_m, size_m=CALIBRATION_SIZE_M)
    result = await fly_or_report("0", "improved", piece, args, drag_per_s=0.0)
    if result is None:
        return None
    if result.drag_fit_per_s is None:
        print("  the daemon reported no drag fit (too little settled cruise)")
        return None
    print(f"  fitted drag {result.drag_fit_per_s:.3f} /s; the flights below use it", flush=True)
    return result.drag_fit_per_s


async def main_async(args: argparse.Namespace) -> int:
    p50, p99 = await baseline_lateness_ms()
    print(
        f"machine baseline: a bare 50 Hz asyncio loop wakes late by p50 {p50:.2f} / p99 {p99:.2f} ms"
    )
    piece = field_piece(width_m=args.width_m, size_m=(args.length_m, args.depth_m))
    if args.calibrate:
        drag = await calibrate(args)
        if drag is None:
            return 1
        args.drag_per_s = drag
    results: list[FlightResult] = []
    for condition in args.conditions:
        for tracker in args.trackers:
            print(f"flying Beaufort {condition} with the {tracker} tracker ...", flush=True)
            result = await fly_or_report(
                condition, tracker, piece, args, drag_per_s=args.drag_per_s
            )
            if result is None:
                continue
            results.append(result)
            print(
                f"  mean {result.mean_error_m:.3f} m, max {result.max_error_m:.3f} m, "
                f"{result.mission_time_s:.1f} s (plan {result.planned_time_s:.1f} s)",
                flush=True,
            )
    print_table(results, piece)
    print(f"daemon's vehicle model: drag {args.drag_per_s:.3f} /s, response lag {args.lag_s} s")
    print(
        f"sensor noise: {'off' if args.no_sensor_noise else f'on, {args.gnss} GNSS (estimate = truth + noise + slow bias)'}"
    )
    return 0 if len(results) == len(args.conditions) * len(args.trackers) else 1


def main(argv: list[str] | None = None) -> int:
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument(
        "--vehicle",
        choices=["sim", "px4"],
        default="sim",
        help="sim (this benchmark) or px4: PX4 SITL beside the simulator (see --vehicle px4 -h)",
    )
    chosen, rest = pre.parse_known_args(argv)
    if chosen.vehicle == "px4":
        from benchmarks.flight_px4 import main as px4_main  # its own options: --vehicle px4 -h

        return px4_main(rest)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], parents=[pre])
    parser.add_argument(
        "--conditions", nargs="+", default=list(CONDITIONS), choices=list(CONDITIONS)
    )
    add_flight_options(parser, v_max_m_s=4.0, a_max_m_s2=2.0, length_m=24.0, depth_m=16.0)
    parser.add_argument(
        "--no-sensor-noise", action="store_true", help="estimate = truth (isolates the tracker)"
    )
    parser.add_argument(
        "--gnss",
        choices=["rtk", "standard"],
        default="rtk",
        help="simulated position estimate: RTK fix (2 cm bias) or standard GNSS (0.3 m bias)",
    )
    add_vehicle_model_options(
        parser,
        drag_per_s=SIM_VEHICLE_DRAG_PER_S,
        lag_s=SIM_VEHICLE_RESPONSE_LAG_S,
        defaults="the simulated vehicle's calibration, as the demo flies it",
    )
    parser.add_argument(
        "--calibrate",
        action="store_true",
        help="first fly a calm calibration flight and use the drag the daemon fits from it",
    )
    return run(parser, argv, main_async)


if __name__ == "__main__":
    raise SystemExit(main())
