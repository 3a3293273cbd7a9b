"""Line placement strategies: where the lines of a plan lie (default mode).

A placement takes the field in the line frame and the working width and returns the line
pieces to fly. :func:`grid_placement` puts every line of the field on one grid (the field's
extent across the lines split evenly, spacing at most the width): on a convex field that
covers everything, but where an arm, a tooth or a bay does not line up with the grid, the strip
along its edge lies beside a line that ends before it, and is never flown.
:func:`block_placement` (the default) flies those leftover strips: it finds every part of the
field the grid's square footprints miss, and covers each with line pieces on their own offset,
placed so that both edges of the strip across the lines are within half a width of a line.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .lines import FloatArray, Intervals, overlay_intervals, scan_intervals
from .metrics import band_breaks, end_crossings, footprint_rows
from .model import COVERAGE_TARGET
from .pieces import END_REACH, Pieces, default_pieces, min_line_m, reflex_corners_tq
from .swaths import FieldGeometry

__all__ = ["Cover", "Placement", "block_placement", "footprint_cover", "grid_placement"]

Placement = Callable[[FieldGeometry, float], Pieces]
"""``(field geometry, width_m) -> pieces``; the pieces are sorted by line then ``t``."""

# Missed parts smaller than this many width x width squares are not flown (the slivers a
# slanted fence leaves at line ends, an acute tip).
FILL_MIN_AREA = 0.3
# Rounds of filling: the pieces of a round can themselves be cut short by the fence.
FILL_ROUNDS = 2
# Filling aims this much above the target: the plan's figure is sampled, and may be that high.
FILL_AIM = COVERAGE_TARGET + 1e-3
_CANDIDATES = 7


grid_placement: Placement = default_pieces
"""Every line of the field on one grid: the baseline, :func:`.pieces.default_pieces` itself."""


@dataclass(frozen=True)
class MissedPart:
    """A connected part of the field that no square footprint reaches, in the line frame.

    ``q``, ``step``, ``t0``, ``t1``: its cross sections, one per sampled band across the lines.
    """

    q: FloatArray
    step: FloatArray
    t0: FloatArray
    t1: FloatArray
    area_m2: float
    """Area of the part (sum of cross sections times band height)."""

    @property
    def q_range(self) -> tuple[float, float]:
        """Extent across the lines."""
        return float(np.min(self.q - 0.5 * self.step)), float(np.max(self.q + 0.5 * self.step))


@dataclass(frozen=True)
class Cover:
    """How the footprints of some pieces cover the field (see :func:`footprint_cover`)."""

    fraction: float
    """Covered fraction of the field, as :func:`.metrics.covered_fractions` gives it."""
    missed: tuple[MissedPart, ...]
    """The connected parts of the field outside every footprint."""


def _samples(
    field_rings_tq: Sequence[FloatArray], q_lines: FloatArray, width_m: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Sample lines across the field: every footprint edge and vertex is a band edge, and no
    band is higher than a tenth of the width. Returns the lines, their bands' heights and the
    bands' edges (one more than lines)."""
    breaks = band_breaks(field_rings_tq, q_lines, 0.5 * width_m)
    heights = np.diff(breaks)
    subdivide = np.maximum(1, np.ceil(heights / (width_m / 10.0))).astype(np.intp)
    band = np.repeat(np.arange(heights.size), subdivide)
    step = heights[band] / subdivide[band]
    within = np.arange(band.size) - np.repeat(np.cumsum(subdivide) - subdivide, subdivide)
    edges = np.append(breaks[band] + within * step, breaks[-1])
    return breaks[band] + (within + 0.5) * step, step, edges


def _cut_bands(
    edges: FloatArray, cuts_q: FloatArray
) -> tuple[npt.NDArray[np.bool_], FloatArray, FloatArray]:
    """The bands between consecutive ``edges`` that a cut falls strictly inside, and the
    middles and heights of the pieces the cuts split those bands into.

    Examples
    --------
    >>> cut, q, h = _cut_bands(np.array([0.0, 1.0, 2.0, 3.0]), np.array([1.5, 1.75, 3.0]))
    >>> cut.tolist(), q.tolist(), h.tolist()
    ([False, True, False], [1.25, 1.625, 1.875], [0.5, 0.25, 0.25])
    """
    band = np.searchsorted(edges, cuts_q, side="right") - 1
    inside = (band >= 0) & (band < edges.size - 1)
    band, cuts_q = band[inside], cuts_q[inside]
    inside = cuts_q > edges[band]
    cut = np.zeros(edges.size - 1, dtype=bool)
    cut[band[inside]] = True
    points = np.unique(np.concatenate((edges[:-1][cut], edges[1:][cut], cuts_q[inside])))
    middles = 0.5 * (points[:-1] + points[1:])
    # Between two cut bands may lie one that is not: its middle is already a sample line.
    band = np.minimum(np.searchsorted(edges, middles, side="right") - 1, cut.size - 1)
    keep = cut[band]
    return cut, middles[keep], np.diff(points)[keep]


