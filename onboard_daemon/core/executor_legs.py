"""The legs the mission executor flies: planning them, starting and advancing them, re-planning.

:class:`ExecutorLegs` builds a :class:`~onboard_daemon.core.mission.MissionPlan` and checks it may
be flown from the vehicle's estimate, plans the transit, segment and brake legs from a commanded
state, starts a mission (arm, wait for the pilot, or transit at once), advances from leg to leg as
time runs and finishes the mission after the last segment. Everything that plans a leg plans it
before it assigns anything, so a leg that cannot be planned changes nothing.

Battery sorties: finishing the segment before one of the mission's ``sortie_starts`` (or the energy
guard, in the executor's tick) ends the sortie: the breakpoint is stored as the resume point, a
home leg flies to the landing point at mission altitude (phase transit), and on arrival the
vehicle lands (phase ending). On the ground the mission waits for ``resume`` in idle, as after any
landing with the mission unfinished; a resume takes off and flies to the breakpoint.
"""

from __future__ import annotations

import math
from dataclasses import replace

from onboard_daemon.core.arrival import Arrival
from onboard_daemon.core.energy_guard import EnergyWatch
from onboard_daemon.core.executor_io import RequestKind, VehicleSnapshot
from onboard_daemon.core.executor_state import ExecutorState, estimate_sample
from onboard_daemon.core.legs import Leg, LegKind, LegState, VerticalMove
from onboard_daemon.core.mission import MissionError, MissionPlan
from onboard_daemon.core.offboard import Offboard
from onboard_daemon.core.phases import Phase, Trigger
from onboard_daemon.core.photos import first_at_or_after, remap_next
from onboard_daemon.core.progress import ResumePoint, advance_flown
from onboard_daemon.core.safety import GuardTrip, MissionArea, check_flight, check_mission_start
from onboard_daemon.core.sorties import ends_sortie
from shared.messages import (
    MISSION_COMPLETED,
    SORTIE_RETURNING,
    EndBehaviour,
    EventLevel,
    Mission,
    StartBehaviour,
)
from shared.trajectory import Limits
from shared.trajectory.stop_free_entry import Entry, entry
from shared.trajectory.stop_free_transit import approach

__all__ = ["ExecutorLegs", "flies_at_once"]

#: Along a segment, the state is saved again after the vehicle has flown this far.
_SAVE_EVERY_M = 10.0
# A commanded start accelerating less than this is steady (a hover, a cruise): an approach at
# speed plans from its position and velocity alone.
_STEADY_M_S2 = 0.05
_MOVING_M_S = 1e-6


