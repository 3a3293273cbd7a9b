"""Coverage planning: time and plan figures on every real field, beside the paper's method.

Run: ``.venv/bin/python benchmarks/coverage.py [--repeats 7] [--width 4] [--quick] [--stop-free]``.
For each of the 25 real fields of ``tests/data/fields``: the median planning time over repeats
of ``plan_coverage`` (default mode, lines east-west and ``auto``) and of the paper's Section 3
method written out as printed (``benchmarks/paper_baseline.py``), both on the same ENU polygon,
then lines, connection length, path length outside the field or over holes, coverage (square
``d x d`` footprint and flat-ended swath, both from exact polygon unions), predicted flight time
(rest to rest on every segment, v 8 m/s, a 3 m/s^2) and working rate. Then a synthetic 500 ha
field with 2000 vertices and 10 ponds. Targets: <= 20 ms per real field, <= 200 ms for the 500 ha
field, ``auto`` <= 50 ms on a real field. ``--sweep``: only the square and headland-swath coverage of every real field at widths of
2-25 m. Then line placement before and after in the same run:
the one-grid placement (``grid_placement``, the baseline) against the default that flies the
strips it leaves (``block_placement``), on four concave shapes and on the real fields, and the
default with one headland pass. Last, planned (not flown) figures of the stop-free flight
style beside rest-to-rest: the paper's 24 m x 55 m field at 4 and 6 m against the
velocity-reversal bound, and the real fields (``--stop-free``: only these). Nothing is asserted:
timings depend on the machine.
"""

from __future__ import annotations

import argparse
import itertools
import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely
from _repo import ROOT  # the repository on sys.path, for tests.support
from paper_baseline import paper_plan
from shapely.geometry import LineString, Polygon

from ground_web.coverage import CoverageError, CoverageParams, Direction, plan_coverage
from ground_web.coverage.placement import (
    Placement,
    block_placement,
    grid_placement,
)
from ground_web.fences import load_fence
from ground_web.flight_style import turn_area_enu
from ground_web.turn_fit import FittedTurns, fit_turns
from shared.geo import enu_from_bearing_deg
from shared.trajectory import (
    Limits,
    MissionTrajectory,
    StopFreePath,
    TrajectoryError,
    rest_to_rest_duration_s,
    stop_free_path,
    velocity_reversal_bound_s,
)

FIELDS = ROOT / "tests" / "data" / "fields"
LIMITS = Limits(8.0, 3.0)


@dataclass(frozen=True)
class Figures:
    ms: float
    lines: int
    connection_m: float
    outside_m: float
    coverage: float
    swath: float
    time_s: float
    rate_ha_h: float


def median_ms(run: Callable[[], object], repeats: int) -> float:
    """Median CPU time of the planning thread per run.

    The machine is shared, so wall time is not ours; and the process's CPU time also counts
    OpenBLAS's worker thread spinning after a numpy call (up to 1.8 x the planning thread's on
    the 500 ha field), which is not planning work.
    """
    times = []
    for _ in range(repeats):
        start = time.thread_time()
        run()
        times.append(time.thread_time() - start)
    return 1e3 * statistics.median(times)


