"""Default-mode behaviour where the paper is silent: concave fields, holes, margins, start, auto."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, MultiPolygon, Point, Polygon

from ground_web.coverage import (
    CoverageError,
    CoverageParams,
    Direction,
    plan_coverage,
)

# A U: two 30 m wide arms, 100 m long, joined by a 30 m base; lines east-west cross both arms.
U_FIELD = Polygon([(0, 0), (90, 0), (90, 100), (60, 100), (60, 30), (30, 30), (30, 100), (0, 100)])
POND_FIELD = Polygon(
    [(0, 0), (120, 0), (120, 80), (0, 80)], [[(40, 25), (70, 25), (70, 55), (40, 55)]]
)


def _params(**kw: object) -> CoverageParams:
    base: dict[str, object] = {"width_m": 5.0, "direction": Direction.bearing(90.0)}
    base.update(kw)
    return CoverageParams(**base)  # type: ignore[arg-type]


def test_a_u_shaped_field_is_swept_arm_by_arm_without_crossing_the_gap() -> None:
    plan = plan_coverage(U_FIELD, _params())
    gap = Polygon([(30, 30), (60, 30), (60, 100), (30, 100)])
    path = LineString(plan.turning_points_enu_m)
    assert path.intersection(gap).length == 0.0
    # Paper mode on the same field flies every line across the gap, back and forth.
    paper = plan_coverage(U_FIELD, _params(mode="paper"))
    assert LineString(paper.turning_points_enu_m).intersection(gap).length > 400.0
    # Default: few long transits (base and two arms are three blocks at most).
    long_hops = [s for s in plan.segments if s.kind == "connection" and s.length_m > 10.0]
    assert len(long_hops) <= 3
    assert plan.metrics.coverage_fraction > 0.99


def test_holes_are_flown_around_and_never_crossed() -> None:
    plan = plan_coverage(POND_FIELD, _params(v_max_m_s=8.0, a_max_m_s2=3.0))
    pond = Polygon(POND_FIELD.interiors[0])
    path = LineString(plan.turning_points_enu_m)
    assert path.intersection(pond).length == 0.0
    assert POND_FIELD.buffer(1e-9).covers(path)
    # Lines are clipped at the pond: no line piece runs through it.
    for seg in plan.segments:
        if seg.kind == "line":
            assert not LineString([seg.start_enu_m, seg.end_enu_m]).intersects(pond.buffer(-1e-6))
    assert plan.metrics.coverage_fraction > 0.99
    assert plan.metrics.area_ha == pytest.approx((120 * 80 - 30 * 30) / 1e4)
    assert plan.metrics.flight_time_s is not None and plan.metrics.rate_ha_h is not None
    assert plan.metrics.rate_ha_h < 5.0 * 8.0 * 0.36


def test_the_margin_keeps_the_path_clear_of_fence_and_pond() -> None:
    plan = plan_coverage(POND_FIELD, _params(margin_m=3.0))
    assert not plan.warnings
    pond = Polygon(POND_FIELD.interiors[0])
    for xy in plan.turning_points_enu_m:
        assert POND_FIELD.exterior.distance(Point(xy)) >= 3.0 - 1e-6
        assert pond.exterior.distance(Point(xy)) >= 3.0 - 1e-6
    path = LineString(plan.turning_points_enu_m)
    assert path.distance(pond) >= 3.0 - 1e-6
    assert plan_coverage(POND_FIELD, _params()).metrics.coverage_fraction > (
        plan.metrics.coverage_fraction
    )


def test_a_margin_wider_than_the_field_is_refused() -> None:
    with pytest.raises(CoverageError, match="margin_m=50"):
        plan_coverage(POND_FIELD, _params(margin_m=50.0))


@pytest.mark.parametrize("corner", [(-20.0, -20.0), (140.0, -5.0), (130.0, 95.0), (-5.0, 90.0)])
def test_the_plan_starts_at_the_line_end_nearest_the_uav(corner: tuple[float, float]) -> None:
    rect = Polygon([(0, 0), (120, 0), (120, 80), (0, 80)])
    plan = plan_coverage(rect, _params(start_enu_m=corner))
    ends = [p for s in plan.segments if s.kind == "line" for p in (s.start_enu_m, s.end_enu_m)]
    nearest = min(ends, key=lambda p: math.dist(p, corner))
    assert plan.turning_points_enu_m[0] == nearest


def test_bearing_and_vector_give_the_same_plan() -> None:
    by_bearing = plan_coverage(U_FIELD, _params(direction=Direction.bearing(45.0)))
    by_vector = plan_coverage(U_FIELD, _params(direction=Direction.vector(3.0, 3.0)))
    assert by_vector.direction_bearing_deg == 45.0
    assert np.allclose(by_bearing.turning_points_enu_m, by_vector.turning_points_enu_m)
    # A bearing and its reverse describe the same lines.
    reverse = plan_coverage(U_FIELD, _params(direction=Direction.bearing(225.0)))
    assert reverse.metrics.lines == by_bearing.metrics.lines
    assert reverse.metrics.line_length_m == pytest.approx(by_bearing.metrics.line_length_m)


def test_auto_flies_a_long_field_along_its_length() -> None:
    long_field = shapely.affinity.rotate(Polygon([(0, 0), (200, 0), (200, 30), (0, 30)]), 30.0)
    plan = plan_coverage(
        long_field, _params(direction=Direction.auto(), v_max_m_s=8.0, a_max_m_s2=3.0)
    )
    assert plan.direction_bearing_deg % 180.0 == pytest.approx(60.0, abs=1e-6)
    assert plan.metrics.lines == 6
    across = plan_coverage(
        long_field, _params(direction=Direction.bearing(150.0), v_max_m_s=8.0, a_max_m_s2=3.0)
    )
    assert across.metrics.flight_time_s is not None and plan.metrics.flight_time_s is not None
    assert plan.metrics.flight_time_s < across.metrics.flight_time_s


def test_auto_without_limits_takes_the_fewest_lines() -> None:
    plan = plan_coverage(POND_FIELD, _params(direction=Direction.auto()))
    assert plan.metrics.flight_time_s is None
    assert plan.direction_bearing_deg in (90.0, 270.0)


def test_segments_chain_the_turning_points() -> None:
    plan = plan_coverage(POND_FIELD, _params())
    pts = plan.turning_points_enu_m
    for i, seg in enumerate(plan.segments):
        assert seg.start_enu_m == pts[i] and seg.end_enu_m == pts[i + 1]
        assert seg.length_m == pytest.approx(math.dist(pts[i], pts[i + 1]))
        assert seg.length_m > 0.0
    assert plan.metrics.segments == len(plan.segments)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width_m": 0.0}, "width_m must be positive"),
        ({"width_m": math.nan}, "width_m must be a finite number"),
        ({"margin_m": -1.0}, "margin_m must be zero or positive"),
        ({"mode": "fast"}, "mode must be"),
        ({"mode": "paper", "margin_m": 2.0}, "no margin"),
        ({"v_max_m_s": 8.0}, "both v_max_m_s and a_max_m_s2"),
        ({"v_max_m_s": -8.0, "a_max_m_s2": 3.0}, "v_max_m_s must be positive"),
        ({"start_enu_m": (math.inf, 0.0)}, "start east_m"),
    ],
)
def test_bad_parameters_say_what_is_wrong(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(CoverageError, match=match):
        _params(**kwargs)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Direction.vector(0.0, 0.0), "zero length"),
        (lambda: Direction.bearing(math.inf), "finite"),
        (lambda: Direction.auto().unit_enu(), "no vector"),
    ],
)
def test_bad_directions_say_what_is_wrong(make: object, match: str) -> None:
    with pytest.raises(CoverageError, match=match):
        make()  # type: ignore[operator]


@pytest.mark.parametrize(
    ("field", "match"),
    [
        (Polygon([(0, 0), (10, 10), (10, 0), (0, 10)]), "not valid: Self-intersection"),
        (Polygon(), "empty"),
        (MultiPolygon([Polygon([(0, 0), (1, 0), (1, 1)])]), "must be a shapely Polygon"),
        (Polygon([(0, 0), (1, 0), (2, 0)]), "not valid|no area"),
    ],
)
def test_bad_fields_say_what_is_wrong(field: object, match: str) -> None:
    with pytest.raises(CoverageError, match=match):
        plan_coverage(field, _params())


def test_a_field_too_short_for_a_line_is_refused_with_the_reason() -> None:
    # 0.3 m along the lines (east), 10 m across: one line, too short to keep clear of the fence.
    sliver = Polygon([(0, 0), (0.3, 0), (0.3, 10), (0, 10)])
    with pytest.raises(CoverageError, match="no line fits"):
        plan_coverage(sliver, _params(width_m=20.0))


def test_a_unit_slip_in_the_width_is_refused() -> None:
    with pytest.raises(CoverageError, match="is the width in metres"):
        plan_coverage(POND_FIELD, _params(width_m=0.001))


def test_segment_kinds_are_the_messages_kinds() -> None:
    from ground_web.coverage.model import SegmentKind as PlanKind
    from shared.messages import SEGMENT_KINDS, SegmentKind

    assert PlanKind is SegmentKind
    assert {kind.value for kind in PlanKind} == set(SEGMENT_KINDS)


def test_auto_ranks_directions_by_the_flight_styles_time_model() -> None:
    from dataclasses import replace

    from ground_web.coverage.direction import _score
    from ground_web.coverage.swaths import rings_of

    field = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])
    rest = CoverageParams(4.0, Direction.auto(), v_max_m_s=8.0, a_max_m_s2=3.0)
    free = replace(rest, stop_free=True)
    rings = rings_of(field)
    # Lines along the long side: 6 lines of 51 m; stop-free is the velocity-reversal bound.
    assert _score(rings, 90.0, free) < _score(rings, 90.0, rest)
    assert _score(rings, 90.0, free) == pytest.approx(6 * 51.0 / 8.0 + 5 * 2 * 8.0 / 3.0, rel=0.01)
    assert plan_coverage(field, free).direction_bearing_deg in (90.0, 270.0)
