"""A flight's mission versions and the plans they were made from, read from the store once.

``GET /api/flights/{id}`` and the downloads look at the same plans for the field's area, its
fence, the planned paths, the photos and the ground covered; each request reads them once here
instead of once per question.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ground_web.store import MissionRecord, PlanRecord, Store

__all__ = ["FlightVersions"]

#: Acknowledgements of a version the vehicle flew (or may have: ``None``, not answered yet).
_FLOWN_ACKS = (None, "accepted", "duplicate")


@dataclass(frozen=True)
class FlightVersions:
    """The versions of a flight in version order, and the plans of theirs still stored."""

    missions: tuple[MissionRecord, ...]
    plans: Mapping[str, PlanRecord]

    @classmethod
    def read(cls, store: Store, flight_id: str) -> FlightVersions:
        """Every version of ``flight_id`` and each distinct plan, one query each."""
        missions = tuple(store.missions_of_flight(flight_id))
        plans: dict[str, PlanRecord] = {}
        for plan_id in dict.fromkeys(m.plan_id for m in missions):
            plan = store.get_plan(plan_id)
            if plan is not None:
                plans[plan_id] = plan
        return cls(missions, plans)

    def plan_of(self, mission: MissionRecord) -> PlanRecord | None:
        """The plan ``mission`` was made from (None: deleted since)."""
        return self.plans.get(mission.plan_id)

    def flown(self) -> list[MissionRecord]:
        """The versions the vehicle accepted (or may have: not yet answered)."""
        return [m for m in self.missions if m.ack_result in _FLOWN_ACKS]

    def plans_newest_first(self) -> list[PlanRecord]:
        """The stored plan of each version, the newest version's first."""
        return [p for m in reversed(self.missions) if (p := self.plan_of(m)) is not None]

    def latest_plan(self) -> PlanRecord | None:
        """The plan of the newest version whose plan is still stored."""
        plans = self.plans_newest_first()
        return plans[0] if plans else None
