"""The paper's Table 1, flown: a 24 m x 55 m field, v_max 8 m/s, a_max 3 m/s^2, widths 4 and 6 m.

Runs the whole system (simulated PX4, onboard daemon, ground station, all over loopback) and
flies eight missions in one run, at both widths: the paper's algorithm (Section 3 path, its
rest-to-rest profile, its Fig. 4 tracker), the project's default planner with the improved
tracker, and that path flown stop-free (every line at cruise, turns at speed) with a 15 m turn
margin and with none (the line ends next to the turns slowed until the turns stay in the field).
Prints flight time and working rate beside the paper's published table (3.3 / 5.0 ha/h; DJI MG-1
2.7 / 4.0 ha/h), the bound d x v_max (11.5 / 17.3 ha/h), and the fraction of inspection-line
length flown within 5 % of cruise speed (planned and measured on the simulator's ground truth).
Also the path deviation (ground truth from the planned path, turns included) and how far the
vehicle got outside the fence. Writes Fig. 3 (the segment profile of the paper's example) and a
Fig. 7 style map per flight.

Flight time is the coverage time, from the start of the first line to the end of the last, as
the paper's working speed implies (flown: measured on ground truth, between the closest passes
of the first and last turning points); take-off, transit and landing are printed apart.

    .venv/bin/python benchmarks/mission.py [--out artifacts/mission] [--beaufort 3] [--gnss rtk]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from _repo import ROOT  # the repository on sys.path, for tests.support

from ground_web.demo_stack import (
    Stack,
    StackConfig,
    arrival_s,
    free_port,
    truth_now_s,
)
from ground_web.fences import Fence, load_fence
from ground_web.flight_style import flown_path_latlon
from ground_web.track_coverage import TruthTrack, read_truth_log
from onboard_daemon import cli_profile
from shared.geo import GeoPoint, LocalFrame

V_MAX_M_S, A_MAX_M_S2, ALTITUDE_M = 8.0, 3.0, 10.0
LENGTH_M, WIDTH_FIELD_M = 55.0, 24.0
PUBLISHED = {4.0: (3.3, 2.7), 6.0: (5.0, 4.0)}  # width -> (paper's system, DJI MG-1) in ha/h
CASES = [  # label, planner mode, tracker, flight style, turn margin (m)
    ("paper algorithm", "paper", "paper", "rest-to-rest", 0.0),
    ("project default", "default", "improved", "rest-to-rest", 0.0),
    # The turns need some 12 m beyond the line ends at 8 m/s and 3 m/s^2: 15 m lets them all
    # fly at cruise; with none, the line ends are slowed until the turns stay in the field.
    ("stop-free, margin 15 m", "default", "improved", "stop-free", 15.0),
    ("stop-free, margin 0", "default", "improved", "stop-free", 0.0),
]


def paper_field(path: Path, origin: GeoPoint) -> Fence:
    """The 24 m x 55 m rectangle, long side east-west, written as GeoJSON."""
    frame = LocalFrame(origin)
    corners = [(0.0, 0.0), (LENGTH_M, 0.0), (LENGTH_M, WIDTH_FIELD_M), (0.0, WIDTH_FIELD_M)]
    lats, lons = frame.to_geo([c[0] for c in corners], [c[1] for c in corners])
    ring = [[float(lo), float(la)] for la, lo in zip(lats, lons, strict=True)]
    geometry = {"type": "Polygon", "coordinates": [[*ring, ring[0]]]}
    feature = {"type": "Feature", "properties": {"name": "paper_24x55"}, "geometry": geometry}
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    return load_fence(path.read_bytes(), path.name)


@dataclass(frozen=True)
class Flown:
    label: str
    width_m: float
    lines: int
    planned_s: float
    coverage_s: float
    total_s: float
    planned_cruise: float
    flown_cruise: float
    deviation_m: tuple[float, float]  # ground truth from the planned path: mean, max
    estimate_deviation_m: tuple[float, float]  # the vehicle's estimate (what it tracks)
    outside_fence_m: float
    plot: Path


def _wait(stack: Stack, predicate: Any, timeout_s: float, what: str) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        stack.check_alive()
        view = stack.request("GET", f"/api/vehicles/{stack.config.vehicle_id}")
        telemetry = view.get("telemetry") or {}
        if predicate(telemetry):
            return dict(telemetry)
        time.sleep(0.1)
    raise RuntimeError(f"timed out waiting for {what}")


def measured_cruise_fraction(
    fence: Fence, truth: TruthTrack, plan: dict[str, Any], t_range_s: tuple[float, float]
) -> float:
    """Share of the distance flown on inspection lines at >= 95 % of v_max (ground truth)."""
    frame = fence.frame()
    pts = plan["turning_points"]
    east, north = frame.to_enu([p["lat"] for p in pts], [p["lon"] for p in pts])
    lines = [
        shapely.LineString([(east[i], north[i]), (east[i + 1], north[i + 1])])
        for i, seg in enumerate(plan["segments"])
        if seg["kind"] == "line"
    ]
    t = np.array(truth.t_s)
    keep = (t >= t_range_s[0]) & (t <= t_range_s[1])
    te, tn = frame.to_enu(np.array(truth.lat_deg)[keep], np.array(truth.lon_deg)[keep])
    tt = t[keep]
    if len(tt) < 3:
        return math.nan
    step = np.hypot(np.diff(te), np.diff(tn))
    speed = step / np.maximum(np.diff(tt), 1e-6)
    mid = shapely.points((te[:-1] + te[1:]) / 2, (tn[:-1] + tn[1:]) / 2)
    on_line = np.min([shapely.distance(line, mid) for line in lines], axis=0) < 0.5
    line_distance = float(step[on_line].sum())
    fast = float(step[on_line & (speed >= 0.95 * V_MAX_M_S)].sum())
    return fast / line_distance if line_distance > 0 else math.nan


def path_deviation_m(
    truth_csv: Path, plan: dict[str, Any], t_range_s: tuple[float, float]
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(mean, max) distance from the planned path of the ground truth, and of the estimate.

    The planned path is the stop-free trajectory (sampled every 20 ms, run-up and run-out
    included) for a stop-free plan, the polyline of the turning points for a rest-to-rest one.
    The vehicle tracks its estimate, so the estimate's figure is the tracking; the truth's adds
    the estimator's error. Both in the simulator's local frame (its home), over ``t_range_s``.
    """
    rows = np.genfromtxt(truth_csv, delimiter=",", names=True, dtype=None, encoding="utf-8")
    frame = LocalFrame(GeoPoint(float(rows["lat_deg"][0]), float(rows["lon_deg"][0])))
    body = {
        "turning_points": plan["turning_points"],
        "segment_kinds": [s["kind"] for s in plan["segments"]],
        "limits": {"v_max_m_s": V_MAX_M_S, "a_max_m_s2": A_MAX_M_S2},
        "flight_style": plan.get("flight_style"),
        "point_speeds_m_s": plan.get("point_speeds_m_s"),
    }
    # The whole trajectory, run-up and run-out included: the time window's ends reach a little
    # into them, and there the vehicle flies on straight beyond the first and last turning
    # point, which is on the path, not off it. (Rest-to-rest: the turning points.)
    latlon = flown_path_latlon(body, 0.02, whole=True)
    east, north = frame.to_enu([p[0] for p in latlon], [p[1] for p in latlon])
    planned = list(zip(east.tolist(), north.tolist(), strict=True))
    line = shapely.LineString(planned)
    t = rows["t_s"]
    keep = (t >= t_range_s[0]) & (t <= t_range_s[1])
    figures = []
    for north_col, east_col in (("north_m", "east_m"), ("est_north_m", "est_east_m")):
        far = shapely.distance(line, shapely.points(rows[east_col][keep], rows[north_col][keep]))
        figures.append((float(np.mean(far)), float(np.max(far))))
    return figures[0], figures[1]


