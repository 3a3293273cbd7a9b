"""Persistence: the stored mission and progress round-trip, and a restart waits for the operator."""

from __future__ import annotations

import json
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.executor import ExecutorConfig, MissionExecutor
from onboard_daemon.core.persist import PersistedMission, PersistError
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.progress import ResumePoint
from onboard_daemon.state_store import StoredState
from shared.geo import GeoPoint
from shared.messages import AckResult, Command, CommandKind, MissionLimits
from tests.support.executor_harness import (
    Flight,
    PerfectVehicle,
    flight_in_coverage,
    zigzag_flight,
    zigzag_mission,
)

DT = 0.02


def _through_json(saved: PersistedMission) -> PersistedMission:
    """What a restart reads back: through the daemon's state file format."""
    mission, progress = saved.to_dicts()
    text = StoredState(mission=mission, progress=progress, saved_at_s=1.0).to_json()
    stored = StoredState.from_json(text)
    return PersistedMission.from_dicts(stored.mission, stored.progress)


def test_outputs_ask_to_persist_at_segment_ends_and_phase_changes() -> None:
    flight = flight_in_coverage(zigzag_mission(), DT)
    flight.until_phase(Phase.DONE, max_s=300.0)
    saves = [r.out.persist for r in flight.records if r.out.persist is not None]
    indices = [s.resume.segment_index for s in saves]
    assert indices == sorted(indices) and set(range(1, 6)) <= set(indices)
    assert saves[-1].finished and saves[-1].resume.segment_index == 5


def test_restart_mid_mission_reports_waits_and_resumes_from_the_stored_point() -> None:
    flight = flight_in_coverage(zigzag_mission(), DT)
    flight.run(lambda o: o.progress.segment_index == 2, max_s=120.0)
    flight.run_for(3.0)
    saved = flight.executor.persisted()
    assert saved is not None and not saved.finished
    assert saved.resume.segment_index == 2 and saved.resume.distance_along_m > 1.0

    # The daemon restarts; PX4 held the vehicle where it was.
    flight.vehicle.flight_mode = "hold"
    restarted = Flight(
        MissionExecutor(ExecutorConfig(vehicle_id="uav-1")), flight.vehicle, dt_s=DT, t_s=500.0
    )
    out = restarted.executor.restore(
        _through_json(saved), restarted.t_s, flight.vehicle.snapshot(500.0)
    )
    assert out.phase is Phase.IDLE and out.reference is None and out.requests == ()
    assert [e.code for e in out.events] == ["mission.restored"]
    assert restarted.executor.mission_id == "m-1" and restarted.executor.mission_version == 1
    assert out.progress.segment_index == 2
    # It does not move by itself.
    n_requests = len(flight.vehicle.requests)
    out = restarted.run_for(10.0)
    assert out.phase is Phase.IDLE and len(flight.vehicle.requests) == n_requests
    # The ground re-sends the same version after the reconnect: a duplicate, still waiting.
    again = restarted.mission(zigzag_mission())
    assert again.acks[0].result is AckResult.DUPLICATE and again.phase is Phase.IDLE

    out = restarted.command(CommandKind.RESUME, "resume-after-restart")
    assert out.phase is Phase.TRANSIT
    out = restarted.until_phase(Phase.COVERAGE, max_s=60.0)
    assert out.progress.segment_index == 2
    assert out.progress.distance_along_m == pytest.approx(saved.resume.distance_along_m, abs=1e-3)
    start = len(restarted.records)
    restarted.until_phase(Phase.DONE, max_s=300.0)
    flown = {o.progress.segment_index for _, o in restarted.references(start)}
    assert flown == {2, 3, 4}  # nothing before the stored point is flown again


def test_a_new_version_after_restart_is_loaded_but_not_started() -> None:
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    vehicle = PerfectVehicle()
    saved = PersistedMission(zigzag_mission(), ResumePoint(1, 3.0), "coverage")
    executor.restore(saved, 0.0, vehicle.snapshot(0.0))
    out = executor.handle_mission(zigzag_mission(version=2), 1.0, vehicle.snapshot(1.0))
    assert out.acks[0].result is AckResult.ACCEPTED
    assert out.phase is Phase.IDLE and out.requests == ()
    assert "mission.loaded" in [e.code for e in out.events]


