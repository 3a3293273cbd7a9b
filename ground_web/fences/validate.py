"""Turn a parser's :class:`RawPolygon` into a valid :class:`Fence`, or say precisely why not.

Checks run cheapest first and stop at the first problem: limits, coordinates (finite, in range,
not evidently swapped), duplicates and ring closure (repaired, with a warning), at least three
distinct vertices per ring, the field's size, zero-area and self-crossing rings (with the crossing
as lat/lon and the edges involved), holes inside the exterior and apart from each other. Geometry
is checked in the fence's local metric frame, so tolerances are metres, not degrees.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np
import shapely

from shared.geo import FloatArray, GeoPoint, LocalFrame

from .model import Fence, FenceError, FenceLimits, RawPolygon, RawRing
from .simplify import simplify_rings
from .text import check_properties, clean_name

__all__ = ["build_fence"]

# A ring smaller than this (square metres) is a line or a point, not a field.
_MIN_RING_AREA_M2 = 1e-3
# A hole vertex this close outside the exterior was meant to lie on it (drawn on the edge).
_TOUCH_M = 0.05


def _latlon(lat_deg: float, lon_deg: float) -> str:
    return f"lat {lat_deg:.7f}, lon {lon_deg:.7f}"


class _Ring:
    """One ring during validation: open, deduplicated, with each vertex's index in the file."""

    def __init__(self, label: str, points: RawRing, source_index: list[int], n_given: int) -> None:
        self.label = label
        self.points = points
        self.source_index = source_index
        self.n_given = n_given
        self.xy: FloatArray = np.empty((0, 2))

    def vertex(self, i: int) -> str:
        """Human name of deduplicated vertex ``i``: its 1-based position in the file's ring."""
        return f"vertex {self.source_index[i] + 1} of {self.n_given}"

    def reverse(self) -> None:
        self.points.reverse()
        self.source_index.reverse()
        self.xy = self.xy[::-1].copy()


def _check_coordinates(raw: RawPolygon, label: str, ring: RawRing) -> None:
    n = len(ring)
    for i, (lat, lon) in enumerate(ring, start=1):
        at = f"{raw.where}, {label}, vertex {i} of {n}"
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise FenceError(f"{at}: coordinate (lat {lat}, lon {lon}) is not a finite number")
        if abs(lat) > 90.0:
            if abs(lon) <= 90.0:
                raise FenceError(
                    f"{at}: latitude {lat} is outside [-90, 90] while longitude {lon} is not: "
                    f"latitude and longitude look swapped (read in {raw.axis_order} order)"
                )
            if abs(lon) > 180.0:
                raise FenceError(
                    f"{at}: latitude {lat} and longitude {lon} are not degrees: projected "
                    "coordinates (metres)? Export the fence in WGS84 latitude/longitude"
                )
            raise FenceError(f"{at}: latitude {lat} is outside [-90, 90]")
        if abs(lon) > 180.0:
            raise FenceError(f"{at}: longitude {lon} is outside [-180, 180]")


def _open_and_dedupe(raw: RawPolygon, label: str, ring: RawRing, warnings: list[str]) -> _Ring:
    n_given = len(ring)
    points = list(ring)
    index = list(range(n_given))
    if len(points) > 1 and points[0] == points[-1]:
        points.pop()
        index.pop()
    elif raw.closed_rings and len(points) > 2:
        warnings.append(f"{raw.where}, {label}: ring was not closed; closed it")
    kept_points: RawRing = []
    kept_index: list[int] = []
    for point, i in zip(points, index, strict=True):
        if kept_points and point == kept_points[-1]:
            continue
        kept_points.append(point)
        kept_index.append(i)
    while len(kept_points) > 1 and kept_points[-1] == kept_points[0]:
        kept_points.pop()
        kept_index.pop()
    dropped = len(points) - len(kept_points)
    if dropped:
        warnings.append(f"{raw.where}, {label}: dropped {dropped} repeated consecutive vertices")
    distinct = len(set(kept_points))
    if distinct < 3:
        raise FenceError(
            f"{raw.where}, {label}: only {distinct} distinct vertices; a polygon needs at least 3"
        )
    return _Ring(label, kept_points, kept_index, n_given)


def _meeting_pairs(geometries: Sequence[shapely.Geometry]) -> list[tuple[int, int]]:
    """Every pair ``i < j`` of the geometries that intersect or touch, in order.

    Examples
    --------
    >>> squares = [shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 6), shapely.box(1, 0, 2, 1)]
    >>> _meeting_pairs(squares)
    [(0, 2)]
    """
    left, right = shapely.STRtree(geometries).query(geometries, predicate="intersects")
    return [(i, j) for i, j in sorted(zip(left.tolist(), right.tolist(), strict=True)) if j > i]


