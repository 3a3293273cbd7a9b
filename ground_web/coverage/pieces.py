"""Line pieces to fly: every piece of every line, ended where the footprint reaches the fence."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .lines import FloatArray, IntArray, LineFamily, line_family, scan_intervals
from .swaths import FieldGeometry

__all__ = [
    "END_REACH",
    "MIN_LINE_M",
    "Pieces",
    "default_pieces",
    "grid_pieces",
    "intersect_intervals",
    "min_line_m",
    "reflex_corners_tq",
]

# Line ends stay this fraction of the spacing from the fence, along the line (the paper: 1/2).
END_REACH = 0.1
# Line pieces shorter than this (or a tenth of the spacing, if less) are not worth two stops.
MIN_LINE_M = 0.2


def min_line_m(spacing_m: float) -> float:
    """Shortest line piece worth flying.

    Examples
    --------
    >>> min_line_m(4.0), min_line_m(0.5)
    (0.2, 0.05)
    """
    return min(MIN_LINE_M, 0.1 * spacing_m)


@dataclass(frozen=True)
class Pieces:
    """Line pieces to fly, sorted by line then ``t``: ``t0 < t1`` on line ``q``.

    Lines ``0 .. family.n - 1`` are the family's; line ``family.n + j`` lies at
    ``extra_q[j]`` (pieces placed on their own offset, off the family's grid).
    """

    line: IntArray
    t0: FloatArray
    t1: FloatArray
    family: LineFamily
    extra_q: FloatArray = field(default_factory=lambda: np.empty(0, dtype=np.float64))

    @property
    def q(self) -> FloatArray:
        """Each piece's line offset across the direction."""
        offsets = self.family.offsets_q
        if self.extra_q.size:
            offsets = np.concatenate((offsets, self.extra_q))
        result: FloatArray = offsets[self.line]
        return result

    @property
    def count(self) -> int:
        """Number of pieces."""
        return int(self.line.size)

    @property
    def lengths_m(self) -> FloatArray:
        """Length of each piece."""
        return self.t1 - self.t0


def intersect_intervals(
    a: tuple[IntArray, FloatArray, FloatArray], b: tuple[IntArray, FloatArray, FloatArray]
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Intersection of two interval sets, each sorted by line then start and disjoint per line.

    Examples
    --------
    >>> k = np.array([0, 0]); out = intersect_intervals(
    ...     (k, np.array([0.0, 5.0]), np.array([4.0, 9.0])),
    ...     (np.array([0]), np.array([2.0]), np.array([6.0])))
    >>> [v.tolist() for v in out]
    [[0, 0], [2.0, 5.0], [4.0, 6.0]]
    """
    ka, sa, ea = (v.tolist() for v in a)
    kb, sb, eb = (v.tolist() for v in b)
    out_k: list[int] = []
    out_s: list[float] = []
    out_e: list[float] = []
    i = j = 0
    while i < len(ka) and j < len(kb):
        if ka[i] != kb[j]:
            if ka[i] < kb[j]:
                i += 1
            else:
                j += 1
            continue
        lo, hi = max(sa[i], sb[j]), min(ea[i], eb[j])
        if hi > lo:
            out_k.append(ka[i])
            out_s.append(lo)
            out_e.append(hi)
        if ea[i] < eb[j]:
            i += 1
        else:
            j += 1
    return (
        np.asarray(out_k, dtype=np.intp),
        np.asarray(out_s, dtype=np.float64),
        np.asarray(out_e, dtype=np.float64),
    )


def _convex_corners_tq(rings_tq: tuple[FloatArray, ...], reflex: bool = False) -> FloatArray:
    """Vertices where the field bulges outwards: the only places, besides a strip's edges,
    where the field's extent along ``t`` within a strip can peak (with ``reflex``: the others,
    where it bulges inwards). The rings have the field on their left (:func:`.swaths.rings_of`)."""
    corners = []
    for ring in rings_tq:
        a = ring - np.roll(ring, 1, axis=0)
        b = np.roll(ring, -1, axis=0) - ring
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        # Interior on the left: a left turn is a convex corner.
        corners.append(ring[cross < 0.0] if reflex else ring[cross > 0.0])
    return np.concatenate(corners) if corners else np.empty((0, 2))


def reflex_corners_tq(rings_tq: tuple[FloatArray, ...]) -> FloatArray:
    """Vertices of the rings where the region bulges inwards (none on a convex field).

    Examples
    --------
    >>> ell = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [2.0, 2.0], [2.0, 4.0], [0.0, 4.0]])
    >>> reflex_corners_tq((ell,)).tolist()
    [[2.0, 2.0]]
    """
    return _convex_corners_tq(rings_tq, reflex=True)


def _strip_extents(
    rings_tq: tuple[FloatArray, ...],
    family: LineFamily,
    pieces: tuple[IntArray, FloatArray, FloatArray],
) -> tuple[FloatArray, FloatArray]:
    """How far the region reaches along ``t`` in each piece's strip (its line +- spacing / 2)."""
    k, a, b = pieces
    lo, hi = a.copy(), b.copy()
    s = family.spacing_m
    edges_q = family.q_min + s * np.arange(family.n + 1, dtype=np.float64)
    ek, e0, e1 = scan_intervals(rings_tq, edges_q)
    by_line: dict[int, list[int]] = {}
    for i, line in enumerate(k.tolist()):
        by_line.setdefault(line, []).append(i)
    edge_of: dict[int, list[int]] = {}
    for j, edge in enumerate(ek.tolist()):
        edge_of.setdefault(edge, []).append(j)
    for line, members in by_line.items():
        for j in edge_of.get(line, []) + edge_of.get(line + 1, []):
            for i in members:
                if e0[j] < b[i] and a[i] < e1[j]:
                    lo[i] = min(lo[i], e0[j])
                    hi[i] = max(hi[i], e1[j])
    corners = _convex_corners_tq(rings_tq)
    band = np.floor((corners[:, 1] - family.q_min) / s).astype(np.intp)
    inside = (band >= 0) & (band < family.n)
    for (t_v, _), line in zip(corners[inside].tolist(), band[inside].tolist(), strict=True):
        on_line = by_line.get(line)
        if not on_line:
            continue
        # The corner belongs to the piece nearest to it along its line.
        i = min(on_line, key=lambda m: max(a[m] - t_v, t_v - b[m], 0.0))
        lo[i] = min(lo[i], t_v)
        hi[i] = max(hi[i], t_v)
    return lo, hi


