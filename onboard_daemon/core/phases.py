"""Executor phases and the table of legal transitions between them.

The executor changes phase only through :func:`next_phase`, so a transition missing from
:data:`TRANSITIONS` is a bug that raises :class:`IllegalTransitionError` naming the phase and the
trigger, instead of silently flying something unplanned.

::

    idle ─mission─▶ waiting_for_pilot ─pilot's offboard─▶ transit ─arrived─▶ coverage
      │                                                    ▲                        │ last segment
      └─mission─▶ arming ─armed─▶ taking_off ─at altitude──┘                        ▼
                                                       done ◀─ ending (hold / land / return)
    paused ◀──pause── transit / coverage ──resume──▶ (same leg)
    transit (home leg) ◀─sortie end─ transit / coverage / paused; arrived: ending (land) -> idle
    pilot_control ◀── any phase that commands, when the mode leaves offboard
    failsafe_hold ◀── fence breach, link loss (hold), offboard refused, arm/takeoff timeout
"""

from __future__ import annotations

from enum import StrEnum

# The phases are wire-visible (telemetry), so the message module defines them.
from shared.messages import Phase

__all__ = [
    "AIRBORNE_COMMANDING",
    "TRANSITIONS",
    "ExecutorError",
    "IllegalTransitionError",
    "Phase",
    "Trigger",
    "next_phase",
]


class ExecutorError(Exception):
    """The executor was driven into a state it does not define (a bug, never bad input)."""


class IllegalTransitionError(ExecutorError):
    """A trigger arrived in a phase that has no transition for it."""

    def __init__(self, phase: Phase, trigger: Trigger) -> None:
        super().__init__(f"no transition from phase {phase.value!r} on {trigger.value!r}")
        self.phase = phase
        self.trigger = trigger


class Trigger(StrEnum):
    """Why the phase changes."""

    MISSION = "mission"  # a mission with another path was accepted in flight
    REPLAN = "replan"  # the same path with other limits or altitude
    REJOIN = "rejoin"  # the same path, stop-free: back to where it is joined at speed
    ARM = "arm"  # start: arm and take off
    WAIT_FOR_PILOT = "wait_for_pilot"  # start: wait for the pilot's takeoff
    ARMED = "armed"
    DISARMED = "disarmed"  # PX4 disarmed on the ground before it took off: arm again
    AT_ALTITUDE = "at_altitude"
    OFFBOARD = "offboard"  # offboard control begins (pilot switch or own request)
    ARRIVED = "arrived"  # transit reached the first point to fly
    FINISHED = "finished"  # last segment flown / end action complete
    PAUSE = "pause"
    RESUME = "resume"  # fly to the point where the mission continues
    CONTINUE = "continue"  # resume a paused segment from the hold point, on the line
    ABORT = "abort"
    END_ACTION = "end_action"  # hold / land / return requested (end of mission, command, battery)
    LANDED = "landed"  # on the ground with the mission unfinished
    PILOT = "pilot"  # the pilot took over
    FAILSAFE = "failsafe"
    TIMEOUT = "timeout"
    DISCARD = "discard"  # a stored mission was dropped on the ground
    SORTIE_END = "sortie_end"  # a battery sortie ends: fly home to land


P, T = Phase, Trigger

TRANSITIONS: dict[tuple[Phase, Trigger], Phase] = {}
for _start in (P.IDLE, P.DONE, P.ENDING):  # a mission (or resume) starts from these
    TRANSITIONS[(_start, T.WAIT_FOR_PILOT)] = P.WAITING_FOR_PILOT
    TRANSITIONS[(_start, T.ARM)] = P.ARMING
    TRANSITIONS[(_start, T.OFFBOARD)] = P.TRANSIT
for _flying in (P.TRANSIT, P.COVERAGE, P.PAUSED):
    TRANSITIONS[(_flying, T.ABORT)] = P.DONE
    TRANSITIONS[(_flying, T.END_ACTION)] = P.ENDING
    TRANSITIONS[(_flying, T.PILOT)] = P.PILOT_CONTROL
    TRANSITIONS[(_flying, T.FAILSAFE)] = P.FAILSAFE_HOLD
    TRANSITIONS[(_flying, T.SORTIE_END)] = P.TRANSIT
