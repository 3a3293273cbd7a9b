"""The ground station ends a flight exactly where the real executor says the mission is over.

The executor (through the harness's perfect vehicle) flies a mission to completion, and aborts
others in flight and before take-off; the station's rules (:func:`ground_web.hub.flight_end`,
:func:`ground_web.hub.event_ends_flight`) are applied to every phase and event code it emits.
"""

from __future__ import annotations

import pytest

from ground_web.flight_rules import event_ends_flight, flight_end
from onboard_daemon.core.executor import EVENT_CODES
from shared.messages import MISSION_COMPLETED, CommandKind, Phase
from tests.support.executor_harness import (
    Flight,
    flight_in_coverage,
    zigzag_flight,
    zigzag_mission,
)


def _first_end(flight: Flight) -> tuple[int, str] | None:
    """(record index, reason) where the station's rules first end the flight, if anywhere."""
    active_seen = False
    for n, record in enumerate(flight.records):
        out = record.out
        for event in out.events:
            if event_ends_flight(event.code):
                return n, event.code
        reason = flight_end(out.phase, resumable=flight.executor.resumable, active_seen=active_seen)
        if reason is not None:
            return n, reason
        active_seen = active_seen or out.phase is not Phase.IDLE
    return None


def test_a_completed_mission_ends_the_flight_at_its_completion_event() -> None:
    flight = flight_in_coverage(zigzag_mission())
    flight.until_phase(Phase.DONE, max_s=600.0)
    end = _first_end(flight)
    assert end is not None
    n, reason = end
    assert reason == MISSION_COMPLETED
    assert flight.records[n].out.mission_completed
    # Nothing before it ended the flight: every earlier phase is one the station lets fly on.
    phases_before = {r.out.phase for r in flight.records[:n]}
    assert Phase.DONE not in phases_before


def test_an_abort_in_flight_ends_the_flight_when_the_phase_is_done() -> None:
    flight = flight_in_coverage(zigzag_mission())
    flight.run_for(2.0)
    flight.command(CommandKind.ABORT, "c-abort")
    flight.run_for(1.0)
    end = _first_end(flight)
    assert end is not None
    n, reason = end
    assert reason == Phase.DONE.value
    assert flight.records[n].out.phase is Phase.DONE
    assert MISSION_COMPLETED not in flight.event_codes()


def test_an_abort_before_take_off_ends_the_flight_at_idle() -> None:
    flight = zigzag_flight()
    flight.mission(zigzag_mission(start_behaviour="wait_for_pilot"))
    flight.run_for(1.0)
    assert flight.executor.phase is Phase.WAITING_FOR_PILOT
    assert _first_end(flight) is None
    flight.command(CommandKind.ABORT, "c-abort")
    flight.run_for(0.5)
    end = _first_end(flight)
    assert end is not None and end[1] == "aborted before take-off"


@pytest.mark.parametrize("phase", list(Phase), ids=str)
def test_only_done_and_an_abandoned_idle_end_a_flight(phase: Phase) -> None:
    ends = flight_end(phase.value, resumable=False, active_seen=True)
    assert (ends is not None) == (phase in (Phase.DONE, Phase.IDLE))
    # A resumable mission never ends in idle (a restarted daemon, a landing mid-mission).
    assert (flight_end(phase.value, resumable=True, active_seen=True) is not None) == (
        phase is Phase.DONE
    )


def test_the_executor_codes_that_end_a_flight_are_the_completion_alone() -> None:
    assert [code for code in EVENT_CODES if event_ends_flight(code)] == [MISSION_COMPLETED]
    # Old spellings a daemon never sends are not matched any more.
    assert not any(event_ends_flight(c) for c in ("mission_aborted", "mission.done", "Done"))