def footprint_cover(
    field_rings_tq: Sequence[FloatArray],
    pieces: Pieces,
    width_m: float,
    reach_m: float | None = None,
) -> Cover:
    """How the pieces' footprints cover the field: the square footprint, or with ``reach_m=0``
    the flat-ended swath (the footprint reaches ``reach_m`` beyond a piece's ends; half a width
    by default). One sampling gives both the missed parts and the covered fraction.

    The missed parts are traced on sample lines no further apart than a tenth of the width. The
    fraction is exact, as :func:`.metrics.covered_fractions` is: a band that no footprint end
    crossing the fence cuts has a covered length linear in ``q``, so its sample line gives its
    area; a cut band is weighed by extra lines at the middles of its pieces instead.

    Examples
    --------
    >>> from .lines import LineFamily
    >>> rect = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 8.0], [0.0, 8.0]])
    >>> p = Pieces(np.array([0]), np.array([2.0]), np.array([18.0]), LineFamily(0, 8, 2, 4.0))
    >>> cover = footprint_cover([rect], p, 4.0)
    >>> round(cover.fraction, 6), [round(part.area_m2, 3) for part in cover.missed]
    (0.5, [80.0])
    """
    half = 0.5 * width_m
    reach = half if reach_m is None else reach_m
    q_lines = pieces.q
    q_s, step, edges = _samples(field_rings_tq, q_lines, width_m)
    cut, q_x, step_x = _cut_bands(edges, end_crossings(field_rings_tq, pieces, half, (reach,)))
    # The tracing lines and the extra lines, scanned and overlaid together; a stable sort, so
    # the tracing lines keep their order.
    q_all = np.concatenate((q_s, q_x))
    order = np.argsort(q_all, kind="stable")
    q_all = q_all[order]
    field = scan_intervals(field_rings_tq, q_all)
    rows, owner = footprint_rows(q_all, q_lines, half)
    footprints = (rows, (pieces.t0 - reach)[owner], (pieces.t1 + reach)[owner])
    gk, g0, g1 = overlay_intervals(field, footprints, covered=False)
    weight = np.concatenate((np.where(cut, 0.0, step), step_x))[order]
    fk, f0, f1 = field
    field_area = float(np.sum((f1 - f0) * weight[fk]))
    missed_area = float(np.sum((g1 - g0) * weight[gk]))
    fraction = max(0.0, 1.0 - missed_area / field_area) if field_area > 0.0 else 0.0
    traced = order[gk] < q_s.size
    gk, g0, g1 = order[gk[traced]], g0[traced], g1[traced]
    return Cover(fraction, _missed_parts(q_s, step, (gk, g0, g1), width_m))


def _missed_parts(
    q_s: FloatArray, step: FloatArray, gaps: Intervals, width_m: float
) -> tuple[MissedPart, ...]:
    """The connected parts of the ``gaps`` on the sample lines ``q_s`` (band heights ``step``)."""
    gk, g0, g1 = gaps
    keep = (g1 - g0) > 1e-3 * width_m
    gk, g0, g1 = gk[keep], g0[keep], g1[keep]
    if gk.size == 0:
        return ()
    # Connected parts: intervals on neighbouring sample lines that overlap along t. The gaps of
    # one sample line are disjoint and sorted, so those of the next line that overlap a gap
    # are a contiguous run, found for every gap at once by searching keys offset per line.
    span = float(max(g1.max(), -g0.min(), 1.0)) * 4.0
    key0, key1 = gk * span + g0, gk * span + g1
    lo = np.searchsorted(key1, (gk + 1) * span + g0, side="left")
    hi = np.searchsorted(key0, (gk + 1) * span + g1, side="right")
    n_next = np.maximum(hi - lo, 0)
    src = np.repeat(np.arange(gk.size), n_next)
    dst = (
        np.repeat(lo, n_next) + np.arange(src.size) - np.repeat(np.cumsum(n_next) - n_next, n_next)
    )
    graph = coo_matrix((np.ones(src.size), (src, dst)), shape=(gk.size, gk.size))
    n_parts, label = connected_components(graph, directed=False)
    order = np.argsort(label, kind="stable")
    bounds = np.searchsorted(label[order], np.arange(n_parts + 1))
    areas = np.bincount(label, weights=(g1 - g0) * step[gk], minlength=n_parts).tolist()
    parts = []
    for r in range(n_parts):
        m = order[bounds[r] : bounds[r + 1]]
        parts.append(MissedPart(q_s[gk[m]], step[gk[m]], g0[m], g1[m], areas[r]))
    return tuple(parts)


