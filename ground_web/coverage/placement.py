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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .lines import FloatArray, overlay_intervals, scan_intervals
from .metrics import covered_fractions
from .model import COVERAGE_TARGET
from .pieces import END_REACH, Pieces, default_pieces, min_line_m, reflex_corners_tq
from .swaths import FieldGeometry

__all__ = ["Placement", "block_placement", "grid_placement", "uncovered_parts"]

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


def grid_placement(geom: FieldGeometry, width_m: float) -> Pieces:
    """Every line of the field on one grid (the baseline; see :func:`.pieces.default_pieces`).

    Examples
    --------
    >>> from shapely.geometry import Polygon
    >>> from .lines import LineFrame
    >>> from .swaths import prepare_field
    >>> rect = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])
    >>> grid_placement(prepare_field(rect, LineFrame.from_direction(1.0, 0.0), 0.0), 4.0).count
    6
    """
    return default_pieces(geom, width_m)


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


def _samples(
    field_rings_tq: Sequence[FloatArray], q_lines: FloatArray, width_m: float
) -> tuple[FloatArray, FloatArray]:
    """Sample lines across the field: every footprint edge and vertex is a band edge, and no
    band is higher than a tenth of the width."""
    q_field = np.concatenate([r[:, 1] for r in field_rings_tq])
    q_lo, q_hi = float(q_field.min()), float(q_field.max())
    half = 0.5 * width_m
    breaks = np.unique(np.concatenate((q_lines - half, q_lines + half, q_field)))
    breaks = np.unique(np.clip(breaks, q_lo, q_hi))
    heights = np.diff(breaks)
    subdivide = np.maximum(1, np.ceil(heights / (width_m / 10.0))).astype(np.intp)
    band = np.repeat(np.arange(heights.size), subdivide)
    step = heights[band] / subdivide[band]
    within = np.arange(band.size) - np.repeat(np.cumsum(subdivide) - subdivide, subdivide)
    return breaks[band] + (within + 0.5) * step, step


def uncovered_parts(
    field_rings_tq: Sequence[FloatArray],
    pieces: Pieces,
    width_m: float,
    reach_m: float | None = None,
) -> list[MissedPart]:
    """The connected parts of the field outside every piece's footprint: the square footprint,
    or with ``reach_m=0`` the flat-ended swath (the footprint reaches ``reach_m`` beyond a
    piece's ends; half a width by default).

    Examples
    --------
    >>> from .lines import LineFamily
    >>> rect = np.array([[0.0, 0.0], [20.0, 0.0], [20.0, 8.0], [0.0, 8.0]])
    >>> p = Pieces(np.array([0]), np.array([2.0]), np.array([18.0]), LineFamily(0, 8, 2, 4.0))
    >>> [round(part.area_m2, 3) for part in uncovered_parts([rect], p, 4.0)]
    [80.0]
    """
    half = 0.5 * width_m
    reach = half if reach_m is None else reach_m
    q_lines = pieces.q
    q_s, step = _samples(field_rings_tq, q_lines, width_m)
    field = scan_intervals(field_rings_tq, q_s)
    first = np.searchsorted(q_s, q_lines - half, side="left")
    last = np.searchsorted(q_s, q_lines + half, side="right")
    counts = last - first
    owner = np.repeat(np.arange(pieces.count), counts)
    ck = first[owner] + np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    cover = (ck.astype(np.intp), (pieces.t0 - reach)[owner], (pieces.t1 + reach)[owner])
    gk, g0, g1 = overlay_intervals(field, cover, covered=False)
    keep = (g1 - g0) > 1e-3 * width_m
    gk, g0, g1 = gk[keep], g0[keep], g1[keep]
    if gk.size == 0:
        return []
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
    return parts


def _fill_parts(
    geom: FieldGeometry, parts: list[MissedPart], width_m: float, shortest: float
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
    parts: list[MissedPart],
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
        parts = uncovered_parts(geom.cover_rings, pieces, width_m, reach)
        if not parts:
            break
        (coverage,) = covered_fractions(geom.cover_rings, pieces, width_m, (reach,))
        chosen = _worth_flying(parts, geom, reflex, width_m, coverage)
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
    >>> u = Polygon([(0, 0), (150, 0), (150, 250), (105, 250), (105, 40), (45, 40), (45, 250),
    ...              (0, 250)])
    >>> g = prepare_field(u, LineFrame.from_direction(0.0, 1.0), 0.0)
    >>> grid_placement(g, 10.0).count, block_placement(g, 10.0).count
    (15, 17)
    """
    return fill_leftovers(geom, grid_placement(geom, width_m), width_m)
