"""Connections around obstacles, and the footprint coverage against shapely's exact unions."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from ground_web.coverage.lines import LineFamily
from ground_web.coverage.metrics import coverage_fractions
from ground_web.coverage.pieces import Pieces
from ground_web.coverage.routing import Connector, Router, reflex_nodes
from ground_web.coverage.swaths import rings_of

SQUARE_WITH_POND = Polygon(
    [(0, 0), (100, 0), (100, 100), (0, 100)], [[(40, 40), (40, 60), (60, 60), (60, 40)]]
)


def _length(
    a: tuple[float, float], bends: list[tuple[float, float]], b: tuple[float, float]
) -> float:
    pts = [a, *bends, b]
    return sum(math.dist(p, q) for p, q in itertools.pairwise(pts))


def test_a_visible_target_needs_no_bend() -> None:
    assert Router(SQUARE_WITH_POND).route((10.0, 10.0), (90.0, 20.0)) == []


@pytest.mark.parametrize(("simplify_m", "slack_m"), [(0.0, 0.01), (0.25, 1.0)])
def test_the_route_around_a_pond_is_the_shortest_one(simplify_m: float, slack_m: float) -> None:
    a, b = (30.0, 50.0), (70.0, 50.0)
    bends = Router(SQUARE_WITH_POND, simplify_m).route(a, b)
    assert bends is not None and len(bends) == 2
    # Over two of the pond's corners: 2 * hypot(10, 10) + 20, up to the nodes' offset.
    shortest = 2 * math.hypot(10, 10) + 20
    assert shortest <= _length(a, bends, b) <= shortest + slack_m
    path = LineString([a, *bends, b])
    assert SQUARE_WITH_POND.covers(path)
    assert path.intersection(Polygon(SQUARE_WITH_POND.interiors[0])).length == 0.0


def test_routes_wind_through_a_concave_field() -> None:
    comb = Polygon([(0, 0), (50, 0), (50, 40), (40, 40), (40, 10), (30, 10), (30, 40), (20, 40),
                    (20, 10), (10, 10), (10, 40), (0, 40)])  # fmt: skip
    a, b = (5.0, 35.0), (45.0, 35.0)
    bends = Router(comb, 0.0).route(a, b)
    assert bends is not None
    path = LineString([a, *bends, b])
    assert comb.covers(path)
    # Down past the first gap, along the bottom, up into the last tooth.
    assert path.length == pytest.approx(2 * math.hypot(5, 25) + 30, abs=0.01)


def test_a_wiggly_boundary_gives_few_nodes_and_few_bends() -> None:
    # An L-shaped field whose inner walls wiggle by 5 cm every metre (a raster or GPS trace).
    wall = [(40.0 + 0.05 * (i % 2), 10.0 + i) for i in range(31)]
    top = [(40.0 + i, 40.0 + 0.05 * (i % 2)) for i in range(1, 31)]
    field = Polygon([(0, 0), (70, 0), (70, 10), *wall, *top, (70, 40), (70, 70), (0, 70)][::-1])
    field = field if field.is_valid else field.buffer(0)
    a, b = (60.0, 5.0), (60.0, 60.0)
    exact, simple = Router(field, 0.0), Router(field)
    assert len(simple.nodes) < len(exact.nodes) / 4
    bends = simple.route(a, b)
    assert bends is not None and len(bends) <= 3
    assert field.covers(LineString([a, *bends, b]))


def test_reflex_nodes_sit_just_inside_the_free_region() -> None:
    nodes = reflex_nodes(SQUARE_WITH_POND, 0.0)
    assert len(nodes) == 4  # the pond's corners, seen from the field
    for x, y in nodes:
        assert SQUARE_WITH_POND.contains(shapely.Point(x, y))
        assert SQUARE_WITH_POND.boundary.distance(shapely.Point(x, y)) < 2e-3


def test_a_connector_keeps_less_margin_only_across_a_neck() -> None:
    dumbbell = Polygon([(0, 0), (40, 0), (40, 17), (60, 17), (60, 0), (100, 0), (100, 40),
                        (60, 40), (60, 23), (40, 23), (40, 40), (0, 40)])  # fmt: skip
    free = dumbbell.buffer(-4.0)
    connector = Connector(dumbbell, free, 4.0)
    assert connector.connect((10.0, 10.0), (30.0, 30.0)) == []
    assert connector.reduced == 0
    bends = connector.connect((20.0, 20.0), (80.0, 20.0))
    assert bends is not None
    assert connector.reduced == 1 and connector.least_clearance_m == pytest.approx(2.0)
    assert dumbbell.covers(LineString([(20.0, 20.0), *bends, (80.0, 20.0)]))


@settings(max_examples=40, deadline=None)
@given(
    data=st.lists(
        st.tuples(st.integers(0, 9), st.floats(-60.0, 60.0), st.floats(0.5, 80.0)),
        min_size=1,
        max_size=25,
    ),
    width=st.floats(3.0, 12.0),
)
def test_sweep_line_coverage_matches_exact_polygon_unions(
    data: list[tuple[int, float, float]], width: float
) -> None:
    field = Polygon(
        [(-50, -5), (60, 0), (70, 80), (10, 95), (-40, 60)], [[(0, 30), (20, 30), (10, 45)]]
    )
    spacing = 0.9 * width
    family = LineFamily(-5.0, -5.0 + 10 * spacing, 10, spacing)
    # Disjoint intervals per line, sorted by line then start.
    by_line: dict[int, list[tuple[float, float]]] = {}
    for line, start, length in data:
        by_line.setdefault(line, []).append((start, start + length))
    k, t0, t1 = [], [], []
    for line in sorted(by_line):
        merged = shapely.union_all([shapely.box(s, 0, e, 1) for s, e in by_line[line]])
        parts = merged.geoms if hasattr(merged, "geoms") else [merged]
        for lo, hi in sorted((p.bounds[0], p.bounds[2]) for p in parts):
            k.append(line)
            t0.append(lo)
            t1.append(hi)
    pieces = Pieces(np.array(k, dtype=np.intp), np.array(t0), np.array(t1), family)
    square, swath = coverage_fractions(rings_of(field), pieces, width)
    q, half = pieces.q, width / 2
    exact = []
    for ext in (half, 0.0):
        boxes = shapely.box(pieces.t0 - ext, q - half, pieces.t1 + ext, q + half)
        exact.append(shapely.union_all(boxes).intersection(field).area / field.area)
    assert square == pytest.approx(exact[0], abs=1e-9)
    assert swath == pytest.approx(exact[1], abs=1e-9)
