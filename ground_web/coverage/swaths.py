"""The field in the line frame: rotated, repaired, and inset by the margin."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import MultiPolygon, Polygon

from .errors import CoverageError
from .lines import FloatArray, LineFrame

__all__ = ["ENDPOINT_CLEAR_M", "FieldGeometry", "inset", "prepare_field", "rings_of"]

QUAD_SEGS = 8
# GEOS puts arc vertices on the circle, so its chords cut inside (by up to 1 - cos(half chord
# angle) of the radius), and it first simplifies the ring by 1 % of the distance. Offsetting by
# 2 % more than asked keeps every point of the inset at least the margin from fence and holes.
_ARC_SLACK = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS)) + 0.015
# Line pieces stay this far inside the free region, so that connections can leave their ends
# towards the routing graph's nodes (which sit 1 mm inside) without grazing the boundary.
ENDPOINT_CLEAR_M = 2e-3


def rings_of(region: Polygon | MultiPolygon) -> list[FloatArray]:
    """Exterior and hole rings of every part, as open ``(N, 2)`` arrays, the region on their
    left (exteriors counter-clockwise, holes clockwise).

    Examples
    --------
    >>> ring = rings_of(Polygon([(0, 0), (0, 1), (1, 0)]))[0]
    >>> ring.tolist()
    [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    """
    polys = list(region.geoms) if isinstance(region, MultiPolygon) else [region]
    rings: list[FloatArray] = []
    for poly in polys:
        if poly.is_empty:
            continue
        rings.append(_oriented(np.asarray(poly.exterior.coords, dtype=np.float64)[:-1], True))
        rings.extend(
            _oriented(np.asarray(r.coords, dtype=np.float64)[:-1], False) for r in poly.interiors
        )
    return rings


def _oriented(ring: FloatArray, ccw: bool) -> FloatArray:
    x, y = ring[:, 0], ring[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    if (area2 > 0.0) == ccw:
        return ring
    # Reversed, keeping the first vertex first.
    out: FloatArray = np.concatenate((ring[:1], ring[:0:-1]))
    return out


def _spike_tips(ring: FloatArray) -> npt.NDArray[np.bool_]:
    """Vertices where the ring doubles back on itself (the tip of a zero-width spike)."""
    a = ring - np.roll(ring, 1, axis=0)
    b = np.roll(ring, -1, axis=0) - ring
    la, lb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    cos = np.einsum("ij,ij->i", a, b) / np.maximum(la * lb, 1e-300)
    # A repeated vertex goes too (only the repeat: its incoming edge has no length).
    tips: npt.NDArray[np.bool_] = (cos < -1.0 + 1e-9) | (la == 0.0)
    return tips


def _without_spikes(ring: FloatArray) -> FloatArray:
    while len(ring) > 3:
        tips = _spike_tips(ring)
        if not tips.any():
            break
        ring = ring[~tips]
    return ring


def _repaired(field_tq: Polygon) -> Polygon:
    """The rotated field without zero-width spikes (they have no area and confuse routing).

    Examples
    --------
    >>> spiky = Polygon([(0, 0), (4, 0), (4, 4), (2, 4), (2, 9), (2, 6), (2, 4), (0, 4)])
    >>> list(_repaired(spiky).exterior.coords)
    [(0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (2.0, 4.0), (0.0, 4.0), (0.0, 0.0)]
    """
    rings = rings_of(field_tq)
    if field_tq.is_valid and not any(_spike_tips(r).any() for r in rings):
        return field_tq
    cleaned = [_without_spikes(r) for r in rings]
    fixed = Polygon(cleaned[0], [h for h in cleaned[1:] if len(h) >= 3])
    if not fixed.is_valid:
        fixed = fixed.buffer(0)
    parts = list(fixed.geoms) if isinstance(fixed, MultiPolygon) else [fixed]
    parts = [p for p in parts if isinstance(p, Polygon) and not p.is_empty]
    if not parts:
        raise CoverageError("the field polygon has no area left once its spikes are removed")
    return max(parts, key=lambda p: p.area)


def inset(
    field: Polygon, clearance_m: float, extra_m: float = 0.0
) -> Polygon | MultiPolygon | None:
    """The points of ``field`` at least ``clearance_m`` (+ ``extra_m``) from fence and holes.

    None when no such point exists.

    Examples
    --------
    >>> sq = Polygon([(0, 0), (10, 0), (10, 10), (0, 10)])
    >>> inset(sq, 0.0) is sq, inset(sq, 6.0)
    (True, None)
    """
    distance = clearance_m * _ARC_SLACK + extra_m
    if distance <= 0.0:
        return field
    region = field.buffer(-distance, quad_segs=QUAD_SEGS)
    if region.is_empty or not isinstance(region, Polygon | MultiPolygon):
        return None
    return region


@dataclass(frozen=True)
class FieldGeometry:
    """The field and the free region (field minus holes minus margin) in the line frame.

    The lines' footprints must cover ``cover_rings_tq`` (area ``cover_area_m2``): the field,
    unless headland passes take its edge (see :mod:`.headland`). With ``flat_ends`` they cover
    it with flat-ended swaths (line ends where the swath reaches the area's edge), otherwise
    with the square footprint (half a width before).
    """

    frame: LineFrame
    field_tq: Polygon
    field_rings_tq: tuple[FloatArray, ...]
    free_tq: Polygon | MultiPolygon
    free_rings_tq: tuple[FloatArray, ...]
    margin_m: float
    # Where line pieces may lie: the free region, ENDPOINT_CLEAR_M further in.
    clip_rings_tq: tuple[FloatArray, ...]
    cover_rings_tq: tuple[FloatArray, ...] | None = None
    cover_area_m2: float | None = None
    flat_ends: bool = False

    @property
    def cover_rings(self) -> tuple[FloatArray, ...]:
        """The area the lines must cover."""
        return self.field_rings_tq if self.cover_rings_tq is None else self.cover_rings_tq

    @property
    def cover_area(self) -> float:
        """Its area in square metres."""
        return self.field_tq.area if self.cover_area_m2 is None else self.cover_area_m2


def prepare_field(field_enu: Polygon, frame: LineFrame, margin_m: float) -> FieldGeometry:
    """Rotate the field into the line frame and inset it by the margin.

    Examples
    --------
    >>> sq = Polygon([(0, 0), (10, 0), (10, 10), (0, 10)])
    >>> g = prepare_field(sq, LineFrame.from_direction(1.0, 0.0), 1.0)
    >>> bool(g.field_tq.boundary.distance(g.free_tq.boundary) >= 1.0)
    True
    """
    field_tq = _repaired(shapely.transform(field_enu, frame.to_tq))
    free = inset(field_tq, margin_m)
    clip = inset(field_tq, margin_m, ENDPOINT_CLEAR_M)
    if free is None or clip is None:
        raise CoverageError(
            f"margin_m={margin_m!r} leaves no room: the field is nowhere {2 * margin_m:g} m wide"
        )
    return FieldGeometry(
        frame,
        field_tq,
        tuple(rings_of(field_tq)),
        free,
        tuple(rings_of(free)),
        margin_m,
        tuple(rings_of(clip)),
    )
