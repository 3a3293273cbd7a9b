"""Mission versions: duplicates, out-of-order versions, smooth mid-flight switches, limit changes."""

from __future__ import annotations

import itertools
import math
from typing import Any

import pytest

from onboard_daemon.core.legs import Leg
from onboard_daemon.core.phases import Phase
from shared.messages import AckResult, CommandKind, MissionLimits
from shared.trajectory import TrajectoryError
from tests.support.executor_harness import (
    ZIGZAG,
    Flight,
    flight_in_coverage,
    mission_from_ned,
    zigzag_flight,
)

DT = 0.02
OTHER = [(20.0, 30.0), (70.0, 30.0), (70.0, 36.0), (20.0, 36.0)]


def _m(points: list[tuple[float, float]] = ZIGZAG, **kw: Any) -> Any:
    kw.setdefault("start_behaviour", "arm_and_takeoff")
    return mission_from_ned(points, **kw)


def _assert_smooth(flight: Flight, since: int, v_max: float, a_max: float) -> None:
    refs = [o.reference for _, o in flight.references(since)]
    for a, b in itertools.pairwise(refs):
        assert a is not None and b is not None
        assert math.dist(a.position_ned_m[:2], b.position_ned_m[:2]) <= v_max * DT + 1e-6
        assert math.dist(a.velocity_ned_m_s[:2], b.velocity_ned_m_s[:2]) <= a_max * DT + 1e-6


def test_same_version_again_is_a_duplicate_and_changes_nothing() -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(3.0)
    before = flight.records[-1].out
    out = flight.mission(_m())
    assert [a.result for a in out.acks] == [AckResult.DUPLICATE]
    assert out.acks[0].ref_id == "m-1" and out.acks[0].version == 1
    assert out.phase is Phase.COVERAGE and out.events == () and out.requests == ()
    assert out.progress.segment_index == before.progress.segment_index


def test_older_version_is_refused_with_a_reason() -> None:
    flight = flight_in_coverage(_m(version=3))
    out = flight.mission(_m(version=2))
    ack = out.acks[0]
    assert ack.result is AckResult.REFUSED and ack.version == 2
    assert "older than version 3" in (ack.error or "")
    assert flight.executor.mission_version == 3 and out.phase is Phase.COVERAGE


def test_new_version_mid_flight_switches_smoothly_to_the_new_path_start() -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(5.0)  # at cruise speed on segment 0
    speed = math.hypot(*flight.records[-1].out.reference.velocity_ned_m_s[:2])  # type: ignore[union-attr]
    assert speed > 4.0
    switch_at = len(flight.records) - 1
    out = flight.mission(_m(OTHER, version=2))
    assert out.acks[0].result is AckResult.ACCEPTED and out.acks[0].version == 2
    assert out.phase is Phase.TRANSIT
    assert out.progress.mission_version == 2 and out.progress.segment_index == 0
    assert flight.executor.mission_version == 2
    flight.until_phase(Phase.COVERAGE, max_s=60.0)
    # At the switch the commanded state is continuous: no jump in position or velocity.
    _assert_smooth(flight, switch_at, v_max=5.0, a_max=3.0)
    assert flight.vehicle.position_ned_m[:2] == pytest.approx(OTHER[0], abs=1e-3)
    flight.until_phase(Phase.DONE, max_s=120.0)
    assert flight.records[-1].out.progress.progress_fraction == 1.0


def test_new_version_with_the_same_path_continues_the_current_segment() -> None:
    flight = flight_in_coverage(_m(v_max=3.0))
    flight.run_for(6.0)
    here = flight.records[-1].out.progress
    out = flight.mission(_m(version=2, v_max=6.0))
    assert out.acks[0].result is AckResult.ACCEPTED
    assert out.phase is Phase.COVERAGE
    assert out.progress.segment_index == here.segment_index
    assert out.progress.distance_along_m == pytest.approx(here.distance_along_m, abs=0.2)
    start = len(flight.records)
    flight.run(lambda o: o.progress.segment_index > here.segment_index, max_s=60.0)
    speeds = [math.hypot(*o.reference.velocity_ned_m_s[:2]) for _, o in flight.references(start)]  # type: ignore[union-attr]
    assert 3.5 < max(speeds) <= 6.0 + 1e-9  # the faster limit is flown
    flight.until_phase(Phase.DONE, max_s=120.0)