def figures(
    field: Polygon,
    points: Sequence[tuple[float, float]],
    kinds: Sequence[str],
    width_m: float,
    ms: float,
) -> Figures:
    """Plan figures computed the same way for both planners (exact shapely unions)."""
    squares: list[Polygon] = []
    swaths: list[Polygon] = []
    lengths = [math.dist(a, b) for a, b in itertools.pairwise(points)]
    for (a, b), kind, length in zip(itertools.pairwise(points), kinds, lengths, strict=True):
        if kind != "line" or length == 0.0:
            continue
        ux, uy = (b[0] - a[0]) / length, (b[1] - a[1]) / length
        # Footprint along the line: extended by d/2 at both ends (square model) or not (swath).
        for ext, bucket in ((width_m / 2, squares), (0.0, swaths)):
            ax, ay = a[0] - ux * ext, a[1] - uy * ext
            bx, by = b[0] + ux * ext, b[1] + uy * ext
            nx, ny = uy * width_m / 2, -ux * width_m / 2
            corners = [
                (ax + nx, ay + ny),
                (bx + nx, by + ny),
                (bx - nx, by - ny),
                (ax - nx, ay - ny),
            ]
            bucket.append(Polygon(corners))
    area = field.area
    # On a micrometre grid: GEOS's exact union can drop a rectangle among many near-coincident.
    cov = shapely.union_all(squares, grid_size=1e-6).intersection(field).area / area
    sw = shapely.union_all(swaths, grid_size=1e-6).intersection(field).area / area
    path = LineString(points)
    outside = path.difference(field).length
    flight = sum(rest_to_rest_duration_s(length, LIMITS) for length in lengths)
    return Figures(
        ms=ms,
        lines=sum(k == "line" for k in kinds),
        connection_m=sum(length for length, k in zip(lengths, kinds, strict=True) if k != "line"),
        outside_m=outside,
        coverage=cov,
        swath=sw,
        time_s=flight,
        rate_ha_h=(area / 1e4) / (flight / 3600.0),
    )


def ours(
    field: Polygon,
    width_m: float,
    direction: Direction,
    repeats: int,
    *,
    placement: Placement = block_placement,
    headland_passes: int = 0,
) -> tuple[Figures, float]:
    params = CoverageParams(
        width_m, direction, v_max_m_s=8.0, a_max_m_s2=3.0, headland_passes=headland_passes
    )
    plan = plan_coverage(field, params, placement)
    ms = median_ms(lambda: plan_coverage(field, params, placement), repeats)
    kinds = [s.kind for s in plan.segments]
    fig = figures(field, plan.turning_points_enu_m, kinds, width_m, ms)
    return fig, plan.direction_bearing_deg


def paper(field: Polygon, width_m: float, bearing_deg: float, repeats: int) -> Figures:
    rings = [list(field.exterior.coords)[:-1]] + [list(r.coords)[:-1] for r in field.interiors]
    w = enu_from_bearing_deg(bearing_deg)
    plan = paper_plan(rings, width_m, w)
    ms = median_ms(lambda: paper_plan(rings, width_m, w), repeats)
    return figures(field, plan.turning_points, plan.kinds, width_m, ms)


def real_fields() -> list[tuple[str, Polygon, int]]:
    import json

    out = []
    for name in ("fields2cover.geojson", "fiboa_cli.geojson", "isoxml_py.geojson"):
        data = (FIELDS / name).read_bytes()
        for feature in json.loads(data)["features"]:
            fence = load_fence(data, name, feature=feature["properties"]["name"])
            out.append((fence.name or "?", fence.polygon_enu(), fence.vertex_count()))
    return out


def synthetic_field(seed: int = 7) -> Polygon:
    """500 ha, a smooth irregular boundary of 2000 vertices with 1 m noise, and 10 ponds."""
    rng = np.random.default_rng(seed)
    theta = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
    shape = 1.0 + 0.12 * np.sin(3 * theta) + 0.06 * np.sin(7 * theta + 1.0)
    base = Polygon(np.column_stack((shape * np.cos(theta), shape * np.sin(theta))))
    radius = math.sqrt(5e6 / base.area)
    r = radius * shape + rng.uniform(-1.0, 1.0, theta.size)
    outer = np.column_stack((r * np.cos(theta), r * np.sin(theta)))
    holes = []
    for k in range(10):
        angle = 2 * np.pi * k / 10
        cx, cy = 0.55 * radius * math.cos(angle), 0.55 * radius * math.sin(angle)
        pr = 20.0 + 2.0 * k
        a = np.linspace(0.0, 2 * np.pi, 24, endpoint=False)[::-1]
        holes.append(np.column_stack((cx + pr * np.cos(a), cy + pr * np.sin(a))))
    field = Polygon(outer, holes)
    scale = math.sqrt(5e6 / field.area)
    return shapely.affinity.scale(field, scale, scale, origin=(0, 0))


