"""The mission executor's state and the plumbing every part of it shares.

:class:`ExecutorState` declares everything a :class:`~onboard_daemon.core.executor.MissionExecutor`
knows (the phase, the plan, the leg flown, the resume points, the latches) and the small steps all
its parts take: change phase, queue a request, an event or an ack, remember where the mission is,
hand the vehicle to a PX4 mode, and assemble the :class:`ExecutorOutput` of a call. The parts build
on it in one line, so each sees only what lies below it and mypy checks every attribute::

    ExecutorState -> ExecutorLegs -> ExecutorPhotos -> ExecutorSorties -> ExecutorCommands
    (this module)    (executor_legs)  (executor_photos) (executor_sorties) (executor_commands)
    -> MissionExecutor (executor)

Nothing here is meant to be used on its own: :mod:`onboard_daemon.core.executor` documents the
behaviour.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, field, replace

from onboard_daemon.core.arrival import Arrival
from onboard_daemon.core.energy_guard import EnergyWatch
from onboard_daemon.core.executor_io import (
    ZERO3,
    ExecutorConfig,
    ExecutorOutput,
    RequestKind,
    VehicleRequest,
    VehicleSnapshot,
)
from onboard_daemon.core.legs import Leg, LegKind, LegState, Vec3
from onboard_daemon.core.mission import MissionError, MissionPlan, PreparedFlight
from onboard_daemon.core.offboard import Offboard
from onboard_daemon.core.persist import PersistedMission
from onboard_daemon.core.phases import AIRBORNE_COMMANDING, Phase, Trigger, next_phase
from onboard_daemon.core.photos import CameraWatch
from onboard_daemon.core.progress import ResumePoint, earlier, measure_progress
from onboard_daemon.core.safety import (
    EstimateSample,
    FailsafePolicy,
    Guard,
    GuardTrip,
    Latches,
    MissionArea,
)
from onboard_daemon.core.sorties import SortieCount, sortie_count
from onboard_daemon.core.timescale import ReferenceClock
from onboard_daemon.core.tracker import Reference
from shared.messages import (
    Ack,
    AckResult,
    Capture,
    EndBehaviour,
    Event,
    EventLevel,
    Mission,
    MissionLimits,
    clip_text,
)
from shared.trajectory import Limits

__all__ = ["ExecutorState", "estimate_sample"]

_MAX_SEEN_MISSIONS = 64


@dataclass
class _Pending:
    requests: list[VehicleRequest] = field(default_factory=list)
    acks: list[Ack] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    persist: bool = False
    reset_tracker: bool = False
    mission_completed: bool = False
    photo_requests: list[int] = field(default_factory=list)


class ExecutorState:
    """The executor's state and shared steps; the base of
    :class:`~onboard_daemon.core.executor.MissionExecutor`'s parts."""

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
        # A stop-free path built off the control loop for the mission or command in hand.
        self._prepared: PreparedFlight | MissionError | None = None
        self._leg: Leg | None = None
        self._resume = ResumePoint()
        # The furthest place on the path the vehicle was measured at: resumes never start past it.
        self._flown = ResumePoint()
        self._flown_saved = ResumePoint()  # the flown place when the state was last saved
        self._resumable = False  # a mission is loaded and not finished, aborted or discarded
        self._paused_kind = LegKind.SEGMENT
        self._offboard = Offboard()
        self._takeoff_seen = False  # PX4 reported its takeoff mode since the takeoff request
        # The start found the vehicle armed (from a landing): one more arm if PX4's auto-disarm
        # then drops the takeoff.
        self._rearm_once = False
        self._latches = Latches()
        self._limits_override: Limits | None = None
        self._restored_waiting = False  # a restored mission waits for the operator's resume
        # Battery sorties: the sortie ended and the vehicle returns to land (until it is down),
        # how many sorties have landed, the energy guard's memory, where this sortie took off.
        self._returning = False
        self._sorties_done = 0
        self._energy_watch = EnergyWatch()
        self._takeoff_xy_m: tuple[float, float] | None = None
        # Photos: the first of the plan's not yet triggered (only moves forward), the camera's
        # answers (onboard_daemon.core.photos).
        self._photo_next = 0
        self._camera = CameraWatch()
        self._photo_fault_reported = False  # a photo step raised (reported once)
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
        self._arrival: tuple[Leg, Arrival] | None = None  # the transit being watched, if any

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

    @property
    def sortie(self) -> SortieCount | None:
        """Which battery sortie of how many (None: the mission is not flown in sorties)."""
        plan = self._plan
        if plan is None or not plan.has_sorties:
            return None
        return sortie_count(
            plan.sortie_starts,
            self._sorties_done,
            self._current_resume_point(),
            returning=self._returning,
        )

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
            sorties_done=self._sorties_done,
            returning=self._returning,
            photos_next=self._photo_next,
        )

    # --- ending and failsafes --------------------------------------------------------------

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

    def _reference_at_measurement(self, leg: Leg, vehicle: VehicleSnapshot) -> Vec3:
        """The leg's reference position when the estimate was measured (never after now)."""
        measured_s = self.reference_clock.reference_time_s(min(vehicle.t_s, self._now_s))
        return leg.sample(measured_s).position_ned_m

    def _guard_hold(self, trip: GuardTrip) -> None:
        self._failsafe(trip.guard.value, trip.text)

    # --- helpers ---------------------------------------------------------------------------

    def _arm_fence(self, armed: bool) -> None:
        """Check the measured position against the fence from now on (or stop: a transit)."""
        self._latches = replace(self._latches, fence_armed=armed)

    def _commanded_state(self) -> LegState:
        assert self._leg is not None
        return self._leg.sample(self._leg_s)

    def _current_resume_point(self) -> ResumePoint:
        plan, leg = self._plan, self._leg
        if plan is None or leg is None or not self._resumable or self._returning:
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

    def _event(
        self, level: EventLevel, code: str, text: str, *, capture: Capture | None = None
    ) -> None:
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
                capture=capture,
            )
        )

    def _ack_mission(self, mission: Mission, result: AckResult, error: str | None = None) -> None:
        self._pending.acks.append(Ack.answering(mission, result, error))

    def _begin(self, now_s: float, vehicle: VehicleSnapshot) -> None:
        self._now_s = now_s
        self._leg_s = self.reference_clock.reference_time_s(now_s)
        self._wall_s = vehicle.wall_time_s
        self._pending = _Pending()
        self._prepared = None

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
            reference_rate=self.reference_clock.rate,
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
            photo_requests=tuple(pending.photo_requests),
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
        if (
            self._phase is Phase.WAITING_FOR_PILOT
            and vehicle.flying
            and estimate_sample(vehicle).finite
        ):
            # Keep a setpoint stream alive so PX4 accepts the pilot's switch to offboard; it only
            # damps the velocity, and PX4 ignores it until then.
            return Reference(vehicle.position_ned_m, ZERO3, ZERO3)
        return None


def estimate_sample(vehicle: VehicleSnapshot) -> EstimateSample:
    """The vehicle's estimate as the plausibility guards take it."""
    return EstimateSample(vehicle.t_s, vehicle.position_ned_m, vehicle.velocity_ned_m_s)
