"""Segment trajectories and trackers: planning time, per-tick cost, durations, wind rejection.

Run: ``.venv/bin/python benchmarks/trajectory.py [--plot fig3.png] [--quick] [--turns-only]``.
Prints figures side by side with the paper's profile; nothing is asserted (timings depend on the
machine). ``--turns-only`` prints only the stop-free turn table (the closed-loop runs take a while).
"""

from __future__ import annotations

import argparse
import functools
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ruckig import InputParameter, Result, Ruckig, Trajectory

from onboard_daemon.core.plant import Plant, PlantParams, TrackingRun, fly
from onboard_daemon.core.tracker import (
    Measurement,
    Reference,
    TrackerGains,
    make_tracker,
)
from shared.trajectory import (
    ChainedSegment,
    Limits,
    MissionTrajectory,
    moving_start_segment,
    plan_turn,
    rest_to_rest_profile,
)


def lawn_points(lines: int, length_m: float, spacing_m: float) -> list[tuple[float, float]]:
    """Boustrophedon turning points: ``lines`` lines joined by connections (2 lines - 1 segments)."""
    points: list[tuple[float, float]] = []
    for k in range(lines):
        a, b = (0.0, k * spacing_m), (length_m, k * spacing_m)
        points.extend([a, b] if k % 2 == 0 else [b, a])
    return points


