"""Battery sorties: predicted energy and time per sortie on large real fields, beside a naive split.

Run: ``.venv/bin/python benchmarks/energy.py [--width 6] [--fly]``.

For each of the largest real fields of ``tests/data/fields``, planned at ``--width`` from a home
15 m outside the field's south-west corner with the station's default energy model (the project
simulator's pack, ``ground_web.settings.DEFAULT_ENERGY``, and the default planning margin):
the sorties the planner splits the plan into (``ground_web.sorties``), and a naive split beside
it, as an operator might do by hand: the coverage time cut into pieces of the hover endurance
less the reserve, at the segment where each piece runs out. Both are then costed with the same model (take-off, transit, path, flight
home, landing), which shows how many naive sorties would land below the reserve. Per sortie of
the largest field: predicted energy (Wh, share of the pack), time, and where it lands.

``--fly`` also flies a one-sortie plan of a small field in the project simulator (simulated
PX4, onboard daemon, ground station, as ``./run demo`` runs them; real time, a few minutes) and
prints the predicted consumed fraction of the pack beside the flown one, read from the
simulator's ground-truth log (its charge-based remaining fraction): from arming to the end of
the coverage, and the way home and landing (the mission ends with ``return``: the simulated
PX4's RTL, which flies home at MPC_XY_CRUISE, 5 m/s, where the prediction flies at v_max; the
plan's altitude is RTL_RETURN_ALT, 30 m, so that RTL does not climb first).
``--fly-sorties`` flies the same field with a small pack (0.8 Ah simulator cells, and the
station's energy model of that pack) so that the station splits it into three sorties, swaps
the battery between them as an operator does and resumes; it prints per sortie the predicted
share of the pack and time beside the flown ones (arming to disarming, from the ground truth).
``--sortie-field FILE:FEATURE --sortie-pack-ah 5`` flies another field with another pack: a
large field with the simulator's own 5 Ah pack takes most of a working day in real time (its 30
sorties of about 10 minutes), which is why the default is the small one.
Nothing is asserted: a benchmark prints figures.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import math
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from _repo import ROOT  # the repository on sys.path, for tests.support

from ground_web.demo_stack import (
    Stack,
    StackConfig,
    free_port,
    home_beside,
    truth_now_s,
)
from ground_web.energy_plan import EnergyTable, FlightEnergy, energy_table
from ground_web.fences import Fence, load_fence
from ground_web.planning import PlanRequest, plan_fence
from ground_web.settings import DEFAULT_ENERGY, DEFAULT_ENERGY_MARGIN_FRACTION
from ground_web.sorties import Sortie, sortie_between, split_sorties
from shared.geo import GeoPoint
from shared.trajectory import Limits
from tests.support.sim import SimControl

FIELDS = ROOT / "tests" / "data" / "fields"
LARGE = [
    ("isoxml_py.geojson", "isoxml_1_vra_for_corn_based_on_pz"),
    ("fiboa_cli.geojson", "fiboa_us_ca_scm_58"),
    ("fields2cover.geojson", "f2c_us_field2"),
    ("fiboa_cli.geojson", "fiboa_dk_53"),
]
SMALL = ("isoxml_py.geojson", "isoxml_blt")
V_MAX_M_S, A_MAX_M_S2, ALTITUDE_M = 8.0, 3.0, 20.0
FLIGHT = FlightEnergy(DEFAULT_ENERGY, margin_fraction=DEFAULT_ENERGY_MARGIN_FRACTION)


@dataclass(frozen=True)
class Split:
    label: str
    sorties: tuple[Sortie, ...]

    @property
    def below_reserve(self) -> int:
        return sum(s.total.energy_wh > DEFAULT_ENERGY.budget_wh + 1e-9 for s in self.sorties)

    @property
    def lowest_landing(self) -> float:
        """The least share of the pack left at any landing."""
        return min(1.0 - s.total.energy_wh / DEFAULT_ENERGY.usable_wh for s in self.sorties)


def naive_split(table: EnergyTable) -> tuple[Sortie, ...]:
    """Cut the path where the coverage time reaches the hover endurance less the reserve."""
    model = DEFAULT_ENERGY
    piece_s = model.budget_wh / model.hover_w * 3600.0
    bounds, elapsed_s = [0], 0.0
    for i, segment in enumerate(table.segments):
        if elapsed_s + segment.time_s > piece_s and i > bounds[-1]:
            bounds.append(i)
            elapsed_s = 0.0
        elapsed_s += segment.time_s
    bounds.append(len(table.segments))
    pairs = enumerate(itertools.pairwise(bounds))
    return tuple(sortie_between(table, k, start, stop) for k, (start, stop) in pairs)


def _fence(file_name: str, feature: str) -> Fence:
    return load_fence((FIELDS / file_name).read_bytes(), file_name, feature=feature)


def _table(fence: Fence, home: GeoPoint, width_m: float) -> tuple[EnergyTable, float]:
    request = PlanRequest(
        width_m=width_m, bearing_deg=None, auto=True, start=home, v_max_m_s=V_MAX_M_S,
        a_max_m_s2=A_MAX_M_S2,
    )  # fmt: skip
    geo = plan_fence(fence, request)
    frame = fence.frame()
    east, north, _ = frame.point_to_enu(home)
    table = energy_table(
        geo.plan.turning_points_enu_m,
        [s.kind for s in geo.plan.segments],
        (east, north),
        limits=Limits(V_MAX_M_S, A_MAX_M_S2),
        flight=FLIGHT,
        altitude_m=ALTITUDE_M,
    )
    coverage_s = geo.plan.metrics.flight_time_s
    return table, float(coverage_s or math.nan)


def plans(width_m: float) -> None:
    model = DEFAULT_ENERGY
    print(
        f"Energy model (project simulator's pack): {model.usable_wh:g} Wh, hover {model.hover_w:g}"
        f" W, cruise {model.cruise_w:g} W at {model.cruise_speed_m_s:g} m/s, reserve"
        f" {model.reserve_fraction:.0%} and a planning margin of {FLIGHT.margin_fraction:.0%}"
        f" (a sortie may use {FLIGHT.sortie_budget_wh:.2f} Wh);"
        f" width {width_m:g} m, v_max {V_MAX_M_S:g} m/s, a_max {A_MAX_M_S2:g} m/s^2,"
        f" altitude {ALTITUDE_M:g} m"
    )
    print()
    head = (
        f"{'field':36}{'ha':>6}{'segs':>6}{'cover s':>9} | {'sorties':>7}{'Wh':>8}{'time s':>8}"
        f"{'ms':>6}{'min left':>9} | {'naive':>6}{'Wh':>8}{'< res':>6}{'min left':>9}"
    )
    print(head)
    print("-" * len(head))
    largest: tuple[str, Split, Split] | None = None
    for file_name, feature in LARGE:
        fence = _fence(file_name, feature)
        lat, lon = home_beside(fence)
        table, coverage_s = _table(fence, GeoPoint(lat, lon), width_m)
        started = time.thread_time()
        project = Split("project", split_sorties(table, FLIGHT.sortie_budget_wh))
        split_ms = 1e3 * (time.thread_time() - started)
        naive = Split("naive", naive_split(table))
        if largest is None:
            largest = (feature, project, naive)
        cells = []
        for split in (project, naive):
            cells.append(
                (
                    len(split.sorties),
                    sum(s.total.energy_wh for s in split.sorties),
                    sum(s.total.time_s for s in split.sorties),
                )
            )
        (pn, pwh, pt), (nn, nwh, _) = cells
        print(
            f"{feature:36}{fence.area_ha():6.1f}{len(table.segments):6d}{coverage_s:9.0f} |"
            f" {pn:7d}{pwh:8.1f}{pt:8.0f}{split_ms:6.0f}{project.lowest_landing:9.0%} |"
            f" {nn:6d}{nwh:8.1f}{naive.below_reserve:6d}{naive.lowest_landing:9.0%}"
        )
    print()
    print("Wh, time s: the sorties' sum, take-off to landing; ms: CPU time of the split; min")
    print("left: the least share of the pack left at a landing; < res: sorties landing below")
    print(f"the {model.reserve_fraction:.0%} reserve.")
    if largest is None:
        return
    feature, project, naive = largest
    print()
    print(f"Per sortie, {feature} (predicted):")
    head = (
        f"{'sortie':>6} | {'segments':>11}{'Wh':>7}{'pack':>6}{'time s':>8}{'left':>6} |"
        f" {'segments':>11}{'Wh':>7}{'pack':>6}{'time s':>8}{'left':>6}"
    )
    print(f"{'':6} | {'project':^38} | {'naive split':^38}")
    print(head)
    print("-" * len(head))
    for k in range(max(len(project.sorties), len(naive.sorties))):
        row = [f"{k:6d}"]
        for split in (project, naive):
            if k >= len(split.sorties):
                row.append(" " * 38)
                continue
            s = split.sorties[k]
            share = s.total.energy_wh / DEFAULT_ENERGY.usable_wh
            segments = f"{s.first_segment}-{s.last_segment}"
            row.append(
                f"{segments:>11}{s.total.energy_wh:7.1f}{share:6.0%}{s.total.time_s:8.0f}"
                f"{1.0 - share:6.0%}"
            )
        print(" | ".join(row))


def _battery_at(rows: list[dict[str, str]], t_s: float) -> float:
    """The simulator's remaining fraction at simulator time ``t_s`` (the nearest row before)."""
    before = [r for r in rows if float(r["t_s"]) <= t_s]
    return float((before or rows[:1])[-1]["battery_fraction"])


