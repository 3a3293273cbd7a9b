"""Stop-free pieces: the cruise at one speed and the jerk-limited turn between moving states."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory
from scipy.integrate import quad

from shared.trajectory import (
    TURN_JERK_M_S3,
    CruiseSegment,
    Limits,
    Segment,
    TrajectoryError,
    TurnSegment,
    plan_turn,
    turn_overshoot_m,
)

Vec = tuple[float, float]
LIMITS = Limits(8.0, 3.0)
DENSE = 2001
REL = 1e-6


def _rot(v: Vec, angle: float) -> Vec:
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _boustrophedon(
    spacing_m: float,
    shift_m: float = 0.0,
    v: float = 8.0,
    limits: Limits = LIMITS,
    jerk: float = 10.0,
) -> TurnSegment:
    return plan_turn(
        (0.0, 0.0), (v, 0.0), (shift_m, spacing_m), (-v, 0.0), limits, jerk_max_m_s3=jerk
    )


# --- cruise ---------------------------------------------------------------------------------------


def test_cruise_follows_the_protocol_and_flies_at_one_speed() -> None:
    seg = CruiseSegment((1.0, 2.0), (7.0, 10.0), 4.0, LIMITS)
    assert isinstance(seg, Segment)
    assert seg.kind == "cruise"
    assert seg.length_m == 10.0 and seg.duration_s == 2.5
    assert seg.start_velocity_xy_m_s == seg.end_velocity_xy_m_s == pytest.approx((2.4, 3.2))
    mid = seg.sample(1.25)
    assert mid.position_xy_m == pytest.approx((4.0, 6.0))
    assert mid.acceleration_xy_m_s2 == (0.0, 0.0) and mid.jerk_xy_m_s3 == (0.0, 0.0)
    assert seg.sample(seg.duration_s).position_xy_m == (7.0, 10.0)
    assert seg.sample(1e9).position_xy_m == (7.0, 10.0)
    assert seg.sample(-3.0).position_xy_m == (1.0, 2.0)
    assert seg.distance_at_m(1.0) == pytest.approx(4.0)
    assert seg.distance_at_m(-1.0) == 0.0 and seg.distance_at_m(9.0) == 10.0
    assert seg.distance_above_speed_m(3.9) == 10.0 and seg.distance_above_speed_m(4.1) == 0.0
    assert seg.peak_velocity_m_s == 4.0 and seg.peak_acceleration_m_s2 == 0.0


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (((0.0, 0.0), (0.0, 0.0), 4.0), "two distinct points"),
        (((0.0, 0.0), (1.0, 0.0), 0.0), "speed_m_s must be > 0"),
        (((0.0, 0.0), (1.0, 0.0), -1.0), "speed_m_s must be > 0.*-1.0"),
        (((0.0, 0.0), (1.0, 0.0), 8.5), "speed_m_s .*<= v_max_m_s 8.0, got 8.5"),
        (((0.0, 0.0), (1.0, 0.0), math.nan), "speed_m_s must be a finite number"),
        (((math.inf, 0.0), (1.0, 0.0), 4.0), r"start_xy_m\[0\] must be a finite number"),
        (((0.0, 0.0), (1.0, math.nan), 4.0), r"end_xy_m\[1\] must be a finite number"),
    ],
)
def test_cruise_rejects_bad_values_by_name(args: tuple[Vec, Vec, float], match: str) -> None:
    with pytest.raises(TrajectoryError, match=match):
        CruiseSegment(*args, LIMITS)


def test_cruise_needs_limits() -> None:
    with pytest.raises(TrajectoryError, match="limits must be a Limits"):
        CruiseSegment((0.0, 0.0), (1.0, 0.0), 1.0, (8.0, 3.0))  # type: ignore[arg-type]


# --- turn: examples -------------------------------------------------------------------------------


def test_turn_follows_the_protocol() -> None:
    turn = _boustrophedon(6.0)
    assert isinstance(turn, Segment)
    assert turn.kind == "turn"


@pytest.mark.parametrize("spacing_m", [4.0, 6.0])
def test_boustrophedon_turn_is_close_to_the_velocity_reversal(spacing_m: float) -> None:
    # v 8, a 3 and the recommended jerk: at most 0.6 s more than reversing the velocity.
    turn = _boustrophedon(spacing_m, jerk=TURN_JERK_M_S3)
    bound = 2.0 * 8.0 / 3.0
    assert bound <= turn.duration_s <= bound + 0.6


def test_turn_duration_respects_the_one_axis_bound_with_jerk() -> None:
    # Reversing 8 m/s at 3 m/s^2 with jerk 10 cannot beat 2 v / a + a / j on the along axis alone.
    turn = _boustrophedon(4.0, jerk=10.0)
    assert turn.duration_s >= 16.0 / 3.0 + 0.3 - 1e-9


def test_run_out_beyond_the_line_end() -> None:
    # Stopping from v at a_max takes v^2 / (2 a); with jerk j the ramp adds v a / (2 j).
    turn = _boustrophedon(6.0, jerk=10.0)
    one_axis = 64.0 / 6.0 + 8.0 * 3.0 / 20.0
    assert 64.0 / 6.0 <= one_axis - 1e-9 <= turn.overshoot_start_m <= 1.1 * one_axis
    assert turn.overshoot_end_m == pytest.approx(turn.overshoot_start_m, rel=1e-6)  # symmetric
    assert turn_overshoot_m(turn) == max(turn.overshoot_start_m, turn.overshoot_end_m)


def test_run_out_includes_an_along_shift() -> None:
    # The next line starts 5 m further along: the turn runs at least 5 m past the line end,
    # and beyond the next line's start only by the braking run-out.
    turn = _boustrophedon(6.0, shift_m=5.0)
    assert turn.overshoot_start_m >= 5.0 + 64.0 / 6.0 - 1e-6
    assert 64.0 / 6.0 - 1e-6 <= turn.overshoot_end_m < turn.overshoot_start_m


def test_stronger_jerk_makes_quicker_turns() -> None:
    durations = [_boustrophedon(6.0, jerk=j).duration_s for j in (5.0, 10.0, 20.0, 50.0)]
    assert durations == sorted(durations, reverse=True)
    assert durations[-1] - 16.0 / 3.0 < 0.3


def test_turn_samples_match_ruckig() -> None:
    # The sections are our own evaluation of Ruckig's profile: rebuild it from the chosen axis
    # limits and compare at many times.
    timings = set()
    for shift in (0.0, -8.0, 8.0):
        turn = _boustrophedon(5.0, shift_m=shift)
        timings.add(turn.cross_timing)
        otg, inp, traj = Ruckig(2), InputParameter(2), Trajectory(2)
        reverse = turn.cross_timing == "cross last"
        start, end = ((0.0, 0.0), (8.0, 0.0)), ((shift, 5.0), (-8.0, 0.0))
        (p_from, v_from), (p_to, v_to) = (end, start) if reverse else (start, end)
        sign = -1.0 if reverse else 1.0
        inp.current_position, inp.target_position = list(p_from), list(p_to)
        inp.current_velocity = [sign * v_from[0], sign * v_from[1]]
        inp.target_velocity = [sign * v_to[0], sign * v_to[1]]
        inp.current_acceleration = [0.0, 0.0]
        inp.target_acceleration = [0.0, 0.0]
        inp.max_velocity = list(turn.axis_velocity_max_m_s)
        inp.max_acceleration = list(turn.axis_acceleration_max_m_s2)
        inp.max_jerk = [10.0, 10.0]
        if turn.cross_timing != "synchronised":
            inp.per_dof_synchronization = [Synchronization.Time, Synchronization.No]
        assert otg.calculate(inp, traj) in (Result.Working, Result.Finished)
        assert traj.duration == pytest.approx(turn.duration_s, rel=1e-12)
        for t in np.linspace(0.0, turn.duration_s, 97).tolist():
            p, v, a = traj.at_time(turn.duration_s - t if reverse else t)
            s = turn.sample(t)
            assert s.position_xy_m == pytest.approx(p, abs=1e-9)
            assert s.velocity_xy_m_s == pytest.approx([sign * x for x in v], abs=1e-9)
            assert s.acceleration_xy_m_s2 == pytest.approx(a, abs=1e-9)
    assert timings == {"synchronised", "cross first", "cross last"}  # every timing was compared


def test_turn_lengths_match_quadrature() -> None:
    turn = plan_turn((0.0, 0.0), (6.0, 2.0), (3.0, 15.0), (-4.0, 1.0), LIMITS, jerk_max_m_s3=8.0)

    def speed(t: float) -> float:
        return turn.sample(t).speed_m_s

    cuts = [*turn.section_times_s, turn.duration_s]
    total = sum(quad(speed, a, b)[0] for a, b in itertools.pairwise(cuts))
    assert turn.length_m == pytest.approx(total, rel=1e-9)
    for frac in (0.1, 0.37, 0.8):
        t = frac * turn.duration_s
        assert turn.distance_at_m(t) == pytest.approx(quad(speed, 0.0, t, limit=200)[0], rel=1e-8)
    assert turn.distance_at_m(-1.0) == 0.0 and turn.distance_at_m(1e9) == turn.length_m


def test_turn_distance_above_speed_matches_dense_samples() -> None:
    turn = _boustrophedon(6.0)
    t = np.linspace(0.0, turn.duration_s, 200_001)
    v = np.array([turn.sample(x).speed_m_s for x in t.tolist()])
    dt = t[1] - t[0]
    for threshold in (2.0, 5.0, 7.5):
        dense = float(np.sum(np.where(v >= threshold, v, 0.0)) * dt)
        assert turn.distance_above_speed_m(threshold) == pytest.approx(dense, abs=2e-3)
    assert turn.distance_above_speed_m(0.0) == turn.length_m
    assert turn.distance_above_speed_m(8.0 * 1.01) == 0.0


def test_turns_in_other_directions() -> None:
    # A right-angle turn, a lane change at speed and a turn between different speeds.
    cases = [
        ((8.0, 0.0), (20.0, 20.0), (0.0, 8.0)),
        ((8.0, 0.0), (60.0, 4.0), (8.0, 0.0)),
        ((5.0, 0.0), (0.0, -6.0), (-2.0, 0.0)),
        ((0.0, 0.0), (10.0, 5.0), (0.0, 0.0)),  # rest to rest
    ]
    for v0, p1, v1 in cases:
        turn = plan_turn((0.0, 0.0), v0, p1, v1, LIMITS, jerk_max_m_s3=10.0)
        end = turn.sample(turn.duration_s)
        assert end.position_xy_m == p1 and end.velocity_xy_m_s == v1
        assert turn.peak_velocity_m_s <= 8.0 * (1 + REL)
        assert turn.peak_acceleration_m_s2 <= 3.0 * (1 + REL)


def test_turn_arrives_at_its_end_continuously() -> None:
    # The end sample is the requested state exactly; the samples just before it must lead there
    # (an axis that reached a moving target early and drifted on would jump at the end).
    v1 = (0.9323511936825556, 0.4360886475517097)
    limits = Limits(1.0625, 1.0)
    turn = plan_turn((0.0, 0.0), (1.0625, 0.0), (0.0, -1.0), v1, limits, jerk_max_m_s3=2.0)
    for dt in (1e-3, 1e-6):
        before = turn.sample(turn.duration_s - dt)
        gap = math.dist(before.position_xy_m, (0.0, -1.0))
        assert gap <= 1.0625 * dt * (1 + REL) + 1e-12
        assert math.dist(before.velocity_xy_m_s, v1) <= 1.0 * dt * (1 + REL) + 1e-12


# --- turn: validation -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"start_xy_m": (math.nan, 0.0)}, r"start_xy_m\[0\] must be a finite number"),
        ({"end_xy_m": (0.0, math.inf)}, r"end_xy_m\[1\] must be a finite number"),
        ({"start_velocity_xy_m_s": (1.0,)}, "start_velocity_xy_m_s must have two components"),
        ({"end_velocity_xy_m_s": (math.nan, 0.0)}, r"end_velocity_xy_m_s\[0\] must be a finite"),
        ({"start_velocity_xy_m_s": (6.0, 6.0)}, "start_velocity_xy_m_s: speed 8.48.* > v_max"),
        ({"end_velocity_xy_m_s": (-9.0, 0.0)}, "end_velocity_xy_m_s: speed 9.0 m/s > v_max"),
        ({"jerk_max_m_s3": 0.0}, "jerk_max_m_s3 must be > 0, got 0.0"),
        ({"jerk_max_m_s3": -5.0}, "jerk_max_m_s3 must be > 0, got -5.0"),
        ({"jerk_max_m_s3": math.inf}, "jerk_max_m_s3 must be a finite number"),
        ({"limits": (8.0, 3.0)}, "limits must be a Limits"),
        (
            {"end_xy_m": (0.0, 0.0), "end_velocity_xy_m_s": (8.0, 0.0)},
            "distinct start and end states",
        ),
    ],
)
def test_turn_rejects_bad_values_by_name(kwargs: dict[str, object], match: str) -> None:
    args: dict[str, object] = {
        "start_xy_m": (0.0, 0.0),
        "start_velocity_xy_m_s": (8.0, 0.0),
        "end_xy_m": (0.0, 6.0),
        "end_velocity_xy_m_s": (-8.0, 0.0),
        "limits": LIMITS,
        "jerk_max_m_s3": 10.0,
    } | kwargs
    with pytest.raises(TrajectoryError, match=match):
        plan_turn(**args)  # type: ignore[arg-type]


# --- turn: properties -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Problem:
    start_xy_m: Vec
    start_velocity_xy_m_s: Vec
    end_xy_m: Vec
    end_velocity_xy_m_s: Vec
    limits: Limits
    jerk_max_m_s3: float

    def plan(self) -> TurnSegment:
        return plan_turn(
            self.start_xy_m,
            self.start_velocity_xy_m_s,
            self.end_xy_m,
            self.end_velocity_xy_m_s,
            self.limits,
            jerk_max_m_s3=self.jerk_max_m_s3,
        )

    def rotated(self, angle: float, about: Vec = (0.0, 0.0)) -> Problem:
        def point(p: Vec) -> Vec:
            q = _rot((p[0] - about[0], p[1] - about[1]), angle)
            return (q[0] + about[0], q[1] + about[1])

        return Problem(
            point(self.start_xy_m),
            _rot(self.start_velocity_xy_m_s, angle),
            point(self.end_xy_m),
            _rot(self.end_velocity_xy_m_s, angle),
            self.limits,
            self.jerk_max_m_s3,
        )


@st.composite
def problems(draw: st.DrawFn, *, antiparallel: bool | None = None) -> Problem:
    v = draw(st.floats(1.0, 12.0))
    a = draw(st.floats(1.0, 5.0))
    jerk = draw(st.floats(2.0, 50.0))
    headroom = draw(st.sampled_from([1.0, 1.0, 1.25]))  # often cruising at v_max itself
    offset = draw(st.floats(0.5, 40.0)) * draw(st.sampled_from([-1.0, 1.0]))
    shift = draw(st.floats(-20.0, 20.0))
    anti = draw(st.booleans()) if antiparallel is None else antiparallel
    if anti:
        v1: Vec = (-v, 0.0)
    else:
        heading = draw(st.floats(-math.pi, math.pi))
        v1 = _rot((v * draw(st.floats(0.3, 1.0)), 0.0), heading)
    problem = Problem((0.0, 0.0), (v, 0.0), (shift, offset), v1, Limits(v * headroom, a), jerk)
    origin = (draw(st.floats(-1e3, 1e3)), draw(st.floats(-1e3, 1e3)))
    moved = problem.rotated(draw(st.floats(0.0, 2.0 * math.pi)))
    return Problem(
        origin,
        moved.start_velocity_xy_m_s,
        (moved.end_xy_m[0] + origin[0], moved.end_xy_m[1] + origin[1]),
        moved.end_velocity_xy_m_s,
        moved.limits,
        moved.jerk_max_m_s3,
    )


def _dense(turn: TurnSegment) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.linspace(0.0, turn.duration_s, DENSE)
    samples = [turn.sample(x) for x in t.tolist()]
    p = np.array([s.position_xy_m for s in samples])
    v = np.array([s.velocity_xy_m_s for s in samples])
    a = np.array([s.acceleration_xy_m_s2 for s in samples])
    j = np.array([s.jerk_xy_m_s3 for s in samples])
    return t, p, v, a, j


@settings(max_examples=60, deadline=None)
@given(problems())
def test_turn_hits_its_end_states_and_keeps_the_limits(problem: Problem) -> None:
    turn = problem.plan()
    start, end = turn.sample(0.0), turn.sample(turn.duration_s)
    assert start.position_xy_m == problem.start_xy_m
    assert start.velocity_xy_m_s == problem.start_velocity_xy_m_s
    assert start.acceleration_xy_m_s2 == (0.0, 0.0)
    assert end.position_xy_m == problem.end_xy_m
    assert end.velocity_xy_m_s == problem.end_velocity_xy_m_s
    assert end.acceleration_xy_m_s2 == (0.0, 0.0)
    assert turn.sample(-1.0) == start and turn.sample(turn.duration_s + 1.0) == end

    t, p, v, a, j = _dense(turn)
    v_max, a_max, jerk = problem.limits.v_max_m_s, problem.limits.a_max_m_s2, problem.jerk_max_m_s3
    speed, accel = np.hypot(v[:, 0], v[:, 1]), np.hypot(a[:, 0], a[:, 1])
    assert speed.max() <= v_max * (1 + REL)
    assert accel.max() <= a_max * (1 + REL)
    ux, uy = turn.frame_u_xy
    along, across = j[:, 0] * ux + j[:, 1] * uy, -j[:, 0] * uy + j[:, 1] * ux
    assert max(np.abs(along).max(), np.abs(across).max()) <= jerk * (1 + REL)
    # The reported peaks are the true ones (exact, so at least every sample).
    assert speed.max() <= turn.peak_velocity_m_s * (1 + 1e-9) <= v_max * (1 + REL)
    assert accel.max() <= turn.peak_acceleration_m_s2 * (1 + 1e-9) <= a_max * (1 + REL)

    # Continuity, step by step: with |a| <= a_max the velocity moves by at most a_max h, with the
    # jerk bounded the acceleration by at most sqrt(2) jerk h, and the position follows v.
    h = t[1] - t[0]
    dv = np.hypot(*np.diff(v, axis=0).T)
    da = np.hypot(*np.diff(a, axis=0).T)
    dp = np.diff(p, axis=0) - v[:-1] * h
    scale = 1e-9 * (1.0 + np.abs(p).max())
    assert dv.max() <= a_max * h * (1 + REL) + 1e-9
    assert da.max() <= math.sqrt(2.0) * jerk * h * (1 + REL) + 1e-9
    assert np.hypot(*dp.T).max() <= a_max * h * h / 2.0 * (1 + REL) + scale


@settings(max_examples=40, deadline=None)
@given(problems(antiparallel=True))
def test_boustrophedon_turn_is_never_quicker_than_the_reversal(problem: Problem) -> None:
    # Both bounds hold for any trajectory within the limits: the velocity reversal at a_max, and
    # the time-optimal jerk-limited move of the along axis alone with the whole of a_max.
    turn = problem.plan()
    v, a = math.hypot(*problem.start_velocity_xy_m_s), problem.limits.a_max_m_s2
    assert turn.duration_s >= 2.0 * v / a * (1 - 1e-9)
    ux, uy = turn.frame_u_xy
    dx, dy = (
        problem.end_xy_m[0] - problem.start_xy_m[0],
        problem.end_xy_m[1] - problem.start_xy_m[1],
    )
    otg, inp, traj = Ruckig(1), InputParameter(1), Trajectory(1)
    inp.current_position, inp.target_position = [0.0], [dx * ux + dy * uy]
    inp.current_velocity, inp.target_velocity = [v], [-v]
    inp.current_acceleration = inp.target_acceleration = [0.0]
    inp.max_velocity = [max(problem.limits.v_max_m_s, v)]  # v may be an ulp above it
    inp.max_acceleration, inp.max_jerk = [a], [problem.jerk_max_m_s3]
    assert otg.calculate(inp, traj) in (Result.Working, Result.Finished)
    assert turn.duration_s >= traj.duration * (1 - 1e-9)
    # Stopping the along motion from v takes at least v^2 / (2 a) past the line end.
    assert turn.overshoot_start_m >= v * v / (2.0 * a) * (1 - 1e-9)
    assert turn.overshoot_end_m >= v * v / (2.0 * a) * (1 - 1e-9)


@settings(max_examples=40, deadline=None)
@given(problems(), st.floats(0.0, 2.0 * math.pi))
def test_rotating_the_problem_rotates_the_turn(problem: Problem, angle: float) -> None:
    turn = problem.plan()
    turned = problem.rotated(angle, about=problem.start_xy_m).plan()
    assert turned.duration_s == pytest.approx(turn.duration_s, rel=1e-9)
    assert turned.length_m == pytest.approx(turn.length_m, rel=1e-6)
    assert turned.overshoot_start_m == pytest.approx(turn.overshoot_start_m, rel=1e-6, abs=1e-6)
    assert turned.overshoot_end_m == pytest.approx(turn.overshoot_end_m, rel=1e-6, abs=1e-6)
    x0, y0 = problem.start_xy_m
    for frac in (0.1, 0.33, 0.5, 0.71, 0.9):
        t = frac * turn.duration_s
        s, r = turn.sample(t), turned.sample(t)
        rel = _rot((s.position_xy_m[0] - x0, s.position_xy_m[1] - y0), angle)
        assert r.position_xy_m == pytest.approx((rel[0] + x0, rel[1] + y0), abs=1e-6)
        assert r.velocity_xy_m_s == pytest.approx(_rot(s.velocity_xy_m_s, angle), abs=1e-6)
        assert r.acceleration_xy_m_s2 == pytest.approx(
            _rot(s.acceleration_xy_m_s2, angle), abs=1e-6
        )


@settings(max_examples=30, deadline=None)
@given(problems())
def test_turn_bookkeeping_is_consistent(problem: Problem) -> None:
    turn = problem.plan()
    _, p, _v, _, _ = _dense(turn)
    chords = float(np.sum(np.hypot(*np.diff(p, axis=0).T)))
    assert chords <= turn.length_m * (1 + 1e-9)
    assert turn.length_m == pytest.approx(chords, rel=1e-3)
    distances = [turn.distance_at_m(x) for x in np.linspace(0.0, turn.duration_s, 101).tolist()]
    assert distances[0] == 0.0 and distances[-1] == turn.length_m
    assert all(b >= a - 1e-9 for a, b in itertools.pairwise(distances))
    # Overshoots are exact maxima of projections: at least every sample, never much more.
    ux, uy = turn.frame_u_xy
    beyond_start = (p[:, 0] - problem.start_xy_m[0]) * ux + (p[:, 1] - problem.start_xy_m[1]) * uy
    e = turn.end_velocity_xy_m_s
    ex, ey = e[0] / math.hypot(*e), e[1] / math.hypot(*e)
    beyond_end = -((p[:, 0] - problem.end_xy_m[0]) * ex + (p[:, 1] - problem.end_xy_m[1]) * ey)
    for exact, sampled in (
        (turn.overshoot_start_m, max(beyond_start.max(), 0.0)),
        (turn.overshoot_end_m, max(beyond_end.max(), 0.0)),
    ):
        assert sampled - 1e-6 <= exact <= sampled + 0.01 * (1.0 + sampled)
    assert turn.distance_above_speed_m(0.0) == turn.length_m
    assert turn.distance_above_speed_m(turn.peak_velocity_m_s * 1.001) == 0.0
