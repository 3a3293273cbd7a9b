"""The station's alerts of its vehicles: raised from telemetry, silence and events, and stored.

The rules live in :mod:`ground_web.alerts` (pure); this module applies them to a vehicle's
:class:`~ground_web.alerts.AlertBook` and records each change in the flight record, so that the
hub only says when something happened.
"""

from __future__ import annotations

import logging
import sqlite3
from collections.abc import Callable
from typing import Any

from ground_web.alerts import (
    CONDITION_CODES,
    SILENCE_CODES,
    Alert,
    AlertBook,
    AlertError,
    AlertLevel,
    AlertLimits,
    silence_condition,
    telemetry_conditions,
)
from ground_web.link import UnknownRequestError
from ground_web.store import Store
from ground_web.vehicle_state import VehicleState

__all__ = ["StationAlerts"]

log = logging.getLogger(__name__)


class StationAlerts:
    """Alerts of the vehicles of one station; ``on_change`` shows a vehicle whose alerts changed."""

    def __init__(
        self, store: Store, limits: AlertLimits, on_change: Callable[[VehicleState], None]
    ) -> None:
        self._store = store
        self._limits = limits
        self._on_change = on_change

    def restored_book(self, vehicle_id: str, now_s: float) -> AlertBook:
        """The alert book of a vehicle at start-up: the alerts still to be seen come back."""
        # Ids carry the start time: unique across restarts.
        return AlertBook(
            vehicle_id,
            limits=self._limits,
            id_prefix=f"a{int(now_s * 1000):x}-",
            kept=[Alert.from_view(v) for v in self._store.shown_alerts(vehicle_id)],
        )

    def record(self, vehicle: VehicleState, changed: list[Alert]) -> None:
        """Record changed alerts in the flight record and show them."""
        if not changed:
            return
        for alert in changed:
            try:
                self._store.put_alert(alert.view())
            except sqlite3.Error as exc:  # shown all the same: the operator must see it
                log.error("cannot store alert %s of %r: %s", alert.id, vehicle.vehicle_id, exc)
        self._on_change(vehicle)

    def raise_event(
        self,
        vehicle: VehicleState,
        now_s: float,
        code: str,
        level: AlertLevel,
        text: str,
        *,
        source: str,
        flight_id: str | None,
    ) -> None:
        """An alert for something that happened once (an event, a withdrawn request)."""
        alert = vehicle.alerts.event(now_s, code, level, text, source=source, flight_id=flight_id)
        self.record(vehicle, [alert])

    def check_telemetry(self, vehicle: VehicleState, data: dict[str, Any], now_s: float) -> None:
        """Raise or clear the alerts a telemetry frame shows (tracking, speed, battery...)."""
        state = vehicle.mission
        conditions = telemetry_conditions(
            data,
            self._limits,
            v_max_m_s=state.v_max_m_s if state is not None else None,
            field=state.field if state is not None else None,
        )
        flight_id = vehicle.flight_id
        changed = vehicle.alerts.observe(now_s, conditions, CONDITION_CODES, flight_id=flight_id)
        # Telemetry flows: the link is not silent.
        changed += vehicle.alerts.observe(now_s, [], SILENCE_CODES, flight_id=flight_id)
        self.record(vehicle, changed)

    def check_silence(self, vehicle: VehicleState, now_s: float) -> None:
        """Raise or clear the alert of a vehicle that has been silent too long."""
        in_air = bool(vehicle.telemetry and vehicle.telemetry.get("in_air"))
        silent_s = None if vehicle.last_seen_s is None else now_s - vehicle.last_seen_s
        conditions = silence_condition(
            silent_s, in_air=in_air, connected=vehicle.session is not None, limits=self._limits
        )
        if conditions or in_air:
            changed = vehicle.alerts.observe(
                now_s, conditions, SILENCE_CODES, flight_id=vehicle.flight_id
            )
            self.record(vehicle, changed)

    def acknowledge(
        self, vehicle: VehicleState, alert_id: str, now_s: float
    ) -> list[dict[str, Any]]:
        """The operator saw an alert (``all``: every one); returns the alerts acknowledged.

        Raises :class:`~ground_web.link.UnknownRequestError` for an id the vehicle has no alert
        with.
        """
        try:
            acked = vehicle.alerts.ack(alert_id, now_s)
        except AlertError as exc:
            raise UnknownRequestError(str(exc)) from None
        self.record(vehicle, acked)
        return [a.view() for a in acked]