def concave_shapes() -> dict[str, Polygon]:
    """The shapes whose arms, teeth and spikes the one-grid placement left strips of."""
    teeth = [shapely.box(10 + 40 * i, 60, 35 + 40 * i, 200) for i in range(5)]
    comb = shapely.union_all([shapely.box(0, 0, 210, 60), *teeth])
    assert isinstance(comb, Polygon)
    return {
        "U, two 45 m arms": Polygon(
            [(0, 0), (150, 0), (150, 250), (100, 250), (100, 40), (45, 40), (45, 250), (0, 250)]
        ),
        "comb, 25 m teeth": comb,
        "16 m spike": Polygon(
            [(0, 0), (120, 0), (120, 100), (70, 100), (62, 260), (54, 100), (0, 100)]
        ),
        "thin triangle 400x60": Polygon([(0, 0), (400, 0), (0, 60)]),
    }


def placement_tables(repeats: int, quick: bool) -> None:
    """Coverage before (one grid) and after (strips flown), and with one headland pass."""
    widths = (5.0, 10.0, 15.0, 25.0)
    print("\nconcave shapes, auto direction: square-footprint coverage (flat-ended swath)")
    print(f"{'shape':22} " + " ".join(f"{f'{w:g} m before -> after':>31}" for w in widths))
    for name, field in concave_shapes().items():
        cells = []
        for w in widths:
            a, _ = ours(field, w, Direction.auto(), 1, placement=grid_placement)
            b, _ = ours(field, w, Direction.auto(), 1)
            cells.append(f"{a.coverage:.3f} ({a.swath:.2f}) -> {b.coverage:.3f} ({b.swath:.2f})")
        print(f"{name:22} " + " ".join(f"{c:>31}" for c in cells))
    print("with one headland pass: flat-ended swath (square)")
    for name, field in concave_shapes().items():
        cells = []
        for w in widths:
            h, _ = ours(field, w, Direction.auto(), 1, headland_passes=1)
            cells.append(f"{h.swath:.3f} ({h.coverage:.3f})")
        print(f"{name:22} " + " ".join(f"{c:>31}" for c in cells))
    fields = real_fields()
    for width in (5.0,) if quick else (5.0, 15.0):
        print(
            f"\nreal fields, auto, width {width:g} m: grid placement (before) | strips flown "
            "(after) | after, one headland pass"
        )
        print(
            f"{'field':30} {'ms':>6} {'ln':>4} {'cov %':>6} {'swath':>6} {'time s':>7} | "
            f"{'ms':>6} {'ln':>4} {'cov %':>6} {'swath':>6} {'time s':>7} | "
            f"{'ms':>6} {'cov %':>6} {'swath':>6}"
        )
        worst = [1.0, 1.0, 1.0, 1.0]
        ms: list[list[float]] = [[], [], []]
        for name, field, _ in fields:
            a, _ = ours(field, width, Direction.auto(), repeats, placement=grid_placement)
            b, _ = ours(field, width, Direction.auto(), repeats)
            h, _ = ours(field, width, Direction.auto(), repeats, headland_passes=1)
            print(
                f"{name[:30]:30} {a.ms:6.1f} {a.lines:4d} {100 * a.coverage:6.2f} "
                f"{100 * a.swath:6.2f} {a.time_s:7.0f} | {b.ms:6.1f} {b.lines:4d} "
                f"{100 * b.coverage:6.2f} {100 * b.swath:6.2f} {b.time_s:7.0f} | "
                f"{h.ms:6.1f} {100 * h.coverage:6.2f} {100 * h.swath:6.2f}"
            )
            worst = [min(worst[0], a.coverage), min(worst[1], b.coverage),
                     min(worst[2], h.coverage), min(worst[3], h.swath)]  # fmt: skip
            for k, fig in enumerate((a, b, h)):
                ms[k].append(fig.ms)
        print(
            f"worst square coverage: before {100 * worst[0]:.2f} %, after {100 * worst[1]:.2f} %; "
            f"one headland pass: square {100 * worst[2]:.2f} %, swath {100 * worst[3]:.2f} %; "
            f"median ms before {statistics.median(ms[0]):.1f}, after "
            f"{statistics.median(ms[1]):.1f}, headland {statistics.median(ms[2]):.1f}"
        )


