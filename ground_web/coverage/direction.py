"""Direction ``auto``: the line direction with the least predicted flight time.

The time model is the flight style's: the rest-to-rest profile, or for a stop-free flight
(``CoverageParams.stop_free``) lines at cruise and a velocity reversal per turn.

Candidates are the directions of the convex hull's edges (lines parallel to a hull edge give the
fewest lines across a convex field) and a coarse sweep every 10 degrees. Each candidate is
scored cheaply from its clipped, shortened line pieces: with limits, the paper's closed-form
rest-to-rest durations of every piece plus one spacing-long hop between pieces; without limits,
the number of pieces. The best few (up to three, within 5 % of the best score) are then planned in
full, connections routed, and of those that reach the coverage target
(:data:`.model.COVERAGE_TARGET`, square footprint) the plan with the least predicted flight time
wins (fewest lines, then shortest connections, without limits). If none reaches it, the one that
covers most wins and the plan says so in a warning.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from shapely.geometry import Polygon

from shared.geo import enu_from_bearing_deg

from .errors import CoverageError
from .lines import FloatArray, LineFrame, line_family, scan_intervals
from .methods import method_of
from .model import COVERAGE_TARGET, CoverageParams, CoveragePlan
from .placement import Placement, block_placement
from .planner import Draft, draft_in_direction
from .swaths import rings_of
from .timing import estimate_durations_s, estimate_stop_free_s

__all__ = ["candidate_bearings_deg", "plan_auto"]

SWEEP_STEP_DEG = 10.0
FULL_PLANS = 3
# Candidates scoring more than this fraction worse than the best are not planned in full.
CLOSE_SCORE = 0.05


def candidate_bearings_deg(field: Polygon) -> list[float]:
    """Hull edge bearings and a coarse sweep, folded into [0, 180), near-duplicates dropped.

    Examples
    --------
    >>> rect = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])
    >>> cands = candidate_bearings_deg(rect)
    >>> 0.0 in cands and 90.0 in cands and len(cands) == 18
    True
    """
    hull = np.asarray(field.convex_hull.exterior.coords, dtype=np.float64)
    edges = np.diff(hull, axis=0)
    edges = edges[np.hypot(edges[:, 0], edges[:, 1]) > 1e-9]
    hull_b = np.degrees(np.arctan2(edges[:, 0], edges[:, 1])) % 180.0
    sweep = np.arange(0.0, 180.0, SWEEP_STEP_DEG)
    chosen: list[float] = []
    for b in np.concatenate((np.round(hull_b, 9) % 180.0, sweep)).tolist():
        if all(min(abs(b - c), 180.0 - abs(b - c)) > 0.25 for c in chosen):
            chosen.append(float(b))
    return chosen


def _score(rings_xy: list[FloatArray], bearing_deg: float, params: CoverageParams) -> float:
    ux, uy = enu_from_bearing_deg(bearing_deg)
    frame = LineFrame.from_direction(ux, uy)
    rings = [frame.to_tq(r) for r in rings_xy]
    method = method_of(params)
    family = line_family(rings[0][:, 1], params.width_m, method.line_rule)
    _, t0, t1 = scan_intervals(rings, family.offsets_q)
    lengths = method.line_lengths(t1 - t0, family, params.width_m)
    if lengths.size == 0:
        return math.inf
    if params.v_max_m_s is None or params.a_max_m_s2 is None:
        return float(lengths.size)
    v, a = params.v_max_m_s, params.a_max_m_s2
    if params.stop_free:
        hops = np.full(lengths.size - 1, family.spacing_m)
        both = np.concatenate([lengths, hops])
        is_line = np.concatenate([np.ones(lengths.size, bool), np.zeros(hops.size, bool)])
        return estimate_stop_free_s(both, is_line, v, a)
    hop = estimate_durations_s(np.array([family.spacing_m]), v, a)[0]
    return float(estimate_durations_s(lengths, v, a).sum() + hop * (lengths.size - 1))


def _draft_key(draft: Draft, coverage: float) -> tuple[float, float, float, float]:
    """Plans that reach the coverage target first, the quickest of them; if none does, the
    one that covers most."""
    m = draft.plan.metrics
    time_s = draft.estimated_time_s()
    short_of = max(0.0, COVERAGE_TARGET - coverage)
    return (short_of, math.inf if time_s is None else time_s, float(m.lines), m.connection_length_m)


def plan_auto(
    field: Polygon, params: CoverageParams, placement: Placement = block_placement
) -> CoveragePlan:
    """Plan the best direction found by the search; ``field`` already checked.

    Examples
    --------
    >>> from .model import Direction
    >>> long = Polygon([(0, 0), (30, 0), (30, 200), (0, 200)])
    >>> plan_auto(long, CoverageParams(5.0, Direction.auto())).direction_bearing_deg
    0.0
    """
    rings_xy = rings_of(field)
    cands = candidate_bearings_deg(field)
    scores = [_score(rings_xy, b, params) for b in cands]
    ranked = sorted(range(len(cands)), key=lambda i: (scores[i], cands[i]))
    best: Draft | None = None
    best_key: tuple[float, float, float, float] | None = None
    best_coverage = math.nan
    errors: list[str] = []
    for i in ranked[:FULL_PLANS]:
        if scores[i] > scores[ranked[0]] * (1.0 + CLOSE_SCORE):
            break
        ux, uy = enu_from_bearing_deg(cands[i])
        try:
            draft = draft_in_direction(field, params, ux, uy, placement)
        except CoverageError as exc:
            errors.append(str(exc))
            continue
        coverage = draft.coverage()[0]
        key = _draft_key(draft, coverage)
        if best_key is None or key < best_key:
            best, best_key, best_coverage = draft, key, coverage
    if best is None:
        raise CoverageError(f"no direction gives a plan: {errors[0] if errors else 'no lines'}")
    plan = best.finished()
    if method_of(params).aims_for_coverage and best_coverage < COVERAGE_TARGET:
        warning = (
            f"no direction tried covers {100 * COVERAGE_TARGET:g} % of the field "
            f"(d x d footprint); bearing {plan.direction_bearing_deg:.1f} deg covers most, "
            f"{100 * best_coverage:.1f} %"
        )
        plan = replace(plan, warnings=(*plan.warnings, warning))
    return plan
