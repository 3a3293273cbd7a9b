"""Photos as flight scenarios: each photo point triggered once where the vehicle is, through
pauses, restarts, new versions and battery sorties; a silent camera is an error, once a sortie.

The mission is :data:`~tests.support.executor_harness.ZIGZAG` (lines 0, 2, 4 of 50 m) with four
photos on each line, flown by the harness's perfect vehicle, whose camera answers on the next
tick.
"""

from __future__ import annotations

import math

import pytest

from onboard_daemon.core.executor import ExecutorConfig, MissionExecutor
from onboard_daemon.core.mission import MissionPlan
from onboard_daemon.core.persist import PersistedMission, PersistError
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.progress import ResumePoint
from onboard_daemon.core.safety import PlausibilityLimits
from shared.messages import (
    CAMERA_CAPTURED,
    CAMERA_NOT_ANSWERING,
    MISSION_COMPLETED,
    AckResult,
    CommandKind,
    EventLevel,
    PhotoPoint,
)
from tests.support.executor_harness import (
    Flight,
    PerfectVehicle,
    flight_in_coverage,
    fly_to_coverage,
    mission_from_ned,
    sortie_mission,
    swap_and_resume,
    zigzag_flight,
    zigzag_mission,
)

PHOTOS = tuple(PhotoPoint(segment=s, along_m=a) for s in (0, 2, 4) for a in (0.0, 12.5, 30.0, 50.0))


def _photo_errors_m(flight: Flight, photos: tuple[PhotoPoint, ...] = PHOTOS) -> list[float]:
    plan = flight.executor.plan
    assert plan is not None
    errors = []
    for index, (n, e, _) in flight.vehicle.photos_taken:
        px, py = plan.point_at(photos[index].segment, photos[index].along_m)
        errors.append(math.hypot(n - px, e - py))
    return errors


def _done(flight: Flight) -> None:
    flight.run(lambda o: MISSION_COMPLETED in [e.code for e in o.events], 600.0)
    flight.run_for(0.1)  # the last capture's report


def _each_photo_once_at_its_point(flight: Flight) -> None:
    """Fly to the end; every photo was asked for once, in order, where the vehicle was at its
    point (one 20 ms tick at 5 m/s at most past it)."""
    _done(flight)
    assert flight.photo_requests() == list(range(len(PHOTOS)))
    assert max(_photo_errors_m(flight)) < 0.15


def _on_line_2(along_m: float) -> Flight:
    """A flight of the photo mission, ``along_m`` into its second line (segment 2)."""
    flight = flight_in_coverage(zigzag_mission(photos=PHOTOS))
    flight.run(lambda o: o.progress.segment_index == 2 and o.progress.distance_along_m > along_m)
    return flight


def test_every_photo_is_triggered_once_in_order_at_its_point() -> None:
    flight = flight_in_coverage(zigzag_mission(photos=PHOTOS))
    _each_photo_once_at_its_point(flight)
    captured = [e for e in flight.events() if e.code == CAMERA_CAPTURED]
    assert [e.capture.index for e in captured if e.capture] == list(range(len(PHOTOS)))
    assert all(e.mission_id == "m-1" and e.level is EventLevel.INFO for e in captured)
    assert CAMERA_NOT_ANSWERING not in flight.event_codes()


def test_photos_change_nothing_that_is_flown() -> None:
    flights = []
    for photos in ((), PHOTOS):
        flight = flight_in_coverage(zigzag_mission(photos=photos))
        _done(flight)
        flights.append(flight.positions())
    assert flights[0] == flights[1]


def test_pause_and_resume_take_no_photo_twice() -> None:
    flight = _on_line_2(20.0)
    flight.command(CommandKind.PAUSE, "p1")
    flight.until_phase(Phase.PAUSED)
    flight.run_for(2.0)
    flight.command(CommandKind.RESUME, "r1")
    _each_photo_once_at_its_point(flight)


def test_a_takeover_resume_reflies_the_line_without_retaking_photos() -> None:
    flight = _on_line_2(35.0)
    flight.vehicle.flight_mode = "posctl"  # the pilot takes it ...
    flight.until_phase(Phase.PILOT_CONTROL)
    n, e, d = flight.vehicle.position_ned_m
    flight.vehicle.position_ned_m = (n + 8.0, e, d)  # ... back along the line (south)
    flight.vehicle.flight_mode = "offboard"
    flight.command(CommandKind.RESUME, "r1")
    _done(flight)
    assert flight.photo_requests() == list(range(len(PHOTOS)))


def test_a_restart_resumes_with_the_photos_left() -> None:
    flight = _on_line_2(20.0)
    flight.run_for(0.1)  # the last request's save
    saved = [r.out.persist for r in flight.records if r.out.persist is not None][-1]
    assert saved.photos_next == 6
    before = flight.photo_requests()
    # The daemon restarts in the air: a new executor from the saved state.
    restarted = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    again = Flight(restarted, flight.vehicle, dt_s=flight.dt_s, t_s=flight.t_s)
    again._keep(restarted.restore(saved, again.t_s, again.vehicle.snapshot(again.t_s)))
    flight.vehicle.photos_taken.clear()
    again.command(CommandKind.RESUME, "r1")
    _done(again)
    assert before + again.photo_requests() == list(range(len(PHOTOS)))
    assert max(_photo_errors_m(again)) < 0.15