SWEEP_WIDTHS_M = (2.0, 3.0, 5.0, 10.0, 15.0, 20.0, 25.0)


def width_sweep() -> None:
    """Coverage of every real field at widths from 2 m up, default mode, auto direction.

    A field counts at a width only while its inscribed width (twice its largest inscribed
    circle's radius, the widest a single pass could be and still lie in the field) is at least
    twice the working width: past that the field is one or two passes wide and "coverage" is a
    question of where its ends are, not of line placement.
    """
    fields = real_fields()
    inscribed = {
        name: 2.0 * shapely.maximum_inscribed_circle(field, 0.1).length for name, field, _ in fields
    }
    print(
        "\nwidth sweep, real fields, auto: worst square coverage (default) | worst flat-ended swath"
        " with one headland pass; fields counted: inscribed width >= 2 x working width"
    )
    print(f"{'width m':>7} {'fields':>6} {'worst sq %':>10} {'< 99 %':>6} {'worst swath %':>13}")
    for width in SWEEP_WIDTHS_M:
        counted = [(n, f) for n, f, _ in fields if inscribed[n] >= 2.0 * width]
        squares, swaths, below = [], [], []
        for name, field in counted:
            b, _ = ours(field, width, Direction.auto(), 1)
            h, _ = ours(field, width, Direction.auto(), 1, headland_passes=1)
            squares.append(b.coverage)
            swaths.append(h.swath)
            if b.coverage < 0.99:
                below.append(f"{name} {100 * b.coverage:.2f} %")
        print(
            f"{width:7g} {len(counted):6d} {100 * min(squares):10.2f} {len(below):6d} "
            f"{100 * min(swaths):13.2f}" + (f"  ({'; '.join(below)})" if below else "")
        )


PAPER_LENGTH_M, PAPER_WIDTH_M = 55.0, 24.0  # the paper's field, long side east-west
TURN_SAMPLE_S = 0.05  # sampling step of the pieces between lines, for the distance off the field


def _off_field_m(field: Polygon, path: StopFreePath) -> float:
    """Farthest the pieces between lines get from the field (outside the fence or over a hole).

    Sampled every ``TURN_SAMPLE_S``: the lines themselves lie in the field.
    """
    pieces = [seg for seg, kind in zip(path.segments, path.kinds, strict=True) if kind != "line"]
    pieces += [seg for seg in (path.run_up, path.run_out) if seg is not None]
    xy = [
        seg.sample(float(t)).position_xy_m
        for seg in pieces
        for t in np.arange(0.0, seg.duration_s + TURN_SAMPLE_S, TURN_SAMPLE_S)
    ]
    if not xy:
        return 0.0
    points = shapely.points(np.asarray(xy))
    return float(np.max(shapely.distance(field, points)))


@dataclass(frozen=True)
class StyleFigures:
    """Planned figures of one plan flown both ways (nothing here is flown)."""

    lines: int
    bound_s: float
    stop_free_s: float  # every segment of the plan, stop-free
    coverage_s: float  # first line start to last line end, stop-free
    run_up_s: float
    run_out_s: float
    rest_s: float  # every segment of the plan, rest to rest (the station's prediction)
    stop_free_cruise: float
    rest_cruise: float
    overshoot_m: float
    off_field_m: float
    build_ms: float
    # Stop-free with no turn margin: line ends slowed until every turn stays in the field.
    tight_s: float | None
    tight_cruise: float | None
    tight_slowed: int
    tight_ms: float


