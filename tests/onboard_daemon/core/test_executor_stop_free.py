"""The executor flies the stop-free style: lines at cruise, turns at speed, every join from rest.

A perfect vehicle flies the reference exactly, so what is checked is the reference itself: the
limits, continuity, lines at cruise, and the places a pause, a resume, a change of limits and a
restart join the path again.
"""

from __future__ import annotations

import itertools
import math

import pytest
from shapely.geometry import Point, Polygon

from ground_web.turn_fit import fit_turns
from onboard_daemon.core.executor import ExecutorConfig, MissionExecutor
from onboard_daemon.core.phases import Phase
from shared.messages import (
    MISSION_COMPLETED,
    SORTIE_RETURNING,
    AckResult,
    CommandKind,
    Mission,
    MissionLimits,
)
from shared.trajectory import Limits
from tests.support.executor_harness import (
    ZIGZAG,
    Flight,
    flight_in_coverage,
    fly_to_coverage,
    swap_and_resume,
    zigzag_flight,
)
from tests.support.executor_harness import zigzag_mission as _zigzag

DT = 0.02
V, A = 8.0, 3.0
#: The zigzag's field, its lines' ends on the fence; the turns reach some 12 m beyond.
FENCE = [(10.0, -1.0), (60.0, -1.0), (60.0, 13.0), (10.0, 13.0)]


def _mission(**kw: object) -> Mission:
    kw = {
        "v_max": V,
        "a_max": A,
        "flight_style": "stop-free",
        "turn_margin_m": 15.0,
        "fence_ne": FENCE,
        "fence_margin_m": 2.0,
        **kw,
    }
    return _zigzag(**kw)


def _on_lines(flight: Flight, since: int = 0) -> list[tuple[float, float, float, float]]:
    """(north, east, speed, t) of the coverage references between the lines' ends."""
    out = []
    for t, o in flight.references(since):
        ref = o.reference
        assert ref is not None
        n, e, _ = ref.position_ned_m
        on_a_line = 10.0 + 1e-6 < n < 60.0 - 1e-6 and min(abs(e - k) for k in (0, 6, 12)) < 1e-6
        if o.phase is Phase.COVERAGE and on_a_line:
            out.append((n, e, math.hypot(*ref.velocity_ned_m_s[:2]), t))
    return out


def _within_limits_and_continuous(flight: Flight, since: int = 0) -> None:
    refs = [o.reference for _, o in flight.references(since) if o.phase is Phase.COVERAGE]
    for a, b in itertools.pairwise(refs):
        assert a is not None and b is not None
        assert math.dist(a.position_ned_m, b.position_ned_m) <= V * DT + 1e-6
        assert math.dist(a.velocity_ned_m_s, b.velocity_ned_m_s) <= A * DT + 1e-6
        assert math.hypot(*b.velocity_ned_m_s[:2]) <= V + 1e-6
        assert math.hypot(*b.acceleration_ned_m_s2[:2]) <= A + 1e-6


def _pause_and_resume(flight: Flight) -> int:
    """Pause, hover 8 s, resume; the index of the first record after the resume."""
    out = flight.command(CommandKind.PAUSE, "c-pause")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.PAUSED
    flight.run_for(8.0)
    out = flight.command(CommandKind.RESUME, "c-resume")
    assert out.acks[0].result is AckResult.ACCEPTED
    return len(flight.records)