def _field_file(out: Path, fence: Fence) -> Path:
    """The fence written alone to ``out`` (emptied first), as an operator uploads it."""
    shutil.rmtree(out, ignore_errors=True)
    field_path = out / "field.geojson"
    field_path.parent.mkdir(parents=True, exist_ok=True)
    field_path.write_text(
        json.dumps({"type": "FeatureCollection", "features": [fence.to_geojson()]})
    )
    return field_path


def _plan_from_the_vehicle(
    stack: Stack, field_path: Path, v_max_m_s: float, altitude_m: float
) -> dict[str, Any]:
    """Upload the field and plan it at 8 m from where the linked vehicle is."""
    fence_id = stack.upload_fence(field_path, None)["id"]
    stack.wait_vehicle()
    plan: dict[str, Any] = stack.request(
        "POST",
        "/api/plans",
        json={"fence_id": fence_id, "width_m": 8.0, "bearing_deg": "auto",
              "v_max_m_s": v_max_m_s, "a_max_m_s2": A_MAX_M_S2, "altitude_m": altitude_m,
              "vehicle_id": stack.config.vehicle_id},
    )  # fmt: skip
    return plan


def fly(out: Path) -> None:
    fence_file, feature = SMALL
    fence = _fence(fence_file, feature)
    home = home_beside(fence)
    field_path = _field_file(out, fence)
    stack = Stack(StackConfig(data_dir=out / "stack", http_port=free_port(), beaufort=0))
    with stack.running(home):
        plan = _plan_from_the_vehicle(stack, field_path, V_MAX_M_S, 30.0)
        (sortie,) = plan["sorties"]
        print(
            f"flying {feature} ({fence.area_ha():.2f} ha) in the project simulator ...", flush=True
        )
        stack.send_mission(plan["id"], end_behaviour="return")
        vehicle = f"/api/vehicles/{stack.config.vehicle_id}"
        phases: list[str] = []
        deadline = time.monotonic() + 900.0
        coverage_end_s = math.nan
        while time.monotonic() < deadline:
            stack.check_alive()
            telemetry = stack.request("GET", vehicle).get("telemetry") or {}
            phase = str(telemetry.get("phase", ""))
            if phases and phases[-1] == "coverage" and phase != "coverage":
                coverage_end_s = truth_now_s(stack.truth_log)
            if not phases or phases[-1] != phase:
                phases.append(phase)
            if "coverage" in phases and not telemetry.get("in_air", True):
                break
            time.sleep(0.2)
        time.sleep(3.0)  # disarmed on the ground: the last rows are logged
    with stack.truth_log.open(newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r.get("battery_fraction")]
    armed = [r for r in rows if r["armed"] in ("1", "True", "true")]
    t_arm_s, t_disarm_s = float(armed[0]["t_s"]), float(armed[-1]["t_s"])
    at_arm = _battery_at(rows, t_arm_s)
    at_coverage_end = _battery_at(rows, coverage_end_s)
    at_disarm = _battery_at(rows, t_disarm_s)
    pack = DEFAULT_ENERGY.usable_wh
    predicted_out = (sortie["outbound_wh"] + sortie["path_wh"]) / pack
    predicted_home = sortie["inbound_wh"] / pack
    print()
    print(f"project simulator, {feature}, one sortie, Beaufort 0: consumed share of the pack")
    print(f"{'':34}{'predicted':>10}{'flown':>10}{'flown/pred':>11}")
    for label, pred, flown in (
        ("take-off, transit, coverage", predicted_out, at_arm - at_coverage_end),
        ("home and landing", predicted_home, at_coverage_end - at_disarm),
        ("whole sortie", sortie["energy_fraction"], at_arm - at_disarm),
    ):
        print(f"{label:34}{pred:10.2%}{flown:10.2%}{flown / pred:11.2f}")
    print(
        f"time: predicted {sortie['time_s']:.0f} s, flown {t_disarm_s - t_arm_s:.0f} s armed"
        f" (phases {' > '.join(p for p in phases if p)})"
    )


