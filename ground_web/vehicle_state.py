"""What the hub holds for each vehicle: its link, mission, flight, alerts, queue and waiters."""

from __future__ import annotations

import asyncio
import functools
from dataclasses import dataclass, field
from typing import Any

from ground_web.alerts import AlertBook, FieldArea
from ground_web.delivery import DeliveryQueue, RequestKey
from ground_web.link import HubError, VehicleSession
from ground_web.store import MissionRecord
from shared.geo import GeoPoint
from shared.messages import Ack

__all__ = ["MissionState", "Ticket", "VehicleState"]


@dataclass(frozen=True)
class Ticket:
    """A queued request a caller may wait for with :meth:`ground_web.hub.Hub.wait`."""

    vehicle_id: str
    key: RequestKey
    what: str
    expires_s: float
    lifetime_s: float
    cancel_path: str
    future: asyncio.Future[Ack]
    flight_id: str | None = None


@dataclass
class MissionState:
    """The mission version a vehicle should fly, and what the hub has seen of it."""

    record: MissionRecord
    acked: bool
    plan: dict[str, Any] | None = None
    # The vehicle reported a phase other than idle for this mission.
    active_seen: bool = False

    @property
    def v_max_m_s(self) -> float | None:
        limits = self.record.body.get("limits")
        value = limits.get("v_max_m_s") if isinstance(limits, dict) else None
        return float(value) if isinstance(value, int | float) else None

    @functools.cached_property
    def field(self) -> FieldArea | None:
        points = self.record.body.get("turning_points") or []
        return FieldArea.around([GeoPoint(p["lat"], p["lon"]) for p in points])


@dataclass
class VehicleState:
    """One registered vehicle as the hub sees it."""

    vehicle_id: str
    session: VehicleSession | None = None
    last_seen_s: float | None = None
    telemetry: dict[str, Any] | None = None
    hello: dict[str, Any] | None = None
    mission: MissionState | None = None
    flight_id: str | None = None
    alerts: AlertBook = field(default_factory=lambda: AlertBook(""))
    queue: DeliveryQueue = field(default_factory=DeliveryQueue)
    # The callers waiting for an ack, by the request they wait for.
    waiters: dict[RequestKey, asyncio.Future[Ack]] = field(default_factory=dict)
    seq: int = 0

    def resolve(self, key: RequestKey, ack: Ack) -> None:
        future = self.waiters.pop(key, None)
        if future is not None and not future.done():
            future.set_result(ack)

    def fail(self, key: RequestKey, error: HubError) -> None:
        """Give a waiting caller ``error`` (marked retrieved: it may have stopped waiting)."""
        future = self.waiters.pop(key, None)
        if future is not None and not future.done():
            future.set_exception(error)
            future.exception()
