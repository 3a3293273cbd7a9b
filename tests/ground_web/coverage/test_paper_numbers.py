"""The paper's own numbers (Section 3, Table 1) from mode ``paper``, and what the default changes."""

from __future__ import annotations

import math

import pytest
from shapely import affinity
from shapely.geometry import Polygon

from ground_web.coverage import CoverageParams, Direction, plan_coverage

RECT = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])  # 55 m east-west, 24 m north-south


@pytest.mark.parametrize(
    ("width_m", "lines", "spacing_m", "length_m"),
    [(4.0, 7, 3.43, 51.57), (6.0, 5, 4.80, 50.20)],
)
@pytest.mark.parametrize(
    "direction", [Direction.bearing(90.0), Direction.bearing(270.0), Direction.vector(2.0, 0.0)]
)
def test_paper_lines_on_the_24_by_55_field(
    width_m: float, lines: int, spacing_m: float, length_m: float, direction: Direction
) -> None:
    plan = plan_coverage(RECT, CoverageParams(width_m, direction, mode="paper"))
    assert plan.metrics.lines == lines
    assert plan.spacing_m == pytest.approx(spacing_m, abs=5e-3)
    line_segments = [s for s in plan.segments if s.kind == "line"]
    assert [round(s.length_m, 2) for s in line_segments] == [length_m] * lines
    # Boustrophedon: line, hop of one spacing, line, ...
    kinds = [s.kind for s in plan.segments]
    assert kinds == ["line", "connection"] * (lines - 1) + ["line"]
    hops = [s.length_m for s in plan.segments if s.kind == "connection"]
    assert hops == pytest.approx([24.0 / lines] * (lines - 1))
    # Eq. 4 with k = 0 .. n-1: first and last line half a spacing inside the field.
    norths = sorted({round(p[1], 6) for p in plan.turning_points_enu_m})
    assert norths[0] == pytest.approx(12.0 / lines)
    assert norths[-1] == pytest.approx(24.0 - 12.0 / lines)


def test_paper_lines_in_a_rotated_field_follow_the_rotation() -> None:
    turned = affinity.rotate(RECT, 37.0, origin=(0, 0))  # counter-clockwise: bearing 90 - 37
    plan = plan_coverage(turned, CoverageParams(4.0, Direction.bearing(53.0), mode="paper"))
    assert plan.metrics.lines == 7
    assert {round(s.length_m, 2) for s in plan.segments if s.kind == "line"} == {51.57}
    assert plan.direction_bearing_deg == pytest.approx(53.0)


@pytest.mark.parametrize(("width_m", "time_s", "rate_ha_h"), [(4.0, 87.4, 5.44), (6.0, 62.7, 7.58)])
def test_paper_flight_time_and_rate_with_v8_a3(
    width_m: float, time_s: float, rate_ha_h: float
) -> None:
    params = CoverageParams(
        width_m, Direction.bearing(90.0), mode="paper", v_max_m_s=8.0, a_max_m_s2=3.0
    )
    m = plan_coverage(RECT, params).metrics
    assert m.flight_time_s == pytest.approx(time_s, abs=0.05)
    assert m.rate_ha_h == pytest.approx(rate_ha_h, abs=0.005)
    assert m.area_ha == pytest.approx(0.132)
    # Never above the bound of flying all the time at v_max: d_r * v_max.
    assert m.rate_ha_h is not None and m.rate_ha_h < width_m * 8.0 * 3600 / 1e4


@pytest.mark.parametrize(
    ("uav", "first"),
    [
        ((-10.0, -10.0), (12 / 7, 12 / 7)),
        ((70.0, -5.0), (55 - 12 / 7, 12 / 7)),
        ((60.0, 30.0), (55 - 12 / 7, 24 - 12 / 7)),
        ((-3.0, 26.0), (12 / 7, 24 - 12 / 7)),
    ],
)
def test_paper_order_starts_at_the_end_nearest_the_uav(
    uav: tuple[float, float], first: tuple[float, float]
) -> None:
    plan = plan_coverage(
        RECT, CoverageParams(4.0, Direction.bearing(90.0), mode="paper", start_enu_m=uav)
    )
    assert plan.turning_points_enu_m[0] == pytest.approx(first)
    # Every turning point is still visited, just reordered.
    assert len(plan.turning_points_enu_m) == 14


def test_paper_square_footprint_covers_the_rectangle_exactly() -> None:
    m = plan_coverage(RECT, CoverageParams(4.0, Direction.bearing(90.0), mode="paper")).metrics
    assert m.coverage_fraction == pytest.approx(1.0)
    # Flat-ended swath: each line is short by the spacing, 7 * 4 m * 3.43 m missing (clipped).
    missing = 2 * (24.0 / 7 / 2) * 24.0
    assert m.coverage_fraction_swath == pytest.approx(1.0 - missing / (55 * 24), abs=1e-9)


def test_default_mode_needs_one_line_fewer_when_the_width_divides_the_field() -> None:
    params = CoverageParams(4.0, Direction.bearing(90.0), v_max_m_s=8.0, a_max_m_s2=3.0)
    plan = plan_coverage(RECT, params)
    assert plan.metrics.lines == 6
    assert plan.spacing_m == pytest.approx(4.0)
    assert plan.metrics.coverage_fraction == pytest.approx(1.0)
    assert plan.metrics.flight_time_s is not None
    assert plan.metrics.flight_time_s < 87.4
    assert math.isclose(plan.segments[0].length_m, 51.0)
