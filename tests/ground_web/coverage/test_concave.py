"""Complete coverage on concave fields, headland passes, measured independently of the planner.

The planner's own coverage figure is computed in the line frame; here the footprints are built
as polygons from the turning points alone (each line segment's ``d x d`` square swept along it,
or its flat-ended swath), united with shapely and clipped to the field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union

from ground_web.coverage import (
    CoverageError,
    CoverageParams,
    CoveragePlan,
    Direction,
    plan_coverage,
)
from ground_web.coverage.headland import lap_tolerance_m
from ground_web.coverage.lines import LineFrame
from ground_web.coverage.metrics import covered_fractions
from ground_web.coverage.model import COVERAGE_TARGET
from ground_web.coverage.placement import FILL_AIM, footprint_cover, grid_placement
from ground_web.coverage.swaths import prepare_field
from shared.geo import enu_from_bearing_deg

from ._fields import assert_flyable, convex_polygons, field_names, real_fence, star_polygons

GRID_M = 1e-6


def measured(field: Polygon, plan: CoveragePlan, width_m: float) -> tuple[float, float]:
    """(square footprint, flat-ended swath) coverage from the path's line segments."""
    squares: list[Polygon] = []
    swaths: list[Polygon] = []
    for seg in plan.segments:
        if seg.kind != "line" or seg.length_m == 0.0:
            continue
        (ax, ay), (bx, by) = seg.start_enu_m, seg.end_enu_m
        ux, uy = (bx - ax) / seg.length_m, (by - ay) / seg.length_m
        nx, ny = uy * width_m / 2, -ux * width_m / 2
        for ext, bucket in ((width_m / 2, squares), (0.0, swaths)):
            px, py = ax - ux * ext, ay - uy * ext
            qx, qy = bx + ux * ext, by + uy * ext
            bucket.append(
                Polygon(
                    [(px + nx, py + ny), (qx + nx, qy + ny), (qx - nx, qy - ny), (px - nx, py - ny)]
                )
            )
    # On a micrometre grid: GEOS 3.14's exact union silently drops one of many rectangles whose
    # edges differ by 1e-14 m (seen on the holed field below).
    return (
        shapely.union_all(squares, grid_size=GRID_M).intersection(field).area / field.area,
        shapely.union_all(swaths, grid_size=GRID_M).intersection(field).area / field.area,
    )


def u_field() -> Polygon:
    """Two 45 m arms 210 m long, a 60 m bay between them."""
    return Polygon(
        [(0, 0), (150, 0), (150, 250), (105, 250), (105, 40), (45, 40), (45, 250), (0, 250)]
    )


def comb_field() -> Polygon:
    """Five 25 m teeth, 140 m long, along one side of a 210 x 60 m back."""
    teeth = [box(10 + 40 * i, 60, 35 + 40 * i, 200) for i in range(5)]
    result = unary_union([box(0, 0, 210, 60), *teeth])
    assert isinstance(result, Polygon)
    return result


def spike_field() -> Polygon:
    """A 120 x 100 m field with a 16 m wide spike running 160 m out of one side."""
    return Polygon([(0, 0), (120, 0), (120, 100), (70, 100), (62, 260), (54, 100), (0, 100)])


def thin_triangle() -> Polygon:
    return Polygon([(0, 0), (400, 0), (0, 60)])


def holed_field() -> Polygon:
    return Polygon(
        [(0, 0), (200, 0), (200, 150), (0, 150)],
        [[(50, 50), (50, 80), (90, 80), (90, 50)], [(130, 90), (160, 90), (160, 120), (130, 120)]],
    )


# Each shape with the widths from 2 m up to its narrowest arm.
SHAPES = {
    "U": (u_field, (2.0, 5.0, 10.0, 15.0, 25.0, 45.0)),
    "comb": (comb_field, (2.0, 5.0, 10.0, 15.0, 25.0)),
    "spike": (spike_field, (2.0, 5.0, 10.0, 15.0)),
    "thin triangle": (thin_triangle, (2.0, 5.0, 10.0, 15.0, 25.0)),
    "holed": (holed_field, (2.0, 5.0, 10.0, 15.0, 25.0, 30.0)),
}
CASES = [(name, w) for name, (_, widths) in SHAPES.items() for w in widths]


def _params(
    width_m: float,
    passes: int = 0,
    margin_m: float = 0.0,
    start_enu_m: tuple[float, float] | None = None,
) -> CoverageParams:
    return CoverageParams(
        width_m,
        Direction.auto(),
        margin_m=margin_m,
        start_enu_m=start_enu_m,
        v_max_m_s=8.0,
        a_max_m_s2=3.0,
        headland_passes=passes,
    )


