"""Plan figures: footprint coverage, lengths, predicted time and working rate."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from shapely.geometry import Polygon

from shared.messages import SegmentKind

from .lines import (
    FloatArray,
    IntArray,
    Intervals,
    line_crossings,
    overlay_intervals,
    scan_intervals,
)
from .model import PathSegment, PlanMetrics
from .pieces import Pieces

__all__ = [
    "band_breaks",
    "coverage_fractions",
    "covered_fractions",
    "end_crossings",
    "footprint_rows",
    "path_coverage_fractions",
    "plan_metrics",
]


def coverage_fractions(
    field_rings_tq: Sequence[FloatArray], pieces: Pieces, width_m: float
) -> tuple[float, float]:
    """Covered fraction of the field by (square footprint, flat-ended swath).

    The square model sweeps a ``width_m x width_m`` square centred on the UAV along each line
    piece, i.e. a ``width_m``-wide swath extended by ``width_m / 2`` beyond both ends; the swath
    model stops at the ends. Both are intersected with the field (holes excluded).

    Computed in the line frame, where every footprint is an axis-aligned rectangle: the ``q``
    axis is cut at every footprint edge, every field vertex and every place where the fence
    crosses a footprint's end. Within a band the field's cross section then changes linearly,
    the footprints not at all, and no end overtakes another, so the covered length is linear
    in ``q`` and a sample at the middle of each band gives the exact area (up to rounding).

    Examples
    --------
    >>> from .lines import LineFamily
    >>> rect = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [0.0, 4.0]])
    >>> p = Pieces(np.array([0]), np.array([2.0]), np.array([8.0]), LineFamily(0, 4, 1, 4.0))
    >>> [round(f, 6) for f in coverage_fractions([rect], p, 4.0)]
    [1.0, 0.6]
    """
    square, swath = covered_fractions(field_rings_tq, pieces, width_m, (0.5 * width_m, 0.0))
    return square, swath


def covered_fractions(
    field_rings_tq: Sequence[FloatArray],
    pieces: Pieces,
    width_m: float,
    reaches_m: Sequence[float],
) -> list[float]:
    """Covered fraction of the field by footprints ``width_m`` wide that reach each of
    ``reaches_m`` beyond the pieces' ends: ``width_m / 2`` is the square footprint, 0 the
    flat-ended swath (see :func:`coverage_fractions`; the samples are shared).

    Examples
    --------
    >>> from .lines import LineFamily
    >>> rect = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [0.0, 4.0]])
    >>> p = Pieces(np.array([0]), np.array([2.0]), np.array([8.0]), LineFamily(0, 4, 1, 4.0))
    >>> [round(f, 6) for f in covered_fractions([rect], p, 4.0, [1.0])]
    [0.8]
    """
    if pieces.count == 0:
        return [0.0 for _ in reaches_m]
    half = 0.5 * width_m
    q_lines = pieces.q
    crossings = end_crossings(field_rings_tq, pieces, half, reaches_m)
    breaks = band_breaks(field_rings_tq, q_lines, half, crossings)
    # Between breaks every interval end is linear in q and none overtakes another, so the
    # covered length is linear too and one sample at the middle of each band is exact.
    step = np.diff(breaks)
    q_samples = 0.5 * (breaks[:-1] + breaks[1:])
    fk, f0, f1 = scan_intervals(field_rings_tq, q_samples)
    field_area = float(np.sum((f1 - f0) * step[fk]))
    if field_area <= 0.0:
        return [0.0 for _ in reaches_m]
    ck, owner = footprint_rows(q_samples, q_lines, half)
    out = []
    for reach in reaches_m:
        c0, c1 = (pieces.t0 - reach)[owner], (pieces.t1 + reach)[owner]
        out.append(min(1.0, _overlap_area((fk, f0, f1), (ck, c0, c1), step) / field_area))
    return out


def path_coverage_fractions(
    field: Polygon, points: FloatArray, kinds: Sequence[str], width_m: float
) -> tuple[float, float]:
    """Covered fraction of ``field`` by the ``"line"`` segments of a path, any directions.

    The same two footprint models as :func:`coverage_fractions`, built as polygons and united
    (for paths with headland laps, whose segments are not all parallel).

    Examples
    --------
    >>> rect = Polygon([(0, 0), (10, 0), (10, 4), (0, 4)])
    >>> pts = np.array([[2.0, 2.0], [8.0, 2.0]])
    >>> [round(f, 6) for f in path_coverage_fractions(rect, pts, ["line"], 4.0)]
    [1.0, 0.6]
    """
    half = 0.5 * width_m
    a, b = points[:-1], points[1:]
    line = np.array([k == SegmentKind.LINE for k in kinds], dtype=bool)
    d = b - a
    length = np.hypot(d[:, 0], d[:, 1])
    line &= length > 0.0
    a, b, d, length = a[line], b[line], d[line], length[line]
    if a.shape[0] == 0:
        return 0.0, 0.0
    u = d / length[:, None]
    n = np.column_stack((-u[:, 1], u[:, 0])) * half
    out = []
    for ext in (half, 0.0):
        p0, p1 = a - u * ext, b + u * ext
        corners = np.stack((p0 + n, p1 + n, p1 - n, p0 - n), axis=1)
        rects = shapely.polygons(corners)
        # On a micrometre grid: exact union can drop one of many rectangles whose edges differ
        # by rounding noise (GEOS 3.14).
        union = shapely.union_all(rects, grid_size=1e-6)
        out.append(union.intersection(field).area / field.area)
    return min(1.0, out[0]), min(1.0, out[1])


def band_breaks(
    field_rings_tq: Sequence[FloatArray], q_lines: FloatArray, half_m: float, *more: FloatArray
) -> FloatArray:
    """Sorted ``q`` of every footprint edge (``q_lines`` +- ``half_m``), every field vertex and
    every value of ``more``, within the field's extent across the lines.

    Examples
    --------
    >>> rect = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0], [0.0, 4.0]])
    >>> band_breaks([rect], np.array([1.0, 3.5]), 1.0, np.array([3.0])).tolist()
    [0.0, 2.0, 2.5, 3.0, 4.0]
    """
    q_field = np.concatenate([r[:, 1] for r in field_rings_tq])
    q_lo, q_hi = float(q_field.min()), float(q_field.max())
    breaks = np.unique(np.concatenate((q_lines - half_m, q_lines + half_m, q_field, *more)))
    result: FloatArray = np.unique(np.clip(breaks, q_lo, q_hi))
    return result


def footprint_rows(
    q_samples: FloatArray, q_lines: FloatArray, half_m: float
) -> tuple[IntArray, IntArray]:
    """Every (sample line, piece) pair where the piece's footprint spans the sample line
    across the lines (``|q_sample - q_line| <= half_m``), grouped by piece.

    ``q_samples`` must be sorted.

    Examples
    --------
    >>> rows, owner = footprint_rows(np.array([0.5, 1.5, 2.5]), np.array([1.0, 2.5]), 1.0)
    >>> rows.tolist(), owner.tolist()
    ([0, 1, 1, 2], [0, 0, 1, 1])
    """
    first = np.searchsorted(q_samples, q_lines - half_m, side="left")
    last = np.searchsorted(q_samples, q_lines + half_m, side="right")
    counts = last - first
    owner = np.repeat(np.arange(q_lines.size), counts)
    rows = first[owner] + np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
    return rows.astype(np.intp), owner


def end_crossings(
    field_rings_tq: Sequence[FloatArray], pieces: Pieces, half_m: float, reaches_m: Sequence[float]
) -> FloatArray:
    """``q`` of every place where the fence crosses a footprint's end (``t`` = a piece's end
    less or plus a reach) within the footprint's extent across the line.

    Examples
    --------
    >>> from .lines import LineFamily
    >>> tri = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    >>> p = Pieces(np.array([0]), np.array([1.0]), np.array([4.0]), LineFamily(5, 5, 1, 4.0))
    >>> end_crossings([tri], p, 2.0, [0.0]).tolist()
    [6.0]
    """
    ends = np.concatenate([e for r in reaches_m for e in (pieces.t0 - r, pieces.t1 + r)])
    owner = np.tile(np.arange(pieces.count), 2 * len(reaches_m))
    order = np.argsort(ends, kind="stable")
    # The fence crossed with the lines t = end: the same scan, with the axes swapped.
    swapped = [ring[:, ::-1] for ring in field_rings_tq]
    k, q = line_crossings(swapped, ends[order])
    q_line = pieces.q[owner[order[k]]]
    result: FloatArray = q[np.abs(q - q_line) < half_m]
    return result


def _overlap_area(field: Intervals, cover: Intervals, step: FloatArray) -> float:
    """Sum over sample lines of ``step * |field intervals n union(cover intervals)|``."""
    k, t0, t1 = overlay_intervals(field, cover, covered=True)
    return float(np.sum((t1 - t0) * step[k]))


def plan_metrics(
    segments: tuple[PathSegment, ...], area_m2: float, coverage: tuple[float, float]
) -> PlanMetrics:
    """Totals over the segments; time and rate only when every segment has a duration.

    Examples
    --------
    >>> segs = (PathSegment("line", (0, 0), (10, 0), 10.0, 4.0),
    ...         PathSegment("connection", (10, 0), (10, 4), 4.0, 2.0))
    >>> m = plan_metrics(segs, 36_000.0, (1.0, 0.9))
    >>> m.lines, m.segments, m.flight_time_s, m.rate_ha_h
    (1, 2, 6.0, 2160.0)
    """
    lines = [s for s in segments if s.kind == SegmentKind.LINE]
    durations = [s.duration_s for s in segments]
    flight_time: float | None = None
    rate: float | None = None
    if segments and all(d is not None for d in durations):
        flight_time = float(sum(d for d in durations if d is not None))
        rate = (area_m2 / 1e4) / (flight_time / 3600.0) if flight_time > 0.0 else None
    return PlanMetrics(
        lines=len(lines),
        segments=len(segments),
        line_length_m=float(sum(s.length_m for s in lines)),
        connection_length_m=float(
            sum(s.length_m for s in segments if s.kind == SegmentKind.CONNECTION)
        ),
        area_ha=area_m2 / 1e4,
        coverage_fraction=coverage[0],
        coverage_fraction_swath=coverage[1],
        flight_time_s=flight_time,
        rate_ha_h=rate,
    )
