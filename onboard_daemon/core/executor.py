"""The mission executor: a pure state machine from missions, commands and vehicle state to
setpoints.

No clock, no I/O: every call gets ``now_s`` (one monotonic clock, the one the trajectories are
timed by) and a :class:`VehicleSnapshot`, and returns an :class:`ExecutorOutput`. The control-loop
adapter drives it like this::

    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1"))
    out = executor.restore(persisted, now_s, vehicle)      # optional, after a restart
    out = executor.handle_mission(mission_body, now_s, vehicle)   # a Mission from the link
    out = executor.handle_command(command_body, now_s, vehicle)   # a Command from the link
    out = executor.tick(now_s, vehicle)                    # every control period (50 Hz)

and for every output, in this order:

1. ``reference`` (a :class:`~onboard_daemon.core.tracker.Reference`, NED, altitude included):
   feed it to the tracker and send the acceleration setpoint. ``None``: send nothing (the
   vehicle is on the ground, in a PX4 mode, or the pilot has it). If ``reset_tracker`` is set,
   call ``tracker.reset(keep_disturbance=False)`` first: the setpoints were not being flown.
2. ``requests``: one-shot actions (arm, takeoff, start offboard, hold, land, return), in order.
   ``start_offboard`` always comes with a reference, so a setpoint is set before offboard starts.
3. ``acks`` and ``events``: wrap them in envelopes for the ground (an ack's ``ack_of`` is the
   seq of the envelope that carried the mission or command).
4. ``persist``: if not None, store ``persist.to_dicts()`` atomically.

``phase`` and ``progress`` feed hello and telemetry.

Phases (see :mod:`onboard_daemon.core.phases` for the table)::

    idle -> arming -> taking_off -> transit -> coverage -> ending -> done      (arm_and_takeoff)
    idle -> waiting_for_pilot ------> transit -> coverage -> ending -> done    (wait_for_pilot)
    transit / coverage -> paused -> (resume) the same leg
    any phase that commands -> pilot_control   (a manual mode: stop, never fight the pilot)
    -> failsafe_hold   (fence breach, link loss with the hold policy, offboard refused: a hold is
                        requested; PX4 left offboard by itself: its mode stands, nothing requested)

Who flies in each mode is :attr:`~onboard_daemon.core.flight_modes.FlightMode.authority`: a pilot
mode (manual, altctl, posctl, acro, stabilized, rattitude) is handed over and never answered with
a request, also while offboard is pending (a switch to another pilot mode hands over at once; the
pilot's switch keeping its mode hands over when offboard times out).

Missions. The same (id, version) again is acknowledged ``duplicate`` and changes nothing; an older
version of the current id is ``refused``; a newer version (or another id) replaces the plan. In
flight the switch is smooth: a moving-start trajectory from the commanded state. If the new
version has the same turning points (only limits, altitude, fence, behaviours changed), the current
segment continues from where the vehicle is; otherwise the vehicle flies to the new path's start,
turning point 0 (the ground station orders a re-planned path from the vehicle's position, so that
is its nearest start). Commands that make no sense in the current phase are refused with the
phase named. A mission restored after a restart is reported in phase idle and flown only after a
``resume`` command, from the stored progress.

Time. Timeouts run on the wall time passed to :meth:`MissionExecutor.tick`; legs (and so the
reference, progress and ETA) run on ``reference_clock``
(:class:`onboard_daemon.core.timescale.ReferenceClock`), which equals the wall time unless the
control loop slows the reference for a vehicle that cannot follow it.

Event codes (:data:`EVENT_CODES`; ``phase.<phase>`` and ``command.<kind>`` besides): a person reads
the text, a program switches on the code.
"""

from __future__ import annotations

import dataclasses
import math
from collections import OrderedDict
from dataclasses import dataclass, field, replace

from onboard_daemon.core.executor_io import (
    ZERO3,
    ExecutorConfig,
    ExecutorOutput,
    RequestKind,
    VehicleRequest,
    VehicleSnapshot,
)
from onboard_daemon.core.flight_modes import FlightMode
from onboard_daemon.core.legs import Leg, LegKind, LegState, Vec3, brake_target
from onboard_daemon.core.mission import MissionError, MissionPlan, limits_from_message
from onboard_daemon.core.offboard import Offboard, OffboardState
from onboard_daemon.core.persist import PersistedMission
from onboard_daemon.core.phases import AIRBORNE_COMMANDING, Phase, Trigger, next_phase
from onboard_daemon.core.progress import ResumePoint, advance_flown, earlier, measure_progress
from onboard_daemon.core.safety import (
    EstimateSample,
    FailsafePolicy,
    Guard,
    GuardTrip,
    Latches,
    MissionArea,
    check_estimate,
    check_flight,
    check_mission_start,
    failsafe_due,
)
from onboard_daemon.core.timescale import ReferenceClock
from onboard_daemon.core.tracker import Reference
from shared.messages import (
    MISSION_COMPLETED,
    Ack,
    AckOf,
    AckResult,
    Command,
    CommandKind,
    EndBehaviour,
    Event,
    EventLevel,
    Mission,
    MissionLimits,
    StartBehaviour,
    clip_text,
)
from shared.trajectory import Limits, TrajectoryError, stopping_distance_m

__all__ = [
    "EVENT_CODES",
    "ExecutorConfig",
    "ExecutorOutput",
    "MissionExecutor",
    "RequestKind",
    "VehicleRequest",
    "VehicleSnapshot",
]