def style_figures(field: Polygon, params: CoverageParams) -> StyleFigures:
    """One plan's planned time and cruise fraction, stop-free against rest-to-rest."""
    plan = plan_coverage(field, params)
    points = list(plan.turning_points_enu_m)
    kinds = [seg.kind for seg in plan.segments]
    limits = Limits(params.v_max_m_s, params.a_max_m_s2)
    start = time.thread_time()
    path = stop_free_path(points, kinds, limits)
    build_ms = 1e3 * (time.thread_time() - start)
    rest = MissionTrajectory.from_waypoints(points, limits, kinds)
    assert plan.metrics.flight_time_s is not None
    start = time.thread_time()
    try:
        tight: FittedTurns | None = fit_turns(points, kinds, limits, turn_area_enu(field, 0.0))
    except CoverageError:
        tight = None
    tight_ms = 1e3 * (time.thread_time() - start)
    lines = [math.dist(points[i], points[i + 1]) for i, k in enumerate(kinds) if k == "line"]
    return StyleFigures(
        lines=len(lines),
        bound_s=velocity_reversal_bound_s(lines, max(len(lines) - 1, 0), limits),
        stop_free_s=sum(path.segment_durations_s),
        coverage_s=path.coverage_duration_s,
        run_up_s=path.run_up_s,
        run_out_s=path.run_out_s,
        rest_s=plan.metrics.flight_time_s,
        stop_free_cruise=path.line_cruise_fraction,
        rest_cruise=rest.cruise_fraction(0.05),
        overshoot_m=path.max_overshoot_m,
        off_field_m=_off_field_m(field, path),
        build_ms=build_ms,
        tight_s=None if tight is None else sum(tight.path.segment_durations_s),
        tight_cruise=None if tight is None else tight.path.line_cruise_fraction,
        tight_slowed=0 if tight is None else tight.slowed,
        tight_ms=tight_ms,
    )