def default_pieces(geom: FieldGeometry, width_m: float) -> Pieces:
    """Every piece of every line inside the field, ended where the footprint reaches the fence.

    Lines span the field's extent across the direction with the fewest lines whose spacing does
    not exceed the width. Each line is clipped into all its pieces. A piece then ends half a
    width before the farthest reach of the field within its strip (the line +- half a spacing),
    so that the ``d x d`` footprint just covers the strip there, but never closer to the fence
    than a tenth of the spacing along the line: where the fence meets the line square on this is the
    paper's half-spacing shortening (with ``d`` for the spacing); where it is slanted the line
    runs on into the corner that the paper's rule leaves uncovered. A piece shorter than
    :func:`min_line_m` grows to that length if it fits, else it is dropped. Finally each piece
    is kept only where it lies in the free region. With ``geom.flat_ends`` (headland passes)
    the lines cover ``geom.cover_rings`` instead and end where their flat swath reaches its edge.

    Examples
    --------
    >>> from shapely.geometry import Polygon
    >>> from .lines import LineFrame
    >>> from .swaths import prepare_field
    >>> rect = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])
    >>> g = prepare_field(rect, LineFrame.from_direction(1.0, 0.0), 0.0)
    >>> p = default_pieces(g, 4.0)
    >>> p.count, p.lengths_m.round(2).tolist()[0], p.family.spacing_m
    (6, 51.0, 4.0)
    """
    if geom.flat_ends:
        return grid_pieces(geom.cover_rings, geom.field_rings_tq, geom.clip_rings_tq, width_m, 0.0)
    return grid_pieces(geom.field_rings_tq, None, geom.clip_rings_tq, width_m, 0.5 * width_m)


