"""Turn fitting one turn at a time: the same speeds as fitting the whole path every round, a
path inside the turn area, and the sampling it checks with equal to the segments' own."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from ground_web.coverage import CoverageParams, Direction, plan_coverage
from ground_web.fences import load_fence
from ground_web.flight_style import turn_area_enu
from ground_web.turn_fit import (
    AREA_TOLERANCE_M,
    FittedTurns,
    _outside_m,
    _points_to_slow,
    excursions_m,
    fit_turns,
)
from shared.trajectory import ChainedSegment, CruiseSegment, Limits, Segment
from shared.trajectory.sampling import positions_xy_m
from shared.trajectory.stop_free import (
    connections_between,
    corner_loop,
    line_piece,
    straight_change_m,
)
from shared.trajectory.stop_free_entry import entry
from tests.support.fields import FIELDS
from tests.support.turn_fit_reference import whole_path_excursions_m, whole_path_fit_turns

LIMITS = Limits(8.0, 3.0)


def _same(local: FittedTurns, whole: FittedTurns) -> None:
    assert local.path.point_speeds_m_s == whole.path.point_speeds_m_s
    assert local.path.segment_durations_s == whole.path.segment_durations_s
    assert local.path.duration_s == whole.path.duration_s
    assert local.path.line_cruise_fraction == whole.path.line_cruise_fraction
    assert (local.slowed, local.stops) == (whole.slowed, whole.stops)
    assert local.full_speed_excess_m == whole.full_speed_excess_m


def _inside(fitted: FittedTurns, area: Polygon) -> None:
    """Sampled as the whole-path fitting sampled: nothing beyond the tolerance but a motion
    between stops (the planner's chord, accepted as drawn)."""
    speeds = fitted.path.point_speeds_m_s
    indices, outside = whole_path_excursions_m(fitted.path, area)
    for index, excess in zip(indices, outside.tolist(), strict=True):
        if excess > AREA_TOLERANCE_M:
            assert all(speeds[p] == 0.0 for p in _points_to_slow(fitted.path.kinds, index))


def _plan(field: Polygon, width_m: float, direction: Direction) -> tuple[list, list[str]]:
    plan = plan_coverage(field, CoverageParams(width_m, direction, v_max_m_s=8.0, a_max_m_s2=3.0))
    return list(plan.turning_points_enu_m), [seg.kind for seg in plan.segments]


@pytest.mark.parametrize(
    ("file_name", "feature"),
    [
        ("isoxml_py.geojson", "isoxml_blt"),
        ("fiboa_cli.geojson", "fiboa_jecam_36"),
    ],
)
def test_real_fields_get_the_speeds_of_the_whole_path_fitting(file_name: str, feature: str) -> None:
    data = (FIELDS / file_name).read_bytes()
    assert feature in {f["properties"]["name"] for f in json.loads(data)["features"]}
    field = load_fence(data, file_name, feature=feature).polygon_enu()
    points, kinds = _plan(field, 4.0, Direction.auto())
    area = turn_area_enu(field, 0.0)
    local = fit_turns(points, kinds, LIMITS, area)
    _same(local, whole_path_fit_turns(points, kinds, LIMITS, area))
    assert local.slowed > 0
    _inside(local, area)
    # The checks sample as the whole-path fitting sampled, to the bit.
    indices, outside = excursions_m(local.path, area)
    expected_indices, expected = whole_path_excursions_m(local.path, area)
    assert indices == expected_indices and outside.tolist() == expected.tolist()


@pytest.mark.parametrize(
    ("file_name", "feature"),
    [("isoxml_py.geojson", "isoxml_blt"), ("fiboa_cli.geojson", "fiboa_jecam_36")],
)
def test_joining_from_rest_stays_within_the_guard_tolerance_of_the_turn_area(
    file_name: str, feature: str
) -> None:
    """A resume, a restart or a sortie joins the path from rest: a run-up behind a point of a
    line, or a turn from rest onto a connection's end. The station fits the path's turns, not
    these joins, so they are measured here, on real fields with no margin (the tightest turn
    area): every line joined at its start, 1 m and 5 m along and half way, and every connection
    at its start and half way, stays within 0.5 m of the turn area. (The daemon's geofence
    guard allows 1 m beyond; measured: 0.29 m at most, a run-up 5 m into a slowed line.)"""
    data = (FIELDS / file_name).read_bytes()
    field = load_fence(data, file_name, feature=feature).polygon_enu()
    points, kinds = _plan(field, 4.0, Direction.auto())
    area = turn_area_enu(field, 0.0)
    path = fit_turns(points, kinds, LIMITS, area).path
    worst_m = 0.0
    for i, kind in enumerate(path.kinds):
        half_m = 0.5 * math.dist(points[i], points[i + 1])
        offsets = (0.0, 1.0, 5.0, half_m) if kind == "line" else (0.0, half_m)
        for offset_m in offsets:
            joined = entry(path, i, offset_m)
            times = np.linspace(0.0, joined.segment.duration_s, 400)
            worst_m = max(
                worst_m, float(_outside_m(area, positions_xy_m(joined.segment, times)).max())
            )
    assert worst_m <= 0.5


@settings(max_examples=10, deadline=None)
@given(
    length_m=st.floats(20.0, 90.0),
    depth_m=st.floats(12.0, 40.0),
    width_m=st.floats(3.0, 9.0),
    bearing_deg=st.floats(0.0, 180.0),
    margin_m=st.sampled_from([0.0, 0.0, 2.0, 5.0, 9.0]),
)
def test_random_rectangles_with_margins_get_the_speeds_of_the_whole_path_fitting(
    length_m: float, depth_m: float, width_m: float, bearing_deg: float, margin_m: float
) -> None:
    field = Polygon([(0, 0), (length_m, 0), (length_m, depth_m), (0, depth_m)])
    points, kinds = _plan(field, width_m, Direction.bearing(bearing_deg))
    area = turn_area_enu(field, margin_m)
    local = fit_turns(points, kinds, LIMITS, area)
    _same(local, whole_path_fit_turns(points, kinds, LIMITS, area))
    _inside(local, area)


def test_a_hole_next_to_the_turn_gets_the_speeds_of_the_whole_path_fitting() -> None:
    field = Polygon(
        [(0, 0), (100, 0), (100, 20), (0, 20)], [[(45, 5), (55, 5), (55, 15), (45, 15)]]
    )
    area = turn_area_enu(field, 30.0)
    for end_x in (43.0, 45.0):  # slowed by the hole; ending on it (stops)
        points = [(3.0, 8.0), (end_x, 8.0), (end_x, 12.0), (3.0, 12.0)]
        kinds = ["line", "connection", "line"]
        local = fit_turns(points, kinds, LIMITS, area)
        _same(local, whole_path_fit_turns(points, kinds, LIMITS, area))


def _segments() -> list[Segment]:
    limits = LIMITS
    slowed = line_piece(0, (0.0, 0.0), (40.0, 10.0), (8.0, 2.5), limits)
    loop = corner_loop(0, slowed.end_velocity_xy_m_s, (0.0, 2.5), (40.0, 10.0), limits)
    assert loop is not None
    long_link = connections_between([(0.0, 0.0), (200.0, 30.0)], (8.0, 0.0), (8.0, 0.0), limits)
    turn = connections_between([(5.0, 3.0), (5.0, 9.0)], (6.0, 0.0), (-6.0, 0.0), limits)
    return [
        slowed,
        loop,
        *long_link,
        *turn,
        CruiseSegment((1.0, 2.0), (31.0, -7.0), 8.0, limits),
        ChainedSegment([slowed, loop], kind="line"),
    ]


def test_the_vectorised_sampling_is_the_segments_own_to_the_bit() -> None:
    assert any(isinstance(seg, ChainedSegment) and len(seg.pieces) == 3 for seg in _segments())
    for seg in _segments():
        times = np.concatenate(
            ([-1.0, 0.0], np.linspace(0.0, seg.duration_s, 97), [seg.duration_s, 1e9])
        )
        expected = [seg.sample(float(t)).position_xy_m for t in times]
        assert [tuple(p) for p in positions_xy_m(seg, times).tolist()] == expected


@settings(max_examples=40, deadline=None)
@given(
    v0=st.sampled_from([0.0, 0.5, 3.0, 8.0]) | st.floats(0.5, 8.0),
    v1=st.sampled_from([0.0, 0.5, 3.0]) | st.floats(0.5, 7.9),
    room=st.floats(1.0, 3.0),
    bearing=st.floats(0.0, 2.0 * math.pi),
)
def test_a_line_with_room_for_its_speed_change_stays_on_its_line(
    v0: float, v1: float, room: float, bearing: float
) -> None:
    # Why the fitting need not plan such a line before the whole path: it cannot leave the area.
    u = (math.cos(bearing), math.sin(bearing))
    length_m = 1.05 * straight_change_m(v0, v1, LIMITS, 10.0) * room + 0.01
    end = (10.0 + length_m * u[0], -5.0 + length_m * u[1])
    piece = line_piece(0, (10.0, -5.0), end, (v0, v1), LIMITS)
    xy = positions_xy_m(piece, np.linspace(0.0, piece.duration_s, 200)) - (10.0, -5.0)
    along, across = xy @ u, xy @ (-u[1], u[0])
    assert along.min() >= -1e-6 and along.max() <= length_m + 1e-6
    assert np.abs(across).max() <= 1e-6
