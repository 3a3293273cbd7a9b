"""Headland passes: laps along the fence and around holes, the lines left to the area inside.

As farm planners do (Fields2Cover's headland generator is the model), ``N`` passes take a band
``N`` working widths wide along the edge of the field; lap ``k`` (from 1) runs on the fence inset
by ``(k - 1/2)`` widths, so its flat-ended swath spans the ``k``-th width of the band. The lines
then cover what the laps' flat-ended swaths leave (the area inside the band, the corners the
laps turn, any arm too narrow for a lap) with flat-ended swaths of their own: each line runs on
until its swath reaches the edge of that area, into the band where the fence is slanted, so the
swaths meet instead of the lines stopping half a width short of the fence.

The vehicle flies straight segments between turning points and stops at each, so a lap is a
polygon of turning points: the inset ring simplified (Douglas-Peucker) by a fifth of the width,
at most 2 m, which drops the hundreds of fence wiggles a surveyed boundary has. The laps run
that tolerance nearer the fence than ``(k - 1/2)`` widths, so the first lap's swath always
reaches the fence, but never nearer than the margin plus the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon

from .lines import FloatArray
from .swaths import FieldGeometry, rings_of

__all__ = ["MAX_PASSES", "Headland", "headland", "lap_tolerance_m", "order_laps"]

MAX_PASSES = 20
# Laps are simplified by this fraction of the width, at most LAP_TOLERANCE_MAX_M.
LAP_TOLERANCE = 0.2
LAP_TOLERANCE_MAX_M = 2.0
# A lap around less than this many width x width squares is not flown (a sliver of the band).
MIN_LAP_AREA = 1.0
GRID_M = 1e-6
# Parts of what the laps leave narrower than twice the lap tolerance, and than twice this, are
# slivers the lines do not chase. Without the cap, 25 m laps (tolerance 2 m) dropped strips up
# to 4 m wide along them: 4.8 % of a 0.9 ha field.
SLIVER_MAX_M = 1.0


def lap_tolerance_m(width_m: float) -> float:
    """How far a lap may stray from its exact inset ring.

    Examples
    --------
    >>> lap_tolerance_m(5.0), lap_tolerance_m(25.0)
    (1.0, 2.0)
    """
    return min(LAP_TOLERANCE * width_m, LAP_TOLERANCE_MAX_M)


@dataclass(frozen=True)
class Headland:
    """The laps (closed rings, first point repeated last, in the line frame) and the geometry
    the lines are placed in (see :class:`.swaths.FieldGeometry`; None: the laps leave nothing)."""

    laps_tq: tuple[FloatArray, ...]
    lines: FieldGeometry | None


def _parts(region: object) -> list[Polygon]:
    """The non-empty polygons of an overlay result (which may also hold lines and points)."""
    if isinstance(region, Polygon):
        return [] if region.is_empty else [region]
    return [p for g in getattr(region, "geoms", []) for p in _parts(g)]


def _polygonal(region: object) -> Polygon | MultiPolygon:
    """The polygons of a repaired overlay result as one geometry."""
    if isinstance(region, Polygon | MultiPolygon):
        return region
    return MultiPolygon(_parts(region))


def _inset(field: Polygon, distance_m: float) -> Polygon | MultiPolygon | None:
    # Mitred joins: an inward offset's corners stay sharp, and no arc adds vertices.
    region = field.buffer(-distance_m, join_style="mitre", mitre_limit=4.0)
    if region.is_empty or not isinstance(region, Polygon | MultiPolygon):
        return None
    return region


def headland(geom: FieldGeometry, width_m: float, passes: int) -> Headland:
    """Laps and the line geometry for ``passes`` headland passes (``passes >= 1``).

    Examples
    --------
    >>> from .lines import LineFrame
    >>> from .swaths import prepare_field
    >>> sq = Polygon([(0, 0), (100, 0), (100, 60), (0, 60)])
    >>> h = headland(prepare_field(sq, LineFrame.from_direction(1.0, 0.0), 0.0), 5.0, 2)
    >>> [len(lap) for lap in h.laps_tq], round(h.lines.cover_area, 1)
    ([5, 5], 3469.0)
    """
    tol = lap_tolerance_m(width_m)
    # The first lap runs the tolerance nearer the fence than half a width, so that simplified
    # it is never more than half a width from the fence and its swath always reaches it.
    first = max(0.5 * width_m - tol, geom.margin_m + tol)
    field = geom.field_tq
    laps: list[FloatArray] = []
    for k in range(passes):
        region = _inset(field, first + k * width_m)
        if region is None:
            break
        for part in _parts(region):
            if part.area < MIN_LAP_AREA * width_m * width_m:
                continue
            simple = part.simplify(tol, preserve_topology=True)
            for ring in rings_of(simple if isinstance(simple, Polygon) else part):
                if len(ring) >= 3:
                    laps.append(np.vstack((ring, ring[:1])))
    if not laps:
        # No room for a lap anywhere: the lines cover the field with flat-ended swaths alone.
        return Headland((), replace(geom, flat_ends=True))
    # What the laps' flat-ended swaths leave: the area inside the band, and wherever the band
    # found no room for a lap (an arm or a spike narrower than the passes), less slivers.
    # Segment by segment, as the flat-ended swath is measured: a lap's turn leaves the corner.
    ends = np.concatenate([np.stack((lap[:-1], lap[1:]), axis=1) for lap in laps])
    swaths = shapely.buffer(shapely.linestrings(ends), 0.5 * width_m, cap_style="flat")
    # Overlay on a micrometre grid: the swaths' edges run along the laps', and exact overlay of
    # such near-coincident edges can fail to node.
    left = shapely.difference(field, shapely.union_all(swaths, grid_size=GRID_M), grid_size=GRID_M)
    sliver = min(tol, SLIVER_MAX_M)
    left = left.buffer(-sliver, join_style="mitre").buffer(sliver, join_style="mitre")
    left = shapely.intersection(_polygonal(shapely.make_valid(left)), field, grid_size=GRID_M)
    cover = _parts(left)
    if not cover:
        return Headland(tuple(laps), None)
    cover_region = MultiPolygon(cover) if len(cover) > 1 else cover[0]
    lines = replace(
        geom,
        cover_rings_tq=tuple(rings_of(cover_region)),
        cover_area_m2=cover_region.area,
        flat_ends=True,
    )
    return Headland(tuple(laps), lines)


def order_laps(
    laps_tq: tuple[FloatArray, ...], start_tq: tuple[float, float] | None
) -> list[FloatArray]:
    """Laps in flight order, nearest first, each entered at its vertex nearest to where the
    vehicle is and flown round back to it.

    Examples
    --------
    >>> ring = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0], [0.0, 0.0]])
    >>> order_laps((ring,), (5.0, 5.0))[0].tolist()
    [[4.0, 4.0], [0.0, 4.0], [0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]
    """
    remaining = list(laps_tq)
    if not remaining:
        return []
    here = np.asarray(start_tq if start_tq is not None else remaining[0][0], dtype=np.float64)
    out: list[FloatArray] = []
    while remaining:
        dists = [np.linalg.norm(lap[:-1] - here, axis=1) for lap in remaining]
        n = int(np.argmin([float(d.min()) for d in dists]))
        lap = remaining.pop(n)
        i = int(np.argmin(dists[n]))
        ring = lap[:-1]
        rotated = np.vstack((ring[i:], ring[:i], ring[i : i + 1]))
        out.append(rotated)
        here = rotated[-1]
    return out