def grid_pieces(
    field_rings_tq: tuple[FloatArray, ...],
    room_rings_tq: tuple[FloatArray, ...] | None,
    clip_rings_tq: tuple[FloatArray, ...],
    width_m: float,
    end_inset_m: float,
) -> Pieces:
    """Lines across ``field_rings_tq``, ended ``end_inset_m`` before its reach in their strip.

    :func:`default_pieces` is this with no room (lines run in the field, a tenth of the spacing
    clear of the fence) and half a width for the inset. Headland passes give what the laps
    leave as the field, the whole field as the room (where a line may run on, so that a
    flat-ended swath still meets a slanted edge of that area) and no inset.

    Examples
    --------
    >>> rect = np.array([[0.0, 0.0], [55.0, 0.0], [55.0, 24.0], [0.0, 24.0]])
    >>> p = grid_pieces((rect,), None, (rect,), 4.0, 0.0)
    >>> p.count, p.lengths_m.round(2).tolist()[0]
    (6, 54.2)
    """
    q_all = np.concatenate([r[:, 1] for r in field_rings_tq])
    family = line_family(q_all, width_m, "ceil")
    q_lines = family.offsets_q
    k, lo_f, hi_f = scan_intervals(field_rings_tq, q_lines)
    lo, hi = _strip_extents(field_rings_tq, family, (k, lo_f, hi_f))
    if room_rings_tq is None:
        a, b = lo_f, hi_f
    else:
        # Each field piece runs on within the room up to where the room's piece ends.
        a, b = _widen_into((k, lo_f, hi_f), scan_intervals(room_rings_tq, q_lines))
    half = end_inset_m
    shortest = min_line_m(family.spacing_m)
    keep_off = END_REACH * family.spacing_m if room_rings_tq is None else 0.0
    first, last = a + keep_off, b - keep_off
    # Field pieces too short to hold the shortest line clear of the fence are not flown.
    roomy = (last - first) >= shortest
    k, lo, hi, first, last = k[roomy], lo[roomy], hi[roomy], first[roomy], last[roomy]
    t0 = np.clip(lo + half, first, last)
    t1 = np.clip(hi - half, first, last)
    # Where one footprint spans the strip, fly the shortest line at its middle.
    centre = np.clip(0.5 * (t0 + t1), first + 0.5 * shortest, last - 0.5 * shortest)
    short = (t1 - t0) < shortest
    t0 = np.where(short, centre - 0.5 * shortest, t0)
    t1 = np.where(short, centre + 0.5 * shortest, t1)
    k, t0, t1 = intersect_intervals((k, t0, t1), scan_intervals(clip_rings_tq, q_lines))
    keep = (t1 - t0) >= shortest * (1.0 - 1e-9)
    return Pieces(k[keep], t0[keep], t1[keep], family)


def _widen_into(
    field: tuple[IntArray, FloatArray, FloatArray], room: tuple[IntArray, FloatArray, FloatArray]
) -> tuple[FloatArray, FloatArray]:
    """For each field piece, the room piece on its line that holds it (the room contains the
    field); field pieces sharing one room piece each get it, and later pieces overlap-trimmed
    by the clip step."""
    k, f0, f1 = field
    rk, r0, r1 = room
    a = f0.copy()
    b = f1.copy()
    by_line: dict[int, list[int]] = {}
    for j, line in enumerate(rk.tolist()):
        by_line.setdefault(line, []).append(j)
    for i, line in enumerate(k.tolist()):
        for j in by_line.get(line, []):
            if r0[j] <= f0[i] + 1e-9 and f1[i] <= r1[j] + 1e-9:
                a[i], b[i] = r0[j], r1[j]
                break
    # A room piece holding several field pieces (the field split by a narrow neck): each keeps
    # only its own part of the room, up to the middle of the gap to its neighbour.
    for i in range(1, k.size):
        if k[i] == k[i - 1] and a[i] < b[i - 1]:
            mid = 0.5 * (f1[i - 1] + f0[i])
            b[i - 1] = min(b[i - 1], mid)
            a[i] = max(a[i], mid)
    return a, b