def test_lines_are_flown_at_cruise_and_turns_never_stop() -> None:
    flight = flight_in_coverage(_mission())
    start = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight, start)
    speeds = [s for _, _, s, _ in _on_lines(flight, start)]
    assert len(speeds) > 3 * 50 / V / DT * 0.9  # all three lines, every tick on them
    assert min(speeds) == pytest.approx(V, abs=1e-6)
    # Between the first line's start and the last line's end the vehicle never stops.
    coverage = [
        math.hypot(*o.reference.velocity_ned_m_s[:2])
        for _, o in flight.references(start)
        if o.reference is not None and o.phase is Phase.COVERAGE
    ]
    first = next(i for i, s in enumerate(coverage) if s >= V - 1e-6)
    last = len(coverage) - next(i for i, s in enumerate(reversed(coverage)) if s >= V - 1e-6)
    assert min(coverage[first:last]) > 1.0  # a 6 m reversal slows to some 2 m/s, never to 0
    # The plan's time: 3 lines at cruise and two turns (5.8 s each) between the lines' ends.
    on_lines = _on_lines(flight, start)
    assert on_lines[-1][3] - on_lines[0][3] == pytest.approx(3 * 50 / V + 2 * 5.79, abs=0.2)


def test_the_cruise_margin_leaves_the_stop_free_path_at_v_max() -> None:
    # The turns' shape depends on the speed, and the path must be the ground station's.
    flight = flight_in_coverage(_mission(), cruise_margin_m_s=0.2)
    plan = flight.executor.plan
    assert plan is not None and plan.limits.v_max_m_s == V and plan.speed_limit_m_s == V


def test_the_cruise_margin_flies_rest_to_rest_lines_under_v_max_after_a_change_of_limits() -> None:
    flight = flight_in_coverage(_zigzag(v_max=V, a_max=A), cruise_margin_m_s=0.2)
    plan = flight.executor.plan
    assert plan is not None and plan.speed_limit_m_s == V  # what the cap and the guards hold
    start = len(flight.records)
    flight.run_for(4.0)
    early = [
        math.hypot(*o.reference.velocity_ned_m_s[:2])
        for _, o in flight.references(start)
        if o.reference
    ]
    assert max(early) == pytest.approx(V - 0.2, abs=1e-6)
    limits = MissionLimits(v_max_m_s=5.0, a_max_m_s2=A)
    out = flight.command(CommandKind.CHANGE_LIMITS, "c-lim", limits)
    assert out.acks[0].result is AckResult.ACCEPTED, out.acks
    changed = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    late = [
        math.hypot(*o.reference.velocity_ned_m_s[:2])
        for _, o in flight.references(changed)
        if o.reference
    ]
    slowed = next(i for i, v in enumerate(late) if v < 4.0)  # braked from the old cruise
    assert max(late[slowed:]) == pytest.approx(5.0 * 0.97, abs=1e-6)  # 3 % of v_max at most
    plan = flight.executor.plan
    assert plan is not None and plan.speed_limit_m_s == 5.0


def test_the_turns_stay_in_the_turn_area_and_a_margin_too_small_is_refused() -> None:
    flight = zigzag_flight()
    out = flight.mission(_mission(turn_margin_m=5.0))
    assert out.acks[0].result is AckResult.REFUSED
    error = out.acks[0].error or ""
    assert "leaves the turn area" in error and "turn margin 5.0 m" in error, error
    assert "raise turn_margin_m or fly rest-to-rest" in error
    fly_to_coverage(flight, _mission(version=2))
    flight.until_phase(Phase.DONE, max_s=300.0)
    norths = [p[0] for p in flight.positions()]
    assert 60.0 + 10.0 < max(norths) <= 60.0 + 15.0  # beyond the line ends, inside the area


def test_pause_on_a_line_then_resume_rejoins_at_cruise_where_it_stopped() -> None:
    flight = flight_in_coverage(_mission())
    flight.run_for(3.0)  # on line 0, at cruise
    resumed = _pause_and_resume(flight)
    held = flight.records[resumed - 2].out.reference  # the last tick of the hover
    assert held is not None and math.hypot(*held.velocity_ned_m_s) < 1e-9
    stopped = held.position_ned_m
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight, resumed)
    line0 = [(n, s) for n, e, s, _ in _on_lines(flight, resumed) if abs(e) < 1e-6]
    # Line 0 is flown again from at most where the reference was when the pause came, at cruise.
    rejoined = [n for n, s in line0 if s >= V - 1e-6]
    assert rejoined and max(rejoined) == pytest.approx(60.0, abs=V * DT)
    paused_at = min(stopped[0], 60.0)
    assert min(rejoined) <= paused_at - 10.0  # the braking distance is flown again at cruise
    assert flight.event_codes().count("mission.completed") == 1