def best_of(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_planning(quick: bool) -> None:
    points = lawn_points(151, 50.0, 4.0)[:301]  # 300 segments
    limits = Limits(8.0, 3.0)
    seconds = best_of(lambda: MissionTrajectory.from_waypoints(points, limits), 5 if quick else 20)
    mission = MissionTrajectory.from_waypoints(points, limits)
    print("## Planning")
    print(
        f"300-segment mission (150 x 50 m lines, 4 m connections, v 8, a 3): {seconds * 1e3:.2f} ms"
    )
    print(
        f"  duration {mission.duration_s:.1f} s, length {mission.length_m:.0f} m, "
        f"cruise fraction (5 %) {mission.cruise_fraction():.3f}"
    )
    starts = [
        ((4.0, 1.0), (1.0, -0.5), (20.0, 30.0)),
        ((7.5, 0.0), (0.0, 2.0), (20.0, 30.0)),
        ((9.0, 0.0), (0.0, 0.0), (20.0, 30.0)),
        ((6.0, 0.0), (-2.0, 0.0), (-150.0, 80.0)),
        ((3.0, 3.0), (1.0, 0.0), (2.0, 1.0)),
    ]
    for v0, a0, target in starts:
        plan = functools.partial(moving_start_segment, (0.0, 0.0), v0, a0, target, limits)
        seconds = best_of(plan, 3 if quick else 10)
        seg = plan()
        form = (
            " + ".join(type(p).__name__ for p in seg.pieces)
            if isinstance(seg, ChainedSegment)
            else type(seg).__name__
        )
        print(
            f"moving start v0={v0} a0={a0} -> {target}: {seconds * 1e3:.1f} ms, {form}, "
            f"T {seg.duration_s:.3f} s, peaks v {seg.peak_velocity_m_s:.3f} "
            f"a {seg.peak_acceleration_m_s2:.3f}, within {getattr(seg, 'within_limits', True)}"
        )


def bench_tick(quick: bool) -> None:
    points = lawn_points(151, 50.0, 4.0)[:301]
    mission = MissionTrajectory.from_waypoints(points, Limits(8.0, 3.0))
    n = 20_000 if quick else 200_000
    times = [mission.duration_s * ((k * 0.6180339887) % 1.0) for k in range(n)]
    print("## Per control tick (sample + tracker update), 300-segment mission")
    t0 = time.perf_counter()
    for t in times:
        mission.sample(t)
    sample_us = (time.perf_counter() - t0) / n * 1e6
    print(f"mission.sample alone: {sample_us:.2f} us")
    for kind in ("paper", "improved"):
        tracker = make_tracker(kind, TrackerGains(drag_per_s=0.5))
        meas = Measurement((0.1, 0.2, -10.0), (1.0, 0.0, 0.0))
        per_tick = []
        for _ in range(3):
            t0 = time.perf_counter()
            for t in times:
                s = mission.sample(t)
                p, v, a = s.position_xy_m, s.velocity_xy_m_s, s.acceleration_xy_m_s2
                tracker.update(
                    Reference((p[0], p[1], -10.0), (v[0], v[1], 0.0), (a[0], a[1], 0.0)), meas, 0.02
                )
            per_tick.append((time.perf_counter() - t0) / n * 1e6)
        print(f"{kind:9} tracker: {min(per_tick):.2f} us per tick (target <= 20 us)")


def ruckig_duration_s(length_m: float, v: float, a: float, j: float) -> float:
    otg = Ruckig(1)
    inp = InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [length_m], [0.0], [0.0]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = Trajectory(1)
    result = otg.calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise RuntimeError(f"ruckig failed for {length_m} m: {result}")
    return float(traj.duration)


def trapezoid_s(length_m: float, v: float, a: float) -> float:
    """Jerk-unlimited bound: bang-coast-bang (triangle below v^2 / a)."""
    return length_m / v + v / a if length_m >= v * v / a else 2.0 * math.sqrt(length_m / a)


def bench_durations() -> None:
    print(
        "## Segment durations: paper profile vs ruckig (same v, a, and the profile's peak jerk) vs trapezoid"
    )
    for v, a in ((10.0, 5.0), (8.0, 3.0), (5.0, 3.0)):
        limits = Limits(v, a)
        s_th = rest_to_rest_profile(0.0, limits).s_th_m
        print(f"v_max {v:g} m/s, a_max {a:g} m/s^2 (s_th {s_th:.2f} m)")
        print(
            f"  {'length m':>9} {'kind':>9} {'paper s':>8} {'jerk':>7} {'ruckig s':>8} {'trap s':>7} {'paper/ruckig':>12}"
        )
        for length in (2.0, 4.0, 10.0, 20.0, round(s_th, 2), 50.0, 51.6, 100.0, 300.0):
            prof = rest_to_rest_profile(length, limits)
            jerk = prof.peak_jerk_m_s3
            rk = ruckig_duration_s(length, v, a, jerk)
            tr = trapezoid_s(length, v, a)
            print(
                f"  {length:9.2f} {prof.kind.value:>9} {prof.duration_s:8.3f} {jerk:7.2f} {rk:8.3f} "
                f"{tr:7.3f} {prof.duration_s / rk:12.3f}"
            )


def _closed_loop(
    mission: MissionTrajectory,
    kind: str,
    *,
    drag_true: float,
    drag_model: float,
    wind_m_s: float,
    gust_m_s: float,
    seed: int,
) -> TrackingRun:
    params = PlantParams(
        drag_per_s=drag_true,
        response_lag_s=0.15,
        wind_ned_m_s=(wind_m_s * math.cos(0.6), wind_m_s * math.sin(0.6), 0.0),
        gust_std_m_s=gust_m_s,
        gust_time_constant_s=3.0,
        seed=seed,
    )
    tracker = make_tracker(kind, TrackerGains(drag_per_s=drag_model))
    plant = Plant(params, position_ned_m=(*mission.sample(0.0).position_xy_m, 0.0))
    # Hover 10 s at the first turning point, as the vehicle does before the mission starts.
    start = mission.sample(0.0).position_xy_m
    fly(
        MissionTrajectory.from_waypoints([start, start], Limits(5.0, 3.0)),
        tracker,
        plant,
        dt_s=0.02,
        extra_s=10.0,
    )
    return fly(mission, tracker, plant, dt_s=0.02)


def bench_closed_loop(quick: bool) -> None:
    points = lawn_points(6, 55.0, 4.0)
    mission = MissionTrajectory.from_waypoints(points, Limits(5.0, 3.0))
    seeds = range(3 if quick else 10)
    print(
        f"## Closed-loop tracking: 24 m x 55 m field, 4 m width (6 lines), v 5, a 3, 50 Hz, "
        f"lag 0.15 s; gusts: {len(seeds)} seeds"
    )
    print(
        f"  {'drag true/model':16} {'wind':24} {'tracker':9} {'mean m':>7} {'rms m':>7} {'max m':>7} {'sat %':>6}"
    )
    cases = [
        (0.3, 0.3, 0.0, 0.0),
        (0.3, 0.3, 5.0, 0.0),
        (0.3, 0.3, 5.0, 1.5),
        (0.6, 0.6, 5.0, 1.5),
        (0.6, 0.3, 5.0, 1.5),
    ]
    for drag_true, drag_model, wind, gust in cases:
        label = f"steady {wind:g} m/s" if wind else "calm"
        if gust:
            label += f" + gusts {gust:g}"
        for kind in ("paper", "improved"):
            runs = [
                _closed_loop(
                    mission,
                    kind,
                    drag_true=drag_true,
                    drag_model=drag_model,
                    wind_m_s=wind,
                    gust_m_s=gust,
                    seed=seed,
                )
                for seed in (seeds if gust else [0])
            ]
            mean = statistics.fmean(r.mean_error_m for r in runs)
            rms = statistics.fmean(r.rms_error_m for r in runs)
            mx = max(r.max_error_m for r in runs)
            sat = 100 * sum(r.saturated_ticks for r in runs) / sum(len(r.error_m) for r in runs)
            drag = f"{drag_true:g}/{drag_model:g}"
            print(f"  {drag:16} {label:24} {kind:9} {mean:7.3f} {rms:7.3f} {mx:7.3f} {sat:6.1f}")
    # The SITL comparison of the paper's form: 30 m line at up to 4.7 m/s, strong drag.
    line = MissionTrajectory.from_waypoints([(0.0, 0.0), (30.0, 0.0)], Limits(4.7, 3.0))
    print("  30 m line, v 4.7, drag 1.0 (strong, like PX4 SIH):")
    for wind in (0.0, 3.6):
        for kind in ("paper", "improved"):
            run = _closed_loop(
                line, kind, drag_true=1.0, drag_model=1.0, wind_m_s=wind, gust_m_s=0.0, seed=0
            )
            print(
                f"    wind {wind:3.1f} m/s {kind:9} rms {run.rms_error_m:6.3f} m  max {run.max_error_m:6.3f} m"
            )


def bench_table1() -> None:
    print("## Table 1 field (24 m x 55 m, lines along 55 m), v 8, a 3: the paper's own profile")
    print(
        f"  {'width m':>7} {'lines':>5} {'flight s':>8} {'ha/h':>6} {'bound ha/h':>10} {'cruise 5 %':>10}"
    )
    for width in (4.0, 6.0):
        n = math.floor(24.0 / width) + 1
        spacing = 24.0 / n
        points: list[tuple[float, float]] = []
        for k in range(n):
            y = spacing / 2 + k * spacing
            a, b = (spacing / 2, y), (55.0 - spacing / 2, y)
            points.extend([a, b] if k % 2 == 0 else [b, a])
        mission = MissionTrajectory.from_waypoints(points, Limits(8.0, 3.0))
        rate = 24.0 * 55.0 / 1e4 / (mission.duration_s / 3600.0)
        print(
            f"  {width:7.0f} {n:5d} {mission.duration_s:8.1f} {rate:6.2f} "
            f"{width * 8.0 * 0.36:10.2f} {mission.cruise_fraction():10.3f}"
        )


def bench_turns(quick: bool) -> None:
    v, a = 8.0, 3.0
    limits = Limits(v, a)
    bound = 2.0 * v / a
    repeat = 3 if quick else 20
    print("## Stop-free turns: duration against the velocity-reversal bound 2 v / a")
    print(
        f"v {v:g} m/s (start and end, antiparallel), a {a:g} m/s^2, bound {bound:.3f} s; "
        f"run-out: beyond the line end along the start direction, v^2 / (2 a) = {v * v / (2 * a):.2f} m"
    )
    print(
        f"  {'jerk':>5} {'d m':>5} {'T s':>7} {'bound s':>7} {'T/bound':>7} {'T-bound':>7} "
        f"{'run-out m':>9} {'plan ms':>7} {'peak v':>7} {'peak a':>7} {'timing':>12}"
    )
    for jerk in (5.0, 10.0, 20.0, 50.0):
        for d in (2.0, 4.0, 6.0, 10.0, 20.0):
            plan = functools.partial(
                plan_turn, (0.0, 0.0), (v, 0.0), (0.0, d), (-v, 0.0), limits, jerk_max_m_s3=jerk
            )
            turn = plan()
            t0 = time.perf_counter()
            for _ in range(repeat):
                plan()
            ms = (time.perf_counter() - t0) / repeat * 1e3
            print(
                f"  {jerk:5.0f} {d:5.0f} {turn.duration_s:7.3f} {bound:7.3f} "
                f"{turn.duration_s / bound:7.3f} {turn.duration_s - bound:7.3f} "
                f"{turn.overshoot_start_m:9.2f} {ms:7.2f} {turn.peak_velocity_m_s:7.3f} "
                f"{turn.peak_acceleration_m_s2:7.3f} {turn.cross_timing:>12}"
            )
    print("  slanted edge (next line starts shifted along), jerk 10, d 6 m:")
    for shift in (-10.0, -4.0, 4.0, 10.0):
        turn = plan_turn((0.0, 0.0), (v, 0.0), (shift, 6.0), (-v, 0.0), limits, jerk_max_m_s3=10.0)
        print(
            f"    shift {shift:+5.0f} m: T {turn.duration_s:6.3f} s, run-out beyond the line end "
            f"{turn.overshoot_start_m:5.2f} m, beyond the next line's start {turn.overshoot_end_m:5.2f} m"
        )


def plot_fig3(path: str) -> None:
    from onboard_daemon.cli_profile import plot_profile

    limits = Limits(10.0, 5.0)
    prof = rest_to_rest_profile(50.0, limits)
    n = 800
    t = [prof.duration_s * k / n for k in range(n + 1)]
    pva = [prof.sample(x) for x in t]
    data = {
        "t_s": t,
        "p_m": [s[0] for s in pva],
        "v_m_s": [s[1] for s in pva],
        "a_m_s2": [s[2] for s in pva],
    }
    title = (
        f"Fig. 3: 50 m, v_max 10, a_max 5: s_th {prof.s_th_m:.2f} m, "
        f"T_s {prof.t_s_s:.3f} s, T' {prof.cruise_s:.3f} s, total {prof.duration_s:.3f} s"
    )
    periods_s = (prof.t_s_s / 2, prof.t_s_s / 2 + prof.cruise_s)
    plot_profile(path, data, title, marks_s=periods_s)
    print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", metavar="FILE.png", help="also draw Fig. 3")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--turns-only", action="store_true", help="only the stop-free turn table")
    args = parser.parse_args(argv)
    if args.turns_only:
        bench_turns(args.quick)
        return 0
    bench_planning(args.quick)
    bench_tick(args.quick)
    bench_durations()
    bench_table1()
    bench_closed_loop(args.quick)
    bench_turns(args.quick)
    if args.plot:
        plot_fig3(args.plot)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