def stop_free_tables(width_m: float) -> None:
    """Planned (not flown) figures of the stop-free style beside rest-to-rest, v 8, a 3."""
    v, a = LIMITS.v_max_m_s, LIMITS.a_max_m_s2
    print(
        f"\nstop-free against rest-to-rest, PLANNED figures (not flown), v {v:g} m/s, "
        f"a {a:g} m/s^2, turn jerk 10 m/s^3; cruise: share of line length within 5 % of v_max"
    )
    print(
        f"paper field {PAPER_WIDTH_M:g} m x {PAPER_LENGTH_M:g} m, lines east-west (bearing 90), "
        "default mode; bound: lines at cruise + 2 v / a per turn; coverage: first line start to "
        "last line end"
    )
    print(
        f"{'width m':>7} {'ln':>3} {'bound s':>7} {'stop-free s':>11} {'run-up s':>8} "
        f"{'run-out s':>9} {'sf/bound':>8} {'rest s':>7} {'rest/bound':>10} {'cruise sf':>9} "
        f"{'cruise rest':>11} {'overshoot m':>11} {'off field m':>11} {'margin 0 s':>10} "
        f"{'m0/rest':>7} {'cruise m0':>9}"
    )
    field = shapely.box(0.0, 0.0, PAPER_LENGTH_M, PAPER_WIDTH_M)
    for width in (4.0, 6.0):
        params = CoverageParams(width, Direction.bearing(90.0), v_max_m_s=v, a_max_m_s2=a)
        f = style_figures(field, params)
        print(
            f"{width:7g} {f.lines:3d} {f.bound_s:7.1f} {f.coverage_s:11.1f} {f.run_up_s:8.2f} "
            f"{f.run_out_s:9.2f} {f.coverage_s / f.bound_s:8.3f} {f.rest_s:7.1f} "
            f"{f.rest_s / f.bound_s:10.3f} {f.stop_free_cruise:9.3f} {f.rest_cruise:11.3f} "
            f"{f.overshoot_m:11.1f} {f.off_field_m:11.1f} {_opt(f.tight_s, 10, 1)} "
            f"{_opt(None if f.tight_s is None else f.tight_s / f.rest_s, 7, 3)} "
            f"{_opt(f.tight_cruise, 9, 3)}"
        )
    print(
        f"\nreal fields, auto direction, width {width_m:g} m: time of every segment of the plan "
        "(stop-free: + run-up and run-out apart); overshoot: beyond the line ends along the lines "
        "(a link to a far block counts whole); off field: farthest a turn gets from the field; "
        "build: CPU ms of the stop-free path; margin 0: stop-free with no turn margin, the line "
        "ends next to turns that leave the field slowed (slowed: turning points; fit: CPU ms)"
    )
    print(
        f"{'field':30} {'ln':>4} {'rest s':>7} {'stop-free s':>11} {'+ru/ro s':>8} {'sf/rest':>7} "
        f"{'cruise rest':>11} {'cruise sf':>9} {'overshoot m':>11} {'off field m':>11} "
        f"{'build ms':>8} {'margin 0 s':>10} {'m0/rest':>7} {'cruise m0':>9} {'slowed':>6} "
        f"{'fit ms':>7}"
    )
    ratios, cruises, builds, failed = [], [], [], []
    tight_ratios, tight_cruises, fits = [], [], []
    for name, polygon, _ in real_fields():
        params = CoverageParams(width_m, Direction.auto(), v_max_m_s=v, a_max_m_s2=a)
        try:
            f = style_figures(polygon, params)
        except TrajectoryError as error:
            failed.append(name)
            print(f"{name[:30]:30} failed: {error}")
            continue
        ratios.append(f.stop_free_s / f.rest_s)
        cruises.append(f.stop_free_cruise)
        builds.append((f.build_ms, name))
        fits.append((f.tight_ms, name))
        if f.tight_s is not None and f.tight_cruise is not None:
            tight_ratios.append(f.tight_s / f.rest_s)
            tight_cruises.append(f.tight_cruise)
        print(
            f"{name[:30]:30} {f.lines:4d} {f.rest_s:7.0f} {f.stop_free_s:11.0f} "
            f"{f.run_up_s + f.run_out_s:8.1f} {f.stop_free_s / f.rest_s:7.3f} "
            f"{f.rest_cruise:11.3f} {f.stop_free_cruise:9.3f} {f.overshoot_m:11.1f} "
            f"{f.off_field_m:11.1f} {f.build_ms:8.0f} {_opt(f.tight_s, 10, 0)} "
            f"{_opt(None if f.tight_s is None else f.tight_s / f.rest_s, 7, 3)} "
            f"{_opt(f.tight_cruise, 9, 3)} {f.tight_slowed:6d} {f.tight_ms:7.0f}"
        )
    if ratios:
        slowest_ms, slowest = max(builds)
        print(
            f"stop-free / rest-to-rest: median {statistics.median(ratios):.3f}, worst "
            f"{max(ratios):.3f}, best {min(ratios):.3f}; stop-free cruise fraction min "
            f"{min(cruises):.3f}; build median {statistics.median(b for b, _ in builds):.0f} ms, "
            f"slowest {slowest_ms:.0f} ms ({slowest}); failed: {', '.join(failed) or 'none'}"
        )
    if tight_ratios:
        slowest_ms, slowest = max(fits)
        print(
            f"margin 0 / rest-to-rest: median {statistics.median(tight_ratios):.3f}, worst "
            f"{max(tight_ratios):.3f}, best {min(tight_ratios):.3f}; cruise fraction median "
            f"{statistics.median(tight_cruises):.3f}, min {min(tight_cruises):.3f}; fit median "
            f"{statistics.median(b for b, _ in fits):.0f} ms, slowest {slowest_ms:.0f} ms "
            f"({slowest}); refused: {len(ratios) - len(tight_ratios)}"
        )


def _opt(value: float | None, width: int, digits: int) -> str:
    """A figure, or a dash where there is none (a plan refused)."""
    return f"{'-':>{width}}" if value is None else f"{value:{width}.{digits}f}"


def row(name: str, a: Figures, b: Figures) -> str:
    return (
        f"{name[:30]:30} {a.ms:6.1f} {a.lines:4d} {a.connection_m:7.0f} {a.outside_m:6.0f} "
        f"{100 * a.coverage:6.2f} {100 * a.swath:6.2f} {a.time_s:7.0f} {a.rate_ha_h:5.2f} | "
        f"{b.ms:6.1f} {b.lines:4d} {b.connection_m:7.0f} {b.outside_m:6.0f} "
        f"{100 * b.coverage:6.2f} {100 * b.swath:6.2f} {b.time_s:7.0f} {b.rate_ha_h:5.2f}"
    )