def test_pause_in_a_turn_brakes_ahead_and_resume_joins_the_next_line() -> None:
    flight = flight_in_coverage(_mission())
    flight.run(
        lambda o: o.reference is not None and o.reference.position_ned_m[0] > 62.0, max_s=60.0
    )
    resumed = _pause_and_resume(flight)
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight, resumed)
    lines = {round(e) for _, e, s, _ in _on_lines(flight, resumed) if s >= V - 1e-6}
    assert lines == {6, 12}  # both remaining lines, each at cruise
    # Nothing flew further out than the turn area allows.
    assert max(p[0] for p in flight.positions()) <= 60.0 + 15.0 + 2.0


def test_change_limits_mid_line_rejoins_at_the_new_cruise_speed() -> None:
    flight = flight_in_coverage(_mission())
    flight.run_for(2.0)
    limits = MissionLimits(v_max_m_s=5.0, a_max_m_s2=A)
    out = flight.command(CommandKind.CHANGE_LIMITS, "c-lim", limits)
    assert out.acks[0].result is AckResult.ACCEPTED, out.acks
    changed = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    speeds = {round(s, 6) for _, _, s, _ in _on_lines(flight, changed) if s > 4.0}
    assert max(speeds) == pytest.approx(5.0, abs=1e-6)
    lines = {round(e) for _, e, s, _ in _on_lines(flight, changed) if abs(s - 5.0) < 1e-6}
    assert lines == {0, 6, 12}


def test_a_restart_mid_line_resumes_by_running_up_to_the_stored_point() -> None:
    flight = flight_in_coverage(_mission())
    flight.run_for(5.5)  # the run-up (3 s) and some 20 m of line 0: saved every 10 m
    stored = next(r.out.persist for r in reversed(flight.records) if r.out.persist is not None)
    assert stored.resume.segment_index == 0 and stored.resume.distance_along_m > 9.0
    # A new process on the same vehicle, hovering where it was.
    fresh = Flight(
        MissionExecutor(ExecutorConfig(vehicle_id="uav-1")), flight.vehicle, dt_s=DT, t_s=flight.t_s
    )
    fresh.vehicle.flight_mode = "hold"
    fresh.executor.restore(stored, fresh.t_s, fresh.vehicle.snapshot(fresh.t_s))
    out = fresh.command(CommandKind.RESUME, "c-resume")
    assert out.acks[0].result is AckResult.ACCEPTED, out.acks
    fresh.until_phase(Phase.DONE, max_s=300.0)
    line0 = [n for n, e, s, _ in _on_lines(fresh) if abs(e) < 1e-6 and s >= V - 1e-6]
    assert min(line0) <= 10.0 + stored.resume.distance_along_m + V * DT
    assert {round(e) for _, e, s, _ in _on_lines(fresh) if s >= V - 1e-6} == {0, 6, 12}


def test_rest_to_rest_stays_the_default_and_stops_at_every_turning_point() -> None:
    flight = zigzag_flight()
    mission = _zigzag(v_max=V, a_max=A)
    assert mission.flight_style.value == "rest-to-rest"
    fly_to_coverage(flight, mission)
    flight.until_phase(Phase.DONE, max_s=300.0)
    at_points = [
        o.reference
        for _, o in flight.references()
        if o.reference is not None
        and o.phase is Phase.COVERAGE
        and min(math.dist(o.reference.position_ned_m[:2], p) for p in ZIGZAG) < 1e-6
    ]
    assert at_points and all(math.hypot(*r.velocity_ned_m_s) < 1e-3 for r in at_points)