EVENT_CODES: dict[str, str] = {
    MISSION_COMPLETED: "the last segment was flown; the end action follows",
    "mission.restored": "a stored mission was loaded after a restart; it waits for resume",
    "mission.restore_failed": "a stored mission could not be used from this origin",
    "mission.loaded": "a mission arrived while a restored one waits; it waits too",
    "mission.replaced": "a mission arrived in a phase that flies it later (arming, held...)",
    "mission.replanned": "the same path with other limits or altitude, not flying",
    "pilot.takeover": "a manual mode: the executor stopped commanding",
    "offboard.lost": "PX4 left offboard by itself; its mode stands",
    "offboard.refused": "offboard was requested but not entered in time",
    "fence.breach": "the measured position left fence + margin + tolerance: hold",
    "fence.reference": "a reference would have left fence + margin: hold",
    "battery.low": "the battery fell below the threshold: the configured action",
    "link.lost": "the ground link went down",
    "link.restored": "the ground link is back",
    "link.lost_hold": "the link stayed down for the timeout: hold",
    "link.lost_return": "the link stayed down for the timeout: return",
    "arm.timeout": "the vehicle did not arm in time",
    "takeoff.timeout": "the takeoff did not reach the mission altitude in time",
    Guard.NON_FINITE.value: "the position or velocity estimate is not finite: hold",
    Guard.ESTIMATE_JUMP.value: "the estimate jumped beyond what velocity and time explain: hold",
    Guard.FAR_FROM_MISSION.value: "the estimate is farther from the field than allowed: hold",
    Guard.OVER_SPEED.value: "the measured speed is over the limit + margin: hold",
    Guard.TRACKING_ERROR.value: "the vehicle is farther from the reference than allowed: hold",
    Guard.CEILING.value: "the measured height is over the altitude ceiling: hold",
}
"""Every event code the executor emits, with its meaning."""
_MAX_SEEN_MISSIONS = 64
_MAX_SEEN_COMMANDS = 256
#: Along a segment, the state is saved again after the vehicle has flown this far.
_SAVE_EVERY_M = 10.0


@dataclass
class _Pending:
    requests: list[VehicleRequest] = field(default_factory=list)
    acks: list[Ack] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    persist: bool = False
    reset_tracker: bool = False
    mission_completed: bool = False