def test_a_finished_mission_is_restored_but_not_resumable() -> None:
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    vehicle = PerfectVehicle()
    saved = PersistedMission(zigzag_mission(), ResumePoint(5, 0.0), "done", finished=True)
    executor.restore(_through_json(saved), 0.0, vehicle.snapshot(0.0))
    assert executor.mission_version == 1
    assert not executor.resumable  # told to the ground in telemetry: idle ends this flight
    out = executor.handle_command(
        Command(command_id="r", kind=CommandKind.RESUME), 1.0, vehicle.snapshot(1.0)
    )
    assert out.acks[0].result is AckResult.REFUSED


def test_a_new_mission_after_a_restored_finished_one_starts() -> None:
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    vehicle = PerfectVehicle()
    saved = PersistedMission(zigzag_mission(), ResumePoint(5, 0.0), "done", finished=True)
    executor.restore(_through_json(saved), 0.0, vehicle.snapshot(0.0))
    out = executor.handle_mission(zigzag_mission(mission_id="m-next"), 1.0, vehicle.snapshot(1.0))
    assert out.acks[0].result is AckResult.ACCEPTED
    assert "mission.loaded" not in [e.code for e in out.events]
    assert out.phase is Phase.ARMING and out.requests


def test_restored_limits_override_the_body() -> None:
    limits = MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0)
    saved = PersistedMission(zigzag_mission(), ResumePoint(0, 0.0), "coverage", limits=limits)
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    executor.restore(_through_json(saved), 0.0, PerfectVehicle().snapshot(0.0))
    assert executor.plan is not None and executor.plan.limits.v_max_m_s == 2.0


def test_abort_discards_a_restored_mission() -> None:
    flight = zigzag_flight(DT)
    flight.executor.restore(
        PersistedMission(zigzag_mission(), ResumePoint(1, 0.0), "paused"),
        0.0,
        flight.vehicle.snapshot(0.0),
    )
    assert flight.executor.resumable  # idle, waiting for resume: the ground keeps the flight
    out = flight.command(CommandKind.ABORT, "drop")
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.IDLE
    assert not flight.executor.resumable
    assert out.persist is not None and out.persist.finished
    assert flight.command(CommandKind.RESUME, "r").acks[0].result is AckResult.REFUSED


def test_a_stored_mission_that_no_longer_fits_is_reported_not_flown() -> None:
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    far = PerfectVehicle()
    far.origin = GeoPoint(10.0, 20.0)  # another origin, thousands of km away
    out = executor.restore(
        PersistedMission(zigzag_mission(), ResumePoint(), "coverage"), 0.0, far.snapshot(0.0)
    )
    assert executor.mission_id is None
    assert [e.code for e in out.events] == ["mission.restore_failed"]


@pytest.mark.parametrize(
    ("progress", "fragment"),
    [
        ({"format": 9}, "format"),
        ({"segment_index": 99}, "segment_index"),
        ({"segment_index": True}, "segment_index"),
        ({"distance_along_m": -1.0}, "distance_along_m"),
        ({"distance_along_m": "3"}, "distance_along_m"),
        ({"phase": 3}, "phase"),
        ({"finished": "no"}, "finished"),
        ({"limits": {"v_max_m_s": -1, "a_max_m_s2": 1}}, "limits"),
    ],
)
def test_bad_stored_progress_is_named(progress: dict[str, Any], fragment: str) -> None:
    mission, good = PersistedMission(zigzag_mission(), ResumePoint(1, 2.0), "coverage").to_dicts()
    with pytest.raises(PersistError, match=fragment):
        PersistedMission.from_dicts(mission, {**good, **progress})


def test_bad_stored_mission_is_named() -> None:
    mission, progress = PersistedMission(
        zigzag_mission(), ResumePoint(1, 2.0), "coverage"
    ).to_dicts()
    mission["version"] = 0
    with pytest.raises(PersistError, match="version"):
        PersistedMission.from_dicts(mission, progress)


@settings(deadline=None, max_examples=50)
@given(
    index=st.integers(0, 5),
    along=st.floats(0, 1e4),
    finished=st.booleans(),
    v=st.one_of(st.none(), st.floats(0.1, 30)),
)
def test_round_trip_through_json(index: int, along: float, finished: bool, v: float | None) -> None:
    limits = None if v is None else MissionLimits(v_max_m_s=v, a_max_m_s2=2.0)
    saved = PersistedMission(
        zigzag_mission(), ResumePoint(index, along), "coverage", finished, limits
    )
    mission, progress = saved.to_dicts()
    json.dumps([mission, progress], allow_nan=False)
    assert _through_json(saved) == saved