def test_turns_slowed_by_the_station_fly_inside_a_field_without_margin() -> None:
    tight = [(8.0, -2.0), (62.0, -2.0), (62.0, 14.0), (8.0, 14.0)]  # 2 m beyond the line ends
    kinds = ["line" if i % 2 == 0 else "connection" for i in range(len(ZIGZAG) - 1)]
    fitted = fit_turns(ZIGZAG, kinds, Limits(V, A), Polygon(tight))
    assert fitted.slowed > 0
    speeds = fitted.path.point_speeds_m_s
    flight = zigzag_flight()
    mission = _mission(
        fence_ne=tight, fence_margin_m=0.0, turn_margin_m=0.0, point_speeds_m_s=speeds
    )
    fly_to_coverage(flight, mission)
    start = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight, start)
    field = Polygon(tight)
    coverage = [
        o.reference.position_ned_m
        for _, o in flight.references(start)
        if o.reference is not None and o.phase is Phase.COVERAGE
    ]
    assert all(field.buffer(1e-6).contains(Point(p[:2])) for p in coverage)
    on_lines = _on_lines(flight, start)
    assert max(s for *_, s, _ in on_lines) == pytest.approx(V, abs=1e-6)
    assert min(s for *_, s, _ in on_lines) < V  # the line ends are slowed
    # The same mission without the station's speeds is refused: its turns leave the field.
    refused = zigzag_flight().mission(
        _mission(fence_ne=tight, fence_margin_m=0.0, turn_margin_m=0.0, version=2)
    )
    assert refused.acks[0].result is AckResult.REFUSED


def test_battery_sorties_stop_free_brake_home_at_the_break_and_run_up_again() -> None:
    """Three sorties (segments 0-1, 2-3, 4): a sortie ends at speed after a turn, brakes and
    flies home without a jump; the next one joins its line from rest with a run-up, at cruise."""
    flight = zigzag_flight()
    out = flight.mission(_mission(sortie_starts=(2, 4)))
    assert out.acks[0].result is AckResult.ACCEPTED
    for n in (1, 2, 3):
        start = len(flight.records)
        flight.run(
            lambda o: (
                o.phase is Phase.DONE or (o.phase is Phase.IDLE and not flight.vehicle.in_air)
            ),
            600.0,
        )
        # From the coverage into the flight home: limits kept and no jump at the break.
        moving = [
            o.reference
            for _, o in flight.references(start)
            if o.phase in (Phase.COVERAGE, Phase.TRANSIT)
        ]
        for a, b in itertools.pairwise(moving):
            assert a is not None and b is not None
            assert math.dist(a.velocity_ned_m_s[:2], b.velocity_ned_m_s[:2]) <= A * DT + 1e-6
            assert math.hypot(*b.velocity_ned_m_s[:2]) <= V + 1e-6
        line = {1: 0.0, 2: 6.0, 3: 12.0}[n]
        on_line = [s for _, e, s, _ in _on_lines(flight, start) if abs(e - line) < 1e-6]
        assert len(on_line) > 50 / V / DT * 0.9 and min(on_line) == pytest.approx(V, abs=1e-6)
        if n < 3:
            assert flight.records[-1].out.phase is Phase.IDLE
            assert flight.vehicle.position_ned_m[:2] == pytest.approx((0.0, 0.0), abs=1e-3)
            assert SORTIE_RETURNING in flight.event_codes()
            swap_and_resume(flight, f"resume-{n}")
    assert flight.records[-1].out.phase is Phase.DONE
    assert flight.event_codes().count(MISSION_COMPLETED) == 1


def _transit_ends(flight: Flight, since: int = 0) -> list[tuple[float, float]]:
    """(time, speed) of the last reference of each transit since record ``since`` (a tick
    before the transit's end: within ``A * DT`` of its end speed)."""
    ends = []
    records = flight.records[since:]
    for a, b in itertools.pairwise(records):
        if a.out.phase is Phase.TRANSIT and b.out.phase is not Phase.TRANSIT:
            ref = a.out.reference
            assert ref is not None
            ends.append((a.t_s, math.hypot(*ref.velocity_ned_m_s[:2])))
    return ends


