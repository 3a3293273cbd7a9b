"""Resumes start where the vehicle stopped, not where the reference ran on to.

A frozen daemon (or PX4's own failsafe) stops the vehicle while the executor's reference clock
keeps running: when the daemon ticks again the reference may be metres or whole lines ahead.
The resume point must be the vehicle's furthest place on the path, or those lines go unflown.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.mission import _example_plan
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.progress import ResumePoint, advance_flown, earlier
from shared.messages import CommandKind
from tests.support.executor_harness import (
    Flight,
    flight_in_coverage,
    zigzag_mission,
)

DT = 0.02


def _freeze(flight: Flight, seconds: float) -> None:
    """The daemon stops ticking for ``seconds``; PX4 loses the setpoints and holds."""
    flight.vehicle.flight_mode = "hold"
    flight.vehicle.velocity_ned_m_s = (0.0, 0.0, 0.0)
    flight.t_s += seconds


@pytest.mark.parametrize("frozen_s", [3.0, 30.0])
def test_a_hold_after_a_freeze_resumes_where_the_vehicle_stopped(frozen_s: float) -> None:
    flight = flight_in_coverage(zigzag_mission(), DT)
    flight.run(lambda o: o.progress.distance_along_m > 20.0, max_s=60.0)
    stopped_n = flight.vehicle.position_ned_m[0]
    _freeze(flight, frozen_s)
    out = flight.step()
    assert out.phase is Phase.FAILSAFE_HOLD
    # The reference ran on (15 m, or past the end of the path); the vehicle did not.
    persisted = flight.executor.persisted()
    assert persisted is not None
    assert persisted.resume.segment_index == 0
    assert persisted.resume.distance_along_m == pytest.approx(stopped_n - 10.0, abs=0.2)

    flight.command(CommandKind.RESUME, "go-on")
    out = flight.until_phase(Phase.COVERAGE, max_s=60.0)
    assert out.progress.segment_index == 0
    since = len(flight.records)
    flight.until_phase(Phase.DONE, max_s=300.0)
    # The rest of the first line is flown as coverage, from the stop to its end.
    line = [p for p in flight.positions(since) if abs(p[1]) < 1e-6 and p[0] >= stopped_n]
    assert line and min(p[0] for p in line) <= stopped_n + 0.5
    assert max(p[0] for p in line) == pytest.approx(60.0, abs=0.01)


def test_a_restart_after_a_freeze_resumes_where_the_vehicle_stopped() -> None:
    flight = flight_in_coverage(zigzag_mission(), DT)
    flight.run(lambda o: o.progress.segment_index == 2 and o.progress.distance_along_m > 10.0)
    stopped_e = flight.vehicle.position_ned_m[0]
    # Frozen, then the state saved on the next tick is what a killed daemon restarts from.
    _freeze(flight, 8.0)
    flight.step()
    persisted = flight.executor.persisted()
    assert persisted is not None
    assert persisted.resume.segment_index == 2
    assert persisted.resume.distance_along_m == pytest.approx(60.0 - stopped_e, abs=0.2)


def test_the_resume_point_follows_the_reference_when_the_vehicle_keeps_up() -> None:
    flight = flight_in_coverage(zigzag_mission(), DT)
    out = flight.run(lambda o: o.progress.distance_along_m > 25.0, max_s=60.0)
    persisted = flight.executor.persisted()
    assert persisted is not None and persisted.resume.segment_index == 0
    # One tick of measurement lag at most.
    assert persisted.resume.distance_along_m == pytest.approx(
        out.progress.distance_along_m, abs=5.0 * DT + 1e-6
    )


def test_flown_never_passes_the_reference_nor_moves_back() -> None:
    plan = _example_plan()
    flown = advance_flown(plan, ResumePoint(0, 10.0), ResumePoint(0, 30.0), (50.0, 0.0), 2.0)
    assert flown == ResumePoint(0, 30.0)
    flown = advance_flown(plan, ResumePoint(0, 10.0), ResumePoint(0, 30.0), (3.0, 0.0), 2.0)
    assert flown == ResumePoint(0, 10.0)


@settings(max_examples=200, deadline=None)
@given(
    flown_m=st.floats(0.0, 55.0),
    ahead_m=st.floats(0.0, 55.0),
    x_m=st.floats(-20.0, 80.0),
    y_m=st.floats(-5.0, 5.0),
)
def test_flown_lies_between_the_last_flown_and_the_reference(
    flown_m: float, ahead_m: float, x_m: float, y_m: float
) -> None:
    plan = _example_plan()
    length_m = plan.segments[0].length_m
    flown = ResumePoint(0, min(flown_m, length_m))
    reference = ResumePoint(0, min(flown_m + ahead_m, length_m))
    result = advance_flown(plan, flown, reference, (x_m, y_m), 2.0)
    assert earlier(flown, result) == flown
    if result.segment_index == 0:
        assert result.distance_along_m <= reference.distance_along_m + 1e-9
        moved = result.distance_along_m > flown.distance_along_m
        # It moved only when the vehicle was measured within the tolerance of the line, and
        # never past the vehicle's own place on it.
        projection_m = min(max(x_m, 0.0), length_m)
        if moved:
            assert math.hypot(x_m - projection_m, y_m) <= 2.0 + 1e-9
            assert result.distance_along_m <= projection_m + 1e-9
    else:
        assert reference.distance_along_m >= length_m - 0.01


def test_the_saved_state_follows_the_vehicle_along_a_line() -> None:
    # A restart resumes from the last save: it is at most 10 m (and a tick) behind the vehicle.
    flight = flight_in_coverage(zigzag_mission(), DT)
    since = len(flight.records)
    flight.run(lambda o: o.progress.segment_index == 0 and o.progress.distance_along_m > 45.0)
    saves = [r.out.persist for r in flight.records[since:] if r.out.persist is not None]
    along = [s.resume.distance_along_m for s in saves if s.resume.segment_index == 0]
    assert along == sorted(along) and len(along) >= 4
    flown_m = flight.vehicle.position_ned_m[0] - 10.0
    assert flown_m - along[-1] <= 10.0 + 5.0 * DT