for _held in (P.PILOT_CONTROL, P.FAILSAFE_HOLD, P.ENDING):
    TRANSITIONS[(_held, T.LANDED)] = P.IDLE  # the mission can still be resumed
    TRANSITIONS[(_held, T.FINISHED)] = P.DONE
TRANSITIONS.update(
    {
        (P.IDLE, T.DISCARD): P.IDLE,
        (P.WAITING_FOR_PILOT, T.OFFBOARD): P.TRANSIT,
        (P.WAITING_FOR_PILOT, T.ABORT): P.IDLE,
        (P.ARMING, T.ARMED): P.TAKING_OFF,
        (P.ARMING, T.TIMEOUT): P.IDLE,
        (P.ARMING, T.ABORT): P.IDLE,
        (P.TAKING_OFF, T.AT_ALTITUDE): P.TRANSIT,
        (P.TAKING_OFF, T.DISARMED): P.ARMING,
        (P.TAKING_OFF, T.ABORT): P.DONE,
        (P.TAKING_OFF, T.PILOT): P.PILOT_CONTROL,
        (P.TAKING_OFF, T.END_ACTION): P.ENDING,
        (P.TAKING_OFF, T.FAILSAFE): P.FAILSAFE_HOLD,
        (P.TRANSIT, T.PAUSE): P.PAUSED,
        (P.COVERAGE, T.PAUSE): P.PAUSED,
        (P.TRANSIT, T.ARRIVED): P.COVERAGE,
        (P.TRANSIT, T.MISSION): P.TRANSIT,
        (P.TRANSIT, T.REPLAN): P.TRANSIT,
        (P.COVERAGE, T.MISSION): P.TRANSIT,
        (P.COVERAGE, T.REPLAN): P.COVERAGE,
        (P.COVERAGE, T.REJOIN): P.TRANSIT,
        (P.COVERAGE, T.FINISHED): P.ENDING,
        (P.PAUSED, T.MISSION): P.PAUSED,
        (P.PAUSED, T.CONTINUE): P.COVERAGE,
        (P.PAUSED, T.RESUME): P.TRANSIT,
        (P.ENDING, T.END_ACTION): P.ENDING,
        (P.ENDING, T.PILOT): P.PILOT_CONTROL,
        (P.PILOT_CONTROL, T.RESUME): P.TRANSIT,
        (P.PILOT_CONTROL, T.ABORT): P.DONE,
        (P.FAILSAFE_HOLD, T.RESUME): P.TRANSIT,
        (P.FAILSAFE_HOLD, T.ABORT): P.DONE,
        (P.FAILSAFE_HOLD, T.END_ACTION): P.ENDING,
        (P.FAILSAFE_HOLD, T.PILOT): P.PILOT_CONTROL,
    }
)
del P, T, _start, _flying, _held

AIRBORNE_COMMANDING = frozenset({Phase.TRANSIT, Phase.COVERAGE, Phase.PAUSED})
"""Phases in which the executor streams the references that fly the vehicle in offboard mode."""


def next_phase(phase: Phase, trigger: Trigger) -> Phase:
    """The phase after ``trigger`` in ``phase``.

    Raises
    ------
    IllegalTransitionError
        The table has no such transition.

    Examples
    --------
    >>> next_phase(Phase.COVERAGE, Trigger.PAUSE)
    <Phase.PAUSED: 'paused'>
    >>> next_phase(Phase.IDLE, Trigger.PAUSE)
    Traceback (most recent call last):
    ...
    onboard_daemon.core.phases.IllegalTransitionError: no transition from phase 'idle' on 'pause'
    """
    try:
        return TRANSITIONS[(phase, trigger)]
    except KeyError:
        raise IllegalTransitionError(phase, trigger) from None