def _line_0_done_s(flight: Flight) -> float:
    """How long from the transit's start until the reference reached the end of line 0 (north
    60 m: line 0 gets there first)."""
    refs = flight.references()
    started_s = next(t for t, o in refs if o.phase is Phase.TRANSIT)
    for t, o in refs:
        ref = o.reference
        assert ref is not None
        if o.phase is Phase.COVERAGE and ref.position_ned_m[0] >= 60.0 - 1e-6:
            return t - started_s
    raise AssertionError("line 0 was not flown to its end")


def _longest_still(speeds: list[float], since_m_s: float = 0.5) -> int:
    """The most ticks in a row below 0.05 m/s once the speed first exceeded ``since_m_s``."""
    moving = next(i for i, s in enumerate(speeds) if s > since_m_s)
    longest = run = 0
    for s in speeds[moving:]:
        run = run + 1 if s < 0.05 else 0
        longest = max(longest, run)
    return longest


def test_a_start_on_line_0s_axis_meets_the_run_up_at_speed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The vehicle takes off at the origin, on line 0's axis 10 m short of its start (1.9 m
    ahead of where a run-up to cruise starts): the transit backs up and runs onto the line,
    reaching coverage at cruise. The same flight with
    the transit that stops at the run-up's start (as before) reaches the end of line 0 later."""
    flight = flight_in_coverage(_mission())
    ((_, speed),) = _transit_ends(flight)
    assert speed == pytest.approx(V, abs=A * DT)
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight)
    assert flight.event_codes().count("mission.completed") == 1

    monkeypatch.setattr("onboard_daemon.core.executor_legs.approach", lambda *a, **k: None)
    stopping = flight_in_coverage(_mission())
    ((_, speed),) = _transit_ends(stopping)
    assert speed == pytest.approx(0.0, abs=A * DT)
    stopping.until_phase(Phase.DONE, max_s=300.0)
    # Backing up and running up without the wait saves 0.29 s here, as the trajectory module
    # has it for a start 1.9 m ahead of the run-up's start (tests/shared).
    saved_s = _line_0_done_s(stopping) - _line_0_done_s(flight)
    assert saved_s == pytest.approx(0.29, abs=2 * DT)


def test_a_resume_on_a_line_backs_up_onto_it_without_waiting() -> None:
    flight = flight_in_coverage(_mission())
    flight.run_for(3.0)
    resumed = _pause_and_resume(flight)
    flight.until_phase(Phase.DONE, max_s=300.0)
    _within_limits_and_continuous(flight, resumed)
    (_, speed), *_ = _transit_ends(flight, resumed)
    assert speed == pytest.approx(V, abs=A * DT)  # into coverage at cruise, past the run-up
    # Backing up along the line: the reference is still only at the reversal, for a tick or
    # two; a transit that stops before the run-up is still for some ten.
    speeds = [
        math.hypot(*o.reference.velocity_ned_m_s[:2])
        for _, o in flight.references(resumed)
        if o.reference is not None and o.phase is Phase.TRANSIT
    ]
    assert _longest_still(speeds) <= 2
    assert max(abs(p[1]) for p in flight.positions(resumed)[: len(speeds)]) < 1e-6


def test_a_start_beside_the_line_stops_before_the_run_up_as_before() -> None:
    """Taking off 10 m east of line 0's axis: no room for a turn onto it at speed."""
    flight = zigzag_flight()
    flight.vehicle.position_ned_m = (0.0, 10.0, 0.0)
    fly_to_coverage(flight, _mission())
    ((_, speed),) = _transit_ends(flight)
    assert speed == pytest.approx(0.0, abs=A * DT)
    flight.until_phase(Phase.DONE, max_s=300.0)
    assert flight.event_codes().count("mission.completed") == 1
