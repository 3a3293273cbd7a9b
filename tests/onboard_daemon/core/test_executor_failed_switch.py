"""A mission switch or limits change that fails leaves the executor exactly as it was.

The executor plans the new state in full before it assigns any of it, so a refused or failed
attempt changes nothing and says nothing but its ack. Each scenario flies two identical flights,
sends the failing attempt to one of them, and checks that both then fly the same, output for
output, to the end of the mission.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pytest

from onboard_daemon.core.executor import ExecutorOutput, MissionExecutor
from onboard_daemon.core.legs import Leg
from onboard_daemon.core.phases import Phase
from shared.messages import AckResult, Command, CommandKind, Mission, MissionLimits
from shared.trajectory import TrajectoryError
from tests.support.executor_harness import (
    ZIGZAG,
    Flight,
    fly_to_coverage,
    mission_from_ned,
    zigzag_flight,
)

FENCE = [(5.0, -5.0), (65.0, -5.0), (65.0, 17.0), (5.0, 17.0)]
OTHER = [(20.0, 30.0), (70.0, 30.0), (70.0, 36.0), (20.0, 36.0)]
#: Braking from cruise at this deceleration needs ~68 m: past the line's end and the fence.
GENTLE = MissionLimits(v_max_m_s=5.0, a_max_m_s2=0.3)


def _mission(points: list[tuple[float, float]] = ZIGZAG, **kw: Any) -> Mission:
    kw.setdefault("start_behaviour", "arm_and_takeoff")
    kw.setdefault("fence_ne", FENCE)
    return mission_from_ned(points, **kw)


# --- where the vehicle is when the attempt arrives -------------------------------------


def _cruising_on_a_line(flight: Flight) -> None:
    fly_to_coverage(flight, _mission())
    flight.run(lambda o: o.progress.distance_along_m > 25.0, max_s=30.0)


def _in_transit(flight: Flight) -> None:
    flight.mission(_mission())
    flight.until_phase(Phase.TRANSIT, max_s=60.0)
    flight.run_for(1.0)


def _hovering_after_done(flight: Flight) -> None:
    fly_to_coverage(flight, _mission(ZIGZAG[:2], kinds=["line"]))
    flight.until_phase(Phase.DONE, max_s=60.0)
    flight.run_for(0.5)


# --- the attempts (straight to the executor: the vehicle must not see their output) ------


def _new_path(flight: Flight) -> ExecutorOutput:
    mission = _mission(OTHER, mission_id="m-2", fence_ne=None)
    return flight.executor.handle_mission(mission, flight.t_s, flight.vehicle.snapshot(flight.t_s))


def _same_path_gentler(flight: Flight) -> ExecutorOutput:
    mission = _mission(version=2, a_max=GENTLE.a_max_m_s2)
    return flight.executor.handle_mission(mission, flight.t_s, flight.vehicle.snapshot(flight.t_s))


def _gentler_limits(flight: Flight) -> ExecutorOutput:
    command = Command(command_id="gentle", kind=CommandKind.CHANGE_LIMITS, limits=GENTLE)
    return flight.executor.handle_command(command, flight.t_s, flight.vehicle.snapshot(flight.t_s))


def _refuse(**_: Any) -> Leg:
    raise TrajectoryError("no feasible move (injected)")


def _observable(executor: MissionExecutor) -> tuple[object, ...]:
    return (
        executor.phase,
        executor.mission_id,
        executor.mission_version,
        executor.resumable,
        executor.persisted(),  # the resume point: where the leg is now
    )


@dataclass(frozen=True)
class Case:
    """Where the vehicle is, what is sent, whether planning a leg fails, and the ack expected."""

    prepare: Callable[[Flight], None]
    attempt: Callable[[Flight], ExecutorOutput]
    inject: bool  # every leg planned during the attempt raises TrajectoryError
    result: AckResult
    needle: str  # in the ack's error


CASES = {
    "mission-in-coverage": Case(_cruising_on_a_line, _new_path, True, AckResult.ERROR, "cannot"),
    "mission-in-transit": Case(_in_transit, _new_path, True, AckResult.ERROR, "cannot"),
    "mission-from-the-hover": Case(
        _hovering_after_done, _new_path, True, AckResult.ERROR, "cannot"
    ),
    "same-path-mission-past-the-fence": Case(
        _cruising_on_a_line, _same_path_gentler, False, AckResult.REFUSED, "fence margin"
    ),
    "limits-past-the-fence": Case(
        _cruising_on_a_line, _gentler_limits, False, AckResult.REFUSED, "fence margin"
    ),
    "limits-in-coverage": Case(
        _cruising_on_a_line, _gentler_limits, True, AckResult.REFUSED, "injected"
    ),
    "limits-in-transit": Case(_in_transit, _gentler_limits, True, AckResult.REFUSED, "injected"),
}


@pytest.mark.parametrize("case", CASES.values(), ids=CASES.keys())
def test_a_failed_attempt_changes_nothing_and_emits_nothing(
    case: Case, monkeypatch: pytest.MonkeyPatch
) -> None:
    flight, twin = zigzag_flight(), zigzag_flight()
    case.prepare(flight)
    case.prepare(twin)
    executor, last = flight.executor, flight.records[-1].out
    before, plan = _observable(executor), executor.plan
    if case.inject:
        monkeypatch.setattr(Leg, "from_state", _refuse)
    out = case.attempt(flight)
    monkeypatch.undo()

    (ack,) = out.acks
    assert ack.result is case.result and case.needle in (ack.error or ""), ack
    assert out.events == () and out.requests == ()
    assert out.persist is None and not out.reset_tracker and not out.mission_completed
    assert out.phase is last.phase and out.reference == last.reference
    assert _observable(executor) == before and executor.plan is plan
    # Flown on, the two flights stay the same: nothing of the attempt was left behind.
    for _ in range(50):
        assert flight.step() == twin.step()
    while twin.executor.phase is not Phase.DONE:
        assert twin.t_s < 300.0, twin.executor.phase
        assert flight.step() == twin.step()
    assert flight.vehicle == twin.vehicle
