"""What is left to cover: line pieces trimmed to the part of the field not covered yet.

A change in flight (new width, direction, limits) plans only the uncovered part of the field. The
planner places its lines over the whole field as usual, then :func:`uncovered_pieces` keeps of
each piece only the stretches whose swath (the working width across the line) is not covered
already; ordering and connections then work on what is left. A part of a swath narrower than
``sliver_m`` (across or along the line) is not chased: a track that wandered a little leaves such
slivers at the edge of every flown line.

All in the line frame ``(t, q)`` of :mod:`.lines`, pure and without I/O.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from .lines import FloatArray, LineFrame
from .pieces import Pieces, min_line_m

__all__ = ["covered_fraction", "to_line_frame", "uncovered_laps", "uncovered_pieces"]


def to_line_frame(geometry_enu: BaseGeometry, frame: LineFrame) -> BaseGeometry:
    """A geometry in ENU metres, in the line frame ``(t, q)``.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> to_line_frame(box(0, 0, 2, 1), LineFrame.from_direction(0.0, 1.0)).bounds
    (0.0, 0.0, 1.0, 2.0)
    """
    return shapely.transform(geometry_enu, frame.to_tq)


def _swaths(pieces: Pieces, width_m: float, reach_m: float = 0.0) -> FloatArray:
    """Each piece's swath, ``reach_m`` longer at both ends."""
    q = pieces.q
    half = 0.5 * width_m
    return np.asarray(shapely.box(pieces.t0 - reach_m, q - half, pieces.t1 + reach_m, q + half))


def uncovered_pieces(
    pieces: Pieces, covered_tq: BaseGeometry, width_m: float, sliver_m: float
) -> Pieces:
    """The stretches of ``pieces`` whose swath is not inside ``covered_tq``.

    A piece wholly covered is dropped; one covered in the middle becomes two; one whose swath
    does not touch covered ground stays as it is. What is left of a touched swath counts only
    where it is at least ``sliver_m`` thick and half a footprint square (``width_m`` squared) in
    area; stretches shorter than a line worth flying are dropped.

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from .lines import LineFamily
    >>> fam = LineFamily(0.0, 12.0, 3, 4.0)  # lines at q = 2, 6, 10
    >>> p = Pieces(np.array([0, 1, 2]), np.zeros(3), np.full(3, 50.0), fam)
    >>> left = uncovered_pieces(p, box(0, 0, 50, 4).union(box(20, 4, 30, 8)), 4.0, 1.0)
    >>> left.line.tolist(), left.t0.tolist(), left.t1.tolist()
    ([1, 1, 2], [0.0, 30.0, 0.0], [20.0, 50.0, 50.0])
    """
    if covered_tq.is_empty or pieces.count == 0:
        return pieces
    shapely.prepare(covered_tq)
    swaths = _swaths(pieces, width_m)
    # A piece whose swath covered ground does not touch is flown as placed, however short: the
    # placement put it there for a corner.
    touched = np.asarray(shapely.intersects(swaths, covered_tq), dtype=bool)
    left = shapely.difference(swaths, covered_tq)
    # Opening by the sliver: what is thinner than it, across or along, disappears.
    half = 0.5 * sliver_m
    cores = shapely.buffer(left, -half, join_style="mitre")
    shortest = min_line_m(pieces.family.spacing_m)
    least_m2 = 0.5 * width_m * width_m
    line: list[int] = []
    t0: list[float] = []
    t1: list[float] = []
    for i, core in enumerate(cores.tolist()):
        if not touched[i]:
            line.append(int(pieces.line[i]))
            t0.append(float(pieces.t0[i]))
            t1.append(float(pieces.t1[i]))
            continue
        if core is None or core.is_empty:
            continue
        # A patch smaller than half a footprint square is not worth the detour to it.
        parts = sorted(
            (
                max(float(pieces.t0[i]), g.bounds[0] - half),
                min(float(pieces.t1[i]), g.bounds[2] + half),
            )
            for g in getattr(core, "geoms", [core])
            if g.buffer(half, join_style="mitre").area >= least_m2
        )
        merged: list[list[float]] = []
        for a, b in parts:
            if merged and a <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        for a, b in merged:
            if b - a >= shortest:
                line.append(int(pieces.line[i]))
                t0.append(a)
                t1.append(b)
    return Pieces(
        np.asarray(line, dtype=np.intp),
        np.asarray(t0, dtype=np.float64),
        np.asarray(t1, dtype=np.float64),
        pieces.family,
        pieces.extra_q,
    )


def uncovered_laps(
    laps_tq: tuple[FloatArray, ...], covered_tq: BaseGeometry, width_m: float
) -> tuple[FloatArray, ...]:
    """The headland laps whose band is not mostly covered already (a lap is flown whole).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> ring = np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0], [0.0, 0.0]])
    >>> [len(uncovered_laps((ring,), box(*c), 4.0)) for c in ((-5, -5, 45, 45), (0, 0, 1, 1))]
    [0, 1]
    """
    if covered_tq.is_empty:
        return laps_tq
    kept = []
    for lap in laps_tq:
        band = shapely.linestrings(lap).buffer(0.5 * width_m, cap_style="flat")
        if shapely.intersection(band, covered_tq).area < 0.5 * band.area:
            kept.append(lap)
    return tuple(kept)


def covered_fraction(
    field_tq: BaseGeometry, covered_tq: BaseGeometry, pieces: Pieces, width_m: float
) -> float:
    """Share of the field inside what was covered or the pieces' square footprints (the
    swaths reach half a width beyond the piece ends, as the planner's coverage counts).

    Examples
    --------
    >>> from shapely.geometry import box
    >>> from .lines import LineFamily
    >>> p = Pieces(np.array([1]), np.zeros(1), np.full(1, 10.0), LineFamily(0.0, 8.0, 2, 4.0))
    >>> covered_fraction(box(0, 0, 10, 8), box(0, 0, 10, 4), p, 4.0)
    1.0
    """
    swaths = (
        shapely.union_all(_swaths(pieces, width_m, 0.5 * width_m))
        if pieces.count
        else shapely.Polygon()
    )
    done = shapely.intersection(field_tq, shapely.union(covered_tq, swaths))
    return float(done.area / field_tq.area)