@pytest.mark.parametrize(("name", "width_m"), CASES, ids=str)
def test_concave_shapes_are_covered_by_the_square_footprint(name: str, width_m: float) -> None:
    field = SHAPES[name][0]()
    plan = plan_coverage(field, _params(width_m))
    square, _ = measured(field, plan, width_m)
    assert square >= COVERAGE_TARGET, f"{name} at {width_m} m: {square:.4f}"
    assert plan.metrics.coverage_fraction == pytest.approx(square, abs=1e-6)
    assert not plan.warnings


@pytest.mark.parametrize(("name", "width_m"), CASES, ids=str)
def test_one_headland_pass_closes_the_flat_ended_swath(name: str, width_m: float) -> None:
    field = SHAPES[name][0]()
    plan = plan_coverage(field, _params(width_m, passes=1))
    square, swath = measured(field, plan, width_m)
    assert swath >= 0.97, f"{name} at {width_m} m: {swath:.4f}"
    assert plan.metrics.coverage_fraction_swath == pytest.approx(swath, abs=1e-6)
    assert plan.metrics.coverage_fraction == pytest.approx(square, abs=1e-6)


def test_the_u_strips_the_grid_left_are_flown() -> None:
    # Lines along the arms at 15 m: the old grid leaves a 5 m strip along the right arm's inner
    # edge (its line at 97.5 m east ends where the base does).
    field = Polygon(
        [(0, 0), (150, 0), (150, 250), (100, 250), (100, 40), (45, 40), (45, 250), (0, 250)]
    )
    w = 15.0
    params = CoverageParams(w, Direction.bearing(0.0))
    before = plan_coverage(field, params, grid_placement)
    after = plan_coverage(field, params)
    assert measured(field, before, w)[0] < 0.97
    assert measured(field, after, w)[0] >= 0.999
    assert after.metrics.lines <= before.metrics.lines + 2


@pytest.mark.parametrize(("file_name", "feature"), field_names(), ids=str)
def test_real_fields_are_covered_measured_independently(file_name: str, feature: str) -> None:
    field = real_fence(file_name, feature).polygon_enu()
    for width_m in (5.0, 10.0):
        plan = plan_coverage(field, _params(width_m))
        square, _ = measured(field, plan, width_m)
        assert square >= COVERAGE_TARGET, f"{feature} at {width_m} m: {square:.4f}"
        assert plan.metrics.coverage_fraction == pytest.approx(square, abs=1e-6)
    plan = plan_coverage(field, _params(5.0, passes=1))
    assert measured(field, plan, 5.0)[1] >= 0.97


@pytest.mark.parametrize(("file_name", "feature"), field_names(), ids=str)
def test_one_headland_pass_closes_the_swath_gap_at_wide_widths(
    file_name: str, feature: str
) -> None:
    # Up to the widest width the field holds twice (as the coverage benchmark's sweep counts):
    # the strips between the laps and the lines were once dropped as slivers (95 % at 25 m).
    field = real_fence(file_name, feature).polygon_enu()
    inscribed_m = 2.0 * shapely.maximum_inscribed_circle(field, 0.1).length
    for width_m in (w for w in (15.0, 25.0) if inscribed_m >= 2.0 * w):
        plan = plan_coverage(field, _params(width_m, passes=1))
        swath = measured(field, plan, width_m)[1]
        assert swath >= 0.97, f"{feature} at {width_m} m: {swath:.4f}"


def _path_length(plan: CoveragePlan) -> float:
    return plan.metrics.line_length_m + plan.metrics.connection_length_m


def _grid_and_default(
    field: Polygon, width_m: float, bearing_deg: float
) -> tuple[CoveragePlan, CoveragePlan]:
    """The field planned on the one grid and by the default placement.

    A field no line fits is no example: Hypothesis is told so and draws another.
    """
    params = CoverageParams(width_m, Direction.bearing(bearing_deg))
    try:
        before = plan_coverage(field, params, grid_placement)
    except CoverageError:
        reject()
    return before, plan_coverage(field, params)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(convex_polygons(), st.sampled_from([2.0, 5.0, 10.0, 15.0]), st.floats(0.0, 180.0))
