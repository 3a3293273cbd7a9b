"""Shortest connections that stay inside the free region (field minus holes minus margin).

A shortest path among polygonal obstacles bends only at reflex corners of the free region, so
the graph's nodes are such corners, nudged 1 mm inwards so that paths never graze the boundary:
those of the region shrunk and simplified by 0.25 m (a fence that wiggles by centimetres gives
a few nodes, and a path with few stops), or every corner when a narrow gap needs them.
Visibility is tested against the exact region (GEOS ``covers`` on a prepared geometry, many
segments per call) and only on demand: A* expands a few nodes for the usual short hop around a
corner, and the candidate set is first limited to an ellipse around the two ends.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import MultiPolygon, Polygon

from .swaths import inset

__all__ = ["Connector", "Router", "reflex_nodes"]

FloatArray = npt.NDArray[np.float64]

NUDGE_M = 1e-3
# Graph nodes come from the region shrunk by this much and then simplified by as much: the
# simplified rings stay within the region (Douglas-Peucker moves a ring by at most its
# tolerance), so chords between neighbouring nodes stay visible, while a boundary wiggling by
# centimetres gives a handful of nodes instead of hundreds (and a path of few stops).
NODE_SIMPLIFY_M = 0.25


def _lengths(d: FloatArray) -> FloatArray:
    """Length of each row of an ``(n, 2)`` array (``np.linalg.norm`` costs more per call)."""
    return np.hypot(d[:, 0], d[:, 1])


def _rings(region: Polygon | MultiPolygon) -> list[FloatArray]:
    polys = list(region.geoms) if isinstance(region, MultiPolygon) else [region]
    rings: list[FloatArray] = []
    for poly in polys:
        oriented = shapely.geometry.polygon.orient(poly, sign=1.0)
        rings.append(np.asarray(oriented.exterior.coords, dtype=np.float64)[:-1])
        rings.extend(np.asarray(r.coords, dtype=np.float64)[:-1] for r in oriented.interiors)
    return rings


def reflex_nodes(region: Polygon | MultiPolygon, simplify_m: float = NODE_SIMPLIFY_M) -> FloatArray:
    """Reflex corners of ``region`` (seen from inside), moved ``NUDGE_M`` into the interior.

    With ``simplify_m > 0`` the corners are those of the region shrunk and then simplified by
    that tolerance (fewer, and up to twice the tolerance further in).

    Examples
    --------
    >>> ell = Polygon([(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)])
    >>> reflex_nodes(ell, 0.0).round(4).tolist()
    [[3.9993, 3.9993]]
    >>> reflex_nodes(ell, 0.25).round(3).tolist()
    [[3.749, 3.749]]
    """
    simple: object = region
    if simplify_m > 0.0:
        shrunk = region.buffer(-simplify_m, join_style="mitre")
        simple = shrunk.simplify(simplify_m, preserve_topology=True)
    if not isinstance(simple, Polygon | MultiPolygon) or simple.is_empty:
        simple = region
    nodes: list[FloatArray] = []
    for ring in _rings(simple):
        if len(ring) < 3:
            continue
        prev, nxt = np.roll(ring, 1, axis=0), np.roll(ring, -1, axis=0)
        a, b = ring - prev, nxt - ring
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        # Interior is on the left of every oriented ring: a right turn is a reflex corner.
        reflex = cross < 0.0
        if not np.any(reflex):
            continue
        la = np.linalg.norm(a, axis=1, keepdims=True)
        lb = np.linalg.norm(b, axis=1, keepdims=True)
        bis = a / np.maximum(la, 1e-12) - b / np.maximum(lb, 1e-12)
        # At a right turn, (a^ - b^) bisects the interior angle, pointing into the region.
        norm = np.linalg.norm(bis, axis=1, keepdims=True)
        step = bis / np.maximum(norm, 1e-12)
        nodes.append((ring + NUDGE_M * step)[reflex])
    if not nodes:
        return np.empty((0, 2), dtype=np.float64)
    pts = np.concatenate(nodes)
    inside = np.asarray(shapely.contains_xy(region, pts[:, 0], pts[:, 1]), dtype=bool)
    result: FloatArray = pts[inside]
    return result


@dataclass
class Router:
    """Shortest paths inside ``region``; reuse one router for all connections of a plan.

    Examples
    --------
    >>> ell = Polygon([(0, 0), (10, 0), (10, 4), (4, 4), (4, 10), (0, 10)])
    >>> [(round(x, 2), round(y, 2)) for x, y in Router(ell, 0.0).route((8, 2), (2, 8))]
    [(4.0, 4.0)]
    """

    region: Polygon | MultiPolygon
    simplify_m: float = NODE_SIMPLIFY_M
    nodes: FloatArray = field(init=False)
    # Node-to-node visibility, filled on demand: 0 unknown, 1 visible, 2 blocked.
    _seen: npt.NDArray[np.int8] = field(init=False)

    def __post_init__(self) -> None:
        shapely.prepare(self.region)
        self.nodes = reflex_nodes(self.region, self.simplify_m)
        n = self.nodes.shape[0]
        self._seen = np.zeros((n, n), dtype=np.int8)
        np.fill_diagonal(self._seen, 2)

    def visible(self, a: FloatArray, b: FloatArray) -> npt.NDArray[np.bool_]:
        """Whether each straight segment ``a[i] -> b[i]`` lies in the region."""
        segs = shapely.linestrings(np.stack((a, b), axis=1))
        return np.asarray(shapely.covers(self.region, segs), dtype=bool)

    def route(
        self, a: tuple[float, float], b: tuple[float, float]
    ) -> list[tuple[float, float]] | None:
        """Bend points of the shortest path from ``a`` to ``b`` (excluding both), or None."""
        pa, pb = np.array([a], dtype=np.float64), np.array([b], dtype=np.float64)
        direct = math.dist(a, b)
        dist_a = _lengths(self.nodes - pa)
        dist_b = _lengths(self.nodes - pb)
        for n, stretch in enumerate((1.25, 2.0, 4.0, math.inf)):
            limit = stretch * direct + 5.0
            allowed = np.flatnonzero(dist_a + dist_b <= limit)
            path = self._astar(pa[0], pb[0], allowed, dist_b, check_direct=n == 0)
            if path is not None:
                return [(float(self.nodes[i, 0]), float(self.nodes[i, 1])) for i in path]
        return None

    def _visible_from_node(self, i: int, candidates: npt.NDArray[np.intp]) -> npt.NDArray[np.intp]:
        """The candidates visible from node ``i`` (tests only pairs not seen before)."""
        row = self._seen[i]
        unknown = candidates[row[candidates] == 0]
        if unknown.size:
            vis = self.visible(
                np.repeat(self.nodes[i : i + 1], unknown.size, axis=0), self.nodes[unknown]
            )
            state = np.where(vis, 1, 2).astype(np.int8)
            row[unknown] = state
            self._seen[unknown, i] = state
        seen: npt.NDArray[np.intp] = candidates[row[candidates] == 1]
        return seen

    def _astar(
        self,
        a: FloatArray,
        b: FloatArray,
        allowed: npt.NDArray[np.intp],
        h: FloatArray,
        *,
        check_direct: bool,
    ) -> list[int] | None:
        """Node indices of the shortest path from ``a`` to ``b`` through ``allowed`` nodes
        (empty if ``check_direct`` and ``a`` sees ``b``), or None."""
        k = allowed.size
        if k == 0 and not check_direct:
            return None
        sub = self.nodes[allowed]
        # One batch for the direct hop, a to every node and every node to b: GEOS calls cost
        # more per call than per segment.
        starts = np.concatenate((a[None, :], np.repeat(a[None, :], k, axis=0), sub))
        ends = np.concatenate((b[None, :], sub, np.repeat(b[None, :], k, axis=0)))
        vis = self.visible(starts, ends) if check_direct else self.visible(starts[1:], ends[1:])
        if check_direct:
            if bool(vis[0]):
                return []
            vis = vis[1:]
        if k == 0:
            return None
        n = self.nodes.shape[0]
        from_a, to_b = vis[:k], vis[k:]
        sees_goal = np.zeros(n, dtype=bool)
        sees_goal[allowed[to_b]] = True
        best = np.full(n, math.inf)
        parent = np.full(n, -1, dtype=np.intp)
        closed = np.zeros(n, dtype=bool)
        first = allowed[from_a]
        best[first] = _lengths(self.nodes[first] - a)
        heap = [(float(best[j] + h[j]), int(j)) for j in first]
        heapq.heapify(heap)
        goal_cost, goal_parent = math.inf, -1
        while heap:
            f, i = heapq.heappop(heap)
            if f >= goal_cost:
                break
            if closed[i]:
                continue
            closed[i] = True
            g = float(best[i])
            if sees_goal[i] and g + float(h[i]) < goal_cost:
                goal_cost, goal_parent = g + float(h[i]), i
            nbr = self._visible_from_node(i, allowed[~closed[allowed]])
            if nbr.size == 0:
                continue
            cost = g + _lengths(self.nodes[nbr] - self.nodes[i])
            better = cost < best[nbr]
            nbr, cost = nbr[better], cost[better]
            best[nbr] = cost
            parent[nbr] = i
            for j, c in zip(nbr.tolist(), (cost + h[nbr]).tolist(), strict=True):
                heapq.heappush(heap, (c, j))
        if goal_parent < 0:
            return None
        path: list[int] = []
        node = goal_parent
        while node >= 0:
            path.append(int(node))
            node = int(parent[node])
        return path[::-1]


@dataclass
class Connector:
    """Connections inside the field, keeping the margin wherever the field allows it.

    A margin can split the free region (a neck of the field narrower than twice the margin);
    connections between the parts then keep half, a quarter of the margin, or at least stay
    inside the fence, whichever first allows a path. ``least_clearance_m`` records the worst.

    Examples
    --------
    >>> field = Polygon([(0, 0), (30, 0), (30, 12), (0, 12)])
    >>> c = Connector(field, field.buffer(-2.0), 2.0)
    >>> c.connect((5.0, 5.0), (25.0, 6.0)), c.reduced
    ([], 0)
    """

    inside: Polygon
    free: Polygon | MultiPolygon
    margin_m: float
    least_clearance_m: float = field(init=False)
    reduced: int = field(init=False, default=0)
    _routers: dict[tuple[float, float], Router | None] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.least_clearance_m = self.margin_m

    def _router(self, clearance_m: float, simplify_m: float) -> Router | None:
        key = (clearance_m, simplify_m)
        if key not in self._routers:
            region = self.free if clearance_m == self.margin_m else inset(self.inside, clearance_m)
            self._routers[key] = None if region is None else Router(region, simplify_m)
        return self._routers[key]

    def connect(
        self, a: tuple[float, float], b: tuple[float, float]
    ) -> list[tuple[float, float]] | None:
        """Bend points from ``a`` to ``b`` (both excluded), or None if even the fence blocks."""
        levels = [self.margin_m]
        if self.margin_m > 0.0:
            levels += [self.margin_m / 2.0, self.margin_m / 4.0, 0.0]
        for clearance in levels:
            route = None
            # The few simplified nodes first, then finer ones; every corner if a narrow gap
            # needs one (a ragged fence then makes a connection stop at every one of them).
            for simplify_m in (NODE_SIMPLIFY_M, 0.4 * NODE_SIMPLIFY_M, 0.0):
                router = self._router(clearance, simplify_m)
                route = None if router is None else router.route(a, b)
                if route is not None:
                    break
            if route is not None:
                if clearance < self.margin_m:
                    self.reduced += 1
                    self.least_clearance_m = min(self.least_clearance_m, clearance)
                return route
        return None
