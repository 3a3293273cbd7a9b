"""Battery sorties in the mission executor: the energy guard, the resume's energy check, a landing.

:class:`ExecutorSorties` holds what a mission flown in battery sorties adds to the executor's
tick and commands: each tick in flight, the energy guard (:mod:`onboard_daemon.core.energy_guard`)
ends the sortie early where the reference is when the energy left is what the flight home needs
plus the reserve; on the ground a ``resume`` is refused while the pack cannot fly out to the
breakpoint and back; a landing with the mission unfinished ends the sortie, counts it and tells
the operator to change the battery. Ending a sortie and the flight home are legs
(:mod:`onboard_daemon.core.executor_legs`).
"""

from __future__ import annotations

import math

from onboard_daemon.core.energy_guard import EnergyWatch, energy_due, resume_energy_need
from onboard_daemon.core.executor_io import VehicleSnapshot
from onboard_daemon.core.executor_photos import ExecutorPhotos
from onboard_daemon.core.mission import MissionPlan
from shared.messages import SORTIE_COMPLETED, SORTIE_ENERGY_LOW, EventLevel

__all__ = ["ExecutorSorties"]


class ExecutorSorties(ExecutorPhotos):
    """The energy guard and a sortie's landing (see :mod:`executor_sorties`)."""

    def _energy_low(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> bool:
        """The energy guard: end the sortie here if the pack holds no more than the flight home,
        the reserve and the margin (True: it ended)."""
        assert plan.energy is not None
        home_n, home_e = self._home_xy(plan)
        north, east, down = vehicle.position_ned_m
        self._energy_watch, need = energy_due(
            self._energy_watch,
            plan.energy,
            self.config.energy,
            now_s=self._now_s,
            battery_fraction=vehicle.battery_fraction,
            distance_home_m=math.hypot(north - home_n, east - home_e),
            height_m=max(-down, 0.0),
            speed_m_s=plan.cruise_speed_m_s,
        )
        if need is None:
            return False
        self._resume = self._current_resume_point()
        self._event(
            EventLevel.WARNING,
            SORTIE_ENERGY_LOW,
            f"battery at {vehicle.battery_fraction:.0%}: {need.describe()}; the sortie ends"
            f" early, at segment {self._resume.segment_index},"
            f" {self._resume.distance_along_m:.1f} m along",
        )
        self._end_sortie(self._commanded_state(), "energy for the flight home")
        return True

    def _sortie_landed(self) -> None:
        plan = self._plan
        count = self.sortie
        assert plan is not None and count is not None
        self._returning = False
        self._sorties_done += 1
        self._energy_watch = EnergyWatch()
        self._pending.persist = True
        point = self._resume
        self._event(
            EventLevel.INFO,
            SORTIE_COMPLETED,
            f"sortie {count.index} of {count.count} done: change the battery, then send resume"
            f" (it continues at segment {point.segment_index}/{plan.segment_count},"
            f" {point.distance_along_m:.1f} m along)",
        )

    def _energy_refusal(self, plan: MissionPlan, vehicle: VehicleSnapshot) -> str | None:
        """Why a resume from the ground may not take off on this pack (None: it may)."""
        if plan.energy is None or vehicle.in_air or vehicle.battery_fraction is None:
            return None
        point = self._current_resume_point()
        i = min(point.segment_index, plan.segment_count - 1)
        bp_n, bp_e = plan.point_at(i, point.distance_along_m)
        home_n, home_e = self._home_xy(plan)
        here_n, here_e, _ = vehicle.position_ned_m
        need = resume_energy_need(
            plan.energy,
            self.config.energy,
            battery_fraction=vehicle.battery_fraction,
            out_and_back_m=math.hypot(bp_n - here_n, bp_e - here_e)
            + math.hypot(bp_n - home_n, bp_e - home_e),
            height_m=plan.mission.altitude_m,
            speed_m_s=plan.cruise_speed_m_s,
        )
        if need is None:
            return None
        return (
            f"the battery at {vehicle.battery_fraction:.0%} cannot fly out to the breakpoint and"
            f" back ({need.describe()}): change the battery first"
        )