def _fill_parts(
    geom: FieldGeometry, parts: Sequence[MissedPart], width_m: float, shortest: float
) -> list[tuple[float, float, float]]:
    """Line pieces ``(q, t0, t1)`` whose footprints cover the ``parts``.

    A part is cut across the lines into bands no higher than the width; any line within half a
    width of both edges of a band covers it across the lines, and of a few such lines the one
    along which the field (less the margin) best holds the band's extent along ``t`` is flown.
    """
    half = 0.5 * width_m
    bands: list[tuple[float, float, float, float]] = []
    for part in parts:
        ga, gb = part.q_range
        n = max(1, int(np.ceil((gb - ga) / width_m - 1e-9)))
        height = (gb - ga) / n
        for i in range(n):
            lo, hi = ga + i * height, ga + (i + 1) * height
            sel = (part.q >= lo) & (part.q <= hi)
            if sel.any():
                bands.append((lo, hi, float(part.t0[sel].min()), float(part.t1[sel].max())))
    if not bands:
        return []
    b_lo, b_hi, tmin, tmax = (np.array(v) for v in zip(*bands, strict=True))
    frac = np.linspace(0.0, 1.0, _CANDIDATES)
    qs = (b_hi - half)[:, None] + (b_lo - b_hi + width_m)[:, None] * frac[None, :]
    flat = qs.ravel()
    order = np.argsort(flat, kind="stable")
    ck, c0, c1 = scan_intervals(geom.clip_rings_tq, flat[order])
    ck = order[ck]
    band_of = ck // _CANDIDATES
    held = np.clip(np.minimum(c1, tmax[band_of]) - np.maximum(c0, tmin[band_of]), 0.0, None)
    score = np.bincount(ck, weights=held, minlength=flat.size).reshape(qs.shape)
    centre = 0.5 * (b_lo + b_hi)
    best = np.argmax(score - 1e-9 * np.abs(qs - centre[:, None]), axis=1)
    keep_off = 0.0 if geom.flat_ends else END_REACH * width_m
    out: list[tuple[float, float, float]] = []
    for n in range(len(bands)):
        if score[n, best[n]] <= 0.0:
            continue
        cand = n * _CANDIDATES + int(best[n])
        q = float(flat[cand])
        reach = 0.0 if geom.flat_ends else half
        if tmax[n] - tmin[n] > 2 * reach + shortest:
            d0, d1 = float(tmin[n]) + reach, float(tmax[n]) - reach
        else:
            mid = 0.5 * float(tmin[n] + tmax[n])
            d0, d1 = mid - 0.5 * shortest, mid + 0.5 * shortest
        for j in np.flatnonzero((ck == cand) & (held > 0.0)).tolist():
            # Clear of the fence along the line as the grid's lines are.
            a, b = float(c0[j]) + keep_off, float(c1[j]) - keep_off
            if b - a < shortest:
                continue
            p0, p1 = max(d0, a), min(d1, b)
            if p1 - p0 < shortest:
                c = min(max(0.5 * (p0 + p1), a + 0.5 * shortest), b - 0.5 * shortest)
                p0, p1 = c - 0.5 * shortest, c + 0.5 * shortest
            out.append((q, p0, p1))
    return out


def with_extra(pieces: Pieces, extra: list[tuple[float, float, float]]) -> Pieces:
    """``pieces`` and one more line for each ``(q, t0, t1)``, each on its own line number.

    Extra lines are numbered ``family.n + 1, + 3, ...`` (after those already there), so no two
    are neighbours and none neighbours the grid: each is swept as a block of its own.
    """
    if not extra:
        return pieces
    base = pieces.family.n + pieces.extra_q.size
    q_new = np.full(2 * len(extra) + 1, np.nan)
    q_new[1::2] = [e[0] for e in extra]
    q_new[0::2] = q_new[1] if len(extra) else 0.0
    extra_q = np.concatenate((pieces.extra_q, q_new))
    lines = base + 1 + 2 * np.arange(len(extra), dtype=np.intp)
    return Pieces(
        np.concatenate((pieces.line, lines)),
        np.concatenate((pieces.t0, [e[1] for e in extra])),
        np.concatenate((pieces.t1, [e[2] for e in extra])),
        pieces.family,
        extra_q,
    )


