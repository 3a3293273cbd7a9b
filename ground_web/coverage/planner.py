"""A plan for one fixed line direction: pieces, order, connections, metrics."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from shared.geo import bearing_deg_from_enu

from .errors import CoverageError
from .headland import headland, order_laps
from .lines import FloatArray, LineFamily, LineFrame
from .methods import method_of
from .metrics import coverage_fractions, path_coverage_fractions, plan_metrics
from .model import CoverageParams, CoveragePlan, PathSegment, SegmentKind, clean_bearing_deg
from .order import Visit
from .pieces import Pieces
from .placement import Placement, block_placement
from .remainder import covered_fraction, to_line_frame, uncovered_laps, uncovered_pieces
from .routing import Connector
from .swaths import FieldGeometry, prepare_field
from .timing import durations_s, estimate_durations_s, estimate_stop_free_s

__all__ = ["Draft", "check_field", "draft_in_direction", "plan_in_direction"]

# Turning points closer than this are merged (a connection of zero length is no segment).
_SAME_POINT_M = 1e-6


def check_field(field_enu: object) -> Polygon:
    """The field as a valid, non-empty polygon, or :class:`CoverageError` saying what is wrong.

    Examples
    --------
    >>> check_field(Polygon([(0, 0), (1, 0), (1, 1)])).area
    0.5
    """
    if not isinstance(field_enu, Polygon):
        raise CoverageError(f"the field must be a shapely Polygon, got {type(field_enu).__name__}")
    if field_enu.is_empty:
        raise CoverageError("the field polygon is empty")
    coords = shapely.get_coordinates(field_enu)
    if not np.all(np.isfinite(coords)):
        raise CoverageError("the field polygon has non-finite coordinates")
    if not field_enu.is_valid:
        raise CoverageError(f"the field polygon is not valid: {explain_validity(field_enu)}")
    if field_enu.area <= 0.0:
        raise CoverageError("the field polygon has no area")
    return field_enu


@dataclass(frozen=True)
class Draft:
    """A plan without durations and coverage fractions yet (None and NaN in ``plan``)."""

    geom: FieldGeometry
    pieces: Pieces
    plan: CoveragePlan
    params: CoverageParams
    # Headland laps are flown too: coverage then comes from every line segment of the path.
    has_laps: bool = False

    def estimated_time_s(self) -> float | None:
        """Flight time from the closed-form profile, for ranking drafts cheaply."""
        v, a = self.params.v_max_m_s, self.params.a_max_m_s2
        if v is None or a is None:
            return None
        lengths = np.array([seg.length_m for seg in self.plan.segments], dtype=np.float64)
        if self.params.stop_free:
            is_line = np.array(
                [seg.kind is SegmentKind.LINE for seg in self.plan.segments], dtype=bool
            )
            return estimate_stop_free_s(lengths, is_line, v, a)
        return float(estimate_durations_s(lengths, v, a).sum())

    def coverage(self) -> tuple[float, float]:
        """Footprint coverage (square, flat-ended swath) of the draft's line segments (and of
        the ground covered before, when the draft plans what is left)."""
        covered = self.params.covered_enu
        if covered is not None:
            covered_tq = to_line_frame(covered, self.geom.frame)
            share = covered_fraction(
                self.geom.field_tq, covered_tq, self.pieces, self.params.width_m
            )
            return share, share
        if self.has_laps:
            pts = self.geom.frame.to_tq(np.asarray(self.plan.turning_points_enu_m))
            kinds = [seg.kind for seg in self.plan.segments]
            return path_coverage_fractions(self.geom.field_tq, pts, kinds, self.params.width_m)
        return coverage_fractions(self.geom.field_rings_tq, self.pieces, self.params.width_m)

    def finished(self) -> CoveragePlan:
        """The plan with segment durations, flight time, rate and footprint coverage."""
        p = self.params
        segments = self.plan.segments
        if p.v_max_m_s is not None and p.a_max_m_s2 is not None:
            times = durations_s([seg.length_m for seg in segments], p.v_max_m_s, p.a_max_m_s2)
            # Built directly: dataclasses.replace costs more per segment on large fields.
            segments = tuple(
                PathSegment(seg.kind, seg.start_enu_m, seg.end_enu_m, seg.length_m, t)
                for seg, t in zip(segments, times, strict=True)
            )
        coverage = self.coverage()
        metrics = plan_metrics(segments, self.geom.field_tq.area, coverage)
        return replace(self.plan, segments=segments, metrics=metrics)


def plan_in_direction(
    field: Polygon,
    params: CoverageParams,
    ux: float,
    uy: float,
    placement: Placement = block_placement,
) -> CoveragePlan:
    """Plan with lines along the unit ENU vector ``(ux, uy)``; ``field`` already checked.

    Examples
    --------
    >>> from .model import Direction
    >>> sq = Polygon([(0, 0), (40, 0), (40, 40), (0, 40)])
    >>> plan = plan_in_direction(sq, CoverageParams(5.0, Direction.auto()), 0.0, 1.0)
    >>> plan.metrics.lines, plan.direction_bearing_deg, plan.metrics.coverage_fraction
    (8, 0.0, 1.0)
    """
    return draft_in_direction(field, params, ux, uy, placement).finished()


def draft_in_direction(
    field: Polygon,
    params: CoverageParams,
    ux: float,
    uy: float,
    placement: Placement = block_placement,
) -> Draft:
    """Everything of :func:`plan_in_direction` but the coverage fractions.

    ``placement`` places the lines in the default mode; the paper's mode has its own.
    """
    frame = LineFrame.from_direction(ux, uy)
    geom = prepare_field(field, frame, params.margin_m)
    laps: tuple[FloatArray, ...] = ()
    line_geom: FieldGeometry | None = geom
    if params.headland_passes:
        band = headland(geom, params.width_m, params.headland_passes)
        laps, line_geom = band.laps_tq, band.lines
    method = method_of(params)
    left_enu = _one_part_left(field, params) if line_geom is geom else None
    if left_enu is not None:
        # A change in flight with one piece of field left: the lines are placed over it, so
        # the first one lies along the edge of the covered ground (connections still use the
        # whole field).
        pieces = method.place(prepare_field(left_enu, frame, 0.0), params.width_m, placement)
    elif line_geom is not None:
        pieces = method.place(line_geom, params.width_m, placement)
    else:
        pieces = _no_pieces(params.width_m)
    if params.covered_enu is not None:
        # A change in flight: only what is not covered yet is flown.
        covered_tq = to_line_frame(params.covered_enu, frame)
        if left_enu is None:
            sliver_m = params.sliver_fraction * params.width_m
            pieces = uncovered_pieces(pieces, covered_tq, params.width_m, sliver_m)
        laps = uncovered_laps(laps, covered_tq, params.width_m)
        if pieces.count == 0 and not laps:
            raise CoverageError(
                "nothing is left to cover: the ground covered so far takes in the whole field "
                f"at width_m={params.width_m!r}"
            )
    if pieces.count == 0 and not laps:
        raise CoverageError(
            f"no line fits: the field is narrower than the spacing along bearing "
            f"{bearing_deg_from_enu(ux, uy):.1f} deg with width_m={params.width_m!r}"
            + (f" and margin_m={params.margin_m!r}" if params.margin_m else "")
        )
    start_tq: tuple[float, float] | None = None
    if params.start_enu_m is not None:
        st = frame.to_tq(np.array([params.start_enu_m], dtype=np.float64))[0]
        start_tq = (float(st[0]), float(st[1]))
    runs = order_laps(laps, start_tq)
    if runs:
        start_tq = (float(runs[-1][-1, 0]), float(runs[-1][-1, 1]))
    visits: list[Visit] = [] if pieces.count == 0 else method.order(pieces, start_tq)
    runs += _line_runs(pieces, visits)
    points_tq, kinds, warnings = _path(geom, runs, routed=method.routed)
    plan = _assemble(geom, pieces, params, (points_tq, kinds), (ux, uy))
    if warnings:
        plan = replace(plan, warnings=warnings)
    return Draft(geom, pieces, plan, params, bool(laps))


def _one_part_left(field: Polygon, params: CoverageParams) -> Polygon | None:
    """The field not covered yet, if it is one polygon once slivers are dropped (and the plan
    has no margin or headland, which the covered edge must not get); else None."""
    covered = params.covered_enu
    if covered is None or params.margin_m > 0.0 or params.headland_passes:
        return None
    half = 0.5 * params.sliver_fraction * params.width_m
    left = shapely.difference(field, covered)
    left = shapely.buffer(shapely.buffer(left, -half, join_style="mitre"), half, join_style="mitre")
    left = shapely.intersection(left, field)
    least_m2 = 0.5 * params.width_m * params.width_m
    parts = [
        g for g in getattr(left, "geoms", [left]) if isinstance(g, Polygon) and g.area >= least_m2
    ]
    if len(parts) != 1 or not parts[0].is_valid:
        return None
    return parts[0]


def _no_pieces(width_m: float) -> Pieces:
    empty = np.empty(0, dtype=np.float64)
    return Pieces(np.empty(0, dtype=np.intp), empty, empty, LineFamily(0.0, 0.0, 1, width_m))


def _line_runs(pieces: Pieces, visits: list[Visit]) -> list[FloatArray]:
    """Each visited piece as a two-point run, from its entry to its exit."""
    q = pieces.q
    runs: list[FloatArray] = []
    for v in visits:
        a, b = pieces.t0[v.index], pieces.t1[v.index]
        if not v.forward:
            a, b = b, a
        runs.append(np.array([[a, q[v.index]], [b, q[v.index]]], dtype=np.float64))
    return runs


def _path(
    geom: FieldGeometry, runs: list[FloatArray], *, routed: bool
) -> tuple[FloatArray, list[SegmentKind], tuple[str, ...]]:
    """Turning points and segment kinds: each run flown as line segments, runs joined by
    connections (routed inside the free region unless ``routed`` is false)."""
    starts = np.array([r[0] for r in runs])
    ends = np.array([r[-1] for r in runs])
    bends: list[list[tuple[float, float]]] = [[] for _ in range(len(runs) - 1)]
    warnings: list[str] = []
    if routed and len(runs) > 1:
        free = geom.free_tq
        shapely.prepare(free)
        segs = shapely.linestrings(np.stack((ends[:-1], starts[1:]), axis=1))
        blocked = np.flatnonzero(~np.asarray(shapely.covers(free, segs), dtype=bool))
        if blocked.size:
            connector = Connector(geom.field_tq, free, geom.margin_m)
            for i in blocked.tolist():
                a = (float(ends[i, 0]), float(ends[i, 1]))
                b = (float(starts[i + 1, 0]), float(starts[i + 1, 1]))
                route = connector.connect(a, b)
                if route is None:
                    raise CoverageError(
                        f"no connection inside the field from ({a[0]:.2f}, {a[1]:.2f}) to "
                        f"({b[0]:.2f}, {b[1]:.2f}) in the line frame"
                    )
                bends[i] = route
            if connector.reduced:
                warnings.append(
                    f"margin_m={geom.margin_m:g} splits the field at narrow necks: "
                    f"{connector.reduced} connection(s) pass with only "
                    f"{connector.least_clearance_m:g} m clearance"
                )
    points: list[tuple[float, float]] = []
    kinds: list[SegmentKind] = []
    for n, run in enumerate(runs):
        if n > 0:
            for bend in bends[n - 1]:
                _append(points, kinds, bend, SegmentKind.CONNECTION)
            _append(points, kinds, (float(run[0, 0]), float(run[0, 1])), SegmentKind.CONNECTION)
        else:
            points.append((float(run[0, 0]), float(run[0, 1])))
        for x, y in run[1:].tolist():
            _append(points, kinds, (x, y), SegmentKind.LINE)
    return np.asarray(points, dtype=np.float64), kinds, tuple(warnings)


def _append(
    points: list[tuple[float, float]],
    kinds: list[SegmentKind],
    point: tuple[float, float],
    kind: SegmentKind,
) -> None:
    if math.dist(points[-1], point) <= _SAME_POINT_M:
        return
    points.append(point)
    kinds.append(kind)


def _assemble(
    geom: FieldGeometry,
    pieces: Pieces,
    params: CoverageParams,
    path: tuple[FloatArray, list[SegmentKind]],
    unit_enu: tuple[float, float],
) -> CoveragePlan:
    points_tq, kinds = path
    xy = geom.frame.to_xy(points_tq)
    pts = tuple((float(x), float(y)) for x, y in xy)
    lengths = np.linalg.norm(np.diff(points_tq, axis=0), axis=1).tolist()
    segments = tuple(
        PathSegment(kind, pts[i], pts[i + 1], float(lengths[i]), None)
        for i, kind in enumerate(kinds)
    )
    metrics = plan_metrics(segments, geom.field_tq.area, (math.nan, math.nan))
    return CoveragePlan(
        turning_points_enu_m=pts,
        segments=segments,
        metrics=metrics,
        direction_bearing_deg=clean_bearing_deg(bearing_deg_from_enu(*unit_enu)),
        spacing_m=pieces.family.spacing_m,
    )