class ExecutorLegs(ExecutorState):
    """Plans, starts and advances the legs of the plan flown (see :mod:`executor_legs`)."""

    # --- building and checking the plan ----------------------------------------------------

    def _build(
        self, mission: Mission, vehicle: VehicleSnapshot, limits: Limits | None
    ) -> MissionPlan:
        ceiling_m = self.config.plausibility.ceiling_m
        if not mission.altitude_m <= ceiling_m:
            raise MissionError(
                f"mission altitude {mission.altitude_m:.1f} m is above the ceiling of"
                f" {ceiling_m:.1f} m above home"
            )
        plan = MissionPlan.build(
            mission,
            vehicle.origin,
            limits=limits,
            max_distance_m=self.config.max_mission_distance_m,
            fence_tolerance_m=self.config.fence_tolerance_m,
            flight=self._prepared,
            cruise_margin_m_s=self.config.cruise_margin_m_s,
        )
        if plan.home_xy_m is not None:
            # The flight home must not trip the far-from-field guard half way.
            far_m = self._mission_area(plan).distance_m(plan.home_xy_m)
            allowed_m = self.config.plausibility.max_distance_from_field_m
            if not far_m <= allowed_m:
                raise MissionError(
                    f"the home point is {far_m:.0f} m from the field (more than the"
                    f" {allowed_m:.0f} m the vehicle may fly from it)"
                )
        return plan

    def _mission_area(self, plan: MissionPlan) -> MissionArea:
        if self._area is None or self._area[0] is not plan:
            fence = None if plan.fence is None else plan.fence.ring_xy_m
            self._area = (plan, MissionArea.of(plan.points_xy_m, fence))
        return self._area[1]

    def _start_refusal(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> str | None:
        """Why ``plan`` may not be flown from the vehicle's estimate now (None: it may)."""
        if not estimate_sample(vehicle).finite:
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
            estimate_sample(vehicle),
            area=self._mission_area(plan),
            reference_ned_m=at_measurement,
            reference_velocity_ned_m_s=reference_now.velocity_ned_m_s,
            v_max_m_s=plan.speed_limit_m_s,
            v_max_vertical_m_s=self.config.vertical_limits.v_max_m_s,
            limits=self.config.plausibility,
        )

    # --- legs ------------------------------------------------------------------------------

    def _start_mission(
        self, vehicle: VehicleSnapshot, reason: str, transit: Leg | None = None
    ) -> None:
        """From the ground or hovering: take off, wait for the pilot, or go straight to transit.

        ``transit`` is the leg to fly at once if the caller planned it already.
        """
        plan = self._plan
        assert plan is not None
        behaviour = plan.mission.start_behaviour
        if not vehicle.in_air:
            # A sortie from the ground: a fresh pack, so the battery reactions start afresh.
            self._takeoff_xy_m = (vehicle.position_ned_m[0], vehicle.position_ned_m[1])
            self._camera = self._camera.new_sortie()
            self._latches = replace(self._latches, battery_acted=False)
            self._energy_watch = EnergyWatch()
        if flies_at_once(plan, vehicle):
            self._start_transit(vehicle, Trigger.OFFBOARD, reason, transit)
        elif behaviour is StartBehaviour.ARM_AND_TAKEOFF and not vehicle.in_air:
            # Armed already: what the arming phase will see is PX4's state from a landing.
            self._rearm_once = vehicle.armed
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
            if self._returning:  # the sortie ended: home first, whatever interrupted it
                leg = self._home_leg(plan, vehicle.state, self._resume)
            else:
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
        if plan.flight is not None and target.segment_index < plan.segment_count:
            # Stop-free: to where the vehicle waits to join the path at speed (a run-up), or
            # onto the run-up without waiting where that keeps to the same ground.
            joined = entry(plan.flight, target.segment_index, target.distance_along_m)
            stopping = self._leg_from_state(
                plan,
                LegKind.TRANSIT,
                joined.index,
                joined.offset_m,
                state,
                target_xy_m=joined.rest_xy_m,
            )
            return self._transit_at_speed(plan, joined, state, stopping) or stopping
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

    @staticmethod
    def _transit_at_speed(
        plan: MissionPlan, joined: Entry, state: LegState, stopping: Leg
    ) -> Leg | None:
        """``stopping`` flown onto the run-up at speed (:func:`approach`), or ``None`` where the
        start is accelerating (a change mid-turn), the approach strays from ``stopping``'s
        ground or the altitude change would outlast it."""
        if joined.run_up is None or joined.onward is None or plan.flight is None:
            return None
        if any(abs(a) > _STEADY_M_S2 for a in state.acceleration_ned_m_s2[:2]):
            return None
        velocity = (state.velocity_ned_m_s[0], state.velocity_ned_m_s[1])
        horizontal = approach(
            (state.xy_m, velocity),
            joined.run_up,
            stopping.horizontal,
            plan.limits,
            jerk_max_m_s3=plan.flight.jerk_max_m_s3,
        )
        if horizontal is None or stopping.vertical.duration_s > horizontal.duration_s:
            return None
        return replace(stopping, horizontal=horizontal)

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

    def _segment_leg(
        self,
        index: int,
        start_xy: tuple[float, float] | None,
        t0_s: float,
        *,
        at_speed: bool = False,
    ) -> Leg | None:
        """The leg flying segment ``index`` (from ``start_xy`` on it, default its start);
        ``at_speed``: a stop-free transit arrived there at the path's speed, past the run-up."""
        plan = self._plan
        assert plan is not None
        if index >= plan.segment_count:
            return None
        seg = plan.segments[index]
        start = seg.start_xy_m if start_xy is None else start_xy
        self._arm_fence(True)
        self._resume = ResumePoint(index, plan.offset_of(index, start))
        if plan.flight is not None:
            # Stop-free: from a transit, join the path at speed; else fly on along it.
            down = VerticalMove.level(plan.down_m)
            if start_xy is None:
                return Leg(
                    LegKind.SEGMENT, index, 0.0, plan.flight.flown_segment(index), down, t0_s
                )
            joined = entry(plan.flight, index, self._resume.distance_along_m)
            flown = joined.onward if at_speed and joined.onward is not None else joined.segment
            return Leg(LegKind.SEGMENT, joined.index, 0.0, flown, down, t0_s)
        return Leg.rest_to_rest(
            segment_index=index,
            start_xy_m=start,
            end_xy_m=seg.end_xy_m,
            down_m=plan.down_m,
            limits=plan.limits,
            t0_s=t0_s,
            segment_kind=plan.kinds[index].value,
        )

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

    def _watch_arrival(self, leg: Leg, vehicle: VehicleSnapshot) -> Arrival:
        """This tick's view of the transit ``leg``: how near the vehicle is to its reference."""
        watched = self._arrival
        arrival = watched[1] if watched is not None and watched[0] is leg else Arrival(self._now_s)
        sample = leg.sample(self._leg_s)
        ref, ref_v = sample.position_ned_m, sample.velocity_ned_m_s
        p, v = vehicle.position_ned_m, vehicle.velocity_ned_m_s
        arrival = arrival.watch(
            self._now_s,
            math.hypot(p[0] - ref[0], p[1] - ref[1]),
            self.config.arrival,
            math.hypot(v[0] - ref_v[0], v[1] - ref_v[1]),
        )
        self._arrival = (leg, arrival)
        return arrival

    def _advance_legs(self, vehicle: VehicleSnapshot) -> None:
        plan, leg = self._plan, self._leg
        assert plan is not None and leg is not None
        arrival = self._watch_arrival(leg, vehicle) if leg.kind is LegKind.TRANSIT else None
        while leg.finished(self._leg_s) and leg.kind is not LegKind.BRAKE:
            i = leg.segment_index
            if leg.kind is LegKind.HOME:
                self._end_with(EndBehaviour.LAND, "home: landing at the end of the sortie")
                return
            if leg.kind is LegKind.TRANSIT:
                moving = math.hypot(*leg.horizontal.end_velocity_xy_m_s) > _MOVING_M_S
                t0_s = leg.end_s
                if not moving and arrival is not None:
                    # Hover at the transit's end until the vehicle is there (core/arrival.py).
                    arrival = arrival.arrived_at(self._now_s)
                    self._arrival = (leg, arrival)
                    if not arrival.settled(self._now_s, self.config.arrival):
                        return
                    if arrival.arrived_s != self._now_s:
                        t0_s = self._leg_s  # it waited: the line starts now, not in the past
                start = plan.point_at(i, leg.offset_m) if i < plan.segment_count else leg.end_xy_m
                # From a resume point: the photos behind it were taken, or are not flown now.
                skip = first_at_or_after(plan.mission.photos, ResumePoint(i, leg.offset_m))
                self._photo_next = max(self._photo_next, skip)
                nxt = self._segment_leg(i, start, t0_s, at_speed=moving)
                if nxt is None:
                    self._finish_mission()
                    return
                self._leg = leg = nxt
                self._go(Trigger.ARRIVED, f"reached segment {i}")
                continue
            self._resume = ResumePoint(i + 1, 0.0)
            self._pending.persist = True
            if i + 1 < plan.segment_count and ends_sortie(plan.sortie_starts, i + 1):
                self._end_sortie(leg.sample(leg.end_s), f"planned break before segment {i + 1}")
                return
            nxt = self._segment_leg(i + 1, None, leg.end_s)
            if nxt is None:
                self._finish_mission()
                return
            self._leg = leg = nxt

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

    # --- battery sorties -------------------------------------------------------------------

    def _home_xy(self, plan: MissionPlan) -> tuple[float, float]:
        """Where a sortie lands: the mission's home, else where this sortie took off, else the
        local origin (PX4's home, unless its estimator started elsewhere)."""
        if plan.home_xy_m is not None:
            return plan.home_xy_m
        return self._takeoff_xy_m if self._takeoff_xy_m is not None else (0.0, 0.0)

    def _home_leg(self, plan: MissionPlan, state: LegState, breakpoint: ResumePoint) -> Leg:
        """To the landing point at mission altitude from any commanded state (assigns nothing);
        the leg names the breakpoint where the next sortie continues."""
        return self._leg_from_state(
            plan,
            LegKind.HOME,
            breakpoint.segment_index,
            breakpoint.distance_along_m,
            state,
            target_xy_m=self._home_xy(plan),
        )

    def _end_sortie(self, state: LegState, reason: str) -> None:
        """End the sortie at the resume point (the breakpoint) and fly home from ``state``."""
        plan = self._plan
        assert plan is not None
        leg = self._home_leg(plan, state, self._resume)
        self._leg = leg
        self._returning = True
        self._arm_fence(False)  # the landing point may lie outside the field
        self._pending.persist = True
        count = self.sortie
        assert count is not None  # a plan that ends sorties has them
        point = self._resume
        self._event(
            EventLevel.INFO,
            SORTIE_RETURNING,
            f"sortie {count.index} of {count.count} ends ({reason}): flying home to land; the"
            f" next continues at segment {point.segment_index}/{plan.segment_count},"
            f" {point.distance_along_m:.1f} m along",
        )
        self._go(Trigger.SORTIE_END, reason)

    # --- re-planning the same path ---------------------------------------------------------

    def _replan_same_path(self, plan: MissionPlan, reason: str, limits: Limits | None) -> None:
        """Swap in a plan with the same turning points, continuing from the commanded state.

        ``limits`` is the operator's override the plan was built with (None: the mission's own).
        The leg is planned before anything is assigned, so a failure changes nothing.
        """
        leg = self._leg
        new_leg: Leg | None = None
        if self._phase in (Phase.TRANSIT, Phase.COVERAGE) and leg is not None:
            new_leg = self._replanned_leg(plan, leg)
        if self._plan is not None:
            old = self._plan.mission.photos
            self._photo_next = remap_next(old, self._photo_next, plan.mission.photos)
        self._plan = plan
        self._limits_override = limits
        self._pending.persist = True
        if new_leg is not None:
            self._leg = new_leg
            if new_leg.kind is LegKind.SEGMENT:
                self._arm_fence(True)
            rejoins = new_leg.kind is LegKind.TRANSIT and self._phase is Phase.COVERAGE
            self._go(Trigger.REJOIN if rejoins else Trigger.REPLAN, reason)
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
        if leg.kind is LegKind.HOME:
            return self._home_leg(plan, state, self._resume)
        if leg.kind is not LegKind.SEGMENT:
            return self._transit_leg(plan, state, ResumePoint(leg.segment_index, leg.offset_m))
        if plan.flight is not None:
            # Stop-free: back to where the path is joined at the new speed, from the moving
            # state; the way there is checked against the turn area like any switch.
            new_leg = self._transit_leg(plan, state, self._current_resume_point())
        else:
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


def flies_at_once(plan: MissionPlan, vehicle: VehicleSnapshot) -> bool:
    """Starting ``plan`` goes straight to transit: the vehicle flies, in offboard or with a
    mission that takes off by itself."""
    return vehicle.flying and (
        vehicle.offboard or plan.mission.start_behaviour is StartBehaviour.ARM_AND_TAKEOFF
    )
