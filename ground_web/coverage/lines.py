"""The paper's parallel lines (Section 3, Eq. 1-5) and their crossings with a polygon.

All work happens in a line frame ``(t, q)``: ``t`` runs along the flight direction
``u = w / |w|``, ``q = (y_w x - x_w y) / |w|`` across it, so the paper's line ``y_w x - x_w y = m``
(Eq. 2) is ``q = m / |w|``. In that frame the system of Eq. 4 is triangular: a fence edge from
``(t1, q1)`` to ``(t2, q2)`` meets line ``q`` at ``t = t1 + (q - q1)(t2 - t1)/(q2 - q1)``, and
Eq. 5 (no solution for parallel edges) is ``q1 == q2``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from .errors import CoverageError
from .model import MAX_LINES

__all__ = [
    "Intervals",
    "LineFamily",
    "LineFrame",
    "line_crossings",
    "line_family",
    "overlay_intervals",
    "scan_intervals",
]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


@dataclass(frozen=True)
class LineFrame:
    """Rotation between ENU ``(x, y)`` and the line frame ``(t, q)``.

    Examples
    --------
    >>> f = LineFrame.from_direction(0.0, 2.0)
    >>> f.to_tq(np.array([[1.0, 5.0]])).tolist()
    [[5.0, 1.0]]
    >>> f.to_xy(np.array([[5.0, 1.0]])).tolist()
    [[1.0, 5.0]]
    """

    ux: float
    uy: float

    @classmethod
    def from_direction(cls, x_w: float, y_w: float) -> LineFrame:
        """Frame for lines along ``w = (x_w, y_w)``."""
        norm = math.hypot(x_w, y_w)
        if not math.isfinite(norm) or norm < 1e-12:
            raise CoverageError(f"direction ({x_w!r}, {y_w!r}) has no usable length")
        return cls(x_w / norm, y_w / norm)

    def to_tq(self, xy: FloatArray) -> FloatArray:
        """``(N, 2)`` ENU points to ``(N, 2)`` ``(t, q)``."""
        x, y = xy[:, 0], xy[:, 1]
        return np.column_stack((x * self.ux + y * self.uy, x * self.uy - y * self.ux))

    def to_xy(self, tq: FloatArray) -> FloatArray:
        """``(N, 2)`` ``(t, q)`` to ENU points (the map is its own inverse)."""
        return self.to_tq(tq)


@dataclass(frozen=True)
class LineFamily:
    """The parallel lines ``q = q_min + spacing/2 + k spacing``, ``k = 0 .. n-1`` (Eq. 3-4)."""

    q_min: float
    q_max: float
    n: int
    spacing_m: float

    @property
    def offsets_q(self) -> FloatArray:
        """The lines' ``q`` (corrected Eq. 4: k runs from 0 to n-1)."""
        return self.q_min + self.spacing_m * (0.5 + np.arange(self.n, dtype=np.float64))


EXTENT_TOLERANCE_M = 1e-3
"""Slack on the extent across the lines; the spacing may exceed d_r by at most this over n."""


def line_family(
    q_vertices: FloatArray, width_m: float, rule: Literal["paper", "ceil"]
) -> LineFamily:
    """Number and spacing of lines across the extent of ``q_vertices``.

    ``rule="paper"`` is Eq. 3, ``n = floor(range / d_r) + 1``; ``"ceil"`` takes the fewest lines
    whose spacing does not exceed ``d_r`` (one fewer when the range is a multiple of ``d_r``).

    Examples
    --------
    >>> fam = line_family(np.array([0.0, 24.0]), 4.0, "paper")
    >>> fam.n, round(fam.spacing_m, 2)
    (7, 3.43)
    >>> line_family(np.array([0.0, 24.0]), 4.0, "ceil").n
    6
    """
    q_min, q_max = float(np.min(q_vertices)), float(np.max(q_vertices))
    extent = q_max - q_min
    ratio = extent / width_m
    if ratio > MAX_LINES:
        raise CoverageError(
            f"width_m={width_m!r} needs {ratio:.0f} lines across {extent:.1f} m "
            f"(limit {MAX_LINES}); is the width in metres?"
        )
    if rule == "paper":
        n = math.floor(ratio) + 1
    else:
        # No fence is surveyed to better than a millimetre: a range that exceeds a multiple of
        # the width by less than that (projection and rounding noise) gains no extra line.
        n = max(1, math.ceil((extent - EXTENT_TOLERANCE_M) / width_m - 1e-12))
    return LineFamily(q_min, q_max, n, extent / n if extent > 0.0 else width_m)