def _find_self_crossing(ring: _Ring) -> tuple[int, int, tuple[float, float]] | None:
    """First pair of edges (i, j) of the ring that cross or touch beyond a shared vertex."""
    xy = ring.xy
    n = len(xy)
    edges = shapely.linestrings(np.stack([xy, np.roll(xy, -1, axis=0)], axis=1))
    for i, j in _meeting_pairs(edges):
        meet = shapely.intersection(edges[i], edges[j])
        adjacent = j == i + 1 or (i == 0 and j == n - 1)
        if adjacent and meet.geom_type == "Point":
            continue  # neighbours share their common vertex, nothing more
        x, y = shapely.get_coordinates(meet)[0]
        return i, j, (float(x), float(y))
    return None


def _check_ring_shape(raw: RawPolygon, ring: _Ring, frame: LocalFrame) -> None:
    if shapely.convex_hull(shapely.multipoints(ring.xy)).area < _MIN_RING_AREA_M2:
        raise FenceError(
            f"{raw.where}, {ring.label}: all {len(ring.points)} vertices lie on one line "
            "(the ring encloses no area)"
        )
    if shapely.LinearRing(ring.xy).is_simple:
        return
    crossing = _find_self_crossing(ring)
    if crossing is None:  # GEOS and the edge search disagree only on degenerate input
        raise FenceError(f"{raw.where}, {ring.label}: the ring crosses or touches itself")
    i, j, (east_m, north_m) = crossing
    n = len(ring.points)
    where = frame.point_from_enu(east_m, north_m)
    raise FenceError(
        f"{raw.where}, {ring.label} crosses or touches itself at "
        f"{_latlon(where.lat_deg, where.lon_deg)}: the edge from {ring.vertex(i)} to "
        f"{ring.vertex((i + 1) % n)} meets the edge from {ring.vertex(j)} to "
        f"{ring.vertex((j + 1) % n)}"
    )


def _located(frame: LocalFrame, geometry: shapely.Geometry) -> str:
    x, y = shapely.get_coordinates(shapely.point_on_surface(geometry))[0]
    point = frame.point_from_enu(float(x), float(y))
    return _latlon(point.lat_deg, point.lon_deg)


def _check_holes(raw: RawPolygon, exterior: _Ring, holes: list[_Ring], frame: LocalFrame) -> None:
    shell = shapely.Polygon(exterior.xy)
    shapely.prepare(shell)
    hole_polygons = [shapely.Polygon(h.xy) for h in holes]
    for hole, polygon in zip(holes, hole_polygons, strict=True):
        if shell.contains(polygon):
            shared = shapely.intersection(shell.boundary, polygon.boundary)
            if not shared.is_empty and shapely.get_dimensions(shared) >= 1:
                raise FenceError(
                    f"{raw.where}, {hole.label} shares a border with the exterior ring near "
                    f"{_located(frame, shared)}"
                )
            continue
        inside = shapely.covers(shell, shapely.points(hole.xy))
        if not inside.all():
            i = min(np.flatnonzero(~inside).tolist(), key=lambda k: hole.source_index[k])
            lat, lon = hole.points[i]
            if shell.boundary.distance(shapely.Point(hole.xy[i])) < _TOUCH_M:
                raise FenceError(
                    f"{raw.where}, {hole.label} touches the exterior ring at {hole.vertex(i)} "
                    f"({_latlon(lat, lon)}): a hole must lie inside the field; make an obstacle "
                    "on the edge part of the exterior ring instead"
                )
            raise FenceError(
                f"{raw.where}, {hole.label} is not inside the exterior ring: "
                f"{hole.vertex(i)} ({_latlon(lat, lon)}) lies outside it"
            )
        crossing = shapely.intersection(shell.boundary, polygon.boundary)
        raise FenceError(
            f"{raw.where}, {hole.label} crosses the exterior ring near {_located(frame, crossing)}"
        )
    if len(hole_polygons) < 2:
        return
    for i, j in _meeting_pairs(hole_polygons):
        meet = shapely.intersection(hole_polygons[i], hole_polygons[j])
        if shapely.get_dimensions(meet) < 1:
            continue  # holes touching at single points still leave a valid polygon
        how = "overlap" if meet.area > 0 else "share a border"
        raise FenceError(
            f"{raw.where}: {holes[i].label} and {holes[j].label} {how} near {_located(frame, meet)}"
        )


_REASON_AT = re.compile(r"^(?P<what>[^\[]+)\[(?P<x>[-+0-9.eE]+) (?P<y>[-+0-9.eE]+)")


def _check_polygon(raw: RawPolygon, exterior: _Ring, holes: list[_Ring], frame: LocalFrame) -> None:
    polygon = shapely.Polygon(exterior.xy, [h.xy for h in holes])
    if polygon.is_valid:
        return
    reason = shapely.is_valid_reason(polygon)
    match = _REASON_AT.match(reason)
    if match:
        point = frame.point_from_enu(float(match["x"]), float(match["y"]))
        reason = f"{match['what'].strip().lower()} at {_latlon(point.lat_deg, point.lon_deg)}"
    raise FenceError(f"{raw.where}: the polygon is not valid: {reason}")


