"""The stop-free path of a whole mission: indexing, continuity, limits, figures, validation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.trajectory import (
    ChainedSegment,
    CruiseSegment,
    Limits,
    StopFreePath,
    TrajectoryError,
    TurnSegment,
    plan_turn,
    stop_free_path,
    velocity_reversal_bound_s,
)

Vec = tuple[float, float]
LIMITS = Limits(8.0, 3.0)
V, A = LIMITS.v_max_m_s, LIMITS.a_max_m_s2
REL = 1e-6


def _boustrophedon(
    length_m: float,
    spacing_m: float,
    count: int,
    *,
    shifts: list[tuple[float, float]] | None = None,
    angle_rad: float = 0.0,
    offset_xy_m: Vec = (0.0, 0.0),
) -> tuple[list[Vec], list[str]]:
    """Lines along x, ``spacing_m`` apart, alternating direction, ends shifted along x."""
    points: list[Vec] = []
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    for k in range(count):
        shift_lo, shift_hi = shifts[k] if shifts else (0.0, 0.0)
        ends = [(shift_lo, k * spacing_m), (length_m + shift_hi, k * spacing_m)]
        for x, y in ends if k % 2 == 0 else ends[::-1]:
            points.append((offset_xy_m[0] + c * x - s * y, offset_xy_m[1] + s * x + c * y))
    kinds = ["line" if i % 2 == 0 else "connection" for i in range(len(points) - 1)]
    return points, kinds


def _line_lengths_m(points: list[Vec], kinds: list[str]) -> list[float]:
    return [math.dist(points[i], points[i + 1]) for i, k in enumerate(kinds) if k == "line"]


def _boundaries_s(path: StopFreePath) -> list[float]:
    """Path times at which one piece ends and the next begins."""
    times, t = [], path.run_up_s
    if path.run_up is not None:
        times.append(t)
    for seg in path.segments:
        t += seg.duration_s
        times.append(t)
    return times[:-1] if path.run_out is None else times


def _dense(path: StopFreePath, count: int = 3000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    samples = [path.sample(t) for t in np.linspace(0.0, path.duration_s, count)]
    return (
        np.array([s.position_xy_m for s in samples]),
        np.array([s.velocity_xy_m_s for s in samples]),
        np.array([s.acceleration_xy_m_s2 for s in samples]),
    )


def _sampled_overshoot_m(path: StopFreePath, points: list[Vec], kinds: list[str]) -> float:
    """Overshoot beyond the line ends, from dense samples of every piece between lines."""
    best = 0.0

    def reach(seg: object, origin: Vec, direction: Vec) -> float:
        assert isinstance(seg, TurnSegment | ChainedSegment)
        ts = np.linspace(0.0, seg.duration_s, 400)
        p = np.array([seg.sample(float(t)).position_xy_m for t in ts])
        return float(np.max((p - origin) @ np.asarray(direction)))

    def unit(i: int) -> Vec:
        (x0, y0), (x1, y1) = points[i], points[i + 1]
        n = math.hypot(x1 - x0, y1 - y0)
        return ((x1 - x0) / n, (y1 - y0) / n)

    for i, kind in enumerate(kinds):
        if kind != "connection":
            continue
        if i > 0 and kinds[i - 1] == "line":
            best = max(best, reach(path.segments[i], points[i], unit(i - 1)))
        if i + 1 < len(kinds) and kinds[i + 1] == "line":
            u = unit(i + 1)
            best = max(best, reach(path.segments[i], points[i + 1], (-u[0], -u[1])))
    if path.run_up is not None:
        u = unit(0)
        best = max(best, reach(path.run_up, points[0], (-u[0], -u[1])))
    if path.run_out is not None:
        best = max(best, reach(path.run_out, points[-1], unit(len(kinds) - 1)))
    return best


@st.composite
def boustrophedons(draw: st.DrawFn) -> tuple[list[Vec], list[str]]:
    length = draw(st.floats(5.0, 200.0))
    spacing = draw(st.floats(1.0, 30.0))
    count = draw(st.integers(1, 12))
    # Shifted ends keep every line at least 1 m long and its direction.
    room = min(10.0, (length - 1.0) / 2.0)
    shift = st.floats(-room, room)
    shifts = [(draw(shift), draw(shift)) for _ in range(count)]
    angle = draw(st.floats(-math.pi, math.pi))
    offset = (draw(st.floats(-1e3, 1e3)), draw(st.floats(-1e3, 1e3)))
    return _boustrophedon(
        length, spacing, count, shifts=shifts, angle_rad=angle, offset_xy_m=offset
    )


@settings(max_examples=40, deadline=None)
@given(boustrophedons())
def test_random_boustrophedons_keep_index_continuity_limits_and_the_bound(
    path_input: tuple[list[Vec], list[str]],
) -> None:
    points, kinds = path_input
    path = stop_free_path(points, kinds, LIMITS)
    # Index alignment: segment i flies from turning point i to turning point i + 1.
    assert len(path.segments) == len(points) - 1 == len(kinds)
    assert path.kinds == tuple(kinds)
    for i, (seg, kind) in enumerate(zip(path.segments, kinds, strict=True)):
        assert seg.start_xy_m == pytest.approx(points[i], abs=1e-9)
        assert seg.end_xy_m == pytest.approx(points[i + 1], abs=1e-9)
        if kind == "line":
            assert isinstance(seg, CruiseSegment) and seg.speed_m_s == V
            assert path.line_pieces[i] is seg
        else:
            assert path.line_pieces[i] is None
            assert seg.start_velocity_xy_m_s == path.segments[i - 1].end_velocity_xy_m_s
            assert seg.end_velocity_xy_m_s == path.segments[i + 1].start_velocity_xy_m_s
    # Continuity of position and velocity across every boundary.
    eps = 1e-6
    for t in _boundaries_s(path):
        before, after = path.sample(t - eps), path.sample(t + eps)
        assert after.segment_index == before.segment_index + 1
        assert math.dist(before.position_xy_m, after.position_xy_m) <= 2 * eps * V + 1e-8
        assert math.dist(before.velocity_xy_m_s, after.velocity_xy_m_s) <= 2 * eps * A + 1e-9
    # The norm limits on dense samples and on each piece's exact peaks.
    _, velocity, acceleration = _dense(path)
    assert np.max(np.hypot(*velocity.T)) <= V * (1 + REL)
    assert np.max(np.hypot(*acceleration.T)) <= A * (1 + REL)
    for seg in (*path.segments, path.run_up, path.run_out):
        assert seg is not None
        assert seg.peak_velocity_m_s <= V * (1 + REL)
        assert seg.peak_acceleration_m_s2 <= A * (1 + REL)
    # At rest at both ends, waiting on the backward extension of the first line.
    start, end = path.sample(0.0), path.sample(path.duration_s)
    assert start.velocity_xy_m_s == (0.0, 0.0) and end.velocity_xy_m_s == (0.0, 0.0)
    assert start.position_xy_m == path.start_xy_m and end.position_xy_m == path.end_xy_m
    assert end.finished and end.segment_index == len(path.segments)
    (x0, y0), (x1, y1) = points[0], points[1]
    back = (path.start_xy_m[0] - x0, path.start_xy_m[1] - y0)
    ux, uy = (
        (x1 - x0) / math.dist(points[0], points[1]),
        (y1 - y0) / math.dist(points[0], points[1]),
    )
    assert back[0] * ux + back[1] * uy < 0.0
    assert abs(back[0] * uy - back[1] * ux) <= 1e-6
    # Durations: the parts add up, and no turn beats the velocity reversal.
    assert path.duration_s == pytest.approx(
        path.run_up_s + sum(path.segment_durations_s) + path.run_out_s, rel=1e-12
    )
    lines = _line_lengths_m(points, kinds)
    bound = velocity_reversal_bound_s(lines, len(lines) - 1, LIMITS)
    assert path.coverage_duration_s >= bound * (1 - 1e-9)
    assert path.line_cruise_fraction == pytest.approx(1.0)
    # The exact overshoot agrees with dense samples of the pieces between lines.
    sampled = _sampled_overshoot_m(path, points, kinds)
    assert sampled <= path.max_overshoot_m + 1e-6
    assert sampled >= path.max_overshoot_m - 0.05


@pytest.mark.parametrize(
    ("width_m", "lines", "length_m", "bound_s"),
    [(4.0, 6, 51.0, 64.9), (6.0, 4, 49.0, 40.5)],
)
def test_paper_field_stop_free_within_five_percent_of_the_reversal_bound(
    width_m: float, lines: int, length_m: float, bound_s: float
) -> None:
    # The 24 m x 55 m field, lines east-west, half a width in from the fence.
    start = (55.0 - length_m) / 2.0
    shifts = [(start, start - (55.0 - length_m))] * lines
    points, kinds = _boustrophedon(
        55.0, width_m, lines, shifts=shifts, offset_xy_m=(0.0, width_m / 2.0)
    )
    assert _line_lengths_m(points, kinds) == pytest.approx([length_m] * lines)
    path = stop_free_path(points, kinds, LIMITS)
    bound = velocity_reversal_bound_s(_line_lengths_m(points, kinds), lines - 1, LIMITS)
    assert round(bound, 1) == bound_s
    assert bound <= path.coverage_duration_s <= 1.05 * bound
    assert path.line_cruise_fraction >= 0.95
    # Run-up and run-out: straight from and to rest at a_max 3 and jerk 10, 2.97 s each.
    assert path.run_up_s == pytest.approx(V / A + A / 10.0, rel=1e-6)
    assert path.run_out_s == pytest.approx(V / A + A / 10.0, rel=1e-6)
    assert 11.8 < path.max_overshoot_m < 13.0


def test_cruise_fraction_is_measured_from_the_line_pieces() -> None:
    points, kinds = _boustrophedon(50.0, 6.0, 2)
    path = stop_free_path(points, kinds, LIMITS)
    assert path.line_cruise_fraction == 1.0
    slow = CruiseSegment(points[0], points[1], 0.9 * V, LIMITS)  # below 95 % of v_max
    pieces = (slow, *path.line_pieces[1:])
    assert dataclasses.replace(path, line_pieces=pieces).line_cruise_fraction == pytest.approx(0.5)


def test_a_leading_connection_starts_at_rest_and_replaces_the_run_up() -> None:
    points = [(-20.0, -10.0), (0.0, 0.0), (50.0, 0.0), (50.0, 4.0), (0.0, 4.0)]
    kinds = ["connection", "line", "connection", "line"]
    path = stop_free_path(points, kinds, LIMITS)
    assert path.run_up is None and path.run_out is not None
    first = path.segments[0]
    assert first.start_velocity_xy_m_s == (0.0, 0.0) and first.end_velocity_xy_m_s == (V, 0.0)
    assert path.start_xy_m == (-20.0, -10.0)
    assert path.sample(0.0).segment_index == 0
    assert path.coverage_duration_s == pytest.approx(sum(path.segment_durations_s[1:]))


def test_a_trailing_connection_ends_at_rest_and_replaces_the_run_out() -> None:
    points = [(0.0, 0.0), (50.0, 0.0), (50.0, 4.0), (0.0, 4.0), (-5.0, -30.0)]
    kinds = ["line", "connection", "line", "connection"]
    path = stop_free_path(points, kinds, LIMITS)
    assert path.run_out is None and path.run_up is not None
    assert path.segments[-1].end_velocity_xy_m_s == (0.0, 0.0)
    end = path.sample(path.duration_s)
    assert end.position_xy_m == (-5.0, -30.0) and end.segment_index == 3


def test_two_collinear_lines_in_a_row_are_chained_at_cruise() -> None:
    path = stop_free_path([(0.0, 0.0), (20.0, 0.0), (50.0, 0.0)], ["line", "line"], LIMITS)
    assert all(isinstance(seg, CruiseSegment) for seg in path.segments)
    assert path.coverage_duration_s == pytest.approx(50.0 / V)


def test_two_lines_at_a_corner_loop_back_onto_the_second() -> None:
    points = [(0.0, 0.0), (50.0, 0.0), (50.0, 30.0)]
    path = stop_free_path(points, ["line", "line"], LIMITS)
    corner = path.segments[0]
    assert isinstance(corner, ChainedSegment)
    assert corner.end_xy_m == (50.0, 0.0) and corner.end_velocity_xy_m_s == (0.0, V)
    t = path.run_up_s + corner.duration_s
    before, after = path.sample(t - 1e-6), path.sample(t + 1e-6)
    assert math.dist(before.velocity_xy_m_s, after.velocity_xy_m_s) < 1e-4
    assert path.line_cruise_fraction == 1.0  # the loop is not counted as line
    assert path.max_overshoot_m > 5.0


def test_connections_in_general_directions_and_between_far_blocks() -> None:
    # An L of blocks: lines east, a connection onto lines heading south far away.
    points = [(0.0, 0.0), (100.0, 0.0), (200.0, -150.0), (200.0, -250.0)]
    kinds = ["line", "connection", "line"]
    path = stop_free_path(points, kinds, LIMITS)
    link = path.segments[1]
    assert link.start_velocity_xy_m_s == (V, 0.0) and link.end_velocity_xy_m_s == (0.0, -V)
    assert link.peak_velocity_m_s <= V * (1 + REL)
    assert link.peak_acceleration_m_s2 <= A * (1 + REL)
    # No faster than flying the chord at cruise.
    assert link.duration_s >= math.dist(points[1], points[2]) / V
    _, velocity, acceleration = _dense(path)
    assert np.max(np.hypot(*velocity.T)) <= V * (1 + REL)
    assert np.max(np.hypot(*acceleration.T)) <= A * (1 + REL)
    # A 90 degree connection between neighbouring lines.
    oblique = stop_free_path([(0.0, 0.0), (50.0, 0.0), (60.0, 10.0), (60.0, 60.0)], kinds, LIMITS)
    assert isinstance(oblique.segments[1], TurnSegment)


@pytest.mark.parametrize(
    ("points", "kinds", "match"),
    [
        ([(0.0, 0.0)], [], "at least 2 turning points, got 1"),
        ([(0.0, 0.0), (1.0, 0.0)], [], r"one entry per segment \(1 for 2 points\), got 0"),
        ([(0.0, 0.0), (1.0, 0.0)], ["line", "line"], r"one entry per segment \(1"),
        ([(0.0, 0.0), (1.0, 0.0)], ["turn"], "segment 0: kind must be 'line' or 'connection'"),
        (
            [(0.0, 0.0), (10.0, 0.0), (10.0, 4.0), (10.0, 4.0)],
            ["line", "connection", "line"],
            r"segment 2 \(line\) has zero length at \(10.0, 4.0\)",
        ),
        (
            [(0.0, 0.0), (10.0, 0.0), (10.0, 0.0), (0.0, 4.0)],
            ["line", "connection", "line"],
            r"segment 1 \(connection\) has zero length",
        ),
        ([(0.0, 0.0), (math.nan, 0.0)], ["line"], r"points_xy_m\[1\]\[0\] must be a finite"),
    ],
)
def test_invalid_paths_are_refused_naming_the_segment(
    points: list[Vec], kinds: list[str], match: str
) -> None:
    with pytest.raises(TrajectoryError, match=match):
        stop_free_path(points, kinds, LIMITS)


def test_velocity_reversal_bound() -> None:
    assert velocity_reversal_bound_s([40.0, 40.0], 1, LIMITS) == pytest.approx(10.0 + 16.0 / 3.0)
    assert velocity_reversal_bound_s([], 0, LIMITS) == 0.0
    with pytest.raises(TrajectoryError, match="turn_count must be an integer >= 0, got -1"):
        velocity_reversal_bound_s([1.0], -1, LIMITS)
    with pytest.raises(TrajectoryError, match=r"line_lengths_m\[1\] must be a finite length"):
        velocity_reversal_bound_s([1.0, math.inf], 0, LIMITS)


def test_a_link_of_two_connections_passes_its_vertex_moving_when_quicker() -> None:
    points = [(0.0, 0.0), (50.0, 0.0), (100.0, 20.0), (150.0, 0.0), (200.0, 0.0)]
    kinds = ["line", "connection", "connection", "line"]
    path = stop_free_path(points, kinds, LIMITS)
    first, second = path.segments[1], path.segments[2]
    vertex_velocity = first.end_velocity_xy_m_s
    assert vertex_velocity == second.start_velocity_xy_m_s
    assert math.hypot(*vertex_velocity) > 1.0
    at_rest = plan_turn((50.0, 0.0), (V, 0.0), (100.0, 20.0), (0.0, 0.0), LIMITS, jerk_max_m_s3=10)
    on = plan_turn((100.0, 20.0), (0.0, 0.0), (150.0, 0.0), (V, 0.0), LIMITS, jerk_max_m_s3=10)
    assert first.duration_s + second.duration_s < at_rest.duration_s + on.duration_s
    _, velocity, acceleration = _dense(path)
    assert np.max(np.hypot(*velocity.T)) <= V * (1 + REL)
    assert np.max(np.hypot(*acceleration.T)) <= A * (1 + REL)