HEADER = (
    f"{'field':30} {'ms':>6} {'ln':>4} {'conn m':>7} {'out m':>6} {'cov %':>6} {'swath':>6} "
    f"{'time s':>7} {'ha/h':>5} | {'ms':>6} {'ln':>4} {'conn m':>7} {'out m':>6} {'cov %':>6} "
    f"{'swath':>6} {'time s':>7} {'ha/h':>5}"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--width", type=float, default=4.0)
    parser.add_argument("--quick", action="store_true", help="3 repeats, no synthetic field")
    parser.add_argument(
        "--sweep", action="store_true", help="only the coverage of the real fields at 2-25 m"
    )
    parser.add_argument(
        "--stop-free",
        action="store_true",
        help="only the planned figures of the stop-free style beside rest-to-rest",
    )
    args = parser.parse_args(argv)
    if args.sweep:
        width_sweep()
        return 0
    if args.stop_free:
        stop_free_tables(args.width)
        return 0
    repeats = 3 if args.quick else args.repeats
    width = args.width
    print(
        f"width {width} m, limits v 8 m/s a 3 m/s^2, ms: median CPU time of the planning thread, {repeats} runs"
    )
    print(f"{'':30} {'ours (default mode)':^57} | {'paper Section 3, as printed':^57}")
    for label, bearing in (("lines east-west (bearing 90)", 90.0), ("auto direction", None)):
        print(f"\n{label}\n{HEADER}")
        ours_ms, paper_ms, totals = [], [], np.zeros(6)
        for name, field, _ in real_fields():
            direction = Direction.auto() if bearing is None else Direction.bearing(bearing)
            a, chosen = ours(field, width, direction, repeats)
            b = paper(field, width, chosen, repeats)
            print(row(name, a, b))
            ours_ms.append(a.ms)
            paper_ms.append(b.ms)
            totals += [a.outside_m, b.outside_m, a.time_s, b.time_s, a.coverage, b.coverage]
        n = len(ours_ms)
        print(
            f"median ms ours {statistics.median(ours_ms):.1f} (max {max(ours_ms):.1f}), "
            f"paper {statistics.median(paper_ms):.1f}; outside the field: ours {totals[0]:.0f} m, "
            f"paper {totals[1]:.0f} m; flight time ours {totals[2] / 3600:.2f} h, paper "
            f"{totals[3] / 3600:.2f} h; mean coverage ours {100 * totals[4] / n:.2f} %, "
            f"paper {100 * totals[5] / n:.2f} %"
        )
    placement_tables(repeats, args.quick)
    if not args.quick:
        field = synthetic_field()
        nv = len(field.exterior.coords) - 1 + sum(len(r.coords) - 1 for r in field.interiors)
        print(
            f"\nsynthetic field: {field.area / 1e4:.0f} ha, {nv} vertices, {len(field.interiors)} ponds"
        )
        print(HEADER)
        a, chosen = ours(field, width, Direction.bearing(90.0), max(3, repeats // 2))
        b = paper(field, width, chosen, max(3, repeats // 2))
        print(row("500 ha, bearing 90", a, b))
        a, chosen = ours(field, width, Direction.auto(), max(3, repeats // 2))
        b = paper(field, width, chosen, max(3, repeats // 2))
        print(row(f"500 ha, auto ({chosen:.0f} deg)", a, b))
        g, _ = ours(
            field, width, Direction.bearing(90.0), max(3, repeats // 2), placement=grid_placement
        )
        a, _ = ours(field, width, Direction.bearing(90.0), max(3, repeats // 2))
        print(
            f"500 ha, bearing 90, grid placement (before): {g.ms:.1f} ms, {g.lines} lines, "
            f"coverage {100 * g.coverage:.2f} %; strips flown (after): {a.ms:.1f} ms, "
            f"{a.lines} lines, coverage {100 * a.coverage:.2f} %"
        )
    stop_free_tables(width)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
