"""The operator's commands to the mission executor: pause, resume, abort, land, return, limits.

:class:`ExecutorCommands` runs one command and says why it was refused (None: it was run); the
executor's ``handle_command`` acknowledges it. A command that makes no sense in the current phase
is refused with the phase named, and changes nothing.
"""

from __future__ import annotations

import math

from onboard_daemon.core.executor_io import RequestKind, VehicleSnapshot
from onboard_daemon.core.executor_sorties import ExecutorSorties
from onboard_daemon.core.legs import LegKind, brake_target
from onboard_daemon.core.mission import MissionError, limits_from_message
from onboard_daemon.core.phases import AIRBORNE_COMMANDING, Phase, Trigger
from onboard_daemon.core.progress import ResumePoint
from shared.messages import Command, CommandKind, EndBehaviour, SegmentKind
from shared.trajectory import Limits, LineSegment, TrajectoryError, stopping_distance_m

__all__ = ["ExecutorCommands"]


class ExecutorCommands(ExecutorSorties):
    """Runs the operator's commands (see :mod:`executor_commands`)."""

    # --- commands --------------------------------------------------------------------------

    def _run_command(self, command: Command, vehicle: VehicleSnapshot) -> str | None:
        """Run the command; the refusal reason, or None if it was accepted."""
        kind, phase = command.kind, self._phase
        here = f"in phase {phase.value}"
        if kind is CommandKind.PAUSE:
            if phase not in (Phase.TRANSIT, Phase.COVERAGE):
                return f"cannot pause {here}: nothing is being flown"
            self._pause(f"pause command {command.command_id}")
            return None
        if kind is CommandKind.RESUME:
            return self._resume_command(command, vehicle)
        if kind is CommandKind.ABORT:
            return self._abort(command, vehicle)
        if kind in (CommandKind.LAND, CommandKind.RETURN):
            action = EndBehaviour.LAND if kind is CommandKind.LAND else EndBehaviour.RETURN
            if phase in (Phase.PILOT_CONTROL, Phase.WAITING_FOR_PILOT):
                return f"cannot {kind.value} {here}: the pilot has control"
            if not vehicle.in_air:
                return f"cannot {kind.value} {here}: the vehicle is not in the air"
            if phase not in AIRBORNE_COMMANDING | {
                Phase.TAKING_OFF,
                Phase.FAILSAFE_HOLD,
                Phase.ENDING,
                Phase.DONE,
                Phase.IDLE,
            }:
                return f"cannot {kind.value} {here}"
            if phase in (Phase.DONE, Phase.IDLE):
                # After a mission (hovering in hold), land / return still make sense.
                self._request(RequestKind(action.value), f"{kind.value} command")
                return None
            self._end_with(action, f"{kind.value} command {command.command_id}")
            return None
        # change_limits
        assert command.limits is not None
        return self._change_limits(limits_from_message(command.limits), command, vehicle)

    def _command_text(self, command: Command) -> str:
        extra = ""
        if command.limits is not None:
            limits = command.limits
            extra = f" (v_max {limits.v_max_m_s:g} m/s, a_max {limits.a_max_m_s2:g} m/s^2)"
        return f"{command.kind.value} command {command.command_id} accepted{extra}"

    def _resume_command(self, command: Command, vehicle: VehicleSnapshot) -> str | None:
        phase, plan = self._phase, self._plan
        here = f"in phase {phase.value}"
        if phase is Phase.PAUSED:
            self._resume_from_pause(f"resume command {command.command_id}")
            return None
        if phase in (Phase.PILOT_CONTROL, Phase.FAILSAFE_HOLD):
            if plan is None or not self._resumable:
                return f"cannot resume {here}: no unfinished mission"
            if not vehicle.flying:
                return f"cannot resume {here}: the vehicle is not flying"
            refusal = self._start_refusal(plan, vehicle)
            if refusal is not None:
                return f"cannot resume {here}: {refusal}"
            self._start_transit(vehicle, Trigger.RESUME, f"resume command {command.command_id}")
            return None
        if phase is Phase.IDLE and plan is not None and self._resumable:
            refusal = self._start_refusal(plan, vehicle) or self._energy_refusal(plan, vehicle)
            if refusal is not None:
                return f"cannot resume {here}: {refusal}"
            self._restored_waiting = False
            self._start_mission(vehicle, f"resume command {command.command_id}")
            return None
        return f"cannot resume {here}: nothing is paused or interrupted"

    def _abort(self, command: Command, vehicle: VehicleSnapshot) -> str | None:
        phase = self._phase
        reason = f"abort command {command.command_id}"
        if self._abort_run(phase, reason):
            self._returning = False  # an aborted mission has no sortie to end
            return None
        return f"cannot abort in phase {phase.value}: no mission is in progress"

    def _abort_run(self, phase: Phase, reason: str) -> bool:
        if phase in AIRBORNE_COMMANDING or phase in (Phase.TAKING_OFF, Phase.FAILSAFE_HOLD):
            if phase is not Phase.FAILSAFE_HOLD:
                self._request(RequestKind.HOLD, reason)
            self._leg = None
            self._resumable = False
            self._go(Trigger.ABORT, reason)
            return True
        if phase in (Phase.ARMING, Phase.WAITING_FOR_PILOT, Phase.PILOT_CONTROL):
            self._resumable = False
            self._go(Trigger.ABORT, reason)
            return True
        if phase is Phase.IDLE and self._plan is not None and self._resumable:
            self._resumable = False
            self._restored_waiting = False
            self._go(Trigger.DISCARD, f"{reason}: stored mission discarded")
            return True
        return False

    def _change_limits(
        self, limits: Limits, command: Command, vehicle: VehicleSnapshot
    ) -> str | None:
        plan = self._plan
        if plan is None:
            return f"cannot change limits in phase {self._phase.value}: no mission"
        try:
            new_plan = plan.with_limits(limits, self._prepared)
        except MissionError as exc:
            return f"cannot change limits: {exc}"
        reason = f"limits changed by command {command.command_id}"
        try:
            self._replan_same_path(new_plan, reason, limits)
        except (TrajectoryError, MissionError) as exc:
            return f"cannot change limits: {exc}"
        return None

    # --- pause / resume --------------------------------------------------------------------

    def _pause(self, reason: str) -> None:
        plan, leg = self._plan, self._leg
        assert plan is not None and leg is not None
        state = self._commanded_state()
        if leg.kind is LegKind.SEGMENT:
            # Brake along the segment: rest-to-rest segments and stop-free lines are straight (a
            # stop-free turn brakes straight ahead).
            straight = plan.flight is None or plan.kinds[leg.segment_index] is SegmentKind.LINE
            along = _direction(plan.segments[leg.segment_index]) if straight else None
            target = brake_target(state, plan.limits, along)
            if plan.flight is None:
                # Stop on the line, never past its end: resume then continues the same segment.
                # (Stop-free brakes into the turn area past a line's end if need be: a stop on
                # the line would brake harder than the limits; resume joins at speed again.)
                i = leg.segment_index
                target = plan.point_at(i, plan.offset_of(i, target))
            offset = 0.0
        else:
            target = brake_target(state, plan.limits)
            offset = leg.offset_m
        vz = state.velocity_ned_m_s[2]
        a_z = self.config.vertical_limits.a_max_m_s2
        stop_down = state.position_ned_m[2] + math.copysign(stopping_distance_m(abs(vz), a_z), vz)
        self._paused_kind = leg.kind
        self._leg = self._leg_from_state(
            plan,
            LegKind.BRAKE,
            leg.segment_index,
            offset,
            state,
            target_xy_m=target,
            target_down_m=stop_down,
        )
        self._pending.persist = True
        self._go(Trigger.PAUSE, reason)

    def _resume_from_pause(self, reason: str) -> None:
        plan, leg = self._plan, self._leg
        assert plan is not None and leg is not None
        state = self._commanded_state()
        i = leg.segment_index
        if self._paused_kind is LegKind.HOME:
            self._leg = self._home_leg(plan, state, self._resume)
            self._go(Trigger.RESUME, reason)
        elif self._paused_kind is LegKind.SEGMENT and plan.flight is not None:
            # Stop-free: wait behind the next unflown place and run up to join the path at speed.
            self._leg = self._transit_leg(plan, state, self._current_resume_point())
            self._go(Trigger.RESUME, reason)
        elif self._paused_kind is LegKind.SEGMENT and i < plan.segment_count:
            self._leg = self._segment_from_state(plan, i, state)
            self._arm_fence(True)
            self._go(Trigger.CONTINUE, reason)
        else:
            target = (
                ResumePoint(i, leg.offset_m)
                if self._paused_kind is LegKind.TRANSIT
                else self._resume
            )
            self._leg = self._transit_leg(plan, state, target)
            self._go(Trigger.RESUME, reason)


def _direction(segment: LineSegment) -> tuple[float, float] | None:
    """The unit vector from a segment's start to its end (None for a zero-length one)."""
    if segment.length_m <= 0.0:
        return None
    (x0, y0), (x1, y1) = segment.start_xy_m, segment.end_xy_m
    return ((x1 - x0) / segment.length_m, (y1 - y0) / segment.length_m)
