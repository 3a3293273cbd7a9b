"""A change in flight plans only what is left: real fields, width and direction changes."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from ground_web.coverage import CoverageError, CoverageParams, Direction, plan_coverage
from ground_web.fences import Fence, load_fence
from ground_web.flown_cover import CoveredRun, flown_line_runs
from ground_web.planning import GeoPlan, PlanRequest, covered_area_enu, plan_fence

FIELDS = Path(__file__).resolve().parents[2] / "data" / "fields" / "fields2cover.geojson"


def _fence(feature: str) -> Fence:
    loaded = load_fence(FIELDS.read_bytes(), FIELDS.name, feature=feature)
    return getattr(loaded, "fence", loaded)  # type: ignore[no-any-return]


def _flown(plan: GeoPlan, share: float) -> tuple[CoveredRun, ...]:
    """The first ``share`` of the plan's lines, as flown runs."""
    tps = plan.turning_points
    lines = [i for i, s in enumerate(plan.plan.segments) if s.kind == "line"]
    width = plan.plan.spacing_m
    return tuple(CoveredRun(width, (tps[i], tps[i + 1])) for i in lines[: int(share * len(lines))])


def _line_swaths(plan: GeoPlan, width_m: float) -> shapely.Geometry:
    return shapely.union_all(
        [
            shapely.LineString([s.start_enu_m, s.end_enu_m]).buffer(0.5 * width_m, cap_style="flat")
            for s in plan.plan.segments
            if s.kind == "line"
        ]
    )


@pytest.mark.parametrize("feature", ["#0", "#1", "#3"])
@pytest.mark.parametrize(("width_m", "bearing_deg"), [(7.0, 30.0), (10.0, 120.0)])
def test_a_change_at_40_percent_flies_only_what_is_left(
    feature: str, width_m: float, bearing_deg: float
) -> None:
    fence = _fence(feature)
    before = plan_fence(fence, PlanRequest(width_m=10.0, bearing_deg=30.0))
    flown = _flown(before, 0.4)
    fresh = plan_fence(fence, PlanRequest(width_m=width_m, bearing_deg=bearing_deg))
    rest = plan_fence(fence, PlanRequest(width_m=width_m, bearing_deg=bearing_deg, covered=flown))
    field = fence.polygon_enu()
    covered = covered_area_enu(before.frame, flown).intersection(field)
    left_share = 1.0 - covered.area / field.area
    # What was flown and what is planned cover the field as well as a fresh plan would.
    assert rest.plan.metrics.coverage_fraction >= fresh.plan.metrics.coverage_fraction - 0.005
    assert rest.plan.metrics.coverage_fraction >= 0.985
    # The lines left are about the uncovered share of a fresh plan's (a direction change costs
    # a little more where the new lines cut the covered edge at an angle).
    assert rest.plan.metrics.line_length_m <= 1.1 * left_share * fresh.plan.metrics.line_length_m
    # Little of what is planned is flown again over covered ground.
    swaths = _line_swaths(rest, width_m)
    assert swaths.intersection(covered).area <= 0.12 * swaths.area
    assert any(w.startswith("planned what is left") for w in rest.plan.warnings)
    assert rest.to_json_dict()["covered"]["type"] in ("Polygon", "MultiPolygon")


def test_after_the_whole_field_only_its_few_gaps_are_left_and_then_nothing() -> None:
    fence = _fence("#1")
    before = plan_fence(fence, PlanRequest(width_m=10.0, bearing_deg=30.0))
    fresh = plan_fence(fence, PlanRequest(width_m=12.0, bearing_deg=30.0))
    gaps = plan_fence(
        fence, PlanRequest(width_m=12.0, bearing_deg=30.0, covered=_flown(before, 1.0))
    )
    assert gaps.plan.metrics.line_length_m < 0.05 * fresh.plan.metrics.line_length_m
    field = fence.polygon_enu()
    params = CoverageParams(12.0, Direction.bearing(30.0), covered_enu=field.buffer(1.0))
    with pytest.raises(CoverageError, match="nothing is left to cover"):
        plan_coverage(field, params)


def test_a_plan_of_a_whole_field_has_no_covered_area() -> None:
    plan = plan_fence(_fence("#1"), PlanRequest(width_m=10.0, bearing_deg=30.0))
    assert plan.to_json_dict()["covered"] is None