class MissionExecutor:
    """Flies one mission at a time; see the module docstring."""

    def __init__(self, config: ExecutorConfig) -> None:
        self.config = config
        # The config is fixed for an executor's life, so its reactions are built once.
        self._failsafe_policy = FailsafePolicy(
            config.low_battery_fraction,
            config.low_battery_action,
            config.link_loss_action,
            config.link_loss_timeout_s,
        )
        self._phase = Phase.IDLE
        self._phase_since_s = 0.0
        self._plan: MissionPlan | None = None
        self._leg: Leg | None = None
        self._resume = ResumePoint()
        # The furthest place on the path the vehicle was measured at: resumes never start past it.
        self._flown = ResumePoint()
        self._flown_saved = ResumePoint()  # the flown place when the state was last saved
        self._resumable = False  # a mission is loaded and not finished, aborted or discarded
        self._paused_kind = LegKind.SEGMENT
        self._offboard = Offboard()
        self._takeoff_seen = False  # PX4 reported its takeoff mode since the takeoff request
        self._latches = Latches()
        self._limits_override: Limits | None = None
        self._restored_waiting = False  # a restored mission waits for the operator's resume
        self._seen_missions: OrderedDict[str, int] = OrderedDict()
        self._seen_commands: OrderedDict[str, Ack] = OrderedDict()
        self._pending = _Pending()
        self._now_s = 0.0
        self._wall_s: float | None = None
        self._last_estimate: EstimateSample | None = None
        self._area: tuple[MissionPlan, MissionArea] | None = None  # the plan's, built once
        # Legs run on the reference clock (onboard_daemon.core.timescale), timeouts on _now_s.
        self.reference_clock = ReferenceClock()
        self._leg_s = 0.0

    # --- read-only state -------------------------------------------------------------------

    @property
    def phase(self) -> Phase:
        return self._phase

    @property
    def mission_id(self) -> str | None:
        return self._plan.mission.mission_id if self._plan else None

    @property
    def resumable(self) -> bool:
        """A mission is loaded and not finished, aborted or discarded: ``resume`` continues it."""
        return self._resumable

    @property
    def mission_version(self) -> int | None:
        return self._plan.mission.version if self._plan else None

    @property
    def plan(self) -> MissionPlan | None:
        return self._plan

    def persisted(self) -> PersistedMission | None:
        """The mission and its resume point now, for periodic saving (None without a mission)."""
        if self._plan is None:
            return None
        limits = None
        if self._limits_override is not None:
            limits = MissionLimits(
                v_max_m_s=self._limits_override.v_max_m_s,
                a_max_m_s2=self._limits_override.a_max_m_s2,
            )
        return PersistedMission(
            self._plan.mission,
            self._current_resume_point(),
            self._phase.value,
            finished=not self._resumable,
            limits=limits,
        )

    # --- entry points ----------------------------------------------------------------------

    def restore(
        self, stored: PersistedMission, now_s: float, vehicle: VehicleSnapshot
    ) -> ExecutorOutput:
        """Load a mission saved before a restart; it waits in idle for a ``resume`` command."""
        self._begin(now_s, vehicle)
        limits = None if stored.limits is None else limits_from_message(stored.limits)
        try:
            plan = self._build(stored.mission, vehicle, limits)
        except MissionError as exc:
            self._event(
                EventLevel.ERROR, "mission.restore_failed", f"stored mission unusable: {exc}"
            )
            return self._finish(vehicle)
        self._plan = plan
        self._limits_override = limits
        self._remember_mission(plan.mission)
        self._resume = self._flown = self._flown_saved = stored.resume
        self._resumable = not stored.finished and stored.resume.segment_index < plan.segment_count
        # Only unfinished work waits for the operator; after a finished one a new mission flies
        # as it would have before the restart.
        self._restored_waiting = self._resumable
        state = "waiting for resume" if self._resumable else "finished"
        self._event(
            EventLevel.WARNING if self._resumable else EventLevel.INFO,
            "mission.restored",
            f"restored mission {plan.mission.mission_id} v{plan.mission.version} ({state}) at"
            f" segment {stored.resume.segment_index}/{plan.segment_count},"
            f" {stored.resume.distance_along_m:.1f} m along; was {stored.phase}",
        )
        return self._finish(vehicle)

    def handle_mission(
        self, mission: Mission, now_s: float, vehicle: VehicleSnapshot
    ) -> ExecutorOutput:
        """Accept, ignore (duplicate) or refuse one mission version."""
        self._begin(now_s, vehicle)
        seen = self._seen_missions.get(mission.mission_id)
        if seen is not None and mission.version == seen:
            self._ack_mission(mission, AckResult.DUPLICATE)
            return self._finish(vehicle)
        if seen is not None and mission.version < seen:
            self._ack_mission(
                mission,
                AckResult.REFUSED,
                f"version {mission.version} of mission {mission.mission_id} is older than"
                f" version {seen} already received",
            )
            return self._finish(vehicle)
        try:
            plan = self._build(mission, vehicle, None)
        except MissionError as exc:
            self._ack_mission(mission, AckResult.REFUSED, str(exc))
            return self._finish(vehicle)
        refusal = self._start_refusal(plan, vehicle)
        if refusal is not None:
            self._ack_mission(mission, AckResult.REFUSED, refusal)
            return self._finish(vehicle)
        try:
            self._switch_to(plan, vehicle)
        except MissionError as exc:
            self._ack_mission(mission, AckResult.REFUSED, str(exc))
            return self._finish(vehicle)
        except TrajectoryError as exc:
            self._ack_mission(mission, AckResult.ERROR, f"cannot switch to the new mission: {exc}")
            return self._finish(vehicle)
        self._remember_mission(mission)
        self._ack_mission(mission, AckResult.ACCEPTED)
        return self._finish(vehicle)

    def handle_command(
        self, command: Command, now_s: float, vehicle: VehicleSnapshot
    ) -> ExecutorOutput:
        """Execute or refuse one operator command; a repeated command_id is not run again."""
        self._begin(now_s, vehicle)
        previous = self._seen_commands.get(command.command_id)
        if previous is not None:
            result = (
                AckResult.DUPLICATE if previous.result is AckResult.ACCEPTED else previous.result
            )
            self._pending.acks.append(previous.model_copy(update={"result": result}))
            return self._finish(vehicle)
        refusal = self._run_command(command, vehicle)
        if refusal is None:
            ack = Ack(of_type=AckOf.COMMAND, ref_id=command.command_id, result=AckResult.ACCEPTED)
            self._event(
                EventLevel.INFO, f"command.{command.kind.value}", self._command_text(command)
            )
        else:
            ack = Ack(
                of_type=AckOf.COMMAND,
                ref_id=command.command_id,
                result=AckResult.REFUSED,
                error=refusal,
            )
        self._seen_commands[command.command_id] = ack
        while len(self._seen_commands) > _MAX_SEEN_COMMANDS:
            self._seen_commands.popitem(last=False)
        self._pending.acks.append(ack)
        return self._finish(vehicle)

    def tick(self, now_s: float, vehicle: VehicleSnapshot) -> ExecutorOutput:
        """Advance with time and the vehicle's state: arrivals, segment switches, guards."""
        self._begin(now_s, vehicle)
        self._watch_link(vehicle)
        sample = _sample(vehicle)
        estimate_trip = check_estimate(self._last_estimate, sample, self.config.plausibility)
        self._last_estimate = sample
        phase = self._phase
        if (
            estimate_trip is not None
            and phase in AIRBORNE_COMMANDING | {Phase.TAKING_OFF}
            and not vehicle.pilot_flying  # the pilot flies by sight: never take it from them
        ):
            self._guard_hold(estimate_trip)
        elif phase in AIRBORNE_COMMANDING:
            self._tick_commanding(vehicle)
        elif phase is Phase.WAITING_FOR_PILOT:
            if vehicle.flying and vehicle.offboard and sample.finite:
                self._start_transit(vehicle, Trigger.OFFBOARD, "the pilot switched to offboard")
        elif phase is Phase.ARMING:
            self._tick_arming(vehicle)
        elif phase is Phase.TAKING_OFF:
            self._tick_taking_off(vehicle)
        elif phase is Phase.ENDING:
            if not vehicle.in_air:
                self._landed()
        elif (
            phase in (Phase.PILOT_CONTROL, Phase.FAILSAFE_HOLD)
            and not vehicle.in_air
            and not vehicle.armed
        ):
            self._landed()
        return self._finish(vehicle)

    # --- ticking ---------------------------------------------------------------------------

    def _tick_commanding(self, vehicle: VehicleSnapshot) -> None:
        if vehicle.offboard:
            self._offboard = Offboard.confirmed()
        elif self._offboard.is_confirmed:
            if vehicle.pilot_flying:
                self._pilot_takeover(vehicle)
            else:
                # PX4 left offboard on its own (a failsafe, or the watchdog's hold): its choice of
                # mode stands, so nothing is requested.
                self._failsafe(
                    "offboard.lost",
                    f"the vehicle left offboard for mode {vehicle.flight_mode}; not commanding,"
                    " send resume to continue",
                    request_hold=False,
                )
            return
        elif self._offboard.state is OffboardState.ASKED:
            mode = vehicle.flight_mode
            if mode.pilot_flying and mode is not self._offboard.asked_from:
                # The pilot switched while offboard was pending: theirs, at once.
                self._pilot_takeover(vehicle)
                return
            if self._now_s - self._offboard.asked_s > self.config.offboard_timeout_s:
                text = (
                    f"offboard mode not entered within {self.config.offboard_timeout_s:.1f} s"
                    f" (mode {mode})"
                )
                if mode.pilot_flying:
                    # The pilot's switch kept its mode: hand over, never hold against it.
                    self._event(EventLevel.ERROR, "offboard.refused", text)
                    self._pilot_takeover(vehicle)
                else:
                    self._failsafe("offboard.refused", text)
                return
        plan = self._plan
        assert plan is not None  # commanding phases always have a plan
        trip = self._flight_trip(plan, vehicle)
        if trip is not None:
            self._guard_hold(trip)
            return
        self._latches, due = failsafe_due(
            self._latches,
            self._failsafe_policy,
            now_s=self._now_s,
            fence=plan.fence,
            position_xy_m=(vehicle.position_ned_m[0], vehicle.position_ned_m[1]),
            battery_fraction=vehicle.battery_fraction,
        )
        if due is not None:
            if due.action is EndBehaviour.HOLD:
                self._failsafe(due.code, due.text)
            else:
                self._event(EventLevel.WARNING, due.code, due.text)
                self._end_with(due.action, due.text)
            return
        leg = self._leg
        if leg is not None and leg.kind is LegKind.SEGMENT:
            self._track_flown(plan, leg, vehicle)
        self._advance_legs()

    def _track_flown(self, plan: MissionPlan, leg: Leg, vehicle: VehicleSnapshot) -> None:
        before = self._flown
        self._flown = flown = advance_flown(
            plan,
            before,
            self._reference_point(leg),
            (vehicle.position_ned_m[0], vehicle.position_ned_m[1]),
            self.config.resume_tolerance_m,
        )
        # Saved when the vehicle starts a segment and every few metres along one, so a restart
        # resumes close to where the vehicle was (the store rate-limits the writes).
        saved = self._flown_saved
        if flown.segment_index != saved.segment_index or (
            flown.distance_along_m - saved.distance_along_m >= _SAVE_EVERY_M
        ):
            self._flown_saved = flown
            self._pending.persist = True

    def _advance_legs(self) -> None:
        plan, leg = self._plan, self._leg
        assert plan is not None and leg is not None
        while leg.finished(self._leg_s) and leg.kind is not LegKind.BRAKE:
            i = leg.segment_index
            if leg.kind is LegKind.TRANSIT:
                start = plan.point_at(i, leg.offset_m) if i < plan.segment_count else leg.end_xy_m
                nxt = self._segment_leg(i, start, leg.end_s)
                if nxt is None:
                    self._finish_mission()
                    return
                self._leg = leg = nxt
                self._go(Trigger.ARRIVED, f"reached segment {i}")
                continue
            self._resume = ResumePoint(i + 1, 0.0)
            self._pending.persist = True
            nxt = self._segment_leg(i + 1, None, leg.end_s)
            if nxt is None:
                self._finish_mission()
                return
            self._leg = leg = nxt

    def _segment_leg(
        self, index: int, start_xy: tuple[float, float] | None, t0_s: float
    ) -> Leg | None:
        """The leg flying segment ``index`` (from ``start_xy`` on it, default its start)."""
        plan = self._plan
        assert plan is not None
        if index >= plan.segment_count:
            return None
        seg = plan.segments[index]
        start = seg.start_xy_m if start_xy is None else start_xy
        self._arm_fence(True)
        self._resume = ResumePoint(index, plan.offset_of(index, start))
        return Leg.rest_to_rest(
            segment_index=index,
            start_xy_m=start,
            end_xy_m=seg.end_xy_m,
            down_m=plan.down_m,
            limits=plan.limits,
            t0_s=t0_s,
            segment_kind=plan.kinds[index].value,
        )

    def _tick_arming(self, vehicle: VehicleSnapshot) -> None:
        plan = self._plan
        assert plan is not None
        # The mode on the ground (often the RC switch's position mode) says nothing yet.
        if vehicle.armed:
            self._takeoff_seen = False
            altitude = plan.mission.altitude_m
            self._request(RequestKind.TAKEOFF, "armed", altitude_m=altitude)
            self._go(Trigger.ARMED, f"armed, taking off to {altitude:.1f} m")
        elif self._now_s - self._phase_since_s > self.config.arm_timeout_s:
            self._event(
                EventLevel.ERROR,
                "arm.timeout",
                f"not armed within {self.config.arm_timeout_s:.0f} s; mission kept, send resume",
            )
            self._go(Trigger.TIMEOUT, "arming timed out")

    def _tick_taking_off(self, vehicle: VehicleSnapshot) -> None:
        plan = self._plan
        assert plan is not None
        if vehicle.flight_mode is FlightMode.TAKEOFF:
            self._takeoff_seen = True
        elif vehicle.pilot_flying and self._takeoff_seen:
            # Only after PX4 took the takeoff: before, the mode is still the one on the ground.
            self._go(Trigger.PILOT, f"the pilot took control (mode {vehicle.flight_mode})")
            return
        height = -vehicle.position_ned_m[2]
        if vehicle.flying and height >= plan.mission.altitude_m - self.config.takeoff_tolerance_m:
            refusal = self._start_refusal(plan, vehicle)
            if refusal is not None:
                self._failsafe(Guard.FAR_FROM_MISSION.value, f"not starting the mission: {refusal}")
                return
            self._start_transit(vehicle, Trigger.AT_ALTITUDE, f"at {height:.1f} m")
        elif self._now_s - self._phase_since_s > self.config.takeoff_timeout_s:
            self._failsafe(
                "takeoff.timeout",
                f"takeoff did not reach {plan.mission.altitude_m:.1f} m within"
                f" {self.config.takeoff_timeout_s:.0f} s (at {height:.1f} m)",
            )

    def _landed(self) -> None:
        if self._resumable:
            self._go(Trigger.LANDED, "landed with the mission unfinished; send resume to continue")
        else:
            self._go(Trigger.FINISHED, "landed")

    def _watch_link(self, vehicle: VehicleSnapshot) -> None:
        down_since_s = self._latches.link_down_since_s
        if vehicle.link_up:
            if down_since_s is not None:
                down_s = self._now_s - down_since_s
                self._event(
                    EventLevel.INFO, "link.restored", f"ground link back after {down_s:.1f} s"
                )
            self._latches = replace(self._latches, link_down_since_s=None, link_acted=False)
        elif down_since_s is None:
            self._latches = replace(self._latches, link_down_since_s=self._now_s)
            self._event(
                EventLevel.WARNING,
                "link.lost",
                f"ground link lost; policy {self.config.link_loss_action.value}",
            )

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
            refusal = self._start_refusal(plan, vehicle)
            if refusal is not None:
                return f"cannot resume {here}: {refusal}"
            self._restored_waiting = False
            self._start_mission(vehicle, f"resume command {command.command_id}")
            return None
        return f"cannot resume {here}: nothing is paused or interrupted"

    def _abort(self, command: Command, vehicle: VehicleSnapshot) -> str | None:
        phase = self._phase
        reason = f"abort command {command.command_id}"
        if phase in AIRBORNE_COMMANDING or phase in (Phase.TAKING_OFF, Phase.FAILSAFE_HOLD):
            if phase is not Phase.FAILSAFE_HOLD:
                self._request(RequestKind.HOLD, reason)
            self._leg = None
            self._resumable = False
            self._go(Trigger.ABORT, reason)
            return None
        if phase in (Phase.ARMING, Phase.WAITING_FOR_PILOT, Phase.PILOT_CONTROL):
            self._resumable = False
            self._go(Trigger.ABORT, reason)
            return None
        if phase is Phase.IDLE and self._plan is not None and self._resumable:
            self._resumable = False
            self._restored_waiting = False
            self._go(Trigger.DISCARD, f"{reason}: stored mission discarded")
            return None
        return f"cannot abort in phase {phase.value}: no mission is in progress"

    def _change_limits(
        self, limits: Limits, command: Command, vehicle: VehicleSnapshot
    ) -> str | None:
        plan = self._plan
        if plan is None:
            return f"cannot change limits in phase {self._phase.value}: no mission"
        try:
            new_plan = plan.with_limits(limits)
        except MissionError as exc:
            return f"cannot change limits: {exc}"
        reason = f"limits changed by command {command.command_id}"
        try:
            self._replan_same_path(new_plan, reason, limits)
        except (TrajectoryError, MissionError) as exc:
            return f"cannot change limits: {exc}"
        return None

    # --- mission switching -----------------------------------------------------------------

    def _build(
        self, mission: Mission, vehicle: VehicleSnapshot, limits: Limits | None
    ) -> MissionPlan:
        ceiling_m = self.config.plausibility.ceiling_m
        if not mission.altitude_m <= ceiling_m:
            raise MissionError(
                f"mission altitude {mission.altitude_m:.1f} m is above the ceiling of"
                f" {ceiling_m:.1f} m above home"
            )
        return MissionPlan.build(
            mission,
            vehicle.origin,
            limits=limits,
            max_distance_m=self.config.max_mission_distance_m,
            fence_tolerance_m=self.config.fence_tolerance_m,
        )

    # --- plausibility ----------------------------------------------------------------------

    def _mission_area(self, plan: MissionPlan) -> MissionArea:
        if self._area is None or self._area[0] is not plan:
            fence = None if plan.fence is None else plan.fence.ring_xy_m
            self._area = (plan, MissionArea.of(plan.points_xy_m, fence))
        return self._area[1]

    def _start_refusal(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> str | None:
        """Why ``plan`` may not be flown from the vehicle's estimate now (None: it may)."""
        if not _sample(vehicle).finite:
            return (
                f"the vehicle's position estimate is not finite ({vehicle.position_ned_m},"
                f" velocity {vehicle.velocity_ned_m_s})"
            )
        distance_m = self._mission_area(plan).distance_m(vehicle.position_ned_m)
        return check_mission_start(distance_m, plan.mission.altitude_m, self.config.plausibility)

    def _flight_trip(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> GuardTrip | None:
        leg = self._leg
        assert leg is not None
        reference_now = leg.sample(self._leg_s)
        # Tracking is judged only once PX4 flies the setpoints; the reference when the estimate
        # was measured, since it arrives some tens of milliseconds later.
        at_measurement = None
        if self._offboard.is_confirmed:
            at_measurement = self._reference_at_measurement(leg, vehicle)
        return check_flight(
            _sample(vehicle),
            area=self._mission_area(plan),
            reference_ned_m=at_measurement,
            reference_velocity_ned_m_s=reference_now.velocity_ned_m_s,
            v_max_m_s=plan.limits.v_max_m_s,
            v_max_vertical_m_s=self.config.vertical_limits.v_max_m_s,
            limits=self.config.plausibility,
        )

    def _reference_at_measurement(self, leg: Leg, vehicle: VehicleSnapshot) -> Vec3:
        """The leg's reference position when the estimate was measured (never after now)."""
        measured_s = self.reference_clock.reference_time_s(min(vehicle.t_s, self._now_s))
        return leg.sample(measured_s).position_ned_m

    def _guard_hold(self, trip: GuardTrip) -> None:
        self._failsafe(trip.guard.value, trip.text)

    def _switch_to(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> None:
        """Make ``plan`` the mission flown, from whatever the executor is doing.

        Planned in full before anything is assigned, as Ruckig adopts an input only once its
        calculation succeeded: the legs are the only steps that raise (``MissionError``,
        ``TrajectoryError``), so a switch that fails changes nothing and queues nothing.
        """
        old, phase = self._plan, self._phase
        if old is not None and self._resumable and old.same_path(plan):
            self._replan_same_path(plan, f"mission v{plan.mission.version} (same path)", None)
            return
        start = ResumePoint()
        flying = phase in (Phase.TRANSIT, Phase.COVERAGE)
        starts = not self._restored_waiting and (
            phase in (Phase.IDLE, Phase.DONE) or (phase is Phase.ENDING and vehicle.flying)
        )
        # Plan: the legs the new plan flies (only these can raise).
        leg = self._leg
        transit: Leg | None = None
        if flying:
            leg = self._transit_leg(plan, self._commanded_state(), start)
        elif phase is Phase.PAUSED:
            assert leg is not None
            # The same brake; resume then flies to the new path's start.
            leg = dataclasses.replace(leg, segment_index=0, offset_m=0.0)
        elif starts and _flies_at_once(plan, vehicle):
            transit = self._transit_leg(plan, vehicle.state, start)
        # Adopt: nothing below raises.
        self._limits_override = None
        self._plan = plan
        self._resume = self._flown = self._flown_saved = start
        self._resumable = plan.segment_count > 0
        self._latches = replace(self._latches, fence_armed=False, battery_acted=False)
        self._pending.persist = True
        version = plan.mission.version
        if flying:
            self._leg = leg
            self._go(Trigger.MISSION, f"switching to mission v{version}")
        elif phase is Phase.PAUSED:
            self._leg = leg
            self._paused_kind = LegKind.TRANSIT
            self._go(Trigger.MISSION, f"mission v{version} loaded while paused")
        elif self._restored_waiting:
            self._event(
                EventLevel.WARNING,
                "mission.loaded",
                f"mission v{version} loaded after a restart; send resume to fly it",
            )
        elif starts:
            self._start_mission(vehicle, f"mission {plan.mission.mission_id} v{version}", transit)
        else:
            # Arming, taking off, waiting, pilot control, failsafe: fly the new plan from its start.
            self._event(
                EventLevel.INFO,
                "mission.replaced",
                f"mission v{version} loaded in phase {phase.value}",
            )

    def _replan_same_path(self, plan: MissionPlan, reason: str, limits: Limits | None) -> None:
        """Swap in a plan with the same turning points, continuing from the commanded state.

        ``limits`` is the operator's override the plan was built with (None: the mission's own).
        The leg is planned before anything is assigned, so a failure changes nothing.
        """
        leg = self._leg
        new_leg: Leg | None = None
        if self._phase in (Phase.TRANSIT, Phase.COVERAGE) and leg is not None:
            new_leg = self._replanned_leg(plan, leg)
        self._plan = plan
        self._limits_override = limits
        self._pending.persist = True
        if new_leg is not None:
            self._leg = new_leg
            if new_leg.kind is LegKind.SEGMENT:
                self._arm_fence(True)
            self._go(Trigger.REPLAN, reason)
        elif self._restored_waiting:
            self._event(
                EventLevel.WARNING,
                "mission.loaded",
                f"{reason} loaded after a restart; send resume to fly it",
            )
        else:
            self._event(
                EventLevel.INFO, "mission.replanned", f"{reason} in phase {self._phase.value}"
            )

    def _replanned_leg(self, plan: MissionPlan, leg: Leg) -> Leg:
        """``leg`` flown on under ``plan`` from the commanded state (assigns nothing)."""
        state = self._commanded_state()
        if leg.kind is not LegKind.SEGMENT:
            return self._transit_leg(plan, state, ResumePoint(leg.segment_index, leg.offset_m))
        new_leg = self._segment_from_state(plan, leg.segment_index, state)
        if plan.fence is not None:
            # Slower limits can stretch the stop past the line's end, out of the field.
            over_m = plan.fence.worst_excursion_m(new_leg.path_xy_m())
            if over_m > 0.0:
                raise MissionError(
                    f"switching now would take the vehicle {over_m:.1f} m beyond the"
                    " fence margin; pause first or change at a turning point"
                )
        return new_leg

    def _start_mission(
        self, vehicle: VehicleSnapshot, reason: str, transit: Leg | None = None
    ) -> None:
        """From the ground or hovering: take off, wait for the pilot, or go straight to transit.

        ``transit`` is the leg to fly at once if the caller planned it already.
        """
        plan = self._plan
        assert plan is not None
        behaviour = plan.mission.start_behaviour
        if _flies_at_once(plan, vehicle):
            self._start_transit(vehicle, Trigger.OFFBOARD, reason, transit)
        elif behaviour is StartBehaviour.ARM_AND_TAKEOFF and not vehicle.in_air:
            self._request(RequestKind.ARM, reason)
            self._go(Trigger.ARM, reason)
        else:
            self._go(
                Trigger.WAIT_FOR_PILOT,
                f"{reason}: waiting for the pilot's takeoff and offboard switch",
            )

    def _start_transit(
        self, vehicle: VehicleSnapshot, trigger: Trigger, reason: str, leg: Leg | None = None
    ) -> None:
        """Take over from the measured state and fly to the resume point (turning point 0 for a
        new mission), asking for offboard mode unless the vehicle is in it already.

        ``leg`` is that transit if the caller planned it already (a mission switch plans before
        it assigns); otherwise it is planned here, before anything is assigned.
        """
        if leg is None:
            plan = self._plan
            assert plan is not None
            leg = self._transit_leg(plan, vehicle.state, self._resume)
        self._leg = leg
        self._arm_fence(False)
        self._restored_waiting = False
        self._pending.reset_tracker = True
        if vehicle.offboard:
            self._offboard = Offboard.confirmed()
        else:
            self._offboard = Offboard.asked(self._now_s, vehicle.flight_mode)
            self._request(RequestKind.START_OFFBOARD, reason)
        self._go(trigger, reason)

    def _transit_leg(self, plan: MissionPlan, state: LegState, target: ResumePoint) -> Leg:
        i = min(target.segment_index, plan.segment_count - 1)
        offset = target.distance_along_m if i == target.segment_index else plan.segments[i].length_m
        return self._leg_from_state(
            plan,
            LegKind.TRANSIT,
            target.segment_index,
            offset,
            state,
            target_xy_m=plan.point_at(i, offset),
        )

    def _segment_from_state(self, plan: MissionPlan, index: int, state: LegState) -> Leg:
        """Continue segment ``index`` to its end from any commanded state (on or near it).

        The caller arms the fence once it flies the leg.
        """
        return self._leg_from_state(
            plan,
            LegKind.SEGMENT,
            index,
            0.0,
            state,
            target_xy_m=plan.segments[index].end_xy_m,
            segment_kind=plan.kinds[index].value,
        )

    def _leg_from_state(
        self,
        plan: MissionPlan,
        kind: LegKind,
        index: int,
        offset_m: float,
        state: LegState,
        *,
        target_xy_m: tuple[float, float],
        target_down_m: float | None = None,
        segment_kind: str = "connection",
    ) -> Leg:
        return Leg.from_state(
            kind=kind,
            segment_index=index,
            offset_m=offset_m,
            state=state,
            target_xy_m=target_xy_m,
            target_down_m=plan.down_m if target_down_m is None else target_down_m,
            limits=plan.limits,
            vertical_limits=self.config.vertical_limits,
            t0_s=self._leg_s,
            segment_kind=segment_kind,
        )

    # --- pause / resume / end --------------------------------------------------------------

    def _pause(self, reason: str) -> None:
        plan, leg = self._plan, self._leg
        assert plan is not None and leg is not None
        state = self._commanded_state()
        if leg.kind is LegKind.SEGMENT:
            seg = plan.segments[leg.segment_index]
            along = None
            if seg.length_m > 0.0:
                (x0, y0), (x1, y1) = seg.start_xy_m, seg.end_xy_m
                along = ((x1 - x0) / seg.length_m, (y1 - y0) / seg.length_m)
            target = brake_target(state, plan.limits, along)
            # Stop on the line, never past its end: resume then continues the same segment.
            target = plan.point_at(leg.segment_index, plan.offset_of(leg.segment_index, target))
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
        if self._paused_kind is LegKind.SEGMENT and i < plan.segment_count:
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

    def _finish_mission(self) -> None:
        plan = self._plan
        assert plan is not None
        self._leg = None
        self._resumable = False
        self._resume = ResumePoint(plan.segment_count, 0.0)
        self._pending.persist = True
        self._event(
            EventLevel.INFO,
            MISSION_COMPLETED,
            f"mission {plan.mission.mission_id} v{plan.mission.version} flown;"
            f" end action {plan.mission.end_behaviour.value}",
        )
        self._pending.mission_completed = True
        end = plan.mission.end_behaviour
        self._request(RequestKind(end.value), "mission completed")
        self._go(Trigger.FINISHED, "last segment flown")
        if end is EndBehaviour.HOLD:
            self._go(Trigger.FINISHED, "holding at the last turning point")

    def _end_with(self, action: EndBehaviour, reason: str) -> None:
        """Hand the vehicle to a PX4 mode (hold, land, return) and stop commanding."""
        self._remember_resume_point()
        self._leg = None
        self._request(RequestKind(action.value), reason)
        self._go(Trigger.END_ACTION, reason)

    def _failsafe(self, code: str, text: str, *, request_hold: bool = True) -> None:
        self._remember_resume_point()
        self._leg = None
        self._event(EventLevel.ERROR, code, text)
        if request_hold:
            self._request(RequestKind.HOLD, text)
        self._go(Trigger.FAILSAFE, text)

    def _pilot_takeover(self, vehicle: VehicleSnapshot) -> None:
        self._remember_resume_point()
        self._leg = None
        self._event(
            EventLevel.WARNING,
            "pilot.takeover",
            f"flight mode changed to {vehicle.flight_mode}: the pilot has control; send resume"
            " to continue",
        )
        self._go(Trigger.PILOT, f"mode {vehicle.flight_mode}")

    # --- helpers ---------------------------------------------------------------------------

    def _arm_fence(self, armed: bool) -> None:
        """Check the measured position against the fence from now on (or stop: a transit)."""
        self._latches = replace(self._latches, fence_armed=armed)

    def _commanded_state(self) -> LegState:
        assert self._leg is not None
        return self._leg.sample(self._leg_s)

    def _current_resume_point(self) -> ResumePoint:
        plan, leg = self._plan, self._leg
        if plan is None or leg is None or not self._resumable:
            return self._resume
        if leg.kind is LegKind.TRANSIT:
            return ResumePoint(leg.segment_index, leg.offset_m)
        if leg.kind is LegKind.BRAKE and self._paused_kind is LegKind.TRANSIT:
            return ResumePoint(leg.segment_index, leg.offset_m)
        # Where the reference is, unless the vehicle is behind it: a reference that ran on while
        # the vehicle held (a frozen process, PX4's own failsafe) must not skip the lines between.
        return earlier(self._reference_point(leg), self._flown)

    def _reference_point(self, leg: Leg) -> ResumePoint:
        """The reference's place on the path now (on the leg's segment)."""
        plan = self._plan
        assert plan is not None
        ref = leg.sample(self._leg_s)
        return ResumePoint(leg.segment_index, plan.offset_of(leg.segment_index, ref.xy_m))

    def _remember_resume_point(self) -> None:
        self._resume = self._current_resume_point()
        self._pending.persist = True

    def _remember_mission(self, mission: Mission) -> None:
        self._seen_missions[mission.mission_id] = mission.version
        self._seen_missions.move_to_end(mission.mission_id)
        while len(self._seen_missions) > _MAX_SEEN_MISSIONS:
            self._seen_missions.popitem(last=False)

    def _go(self, trigger: Trigger, reason: str) -> None:
        new = next_phase(self._phase, trigger)
        old = self._phase
        self._phase = new
        self._phase_since_s = self._now_s
        self._pending.persist = True
        if new is not old:
            self._event(
                EventLevel.INFO, f"phase.{new.value}", f"{old.value} -> {new.value}: {reason}"
            )

    def _request(self, kind: RequestKind, reason: str, *, altitude_m: float | None = None) -> None:
        self._pending.requests.append(VehicleRequest(kind, altitude_m, reason))

    def _event(self, level: EventLevel, code: str, text: str) -> None:
        t_s = self._wall_s if self._wall_s is not None else max(self._now_s, 0.0)
        self._pending.events.append(
            Event(
                vehicle_id=self.config.vehicle_id,
                t_s=t_s,
                level=level,
                code=code,
                text=clip_text(text),
                mission_id=self.mission_id,
                mission_version=self.mission_version,
            )
        )

    def _ack_mission(self, mission: Mission, result: AckResult, error: str | None = None) -> None:
        self._pending.acks.append(
            Ack(
                of_type=AckOf.MISSION,
                ref_id=mission.mission_id,
                version=mission.version,
                result=result,
                error=None if error is None else clip_text(error),
            )
        )

    def _begin(self, now_s: float, vehicle: VehicleSnapshot) -> None:
        self._now_s = now_s
        self._leg_s = self.reference_clock.reference_time_s(now_s)
        self._wall_s = vehicle.wall_time_s
        self._pending = _Pending()

    def _finish(self, vehicle: VehicleSnapshot) -> ExecutorOutput:
        reference = self._reference(vehicle)
        pending = self._pending
        leg = self._leg if self._phase in AIRBORNE_COMMANDING else None
        at_measurement = None
        if reference is not None and leg is not None and vehicle.t_s < self._now_s:
            at_measurement = self._reference_at_measurement(leg, vehicle)
        progress = measure_progress(
            self._plan,
            leg,
            self._resume,
            self._leg_s,
            None if reference is None else reference.position_ned_m,
            vehicle.position_ned_m,
            reference_at_measurement_ned_m=at_measurement,
        )
        persist = self.persisted() if pending.persist else None
        self._pending = _Pending()
        return ExecutorOutput(
            reference=reference,
            requests=tuple(pending.requests),
            acks=tuple(pending.acks),
            events=tuple(pending.events),
            phase=self._phase,
            progress=progress,
            persist=persist,
            reset_tracker=pending.reset_tracker,
            mission_completed=pending.mission_completed,
            tracker=None if self._plan is None else self._plan.mission.tracker,
        )

    def _reference(self, vehicle: VehicleSnapshot) -> Reference | None:
        if self._phase in AIRBORNE_COMMANDING and self._leg is not None:
            state = self._leg.sample(self._leg_s)
            plan = self._plan
            fence = None if plan is None else plan.fence
            values = (*state.position_ned_m, *state.velocity_ned_m_s, *state.acceleration_ned_m_s2)
            if not all(math.isfinite(c) for c in values):
                self._failsafe(
                    Guard.NON_FINITE.value, f"the reference is not finite: {state}; not flown"
                )
                return None
            if (
                self._latches.fence_armed
                and fence is not None
                and not fence.reference_ok(state.xy_m)
            ):
                outside_m = fence.outside_by_m(state.xy_m)
                self._failsafe(
                    "fence.reference", f"the reference would leave the field by {outside_m:.1f} m"
                )
                return None
            return Reference(
                state.position_ned_m,
                state.velocity_ned_m_s,
                state.acceleration_ned_m_s2,
                state.jerk_ned_m_s3,
            )
        if self._phase is Phase.WAITING_FOR_PILOT and vehicle.flying and _sample(vehicle).finite:
            # Keep a setpoint stream alive so PX4 accepts the pilot's switch to offboard; it only
            # damps the velocity, and PX4 ignores it until then.
            return Reference(vehicle.position_ned_m, ZERO3, ZERO3)
        return None


def _sample(vehicle: VehicleSnapshot) -> EstimateSample:
    return EstimateSample(vehicle.t_s, vehicle.position_ned_m, vehicle.velocity_ned_m_s)


def _flies_at_once(plan: MissionPlan, vehicle: VehicleSnapshot) -> bool:
    """Starting ``plan`` goes straight to transit: the vehicle flies, in offboard or with a
    mission that takes off by itself."""
    return vehicle.flying and (
        vehicle.offboard or plan.mission.start_behaviour is StartBehaviour.ARM_AND_TAKEOFF
    )