def test_battery_sorties_take_every_photo_once() -> None:
    flight = zigzag_flight()
    out = flight.mission(sortie_mission(photos=PHOTOS))
    assert out.acks[0].result is AckResult.ACCEPTED
    for n in range(2):
        flight.run(lambda o: o.phase is Phase.IDLE and not flight.vehicle.in_air, 600.0)
        swap_and_resume(flight, f"r{n}")
    _each_photo_once_at_its_point(flight)


def test_a_new_version_takes_its_own_photos_and_a_same_path_one_none_twice() -> None:
    flight = _on_line_2(20.0)
    # The same path with other limits: the photos taken stay taken.
    out = flight.mission(zigzag_mission(version=2, v_max=4.0, photos=PHOTOS))
    assert out.acks[0].result is AckResult.ACCEPTED
    flight.run(lambda o: o.progress.segment_index == 4)
    # A new path (the rest re-planned from here): all of its photos, from its start.
    rest = [(10.0, 6.0), (10.0, 12.0), (60.0, 12.0)]
    new_photos = (PhotoPoint(segment=1, along_m=10.0), PhotoPoint(segment=1, along_m=40.0))
    body = mission_from_ned(
        rest,
        version=3,
        kinds=["connection", "line"],
        start_behaviour="arm_and_takeoff",
        photos=new_photos,
    )
    assert flight.mission(body).acks[0].result is AckResult.ACCEPTED
    _done(flight)
    requests = flight.photo_requests()
    first_part = requests[: requests.index(0, 1)]
    assert first_part == list(range(len(first_part)))
    assert requests[len(first_part) :] == [0, 1]


def test_a_silent_camera_is_an_error_once_per_sortie_and_clears_on_captures() -> None:
    flight = zigzag_flight(camera_timeout_s=2.0)
    flight.vehicle.camera_answers = False
    fly_to_coverage(flight, zigzag_mission(photos=PHOTOS))
    flight.run(lambda o: o.progress.segment_index == 2)
    errors = [e for e in flight.events() if e.code == CAMERA_NOT_ANSWERING]
    assert len(errors) == 1 and errors[0].level is EventLevel.ERROR
    assert flight.executor._camera.not_answering
    flight.vehicle.camera_answers = True
    _done(flight)
    assert not flight.executor._camera.not_answering
    assert [e.code for e in flight.events()].count(CAMERA_NOT_ANSWERING) == 1
    # Nothing about the flight changed: every photo was still asked for.
    assert flight.photo_requests() == list(range(len(PHOTOS)))


def test_the_silent_camera_is_reported_again_in_the_next_sortie() -> None:
    flight = zigzag_flight()
    flight.vehicle.camera_answers = False
    flight.mission(sortie_mission(photos=PHOTOS))
    flight.run(lambda o: o.phase is Phase.IDLE and not flight.vehicle.in_air, 600.0)
    swap_and_resume(flight, "r0")
    flight.run(lambda o: o.phase is Phase.IDLE and not flight.vehicle.in_air, 600.0)
    assert flight.event_codes().count(CAMERA_NOT_ANSWERING) == 2


def test_no_photos_are_taken_away_from_the_path() -> None:
    """A vehicle pushed off the line (beyond the tolerance) takes no photo there."""
    flight = Flight(
        MissionExecutor(
            ExecutorConfig(
                vehicle_id="uav-1", plausibility=PlausibilityLimits(max_tracking_error_m=50.0)
            ),
        ),
        PerfectVehicle(),
        dt_s=0.02,
    )
    fly_to_coverage(flight, zigzag_mission(photos=PHOTOS))
    flight.run(lambda o: o.progress.distance_along_m > 5.0)
    plan = flight.executor.plan
    assert isinstance(plan, MissionPlan)
    for _ in range(200):  # 4 s offset 3 m east of the line
        ref = flight.step().reference
        if ref is not None:
            n, _, d = ref.position_ned_m
            flight.vehicle.position_ned_m = (n, 3.0, d)
    taken = flight.photo_requests()
    assert taken == [0]  # photo 0 at the start; 12.5 m was passed off the line


def test_the_photos_taken_are_saved_and_older_state_reads_none_taken() -> None:
    saved = PersistedMission(
        zigzag_mission(photos=PHOTOS), ResumePoint(2, 20.0), "coverage", photos_next=6
    )
    mission, progress = saved.to_dicts()
    assert PersistedMission.from_dicts(mission, progress) == saved
    del progress["photos_next"]  # saved before photos existed
    assert PersistedMission.from_dicts(mission, progress).photos_next == 0
    for bad in (13, -1, True, "6"):
        with pytest.raises(PersistError, match="photos_next"):
            PersistedMission.from_dicts(mission, {**progress, "photos_next": bad})


def test_a_failing_photo_step_is_one_event_and_the_flight_goes_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    plain = flight_in_coverage(zigzag_mission(photos=PHOTOS))
    _done(plain)
    flight = zigzag_flight()

    def broken(*_args: object) -> None:
        raise ZeroDivisionError("a bug in the photo path")

    monkeypatch.setattr(flight.executor, "_track_photos_now", broken)
    fly_to_coverage(flight, zigzag_mission(photos=PHOTOS))
    _done(flight)
    assert flight.event_codes().count("camera.error") == 1
    assert flight.positions() == plain.positions()