@settings(max_examples=40, deadline=None)
@given(
    st.floats(40.0, 120.0),
    st.floats(30.0, 90.0),
    st.floats(0.1, 0.8),
    st.floats(3.0, 8.0),
    st.sampled_from([0.0, 45.0, 90.0]),
)
def test_a_covered_band_is_not_flown_again_and_the_field_stays_covered(
    length_m: float, depth_m: float, share: float, width_m: float, bearing_deg: float
) -> None:
    field = Polygon([(0, 0), (length_m, 0), (length_m, depth_m), (0, depth_m)])
    covered = box(0, 0, length_m, share * depth_m)
    params = CoverageParams(width_m, Direction.bearing(bearing_deg), covered_enu=covered)
    try:
        plan = plan_coverage(field, params)
    except CoverageError as exc:
        assert "nothing is left" in str(exc)
        return
    # What is left uncovered is at most a sliver along the covered edge (not chased).
    sliver_m = params.sliver_fraction * width_m
    uncovered_m2 = (1.0 - plan.metrics.coverage_fraction) * field.area
    assert uncovered_m2 <= sliver_m * length_m + 1e-6 * field.area
    for seg in plan.segments:
        if seg.kind == "line":
            swath = shapely.LineString([seg.start_enu_m, seg.end_enu_m]).buffer(
                0.5 * width_m, cap_style="flat"
            )
            # Every line flown has something left to cover under it.
            assert swath.difference(covered).area > 0.05 * width_m * seg.length_m


def test_runs_follow_lines_and_break_at_gaps_versions_and_connections() -> None:
    kinds = {1: ["line", "connection", "line"], 2: ["line"]}
    widths = {1: 5.0, 2: 8.0}
    samples = [
        (0.0, 52.0, 5.0, 1, 0),
        (0.5, 52.00005, 5.0, 1, 0),
        (1.0, 52.0001, 5.0, 1, 0),
        (10.0, 52.0002, 5.0, 1, 0),  # after a 9 s gap (a lost link): a new run
        (10.5, 52.0003, 5.0, 1, 0),
        (11.0, 52.0003, 5.0001, 1, 1),  # a connection: not covered ground
        (12.0, 52.0004, 5.0001, 1, 2),
        (12.5, 52.0005, 5.0001, 2, 0),  # version 2 from here: its own width
        (13.0, 52.0006, 5.0001, 2, 0),
        (13.5, 52.0007, 5.0001, 3, 0),  # a version the station does not know
    ]
    runs = flown_line_runs(samples, kinds, widths)
    assert [(r.width_m, len(r.points)) for r in runs] == [(5.0, 3), (5.0, 2), (8.0, 2)]
    assert CoveredRun.from_json(runs[0].to_json()) == runs[0]
    with pytest.raises(ValueError, match="positive width_m"):
        CoveredRun.from_json({"width_m": 0, "points": []})


def test_samples_closer_than_half_a_metre_are_thinned_but_the_run_keeps_its_end() -> None:
    samples = [(i * 0.01, 52.0 + i * 1e-7, 5.0, 1, 0) for i in range(200)]  # 2.2 m in 1 cm steps
    (run,) = flown_line_runs(samples, {1: ["line"]}, {1: 4.0})
    assert len(run.points) < 10
    assert run.points[0].lat_deg == 52.0 and run.points[-1].lat_deg == samples[-1][1]


def test_the_first_new_line_lies_along_the_covered_edge_so_little_is_flown_twice() -> None:
    """The CI system test's field: 40 % of the path flown at 8 m, the rest at 7 m."""
    collection = json.loads((FIELDS.parent / "isoxml_py.geojson").read_text(encoding="utf-8"))
    feature = next(f for f in collection["features"] if f["properties"]["name"] == "isoxml_blt")
    data = json.dumps({"type": "FeatureCollection", "features": [feature]}).encode()
    fence = load_fence(data, "isoxml_blt.geojson")
    before = plan_fence(fence, PlanRequest(width_m=8.0, v_max_m_s=5.0, a_max_m_s2=3.0))
    segments, points = before.plan.segments, before.turning_points
    total_m, flown_m, runs = sum(s.length_m for s in segments), 0.0, []
    for i, seg in enumerate(segments):
        if flown_m + seg.length_m > 0.4 * total_m:
            break
        flown_m += seg.length_m
        if seg.kind == "line":
            runs.append(CoveredRun(8.0, (points[i], points[i + 1])))
    field = fence.polygon_enu()
    left = 1.0 - covered_area_enu(before.frame, tuple(runs)).intersection(field).area / field.area
    same = before.plan.direction_bearing_deg
    for bearing_deg, bound in ((same, 1.03), ((same + 90.0) % 180.0, 1.10)):
        request = PlanRequest(width_m=7.0, bearing_deg=bearing_deg, v_max_m_s=5.0, a_max_m_s2=3.0)
        fresh = plan_fence(fence, request).plan.metrics
        rest = plan_fence(fence, replace(request, covered=tuple(runs), start=points[i])).plan
        fresh_m = fresh.line_length_m + fresh.connection_length_m
        rest_m = rest.metrics.line_length_m + rest.metrics.connection_length_m
        assert rest_m <= bound * left * fresh_m, (bearing_deg, rest_m, left * fresh_m)
        assert rest.metrics.coverage_fraction >= 0.995