def _check_extent(raw: RawPolygon, exterior: _Ring, limits: FenceLimits) -> None:
    span_east_m, span_north_m = np.ptp(exterior.xy, axis=0).tolist()
    if max(span_east_m, span_north_m) > limits.max_extent_m:
        raise FenceError(
            f"{raw.where}: the field spans {span_east_m / 1000:.1f} km east-west by "
            f"{span_north_m / 1000:.1f} km north-south, more than the "
            f"{limits.max_extent_m / 1000:g} km a fence may span (a mistyped coordinate?)"
        )


def build_fence(
    raw: RawPolygon, source_format: str, limits: FenceLimits, simplify_m: float = 0.0
) -> Fence:
    """Validate and repair one polygon; the result has open rings in RFC 7946 winding.

    Examples
    --------
    >>> ring = [(52.0, 5.0), (52.001, 5.0), (52.001, 5.001), (52.0, 5.001), (52.0, 5.0)]
    >>> raw = RawPolygon(name="demo", exterior=ring, holes=[], where="example")
    >>> fence = build_fence(raw, "geojson", FenceLimits())
    >>> len(fence.exterior), fence.warnings
    (4, ('example, exterior: ring was clockwise; reversed it',))
    >>> bad = RawPolygon(name=None, exterior=[(52.0, 5.0), (52.0, 5.001)], holes=[], where="x")
    >>> build_fence(bad, "geojson", FenceLimits())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.fences.model.FenceError: x, exterior: only 2 distinct vertices; a polygon needs ...
    """
    if not (math.isfinite(simplify_m) and simplify_m >= 0.0):
        raise FenceError(f"simplify_m must be a finite number >= 0, got {simplify_m!r}")
    # Counted like the fence will hold them: without the closing repeat of each ring.
    n_vertices = sum(len(r) - (len(r) > 1 and r[0] == r[-1]) for r in (raw.exterior, *raw.holes))
    if n_vertices > limits.max_vertices:
        raise FenceError(
            f"{raw.where}: {n_vertices} vertices, more than the limit of {limits.max_vertices}"
        )
    if len(raw.holes) > limits.max_holes:
        raise FenceError(
            f"{raw.where}: {len(raw.holes)} holes, more than the limit of {limits.max_holes}"
        )
    labelled = [("exterior", raw.exterior)]
    labelled += [(f"hole {k}", h) for k, h in enumerate(raw.holes, start=1)]
    for label, raw_ring in labelled:
        _check_coordinates(raw, label, raw_ring)

    name, name_warnings = clean_name(raw.name, raw.where)
    check_properties(raw.properties, raw.where)
    warnings = [*raw.warnings, *name_warnings]
    rings = [_open_and_dedupe(raw, label, raw_ring, warnings) for label, raw_ring in labelled]
    exterior, holes = rings[0], rings[1:]
    frame = LocalFrame.centred_on(GeoPoint(lat, lon) for lat, lon in exterior.points)
    for ring in rings:
        east_m, north_m = frame.to_enu([p[0] for p in ring.points], [p[1] for p in ring.points])
        ring.xy = np.column_stack([east_m, north_m])
    _check_extent(raw, exterior, limits)
    for ring in rings:
        _check_ring_shape(raw, ring, frame)
    for ring, want_ccw in [(exterior, True), *((h, False) for h in holes)]:
        if shapely.LinearRing(ring.xy).is_ccw != want_ccw:
            ring.reverse()
            turn = "clockwise" if want_ccw else "counter-clockwise"
            warnings.append(f"{raw.where}, {ring.label}: ring was {turn}; reversed it")
    _check_holes(raw, exterior, holes, frame)
    _check_polygon(raw, exterior, holes, frame)

    kept = [list(range(len(r.points))) for r in rings]
    if simplify_m > 0.0:
        simplified = simplify_rings([r.xy for r in rings], simplify_m)
        before = sum(len(r.points) for r in rings)
        if simplified is None:
            warnings.append(
                f"{raw.where}: not simplified: a {simplify_m:g} m tolerance would change the shape"
            )
        else:
            kept = simplified
            removed = before - sum(len(k) for k in kept)
            # Nothing removed is not news: the summary shows the vertex count anyway.
            if removed:
                warnings.append(
                    f"{raw.where}: simplified with a {simplify_m:g} m tolerance: {before} ->"
                    f" {before - removed} vertices ({removed} near-collinear vertices removed)"
                )
    geo_rings = [
        tuple(GeoPoint(*ring.points[i]) for i in keep)
        for ring, keep in zip(rings, kept, strict=True)
    ]
    fence = Fence(
        exterior=geo_rings[0],
        holes=tuple(geo_rings[1:]),
        name=name,
        source_format=source_format,
        warnings=tuple(warnings),
        properties=raw.properties,
    )
    # Building a frame costs milliseconds; reuse ours when the exterior (its bounding box) is
    # unchanged, and the polygon too when no vertex was dropped.
    if len(kept[0]) == len(exterior.points):
        unchanged = all(len(k) == len(r.points) for k, r in zip(kept, rings, strict=True))
        polygon = shapely.Polygon(exterior.xy, [h.xy for h in holes]) if unchanged else None
        fence._prime(frame, polygon)
    return fence