def _beside_reflex(part: MissedPart, reflex_tq: FloatArray, width_m: float) -> bool:
    """Whether the part starts within a width of a reflex corner of the field."""
    if reflex_tq.size == 0:
        return False
    q_lo, q_hi = part.q_range
    t_lo, t_hi = float(part.t0.min()), float(part.t1.max())
    near = (
        (reflex_tq[:, 1] >= q_lo - width_m)
        & (reflex_tq[:, 1] <= q_hi + width_m)
        & (reflex_tq[:, 0] >= t_lo - width_m)
        & (reflex_tq[:, 0] <= t_hi + width_m)
    )
    reflex_tq = reflex_tq[near]
    if reflex_tq.size == 0:
        return False
    dq = np.abs(part.q[:, None] - reflex_tq[None, :, 1])
    dt = np.maximum(
        part.t0[:, None] - reflex_tq[None, :, 0], reflex_tq[None, :, 0] - part.t1[:, None]
    )
    return bool(np.any((dq <= width_m) & (dt <= width_m)))


def _worth_flying(
    parts: Sequence[MissedPart],
    geom: FieldGeometry,
    reflex_tq: FloatArray,
    width_m: float,
    coverage: float,
) -> list[MissedPart]:
    """The missed parts to fly: those beside a reflex corner of the field, and others (largest
    first) while the coverage is below :data:`.model.COVERAGE_TARGET`.

    A strip along an arm, tooth or bay lies beside a line that ends at the arm's inner corner;
    on a convex field the grid misses only the corners where a slanted fence meets the line
    ends, and those are flown only if the field is not covered to the target without them.
    """
    small = FILL_MIN_AREA * width_m * width_m
    # The plan's own figure decides whether the target is met; the parts' areas say by how much.
    missed = (1.0 - coverage) * geom.cover_area
    allowed = (1.0 - FILL_AIM) * geom.cover_area
    # Below target, a part worth a quarter of the shortfall allowed is flown however small.
    below_target = min(small, 0.25 * allowed)
    chosen: list[MissedPart] = []
    for part in sorted(parts, key=lambda p: -p.area_m2):
        area = part.area_m2
        if (area >= below_target and missed > allowed) or (
            area >= small and _beside_reflex(part, reflex_tq, width_m)
        ):
            chosen.append(part)
            missed -= area
    return chosen


def fill_leftovers(geom: FieldGeometry, pieces: Pieces, width_m: float) -> Pieces:
    """``pieces`` with the parts of the field their footprints miss flown by extra pieces."""
    shortest = min_line_m(pieces.family.spacing_m)
    reflex = reflex_corners_tq(geom.cover_rings)
    reach = 0.0 if geom.flat_ends else 0.5 * width_m
    for _ in range(FILL_ROUNDS):
        cover = footprint_cover(geom.cover_rings, pieces, width_m, reach)
        if not cover.missed:
            break
        chosen = _worth_flying(cover.missed, geom, reflex, width_m, cover.fraction)
        extra = _fill_parts(geom, chosen, width_m, shortest)
        if not extra:
            break
        pieces = with_extra(pieces, extra)
    return pieces


def block_placement(geom: FieldGeometry, width_m: float) -> Pieces:
    """The grid, and every strip it leaves unflown flown on its own offset.

    Examples
    --------
    >>> from shapely.geometry import Polygon
    >>> from .lines import LineFrame
    >>> from .swaths import prepare_field
    >>> east = LineFrame.from_direction(1.0, 0.0)
    >>> rect = prepare_field(Polygon([(0, 0), (55, 0), (55, 24), (0, 24)]), east, 0.0)
    >>> grid_placement(rect, 4.0).count, block_placement(rect, 4.0).count
    (6, 6)
    >>> u = Polygon([(0, 0), (150, 0), (150, 250), (105, 250), (105, 40), (45, 40), (45, 250),
    ...              (0, 250)])
    >>> g = prepare_field(u, LineFrame.from_direction(0.0, 1.0), 0.0)
    >>> grid_placement(g, 10.0).count, block_placement(g, 10.0).count
    (15, 17)
    """
    return fill_leftovers(geom, grid_placement(geom, width_m), width_m)