def test_change_limits_command_mid_segment_keeps_segment_and_version() -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(5.0)
    here = flight.records[-1].out.progress
    limits = MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0)
    switch_at = len(flight.records) - 1
    out = flight.command(CommandKind.CHANGE_LIMITS, "lim-1", limits)
    assert out.acks[0].result is AckResult.ACCEPTED
    assert out.phase is Phase.COVERAGE and out.progress.mission_version == 1
    assert out.progress.segment_index == here.segment_index
    flight.run_for(8.0)  # long enough to slow down from 5 m/s at 1 m/s^2
    assert math.hypot(*flight.vehicle.velocity_ned_m_s[:2]) <= 2.0 + 1e-6
    # Slowing down from above the new limit uses the old state as its bound: still smooth.
    _assert_smooth(flight, switch_at, v_max=5.0, a_max=3.0)
    persisted = flight.executor.persisted()
    assert persisted is not None and persisted.limits == limits
    flight.until_phase(Phase.DONE, max_s=300.0)


def test_a_mission_that_cannot_be_flown_is_refused_and_nothing_changes() -> None:
    flight = flight_in_coverage(_m())
    far = _m([(30_000.0, 0.0), (30_050.0, 0.0)], version=2)
    out = flight.mission(far)
    assert out.acks[0].result is AckResult.REFUSED
    assert "km from the vehicle's origin" in (out.acks[0].error or "")
    assert out.phase is Phase.COVERAGE and flight.executor.mission_version == 1
    # A refused version is not remembered: once fixed, the same version is accepted.
    fixed = _m(OTHER, version=2)
    assert flight.mission(fixed).acks[0].result is AckResult.ACCEPTED


def test_turning_point_outside_the_fence_is_refused_naming_it() -> None:
    flight = zigzag_flight()
    fence = [(0.0, -5.0), (50.0, -5.0), (50.0, 20.0), (0.0, 20.0)]
    out = flight.mission(_m(fence_ne=fence, fence_margin_m=1.0))  # ZIGZAG reaches north 60
    ack = out.acks[0]
    assert ack.result is AckResult.REFUSED
    assert "turning point 1" in (ack.error or "") and "outside the fence" in (ack.error or "")
    assert out.phase is Phase.IDLE


def test_another_mission_id_replaces_the_current_one() -> None:
    flight = flight_in_coverage(_m())
    out = flight.mission(_m(OTHER, mission_id="m-2"))
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.TRANSIT
    assert flight.executor.mission_id == "m-2"
    # The first mission, sent again late, is a duplicate of what was accepted: not re-flown.
    late = flight.mission(_m())
    assert late.acks[0].result is AckResult.DUPLICATE
    assert flight.executor.mission_id == "m-2"


def test_new_version_while_paused_stays_paused_and_resume_flies_it() -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(3.0)
    flight.command(CommandKind.PAUSE, "p")
    flight.run_for(4.0)
    out = flight.mission(_m(OTHER, version=2))
    assert out.acks[0].result is AckResult.ACCEPTED and out.phase is Phase.PAUSED
    out = flight.command(CommandKind.RESUME, "r")
    assert out.phase is Phase.TRANSIT
    flight.until_phase(Phase.COVERAGE, max_s=60.0)
    assert flight.vehicle.position_ned_m[:2] == pytest.approx(OTHER[0], abs=1e-3)


def test_new_mission_after_done_starts_from_the_hover() -> None:
    flight = flight_in_coverage(_m([(10.0, 0.0), (30.0, 0.0)], kinds=["line"]))
    flight.until_phase(Phase.DONE, max_s=60.0)
    assert flight.vehicle.in_air  # end behaviour hold
    out = flight.mission(_m(OTHER, mission_id="m-2"))
    assert out.acks[0].result is AckResult.ACCEPTED
    assert out.phase is Phase.TRANSIT and out.reference is not None
    assert [r.kind.value for r in out.requests] == ["start_offboard"]
    flight.until_phase(Phase.DONE, max_s=120.0)


def test_a_switch_that_fails_half_way_leaves_the_old_mission_flying(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    flight = flight_in_coverage(_m())
    flight.run_for(3.0)
    before = flight.records[-1].out

    def refuse(**_: Any) -> Any:
        raise TrajectoryError("no feasible move (injected)")

    monkeypatch.setattr(Leg, "from_state", refuse)
    out = flight.mission(_m(OTHER, version=2))
    assert out.acks[0].result is AckResult.ERROR and "injected" in (out.acks[0].error or "")
    assert out.phase is Phase.COVERAGE and out.events == () and out.requests == ()
    assert flight.executor.mission_version == 1
    limits = MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0)
    refused = flight.command(CommandKind.CHANGE_LIMITS, "lim", limits)
    assert refused.acks[0].result is AckResult.REFUSED
    assert flight.executor.plan is not None and flight.executor.plan.limits.v_max_m_s == 5.0
    monkeypatch.undo()
    # The old mission goes on exactly as before, and v2 can still be sent.
    after = flight.step()
    assert after.progress.segment_index == before.progress.segment_index
    assert out.reference is not None and after.reference is not None
    assert math.dist(out.reference.position_ned_m, after.reference.position_ned_m) <= 5.0 * DT
    assert flight.mission(_m(OTHER, version=2)).acks[0].result is AckResult.ACCEPTED