def outside_fence_m(fence: Fence, truth: TruthTrack, t_range_s: tuple[float, float]) -> float:
    """How far the ground truth got outside the fence during coverage (0.0: never)."""
    frame = fence.frame()
    t = np.array(truth.t_s)
    keep = (t >= t_range_s[0]) & (t <= t_range_s[1])
    te, tn = frame.to_enu(np.array(truth.lat_deg)[keep], np.array(truth.lon_deg)[keep])
    field = fence.polygon_enu()
    return float(np.max(shapely.distance(field, shapely.points(te, tn)), initial=0.0))


def flown_coverage_s(
    fence: Fence, truth: TruthTrack, plan: dict[str, Any], t_range_s: tuple[float, float]
) -> float:
    """Ground-truth time from the first turning point to the last one (closest passes)."""
    first, last = plan["turning_points"][0], plan["turning_points"][-1]
    t0, t1 = t_range_s
    return arrival_s(fence, truth, last, t1 - 5.0, t1 + 5.0) - arrival_s(
        fence, truth, first, t0 - 3.0, t0 + 3.0
    )


def fly(
    stack: Stack, fence: Fence, fence_id: str, *, width_m: float, mode: str, tracker: str,
    label: str, out: Path, style: str = "rest-to-rest", turn_margin_m: float = 0.0,
) -> Flown:  # fmt: skip
    plan = stack.request(
        "POST",
        "/api/plans",
        json={
            "fence_id": fence_id, "width_m": width_m, "bearing_deg": 90.0, "mode": mode,
            "v_max_m_s": V_MAX_M_S, "a_max_m_s2": A_MAX_M_S2, "altitude_m": ALTITUDE_M,
            "vehicle_id": stack.config.vehicle_id, "flight_style": style,
            "turn_margin_m": turn_margin_m,
        },
    )  # fmt: skip
    from shared.trajectory import Limits, MissionTrajectory

    frame = fence.frame()
    pts = plan["turning_points"]
    east, north = frame.to_enu([p["lat"] for p in pts], [p["lon"] for p in pts])
    kinds = [s["kind"] for s in plan["segments"]]
    planned = MissionTrajectory.from_waypoints(
        list(zip(east.tolist(), north.tolist(), strict=True)), Limits(V_MAX_M_S, A_MAX_M_S2), kinds
    )
    started_wall = time.monotonic()
    started = stack.send_mission(plan["id"], tracker=tracker)
    _wait(stack, lambda t: t.get("phase") == "coverage", 120, "coverage")
    t0 = truth_now_s(stack.truth_log)
    _wait(stack, lambda t: t.get("phase") not in ("coverage",), 600, "the end of coverage")
    t1 = truth_now_s(stack.truth_log)
    flight_id = started["flight_id"]
    while True:
        flight = stack.request("GET", f"/api/flights/{flight_id}")
        if flight.get("ended_at") is not None:
            break
        time.sleep(0.5)
    # Landed and disarmed: a takeoff asked for before the auto-disarm would be lost to it.
    _wait(stack, lambda t: not t.get("in_air") and not t.get("armed"), 120, "landing")
    plot = out / f"fig7-{mode}-{style}-{turn_margin_m:g}-{width_m:g}m.png"
    plot.write_bytes(stack.client.get(f"/api/flights/{flight_id}/plot.png").content)
    truth = read_truth_log(stack.truth_log)
    coverage_s = flown_coverage_s(fence, truth, plan, (t0, t1))
    planned_s, planned_cruise = (
        float(plan["metrics"]["flight_time_s"]),
        planned.cruise_fraction(0.05),
    )
    if style == "stop-free":  # from the first line's start to the last line's end, as flown
        planned_s = sum(float(seg["duration_s"]) for seg in plan["segments"])
        planned_cruise = float(plan["metrics"]["cruise_fraction"])
    first_line = arrival_s(fence, truth, plan["turning_points"][0], t0 - 3.0, t0 + 10.0)
    deviation, estimate = path_deviation_m(
        stack.truth_log, plan, (first_line, first_line + coverage_s)
    )
    return Flown(
        label=label,
        width_m=width_m,
        lines=int(plan["metrics"]["lines"]),
        planned_s=planned_s,
        coverage_s=coverage_s,
        total_s=time.monotonic() - started_wall,
        planned_cruise=planned_cruise,
        flown_cruise=measured_cruise_fraction(fence, truth, plan, (t0, t1)),
        deviation_m=deviation,
        estimate_deviation_m=estimate,
        outside_fence_m=outside_fence_m(fence, truth, (t0, t1)),
        plot=plot,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "artifacts" / "mission")
    parser.add_argument("--beaufort", type=int, default=3)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument(
        "--gnss",
        choices=("standard", "rtk"),
        default="standard",
        help="the simulated estimate: a plain GNSS fix (0.3 m slow bias, so the ground truth is"
        " that far from what the vehicle tracks) or an RTK fix (2 cm); default %(default)s",
    )
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    cli_profile.main(
        ["--length-m", "50", "--v-max", "10", "--a-max", "5", "--plot", str(args.out / "fig3.png")]
    )
    origin = GeoPoint(52.0337, 5.8756)
    fence = paper_field(args.out / "paper_24x55.geojson", origin)
    home = fence.frame().point_from_enu(-10.0, -10.0)
    # A fresh stack each run: a mission the daemon stored in an earlier run would be restored.
    shutil.rmtree(args.out / "stack", ignore_errors=True)
    stack = Stack(
        StackConfig(
            data_dir=args.out / "stack", http_port=free_port(), beaufort=args.beaufort,
            seed=args.seed, extra_sim_args=("--gnss", args.gnss),
        )
    )  # fmt: skip
    results: list[Flown] = []
    with stack.running((home.lat_deg, home.lon_deg)):
        fence_id = stack.upload_fence(args.out / "paper_24x55.geojson", None)["id"]
        stack.wait_vehicle()
        for width in (4.0, 6.0):
            for label, mode, tracker, style, margin in CASES:
                print(f"flying {label} at {width:g} m ...", flush=True)
                results.append(
                    fly(stack, fence, fence_id, width_m=width, mode=mode, tracker=tracker,
                        label=label, out=args.out, style=style, turn_margin_m=margin)
                )  # fmt: skip
    area_ha = fence.area_ha()
    print()
    print(f"Table 1: {WIDTH_FIELD_M:g} m x {LENGTH_M:g} m field ({area_ha:.3f} ha), "
          f"v_max {V_MAX_M_S:g} m/s, a_max {A_MAX_M_S2:g} m/s^2, Beaufort {args.beaufort}, "
          f"{args.gnss} GNSS")  # fmt: skip
    header = f"{'':34}" + "".join(f"{f'width {w:g} m':>30}" for w in (4.0, 6.0))
    print(header)
    print(f"{'':34}" + f"{'lines  time s   ha/h  cruise':>30}" * 2)

    def row(label: str, cells: list[str]) -> None:
        print(f"{label:34}" + "".join(f"{c:>30}" for c in cells))

    row("paper's system (published)", [f"{PUBLISHED[w][0]:.1f}" + " " * 8 for w in (4.0, 6.0)])
    row("DJI MG-1 (published)", [f"{PUBLISHED[w][1]:.1f}" + " " * 8 for w in (4.0, 6.0)])
    for label, *_ in CASES:
        for source in ("plan", "flown"):
            cells = []
            for width in (4.0, 6.0):
                r = next(x for x in results if x.label == label and x.width_m == width)
                t = r.planned_s if source == "plan" else r.coverage_s
                cruise = r.planned_cruise if source == "plan" else r.flown_cruise
                cells.append(f"{r.lines:5d} {t:7.1f} {area_ha / (t / 3600):6.2f} {cruise:7.0%}")
            row(f"{label} ({source})", cells)
    row("bound d x v_max", [f"{w * V_MAX_M_S * 0.36:.1f}" + " " * 8 for w in (4.0, 6.0)])
    print()
    print(
        "Path deviation from the planned path, first line to last, turns included (mean / max m):"
        " of the vehicle's estimate (what it tracks) and of the ground truth (the estimator's"
        " error added); and the farthest the ground truth got outside the fence in coverage:"
    )
    for r in results:
        (em, ex), (tm, tx) = r.estimate_deviation_m, r.deviation_m
        print(
            f"  {r.label:24} {r.width_m:g} m: estimate {em:.3f} / {ex:.3f}, truth {tm:.3f} /"
            f" {tx:.3f}; outside the fence {r.outside_fence_m:.2f} m"
        )
    for r in results:
        print(f"{r.label:24} {r.width_m:g} m: take-off to landing {r.total_s:.0f} s, map {r.plot}")
    print(f"Fig. 3: {args.out / 'fig3.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