def line_crossings(
    rings_tq: Sequence[FloatArray], q_lines: FloatArray
) -> tuple[IntArray, FloatArray]:
    """Every crossing of a ring edge with a line ``q = q_lines[k]``: ``(k, t)`` pairs, unsorted.

    An edge counts for ``q`` when ``min(q1, q2) <= q < max(q1, q2)`` (edges parallel to the
    lines never do). ``q_lines`` must be sorted.

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    >>> k, t = line_crossings([square], np.array([2.0, 5.0]))
    >>> sorted(zip(k.tolist(), t.tolist()))
    [(0, 0.0), (0, 10.0), (1, 0.0), (1, 10.0)]
    """
    starts = np.concatenate([ring for ring in rings_tq])
    ends = np.concatenate([np.roll(ring, -1, axis=0) for ring in rings_tq])
    t1, q1, t2, q2 = starts[:, 0], starts[:, 1], ends[:, 0], ends[:, 1]
    keep = q1 != q2
    t1, q1, t2, q2 = t1[keep], q1[keep], t2[keep], q2[keep]
    q_lo, q_hi = np.minimum(q1, q2), np.maximum(q1, q2)
    first = np.searchsorted(q_lines, q_lo, side="left")
    last = np.searchsorted(q_lines, q_hi, side="left")
    counts = last - first
    total = int(counts.sum())
    edge = np.repeat(np.arange(t1.size), counts)
    # Line index for each (edge, line) pair: first[edge] + 0, 1, ... counts[edge] - 1.
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    line = (first[edge] + offsets).astype(np.intp)
    q = q_lines[line]
    t = t1[edge] + (q - q1[edge]) * (t2[edge] - t1[edge]) / (q2[edge] - q1[edge])
    return line, t


def scan_intervals(
    rings_tq: Sequence[FloatArray], q_lines: FloatArray
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Inside intervals of each line ``q = q_lines[k]`` in a polygon given by its rings.

    Every ring edge is crossed with every line at once (Eq. 4), skipping edges parallel to the
    lines (Eq. 5). An edge counts for ``q`` when ``min(q1, q2) <= q < max(q1, q2)``, so a line
    through a vertex is counted once and each closed ring is crossed an even number of times;
    sorted crossings then pair up as (enter, leave) by the even-odd rule, which holds for holes
    and for several disjoint parts alike. ``q_lines`` must be sorted.

    Returns
    -------
    line_index, t_start, t_end
        One entry per interval, sorted by line then ``t``; zero-length intervals are dropped.

    Examples
    --------
    >>> square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    >>> hole = np.array([[4.0, 4.0], [4.0, 6.0], [6.0, 6.0], [6.0, 4.0]])
    >>> k, t0, t1 = scan_intervals([square, hole], np.array([2.0, 5.0]))
    >>> k.tolist(), t0.tolist(), t1.tolist()
    ([0, 1, 1], [0.0, 0.0, 6.0], [10.0, 4.0, 10.0])
    """
    line, t = line_crossings(rings_tq, q_lines)
    if line.size == 0:
        empty_f = np.empty(0, dtype=np.float64)
        return np.empty(0, dtype=np.intp), empty_f, empty_f
    order = np.lexsort((t, line))
    line, t = line[order], t[order]
    k, t_in, t_out = line[0::2], t[0::2], t[1::2]
    positive = t_out > t_in
    return k[positive], t_in[positive], t_out[positive]


Intervals = tuple[IntArray, FloatArray, FloatArray]
"""``(line index, t_start, t_end)`` per interval, as :func:`scan_intervals` returns them."""


def overlay_intervals(field: Intervals, cover: Intervals, *, covered: bool) -> Intervals:
    """Per line, the parts of the ``field`` intervals inside (``covered``) or outside the union
    of the ``cover`` intervals (which may overlap), sorted by line then ``t``.

    Examples
    --------
    >>> field = (np.array([0]), np.array([0.0]), np.array([10.0]))
    >>> cover = (np.array([0, 0]), np.array([2.0, 3.0]), np.array([4.0, 6.0]))
    >>> [a.tolist() for a in overlay_intervals(field, cover, covered=False)]
    [[0, 0], [0.0, 6.0], [2.0, 10.0]]
    """
    fk, f0, f1 = field
    ck, c0, c1 = cover
    line = np.concatenate((fk, fk, ck, ck))
    t = np.concatenate((f0, f1, c0, c1))
    nf, nc = fk.size, ck.size
    w_field = np.concatenate((np.ones(nf), -np.ones(nf), np.zeros(2 * nc)))
    w_cover = np.concatenate((np.zeros(2 * nf), np.ones(nc), -np.ones(nc)))
    order = np.lexsort((t, line))
    line, t = line[order], t[order]
    # Every line's weights sum to zero, so global running sums are per-line depths.
    depth_f = np.cumsum(w_field[order])
    depth_c = np.cumsum(w_cover[order])
    in_cover = depth_c[:-1] > 0.5 if covered else depth_c[:-1] < 0.5
    keep = (depth_f[:-1] > 0.5) & in_cover & (line[:-1] == line[1:]) & (t[1:] > t[:-1])
    idx = np.flatnonzero(keep)
    return line[idx], t[idx], t[idx + 1]
