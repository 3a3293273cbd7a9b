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
5. ``photo_requests``: trigger these photos (indices into ``Mission.photos``), in order, without
   holding up anything above; the camera's captures come back through ``tick(..., captures)``
   (:mod:`onboard_daemon.core.executor_photos`).

``phase`` and ``progress`` feed hello and telemetry.

Phases (see :mod:`onboard_daemon.core.phases` for the table)::

    idle -> arming -> taking_off -> transit -> coverage -> ending -> done      (arm_and_takeoff)
    idle -> waiting_for_pilot ------> transit -> coverage -> ending -> done    (wait_for_pilot)
    transit / coverage -> paused -> (resume) the same leg
    transit / coverage / paused -> transit (home) -> ending (land) -> idle -> (resume) arming ...
                       (a battery sortie ends: planned, or the energy guard)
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

Battery sorties. A mission with ``sortie_starts`` ends a sortie when the segment before a start is
flown; one with ``energy`` also when the energy left falls to what the flight home needs plus the
reserve (:mod:`onboard_daemon.core.energy_guard`; the breakpoint is then where the reference
was, on the line). Either way the breakpoint is saved as the resume point, the vehicle flies home
(``Mission.home``, else where the sortie took off) at mission altitude and lands; PX4 disarms.
The mission then waits in idle, resumable, like any landing with the mission unfinished (the
ground station's flight goes on), and ``resume`` takes off, flies to the breakpoint and goes on;
it is refused while the battery cannot even fly out to the breakpoint and back with the reserve.
Whatever interrupts the flight home (pause, a pilot, a failsafe hold, a restart in the air), a
resume in the air flies home again: a sortie that ended never flies on. Pilot takeover, the
plausibility guards and the failsafes (fence, low battery, link loss) come before the energy
guard, which never acts on a missing battery reading.

Event codes (:data:`EVENT_CODES`; ``phase.<phase>`` and ``command.<kind>`` besides): a person reads
the text, a program switches on the code.

The parts live in modules of their own, each building on the one before:
:mod:`~onboard_daemon.core.executor_state` (the state, phase changes, events and the output),
:mod:`~onboard_daemon.core.executor_legs` (planning, starting and advancing legs, ending a
sortie), :mod:`~onboard_daemon.core.executor_sorties` (the energy guard, a sortie's landing),
:mod:`~onboard_daemon.core.executor_commands` (the operator's commands); this module adds the
entry points, mission switching and the per-phase tick handlers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import replace

from onboard_daemon.core.energy_guard import EnergyWatch
from onboard_daemon.core.executor_commands import ExecutorCommands
from onboard_daemon.core.executor_io import (
    ExecutorConfig,
    ExecutorOutput,
    RequestKind,
    VehicleRequest,
    VehicleSnapshot,
)
from onboard_daemon.core.executor_legs import flies_at_once
from onboard_daemon.core.executor_state import estimate_sample
from onboard_daemon.core.flight_modes import FlightMode
from onboard_daemon.core.legs import Leg, LegKind
from onboard_daemon.core.mission import (
    MissionError,
    MissionPlan,
    PreparedFlight,
    limits_from_message,
)
from onboard_daemon.core.offboard import Offboard, OffboardState
from onboard_daemon.core.persist import PersistedMission
from onboard_daemon.core.phases import AIRBORNE_COMMANDING, Phase, Trigger
from onboard_daemon.core.progress import ResumePoint
from onboard_daemon.core.safety import Guard, check_estimate, failsafe_due
from shared.geo import GeoPoint
from shared.messages import (
    CAMERA_CAPTURED,
    CAMERA_ERROR,
    CAMERA_NOT_ANSWERING,
    MISSION_COMPLETED,
    SORTIE_COMPLETED,
    SORTIE_ENERGY_LOW,
    SORTIE_RETURNING,
    Ack,
    AckResult,
    Capture,
    Command,
    CommandKind,
    EndBehaviour,
    EventLevel,
    FlightStyle,
    Mission,
)
from shared.trajectory import Limits, TrajectoryError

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
    SORTIE_RETURNING: "a battery sortie ends: the vehicle flies home to land",
    SORTIE_ENERGY_LOW: "the energy left is what the flight home needs + the reserve: home",
    SORTIE_COMPLETED: "landed after a sortie: change the battery, then send resume",
    CAMERA_CAPTURED: "the camera reported a photo taken; the event carries the capture",
    CAMERA_NOT_ANSWERING: "a photo was not confirmed in time: a gap (once per sortie)",
    CAMERA_ERROR: "a photo step failed; reported once, the mission flies on",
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
    "takeoff.disarmed": "disarmed on the ground before the takeoff: armed again once after a"
    " landing, else left to the operator",
    Guard.NON_FINITE.value: "the position or velocity estimate is not finite: hold",
    Guard.ESTIMATE_JUMP.value: "the estimate jumped beyond what velocity and time explain: hold",
    Guard.FAR_FROM_MISSION.value: "the estimate is farther from the field than allowed: hold",
    Guard.OVER_SPEED.value: "the measured speed is over the limit + margin: hold",
    Guard.TRACKING_ERROR.value: "the vehicle is farther from the reference than allowed: hold",
    Guard.CEILING.value: "the measured height is over the altitude ceiling: hold",
}
"""Every event code the executor emits, with its meaning."""
_MAX_SEEN_COMMANDS = 256


class MissionExecutor(ExecutorCommands):
    """Flies one mission at a time; see the module docstring."""

    # --- entry points ----------------------------------------------------------------------

    def restore(
        self,
        stored: PersistedMission,
        now_s: float,
        vehicle: VehicleSnapshot,
        *,
        flight: PreparedFlight | MissionError | None = None,
    ) -> ExecutorOutput:
        """Load a mission saved before a restart; it waits in idle for a ``resume`` command.

        ``flight``: its stop-free path if the caller built it already, off the control loop.
        """
        self._begin(now_s, vehicle)
        self._prepared = flight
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
        self._sorties_done = stored.sorties_done
        self._photo_next = stored.photos_next
        # Restored on the ground while it returned: that sortie is over.
        self._returning = stored.returning and vehicle.in_air and self._resumable
        if stored.returning and not self._returning and self._resumable:
            self._sorties_done += 1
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
        self,
        mission: Mission,
        now_s: float,
        vehicle: VehicleSnapshot,
        *,
        flight: PreparedFlight | MissionError | None = None,
    ) -> ExecutorOutput:
        """Accept, ignore (duplicate) or refuse one mission version.

        ``flight``: the mission's stop-free path (or the error building it) if the caller built
        it already, off the control loop (:meth:`flight_to_build`).
        """
        self._begin(now_s, vehicle)
        self._prepared = flight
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
        self,
        command: Command,
        now_s: float,
        vehicle: VehicleSnapshot,
        *,
        flight: PreparedFlight | MissionError | None = None,
    ) -> ExecutorOutput:
        """Execute or refuse one operator command; a repeated command_id is not run again.

        ``flight``: for ``change_limits``, the stop-free path under the new limits if the caller
        built it already (:meth:`flight_to_build`).
        """
        self._begin(now_s, vehicle)
        self._prepared = flight
        previous = self._seen_commands.get(command.command_id)
        if previous is not None:
            result = (
                AckResult.DUPLICATE if previous.result is AckResult.ACCEPTED else previous.result
            )
            self._pending.acks.append(previous.model_copy(update={"result": result}))
            return self._finish(vehicle)
        refusal = self._run_command(command, vehicle)
        if refusal is None:
            ack = Ack.answering(command, AckResult.ACCEPTED)
            self._event(
                EventLevel.INFO, f"command.{command.kind.value}", self._command_text(command)
            )
        else:
            ack = Ack.answering(command, AckResult.REFUSED, refusal)
        self._seen_commands[command.command_id] = ack
        while len(self._seen_commands) > _MAX_SEEN_COMMANDS:
            self._seen_commands.popitem(last=False)
        self._pending.acks.append(ack)
        return self._finish(vehicle)

    def flight_to_build(
        self, body: Mission | Command, vehicle: VehicleSnapshot
    ) -> tuple[Mission, GeoPoint, Limits | None] | None:
        """What :func:`~onboard_daemon.core.mission.stop_free_flight` must build for ``body``
        (None: nothing, it flies rest to rest or is no new plan): the caller builds it off the
        control loop and hands it to ``handle_mission`` / ``handle_command``."""
        if isinstance(body, Mission):
            if body.flight_style is FlightStyle.STOP_FREE:
                return (body, vehicle.origin, None)
            return None
        plan, limits = self._plan, body.limits
        if body.kind is CommandKind.CHANGE_LIMITS and limits is not None and plan is not None:
            return (
                None
                if plan.flight is None
                else (plan.mission, plan.origin, limits_from_message(limits))
            )
        return None

    def tick(
        self, now_s: float, vehicle: VehicleSnapshot, captures: Sequence[Capture] = ()
    ) -> ExecutorOutput:
        """Advance with time and the vehicle's state: arrivals, segment switches, guards.

        ``captures`` are the photos the camera reported since the last tick (each becomes a
        ``camera.captured`` event); photos due come out in ``photo_requests``.
        """
        self._begin(now_s, vehicle)
        self._take_captures(captures)
        self._watch_link(vehicle)
        sample = estimate_sample(vehicle)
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
        self._watch_camera()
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
        photos = self._offboard.is_confirmed and vehicle.flying
        if plan.energy is not None and not self._returning and self._energy_low(plan, vehicle):
            if photos:
                self._photos_at_end(plan, vehicle)
            return
        leg = self._leg
        on_segment = leg is not None and leg.kind is LegKind.SEGMENT
        if leg is not None and on_segment:
            self._track_flown(plan, leg, vehicle)
            if photos:
                self._track_photos(plan, leg, vehicle)
        self._advance_legs(vehicle)
        if photos and on_segment and (self._leg is None or self._leg.kind is LegKind.HOME):
            # The mission or the sortie ended as the reference reached its end; the vehicle
            # is a tracking lag short of it.
            self._photos_at_end(plan, vehicle)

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
        if not vehicle.armed and not vehicle.in_air:
            self._disarmed_before_takeoff()
            return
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

    def _disarmed_before_takeoff(self) -> None:
        """The vehicle disarmed on the ground after the takeoff request.

        A mission that started on a vehicle still armed from its landing saw PX4's arming, not
        its own, and PX4's auto-disarm then drops the takeoff: arm again, once. Any other disarm
        may be the pilot's (a disarm switch, the sticks) or PX4 refusing to fly: never arm
        against it; the mission waits for the operator, at once rather than after the takeoff
        timeout."""
        if self._rearm_once:
            self._rearm_once = False
            self._event(
                EventLevel.WARNING,
                "takeoff.disarmed",
                "the vehicle disarmed on the ground before taking off: it was still armed from"
                " its landing and PX4's auto-disarm dropped the takeoff; arming again",
            )
            self._request(RequestKind.ARM, "disarmed before the takeoff")
            self._go(Trigger.DISARMED, "disarmed before the takeoff: arming again")
            return
        self._failsafe(
            "takeoff.disarmed",
            "the vehicle disarmed on the ground before taking off (the pilot, or PX4 refused"
            " the takeoff); not arming it again: mission kept, send resume",
            request_hold=False,  # on the ground, disarmed: nothing to hold, no mode to take
        )

    def _landed(self) -> None:
        plan = self._plan
        if self._resumable and plan is not None and plan.has_sorties:
            # A sortie's end, planned or by the energy guard, or any other landing (a failsafe's
            # return, the pilot): the next take-off is the next sortie.
            self._sortie_landed()
        self._returning = False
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

    # --- mission switching -----------------------------------------------------------------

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
        # A sortie that ended lands first, also under a new mission: it flies after the resume.
        starts = (
            not self._restored_waiting
            and not self._returning
            and (phase in (Phase.IDLE, Phase.DONE) or (phase is Phase.ENDING and vehicle.flying))
        )
        # Plan: the legs the new plan flies (only these can raise).
        leg = self._leg
        transit: Leg | None = None
        if flying and self._returning:
            leg = self._home_leg(plan, self._commanded_state(), start)
        elif flying:
            leg = self._transit_leg(plan, self._commanded_state(), start)
        elif phase is Phase.PAUSED:
            assert leg is not None
            # The same brake; resume then flies to the new path's start.
            leg = dataclasses.replace(leg, segment_index=0, offset_m=0.0)
        elif starts and flies_at_once(plan, vehicle):
            transit = self._transit_leg(plan, vehicle.state, start)
        # Adopt: nothing below raises.
        if old is None or old.mission.mission_id != plan.mission.mission_id:
            self._sorties_done = 0  # a new version of the same mission keeps its sorties
        self._energy_watch = EnergyWatch()
        self._limits_override = None
        self._plan = plan
        self._resume = self._flown = self._flown_saved = start
        self._photo_next = 0  # a new path: its photos are all to take
        self._resumable = plan.segment_count > 0
        self._latches = replace(self._latches, fence_armed=False, battery_acted=False)
        self._pending.persist = True
        version = plan.mission.version
        if flying:
            self._leg = leg
            home = "; still flying home to end the sortie" if self._returning else ""
            self._go(Trigger.MISSION, f"switching to mission v{version}{home}")
        elif phase is Phase.PAUSED:
            self._leg = leg
            self._paused_kind = LegKind.HOME if self._returning else LegKind.TRANSIT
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
