"""Turn fitting: one turn at a time against the whole path every round, on the real fields.

Run: ``.venv/bin/python benchmarks/turn_fit.py [--width 4] [--margin 0] [--repeats 1]
[--fields NAME ...]``. For each of the 25 real fields of ``tests/data/fields``: the plan of the
default mode (auto direction, v 8 m/s, a 3 m/s^2), its stop-free turns fitted into the turn area
(the field, ``--margin`` metres grown, holes excluded) by :func:`ground_web.turn_fit.fit_turns`
(after: only the parts whose speeds changed planned and checked again, the whole path built once)
and by the fitting it replaced (before: ``tests/support/turn_fit_reference.py``, the whole path
planned and checked every round), both in this run. CPU seconds of the fitting thread (median
over ``--repeats``, each from an empty turn cache, as for a new plan), then the planned flight
time and line cruise share of both, whether the speeds per turning point are equal, and how far
the fitted path gets outside the turn area (a motion between two stops, flown along the chord the
planner drew, left out). Nothing is asserted: timings depend on the machine.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Sequence

from _repo import ROOT  # noqa: F401  (the repository on sys.path, for tests.support)
from coverage import LIMITS, real_fields
from shapely.geometry.base import BaseGeometry

from ground_web.coverage import CoverageParams, Direction, plan_coverage
from ground_web.flight_style import turn_area_enu
from ground_web.turn_fit import FittedTurns, _points_to_slow, fit_turns
from shared.trajectory import stop_free
from tests.support.turn_fit_reference import whole_path_excursions_m, whole_path_fit_turns

Fit = Callable[..., FittedTurns]


def timed(fit: Fit, args: Sequence[object], repeats: int) -> tuple[float, FittedTurns]:
    """Median CPU seconds of ``fit(*args)`` from an empty turn cache, and its result."""
    times, result = [], None
    for _ in range(repeats):
        stop_free._turn.cache_clear()
        start = time.thread_time()
        result = fit(*args)
        times.append(time.thread_time() - start)
    assert result is not None
    return statistics.median(times), result


def outside_m(fitted: FittedTurns, area: BaseGeometry) -> float:
    """Farthest the fitted path gets outside the area, a motion between stops left out."""
    speeds = fitted.path.point_speeds_m_s
    indices, outside = whole_path_excursions_m(fitted.path, area)
    kept = [
        d
        for i, d in zip(indices, outside.tolist(), strict=True)
        if any(speeds[p] for p in _points_to_slow(fitted.path.kinds, i))
    ]
    return max(kept, default=0.0)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--width", type=float, default=4.0)
    parser.add_argument("--margin", type=float, default=0.0, help="turn margin, m")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--fields", nargs="*", help="only these fields (names)")
    args = parser.parse_args(argv)
    v, a = LIMITS.v_max_m_s, LIMITS.a_max_m_s2
    print(
        f"stop-free turn fitting, width {args.width:g} m, turn margin {args.margin:g} m, "
        f"v {v:g} m/s, a {a:g} m/s^2; CPU s of the fitting thread (median of {args.repeats}, "
        "empty turn cache); before: whole path every round; after: one turn at a time"
    )
    print(
        f"{'field':30} {'ln':>4} {'before s':>8} {'after s':>7} {'x':>5} {'time s':>8} "
        f"{'after s':>8} {'cruise':>6} {'after':>6} {'slowed':>6} {'after':>5} {'speeds':>6} "
        f"{'out m':>6}"
    )
    before_s, after_s, same = [], [], 0
    for name, field, _ in real_fields():
        if args.fields and name not in args.fields:
            continue
        params = CoverageParams(args.width, Direction.auto(), v_max_m_s=v, a_max_m_s2=a)
        plan = plan_coverage(field, params)
        points = list(plan.turning_points_enu_m)
        kinds = [seg.kind for seg in plan.segments]
        area = turn_area_enu(field, args.margin)
        fit_args = (points, kinds, LIMITS, area)
        old_s, old = timed(whole_path_fit_turns, fit_args, args.repeats)
        new_s, new = timed(fit_turns, fit_args, args.repeats)
        before_s.append(old_s)
        after_s.append(new_s)
        equal = new.path.point_speeds_m_s == old.path.point_speeds_m_s
        same += equal
        print(
            f"{name[:30]:30} {kinds.count('line'):4d} {old_s:8.2f} {new_s:7.2f} "
            f"{old_s / new_s:5.1f} {old.path.duration_s:8.1f} {new.path.duration_s:8.1f} "
            f"{old.path.line_cruise_fraction:6.3f} {new.path.line_cruise_fraction:6.3f} "
            f"{old.slowed:6d} {new.slowed:5d} {'equal' if equal else 'DIFFER':>6} "
            f"{outside_m(new, area):6.3f}"
        )
    if before_s:
        print(
            f"CPU s before: median {statistics.median(before_s):.2f}, max {max(before_s):.2f}; "
            f"after: median {statistics.median(after_s):.2f}, max {max(after_s):.2f}; "
            f"total {sum(before_s):.1f} -> {sum(after_s):.1f}; speeds equal on {same} of "
            f"{len(before_s)} fields"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