SMALL_PACK_AH = 0.8


def _armed_spans(rows: list[dict[str, str]]) -> list[tuple[float, float, float, float]]:
    """(t_arm_s, t_disarm_s, battery at arming, battery at disarming) of each flight."""
    spans: list[tuple[float, float, float, float]] = []
    start: dict[str, str] | None = None
    previous: dict[str, str] | None = None
    for row in rows:
        armed = row["armed"] in ("1", "True", "true")
        if armed and start is None:
            start = row
        elif not armed and start is not None and previous is not None:
            spans.append(
                (
                    float(start["t_s"]),
                    float(previous["t_s"]),
                    float(start["battery_fraction"]),
                    float(previous["battery_fraction"]),
                )
            )
            start = None
        previous = row
    return spans


def fly_sorties(out: Path, field: tuple[str, str], pack_ah: float) -> None:
    fence_file, feature = field
    fence = _fence(fence_file, feature)
    field_path = _field_file(out, fence)
    config = StackConfig(
        data_dir=out / "stack",
        http_port=free_port(),
        beaufort=0,
        extra_sim_args=("--battery-ah", str(pack_ah)),
        extra_ground_env={"FIELD_GROUND_ENERGY_USABLE_WH": str(pack_ah * 15.4)},
    )
    stack = Stack(config)
    sim = SimControl("127.0.0.1", stack.control_port)
    vehicle = f"/api/vehicles/{config.vehicle_id}"
    with stack.running(home_beside(fence)):
        plan = _plan_from_the_vehicle(stack, field_path, 5.0, 6.0)
        sorties = plan["sorties"]
        print(
            f"flying {feature} in {len(sorties)} sorties in the project simulator ...", flush=True
        )
        flight_id = stack.send_mission(plan["id"])["flight_id"]
        swapped = 0
        deadline = time.monotonic() + 1.5 * sum(s["time_s"] for s in sorties) + 120.0 * len(sorties)
        while time.monotonic() < deadline:
            stack.check_alive()
            t = stack.request("GET", vehicle).get("telemetry") or {}
            if stack.request("GET", f"/api/flights/{flight_id}").get("ended_at") is not None:
                break
            between = t.get("phase") == "idle" and t.get("resumable") and not t.get("armed")
            if between and t.get("sortie_index") == swapped + 2 and not sim.status()["armed"]:
                sim.request({"op": "battery_swap"})
                while (stack.request("GET", vehicle).get("telemetry") or {}).get(
                    "battery_fraction", 0.0
                ) < 0.95:
                    time.sleep(0.5)
                stack.request("POST", f"{vehicle}/commands", json={"kind": "resume"})
                swapped += 1
            time.sleep(0.5)
        # The flight ends at mission.completed; the last landing follows.
        landing_deadline = time.monotonic() + 60.0
        while sim.status()["armed"] and time.monotonic() < landing_deadline:
            time.sleep(0.5)
        time.sleep(3.0)  # on the ground: the last rows are logged
    with stack.truth_log.open(newline="", encoding="utf-8") as f:
        rows = [r for r in csv.DictReader(f) if r.get("battery_fraction")]
    spans = _armed_spans(rows)
    print()
    print(
        f"project simulator, {feature}, {pack_ah} Ah pack, Beaufort 0: per sortie, "
        "predicted against flown (the last sortie lands where it ends, the others at home)"
    )
    print(f"{'sortie':>6}{'pred %':>9}{'flown %':>9}{'ratio':>7}{'pred s':>8}{'flown s':>9}")
    for number, (sortie, (t0, t1, b0, b1)) in enumerate(zip(sorties, spans, strict=False), 1):
        pred, flown = sortie["energy_fraction"], b0 - b1
        print(
            f"{number:>6}{pred:9.1%}{flown:9.1%}{flown / pred:7.2f}"
            f"{sortie['time_s']:8.0f}{t1 - t0:9.0f}"
        )
    if len(spans) != len(sorties):
        print(f"({len(spans)} flights were flown for {len(sorties)} planned sorties)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--width", type=float, default=6.0)
    parser.add_argument("--fly", action="store_true", help="also fly a small field")
    parser.add_argument(
        "--fly-sorties", action="store_true", help="also fly a small field in three sorties"
    )
    parser.add_argument(
        "--sortie-field",
        default=":".join(SMALL),
        metavar="FILE:FEATURE",
        help="the field --fly-sorties flies (a large one with the full pack takes hours)",
    )
    parser.add_argument(
        "--sortie-pack-ah",
        type=float,
        default=SMALL_PACK_AH,
        help="the pack --fly-sorties flies with (the simulator's own is 5 Ah)",
    )
    parser.add_argument("--out", type=Path, default=None, help="where --fly keeps its stack")
    args = parser.parse_args(argv)
    plans(args.width)
    out = args.out or Path(tempfile.mkdtemp(prefix="energy-bench-"))
    if args.fly:
        print()
        fly(out / "one")
    if args.fly_sorties:
        print()
        file_name, _, feature = args.sortie_field.partition(":")
        fly_sorties(out / "sorties", (file_name, feature), args.sortie_pack_ah)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