def test_convex_fields_that_reach_the_target_keep_their_plan(
    field: Polygon, width_m: float, bearing_deg: float
) -> None:
    before, after = _grid_and_default(field, width_m, bearing_deg)
    assert after.metrics.coverage_fraction >= before.metrics.coverage_fraction - 1e-9
    if before.metrics.coverage_fraction >= FILL_AIM:
        assert after.metrics.lines == before.metrics.lines
        assert _path_length(after) == pytest.approx(_path_length(before), rel=0.01)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_polygons(), st.sampled_from([2.0, 5.0, 10.0]), st.floats(0.0, 180.0))
def test_concave_fields_never_lose_coverage_and_stay_inside(
    field: Polygon, width_m: float, bearing_deg: float
) -> None:
    before, after = _grid_and_default(field, width_m, bearing_deg)
    square, _ = measured(field, after, width_m)
    assert square >= before.metrics.coverage_fraction - 1e-6
    assert after.metrics.coverage_fraction == pytest.approx(square, abs=1e-6)
    path = LineString(after.turning_points_enu_m)
    assert path.difference(field.buffer(1e-6)).length <= 1e-6


@settings(max_examples=60, deadline=None)
@given(
    star_polygons(),
    st.sampled_from([2.0, 5.0, 10.0]),
    st.floats(0.0, 180.0),
    st.sampled_from([0.0, 0.5]),
)
def test_the_fill_rounds_measure_coverage_as_the_plan_does(
    field: Polygon, width_m: float, bearing_deg: float, reach: float
) -> None:
    # The fill rounds take the fraction from the sampling that traces the missed parts; it
    # must stay the exact figure the plan reports, or filling would stop short or run on.
    geom = prepare_field(field, LineFrame.from_direction(*enu_from_bearing_deg(bearing_deg)), 0.0)
    pieces = grid_placement(geom, width_m)
    reach_m = reach * width_m
    (exact,) = covered_fractions(geom.cover_rings, pieces, width_m, (reach_m,))
    assert footprint_cover(geom.cover_rings, pieces, width_m, reach_m).fraction == pytest.approx(
        exact, abs=1e-12
    )


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(star_polygons(), st.sampled_from([4.0, 8.0]), st.integers(1, 2), st.sampled_from([0.0, 1.0]))
def test_headland_laps_are_flyable_and_keep_the_margin(
    field: Polygon, width_m: float, passes: int, margin_m: float
) -> None:
    try:
        plan = plan_coverage(field, _params(width_m, passes=passes, margin_m=margin_m))
    except CoverageError:
        return
    assert_flyable(field, plan, margin_m)
    # Laps are simplified: no more turning points than one per tolerance of fence length.
    tol = lap_tolerance_m(width_m)
    assert (
        len(plan.turning_points_enu_m) <= (passes + 1) * field.length / tol + 4 * plan.metrics.lines
    )


def test_laps_follow_the_fence_and_come_first() -> None:
    field = Polygon([(0, 0), (100, 0), (100, 60), (0, 60)])
    plan = plan_coverage(field, _params(5.0, passes=2, start_enu_m=(0.0, 0.0)))
    pts = np.asarray(plan.turning_points_enu_m)
    # Two rectangular laps of five turning points (closed), then the lines.
    first, second = pts[:5], pts[5:10]
    assert np.allclose(first[0], first[-1]) and np.allclose(second[0], second[-1])
    inset = [float(field.boundary.distance(Point(p))) for p in first]
    tol = lap_tolerance_m(5.0)
    assert all(math.isclose(d, 2.5 - tol, abs_tol=1e-6) for d in inset)
    assert plan.metrics.coverage_fraction_swath >= 0.995


def test_auto_warns_when_no_direction_reaches_the_target() -> None:
    # A 4 m margin on a 20 m wide strip at width 6: the lines cannot reach the fence.
    strip = Polygon([(0, 0), (200, 0), (200, 20), (0, 20)])
    plan = plan_coverage(strip, _params(6.0, margin_m=4.0))
    assert plan.metrics.coverage_fraction < COVERAGE_TARGET
    assert any("no direction tried covers 99 %" in w for w in plan.warnings)
    assert not plan_coverage(strip, _params(6.0)).warnings


@pytest.mark.parametrize("passes", [-1, 21, 1.5, True])
def test_bad_headland_passes_are_refused(passes: object) -> None:
    with pytest.raises(CoverageError, match="headland_passes"):
        CoverageParams(5.0, Direction.auto(), headland_passes=passes)  # type: ignore[arg-type]


def test_the_paper_mode_has_no_headland() -> None:
    with pytest.raises(CoverageError, match="paper"):
        CoverageParams(5.0, Direction.auto(), mode="paper", headland_passes=1)
