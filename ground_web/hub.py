"""The vehicle hub: link sessions, reliable mission delivery, commands, UI fan-out.

The hub is transport-agnostic (no web framework here): a websocket endpoint hands it a
:class:`~ground_web.link.VehicleSession` after authenticating the hello, feeds it the frames it
receives and drains ``session.outbox`` into the socket. The hub never awaits the network, so a
slow vehicle or browser cannot stall another. Its parts: the delivery queue
(:mod:`ground_web.delivery`), the flight-end rules (:mod:`ground_web.flight_rules`), the alerts
(:mod:`ground_web.alerts`, applied by :mod:`ground_web.station_alerts`), the telemetry batches
(:mod:`ground_web.telemetry_buffer`), what it holds per vehicle (:mod:`ground_web.vehicle_state`),
sessions and errors (:mod:`ground_web.link`).

Delivery rules
--------------
The queue's rules (lifetimes, supersedes, ack matching, fates) are decided by the pure
:class:`~ground_web.delivery.DeliveryQueue`; the hub wires it to the store, the sockets and the
callers waiting for acks.

* Each vehicle has one queue of requests (mission versions and commands), in the order the
  operator made them. Each request is stamped with a lifetime (``issued_at_s``,
  ``expires_at_s``: ``mission_ttl_s`` / ``command_ttl_s``), sent, and re-sent every
  ``resend_interval_s`` while the vehicle is connected, also after a reconnect, until it is
  acknowledged or it ends: withdrawn when its lifetime is over, cancelled by the operator
  (:meth:`Hub.cancel_mission`, :meth:`Hub.cancel_command`) or superseded. Acks are matched by
  (mission_id, version) or command_id, so an ack of any of the copies counts.
* Superseding: a newer mission version or mission supersedes an older queued one; a stop command
  (:data:`~shared.messages.STOP_COMMANDS`: pause, abort, land, return) supersedes every older
  queued mission and non-stop command. Nothing supersedes a queued stop command.
* A refusal with ``retry_later`` (the vehicle's home is not known yet) keeps the request queued
  as *waiting*; it is sent again until accepted or withdrawn.
* On a hello the hub compares the vehicle's (mission_id, version) with the mission it should
  fly: the vehicle holding the queued version counts as its ack. A mission that was
  acknowledged and that the vehicle no longer holds is never sent again (the operator starts it
  anew); a warning event says so.
* After a restart of the ground station a stored mission version that was never acknowledged is
  queued again only while its lifetime lasts; otherwise it is marked withdrawn in the store.
  Commands are not stored: they are never re-sent across a restart.
* Callers queue with :meth:`Hub.queue_mission` / :meth:`Hub.queue_command` and wait for the ack
  with :meth:`Hub.wait` (:meth:`Hub.deliver_mission` / :meth:`Hub.send_command` do both), which
  raise :class:`VehicleOfflineError`, :class:`RefusedError`, :class:`WithdrawnError` or
  :class:`AckTimeoutError`; the timeout message says when the still-queued request will be
  withdrawn and how to cancel it.
* A flight starts with the first version of a mission and ends when the vehicle reports the
  mission finished or aborted (telemetry phase or event code), or when its first version is
  refused. Telemetry is buffered and written in batches.
* Each UI subscriber has a bounded queue; when it is full the oldest frame is dropped.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import secrets
import sqlite3
import time
import uuid
from collections.abc import Callable
from typing import Any

from ground_web.alerts import AlertLevel, AlertLimits
from ground_web.delivery import (
    Ended,
    Request,
    RequestKey,
    RequestState,
    is_accepted,
    stamp,
    utc_text,
)
from ground_web.flight_rules import event_ends_flight, flight_end
from ground_web.link import (
    AckTimeoutError,
    HubError,
    RefusedError,
    UiSubscriber,
    UnknownRequestError,
    UnknownVehicleError,
    VehicleOfflineError,
    VehicleSession,
    WithdrawnError,
)
from ground_web.settings import GroundSettings
from ground_web.station_alerts import StationAlerts
from ground_web.store import FlightRecord, MissionRecord, Store, hash_token
from ground_web.telemetry_buffer import TelemetryBuffer
from ground_web.vehicle_state import MissionState, Ticket, VehicleState
from shared.messages import (
    Ack,
    AckOf,
    AckResult,
    Command,
    Envelope,
    ErrorMessage,
    Event,
    EventLevel,
    Hello,
    MessageError,
    Mission,
    Phase,
    Telemetry,
    Welcome,
    clip_text,
    make_envelope,
    parse_envelope,
)

__all__ = ["Hub", "Ticket"]

log = logging.getLogger(__name__)


class Hub:
    """Vehicle sessions and UI subscribers over a :class:`Store`. Call :meth:`start` first."""

    def __init__(
        self,
        store: Store,
        settings: GroundSettings,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self._store = store
        self._settings = settings
        self._clock = clock
        self._vehicles: dict[str, VehicleState] = {}
        self._subscribers: set[UiSubscriber] = set()
        self._telemetry = TelemetryBuffer(store, settings.telemetry_flush_rows)
        self._tasks: list[asyncio.Task[None]] = []
        limits = AlertLimits(
            tracking_error_m=settings.alert_tracking_error_m,
            over_speed_margin_m_s=settings.alert_over_speed_margin_m_s,
            low_battery_fraction=settings.alert_low_battery_fraction,
            critical_battery_fraction=settings.alert_critical_battery_fraction,
            eta_max_s=settings.alert_eta_max_s,
            far_from_field_m=settings.alert_far_from_field_m,
            silent_s=settings.link_stale_s,
        )
        self._alerts = StationAlerts(store, limits, self._publish_vehicle)
        for vehicle_id in store.vehicle_ids():
            self._restore(vehicle_id)

    # -- lifecycle ---------------------------------------------------------------------------

    def _restore(self, vehicle_id: str) -> VehicleState:
        vehicle = VehicleState(vehicle_id)
        self._vehicles[vehicle_id] = vehicle
        now_s = self._clock()
        vehicle.alerts = self._alerts.restored_book(vehicle_id, now_s)
        while (record := self._store.latest_mission(vehicle_id)) is not None:
            acked = record.ack_result in (AckResult.ACCEPTED, AckResult.DUPLICATE)
            expires = record.body.get("expires_at_s")
            if acked or (isinstance(expires, int | float) and now_s < expires):
                break
            # Never acknowledged and its lifetime is over: it must not reach the vehicle now.
            reason = (
                f"its lifetime ended at {utc_text(expires)} while the ground station was down"
                if isinstance(expires, int | float)
                else "stored without a lifetime by an older ground station"
            )
            self._store.set_mission_withdrawn(record.mission_id, record.version, reason, now_s)
            if record.version == 1:
                self._store.end_flight(record.flight_id, now_s, RequestState.WITHDRAWN.value)
            vehicle.queue.note_ended(
                Mission.model_validate(record.body), RequestState.WITHDRAWN, reason, now_s
            )
        if record is not None:
            vehicle.mission = MissionState(record, acked)
            plan = self._store.get_plan(record.plan_id)
            vehicle.mission.plan = plan.result if plan else None
        flight = self._store.open_flight(vehicle_id)
        vehicle.flight_id = flight.id if flight else None
        return vehicle

    def _queue_restored(self, vehicle: VehicleState) -> None:
        """Queue a stored, unacknowledged mission version that is still within its lifetime."""
        state = vehicle.mission
        if state is None or state.acked or vehicle.flight_id != state.record.flight_id:
            return
        vehicle.queue.restore(Mission.model_validate(state.record.body))

    async def start(self) -> None:
        for vehicle in self._vehicles.values():
            self._queue_restored(vehicle)
        self._tasks = [
            asyncio.create_task(self._resend_loop(), name="hub-resend"),
            asyncio.create_task(self._flush_loop(), name="hub-flush"),
        ]

    async def stop(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks = []
        for vehicle in self._vehicles.values():
            if vehicle.session is not None:
                vehicle.session.close(1001, "ground station shutting down")
            for key in list(vehicle.waiters):
                vehicle.fail(key, VehicleOfflineError("ground station shutting down"))
        try:
            self.flush_telemetry()
        except sqlite3.Error as exc:
            log.error("lost %d telemetry rows at shutdown: %s", len(self._telemetry), exc)

    async def _resend_loop(self) -> None:
        next_resend_s = self._clock() + self._settings.resend_interval_s
        while True:
            # Wake for the next resend or the next lifetime end, whichever is first, so that a
            # request is withdrawn (and the views say so) when its lifetime ends.
            ends = [v.queue.next_expiry_s() for v in self._vehicles.values()]
            wake_s = min([next_resend_s, *(e for e in ends if e is not None)])
            await asyncio.sleep(min(max(wake_s - self._clock(), 0.01), 60.0))
            now_s = self._clock()
            resend = now_s >= next_resend_s
            if resend:
                next_resend_s = now_s + self._settings.resend_interval_s
            self.tick(now_s, resend=resend)

    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self._settings.telemetry_flush_interval_s)
            try:
                self.flush_telemetry()
            except sqlite3.Error as exc:  # disk full, locked: keep the rows, try again
                log.error("cannot store %d telemetry rows: %s", len(self._telemetry), exc)

    def flush_telemetry(self) -> int:
        """Write buffered telemetry in one transaction; returns the number of rows.

        On a database error the rows stay buffered (see
        :class:`~ground_web.telemetry_buffer.TelemetryBuffer`) and the error propagates.
        """
        return self._telemetry.flush()

    # -- registration and authentication -----------------------------------------------------

    def register_vehicle(self, vehicle_id: str, token: str | None = None) -> str:
        """Register a vehicle (or replace its token); returns the token, generated if None."""
        token = token or secrets.token_urlsafe(24)
        self._store.set_vehicle_token(vehicle_id, token, self._clock())
        if vehicle_id not in self._vehicles:
            self._restore(vehicle_id)
        return token

    def rotate_token(self, vehicle_id: str) -> str:
        """A new generated link token for a registered vehicle; its open link is closed."""
        self._vehicle(vehicle_id)
        token = self.register_vehicle(vehicle_id)
        self._close_link(vehicle_id, "the link token was rotated; reconnect with the new one")
        return token

    def revoke_token(self, vehicle_id: str) -> None:
        """No token of this vehicle is accepted any more; its open link is closed."""
        self._vehicle(vehicle_id)
        self._store.revoke_vehicle_token(vehicle_id)
        self._close_link(vehicle_id, "the link token was revoked")

    def _close_link(self, vehicle_id: str, reason: str) -> None:
        session = self._vehicles[vehicle_id].session
        if session is not None:
            log.warning("closing the link of vehicle %r: %s", vehicle_id, reason)
            session.close(4401, reason)

    def authenticate(self, vehicle_id: str, token: str) -> bool:
        """Constant-time check of a vehicle's link token."""
        expected = self._store.vehicle_token_hash(vehicle_id)
        # Compare even for an unknown vehicle, so timing does not reveal which ids exist.
        return secrets.compare_digest(expected or "0" * 64, hash_token(token)) and (
            expected is not None
        )

    def vehicle_ids(self) -> list[str]:
        return sorted(self._vehicles)

    def _vehicle(self, vehicle_id: str) -> VehicleState:
        try:
            return self._vehicles[vehicle_id]
        except KeyError:
            raise UnknownVehicleError(f"no vehicle {vehicle_id!r} is registered") from None

    # -- link --------------------------------------------------------------------------------

    def _send(self, vehicle: VehicleState, body: Any, ack_of: int | None = None) -> int:
        if vehicle.session is None or vehicle.session.closed:
            return -1
        vehicle.seq += 1
        envelope = make_envelope(body, seq=vehicle.seq, sent_at_s=self._clock(), ack_of=ack_of)
        if not vehicle.session.offer(envelope.to_json()):
            return -1
        return vehicle.seq

    def attach(self, hello: Hello, hello_seq: int) -> VehicleSession:
        """Open a session for an authenticated hello: welcome, then reconcile the mission."""
        vehicle = self._vehicle(hello.vehicle_id)
        if vehicle.session is not None:
            vehicle.session.close(4409, "replaced by a newer connection of the same vehicle")
        session = VehicleSession(hello.vehicle_id)
        vehicle.session = session
        vehicle.last_seen_s = self._clock()
        vehicle.hello = hello.model_dump(mode="json", exclude={"token"})
        self._send(
            vehicle,
            Welcome(vehicle_id=hello.vehicle_id, server_time_s=self._clock()),
            ack_of=hello_seq,
        )
        self._reconcile(vehicle, hello.mission_id, hello.mission_version)
        self._publish_vehicle(vehicle)
        return session

    def _reconcile(
        self, vehicle: VehicleState, mission_id: str | None, version: int | None
    ) -> None:
        state = vehicle.mission
        if state is not None and vehicle.flight_id == state.record.flight_id:
            record = state.record
            if (mission_id, version) == (record.mission_id, record.version):
                if not state.acked:
                    # The vehicle holds it already; the ack was lost with the old link.
                    ack = Ack(
                        of_type=AckOf.MISSION,
                        ref_id=record.mission_id,
                        version=record.version,
                        result=AckResult.DUPLICATE,
                    )
                    self._on_ack(vehicle, ack)
            elif state.acked:
                # An acknowledged mission is never sent again: only a request fresh from the
                # operator may make the vehicle fly.
                holds = f"mission {mission_id!r} v{version}" if mission_id else "no mission"
                self._warn(
                    vehicle,
                    "mission_not_resent",
                    f"the vehicle reports {holds}, not the acknowledged mission "
                    f"{record.mission_id!r} v{record.version}; it is not sent again: start it "
                    "anew if it should fly",
                )
        # Everything still queued, in order.
        for request in vehicle.queue:
            self._transmit(vehicle, request)

    def detach(self, session: VehicleSession) -> None:
        """The socket of ``session`` closed; queued requests stay queued for the next link."""
        session.closed = True
        vehicle = self._vehicles.get(session.vehicle_id)
        if vehicle is None or vehicle.session is not session:
            return
        vehicle.session = None
        self._publish_vehicle(vehicle)

    def receive(self, session: VehicleSession, text: str | bytes) -> None:
        """Handle one frame from the vehicle of ``session``."""
        vehicle = self._vehicles.get(session.vehicle_id)
        if vehicle is None or vehicle.session is not session:
            return
        vehicle.last_seen_s = self._clock()
        try:
            envelope = parse_envelope(text)
        except MessageError as exc:
            self._send(vehicle, ErrorMessage(error=clip_text(str(exc))))
            return
        try:
            self._dispatch(vehicle, envelope)
        except sqlite3.Error as exc:
            # Keep the link up: the vehicle must still get acks and commands.
            log.error("database error handling %s from %r: %s", envelope.body.type,
                      vehicle.vehicle_id, exc)  # fmt: skip

    def _dispatch(self, vehicle: VehicleState, envelope: Envelope) -> None:
        body = envelope.body
        if isinstance(body, Telemetry | Event) and body.vehicle_id != vehicle.vehicle_id:
            self._send(
                vehicle,
                ErrorMessage(
                    error=f"{body.type} names vehicle {body.vehicle_id!r}, "
                    f"but this link belongs to {vehicle.vehicle_id!r}",
                    ref_seq=envelope.seq,
                ),
            )
            return
        if isinstance(body, Ack):
            self._on_ack(vehicle, body)
        elif isinstance(body, Telemetry):
            self._on_telemetry(vehicle, body)
        elif isinstance(body, Event):
            self._on_event(vehicle, body)
        elif isinstance(body, ErrorMessage):
            self._store.add_event(
                vehicle.flight_id,
                vehicle.vehicle_id,
                self._clock(),
                {"level": "warning", "code": "link_error", "text": body.error},
            )
        else:
            self._send(
                vehicle,
                ErrorMessage(
                    error=f"a vehicle may not send {body.type!r} frames", ref_seq=envelope.seq
                ),
            )

    def _transmit(self, vehicle: VehicleState, request: Request) -> None:
        if self._send(vehicle, request.body) >= 0:
            request.sent += 1

    def tick(self, now_s: float | None = None, *, resend: bool = True) -> None:
        """Withdraw requests whose lifetime is over; re-send the rest (if ``resend``)."""
        now_s = self._clock() if now_s is None else now_s
        for vehicle in self._vehicles.values():
            for ended in vehicle.queue.due(now_s):
                self._on_ended(vehicle, ended)
            self._alerts.check_silence(vehicle, now_s)
            if resend and vehicle.session is not None:
                for request in vehicle.queue:
                    self._transmit(vehicle, request)

    def resend_due(self) -> None:
        """Withdraw what is over and re-send everything else now."""
        self.tick()

    def _on_ended(self, vehicle: VehicleState, ended: Ended) -> None:
        """A queued request ended without an ack: tell its caller, store it, fall back."""
        error_type = WithdrawnError if ended.state is RequestState.WITHDRAWN else HubError
        vehicle.fail(ended.key, error_type(ended.message()))
        body = ended.body
        if isinstance(body, Mission):
            self._store.set_mission_withdrawn(
                body.mission_id, body.version, ended.reason, ended.at_s
            )
            current = vehicle.mission
            if ended.fall_back and (
                current is not None
                and (current.record.mission_id, current.record.version)
                == (body.mission_id, body.version)
            ):
                self._fall_back(vehicle, current, ended.state.value)
        self._store.add_event(
            vehicle.flight_id,
            vehicle.vehicle_id,
            ended.at_s,
            {"level": "warning", "code": f"request_{ended.state.value}",
             "text": f"{ended.describe()} {ended.state.value}: {ended.reason}"},
        )  # fmt: skip
        if ended.state is RequestState.WITHDRAWN:
            # Nobody may be waiting any more: the operator must learn it did not reach the vehicle.
            self._alerts.raise_event(
                vehicle,
                ended.at_s,
                "request_withdrawn",
                AlertLevel.WARNING,
                f"{ended.describe()} did not reach the vehicle: {ended.reason}",
                source="station",
                flight_id=vehicle.flight_id,
            )
        self._publish_vehicle(vehicle)

    def _fall_back(self, vehicle: VehicleState, state: MissionState, end_reason: str) -> None:
        """The vehicle will not fly ``state``: go back to the newest version it accepted."""
        if state.record.version == 1:
            self.flush_telemetry()
            self._store.end_flight(state.record.flight_id, self._clock(), end_reason)
        previous = self._store.latest_mission(vehicle.vehicle_id)
        vehicle.mission = None
        vehicle.flight_id = None
        if previous is not None:
            plan = self._store.get_plan(previous.plan_id)
            vehicle.mission = MissionState(
                previous, previous.acked_s is not None, plan.result if plan else None
            )
            flight = self._store.get_flight(previous.flight_id)
            if flight is not None and flight.ended_s is None:
                vehicle.flight_id = flight.id

    def _warn(self, vehicle: VehicleState, code: str, text: str) -> None:
        data = {"level": "warning", "code": code, "text": text}
        now_s = self._clock()
        self._store.add_event(vehicle.flight_id, vehicle.vehicle_id, now_s, data)
        self._publish({"type": "event", "vehicle_id": vehicle.vehicle_id, "event": data})
        self._alerts.raise_event(
            vehicle,
            now_s,
            code,
            AlertLevel.WARNING,
            text,
            source="station",
            flight_id=vehicle.flight_id,
        )

    def acknowledge_alert(self, vehicle_id: str, alert_id: str) -> list[dict[str, Any]]:
        """The operator saw an alert (``all``: every one); returns the alerts acknowledged.

        Raises :class:`UnknownRequestError` for an id the vehicle has no alert with.
        """
        return self._alerts.acknowledge(self._vehicle(vehicle_id), alert_id, self._clock())

    # -- inbound bodies ----------------------------------------------------------------------

    def _on_ack(self, vehicle: VehicleState, ack: Ack) -> None:
        request = vehicle.queue.answer(ack)
        if ack.retry_later:
            # Not ready yet (no home position): it stays queued and is sent again. For a
            # request no longer queued it changes nothing.
            if request is not None:
                self._publish_vehicle(vehicle)
            return
        ok = is_accepted(ack)
        if request is None and ok:
            self._late_ack(vehicle, ack)
        if ack.of_type is AckOf.MISSION and ack.version is not None:
            self._on_mission_ack(vehicle, ack, ok)
        if request is not None:
            vehicle.resolve(request.key, ack)
            self._publish_vehicle(vehicle)

    def _late_ack(self, vehicle: VehicleState, ack: Ack) -> None:
        """An ack of a request that had ended (withdrawn, cancelled) is the vehicle's truth."""
        ended = vehicle.queue.ended_entry(ack)
        if ended is not None:
            self._warn(
                vehicle,
                "late_ack",
                f"the vehicle {ack.result.value} {ended.describe()} after it was "
                f"{ended.state.value}; it may act on it: watch it, and send abort to stop it",
            )

    def _on_mission_ack(self, vehicle: VehicleState, ack: Ack, ok: bool) -> None:
        state = vehicle.mission
        assert ack.version is not None
        if state is None or (state.record.mission_id, state.record.version) != (
            ack.ref_id,
            ack.version,
        ):
            return  # an ack of a superseded version; the newer one is pending
        if state.acked and ok:
            return
        self._store.set_mission_ack(
            ack.ref_id, ack.version, ack.result.value, ack.error, self._clock()
        )
        if ok:
            state.acked = True
            if state.record.version == 1:
                # Any older open flight of this vehicle was replaced by this mission (also one
                # left open across a restart of the ground station).
                self.flush_telemetry()
                self._store.end_open_flights(
                    vehicle.vehicle_id, self._clock(), "superseded", keep=state.record.flight_id
                )
        else:
            self._fall_back(vehicle, state, "refused")
        self._publish_vehicle(vehicle)

    def _on_telemetry(self, vehicle: VehicleState, telemetry: Telemetry) -> None:
        now_s = self._clock()
        data = telemetry.model_dump(mode="json")
        vehicle.telemetry = data
        flight_id = vehicle.flight_id
        if flight_id is not None:
            self._telemetry.add(flight_id, now_s, telemetry, data)
        self._publish({"type": "telemetry", "vehicle_id": vehicle.vehicle_id, "telemetry": data})
        self._alerts.check_telemetry(vehicle, data, now_s)
        state = vehicle.mission
        if flight_id is None or state is None or telemetry.mission_id != state.record.mission_id:
            return
        reason = flight_end(
            telemetry.phase, resumable=telemetry.resumable, active_seen=state.active_seen
        )
        if reason is not None:
            self._end_flight(vehicle, reason)
        elif telemetry.phase != Phase.IDLE:
            state.active_seen = True

    def _on_event(self, vehicle: VehicleState, event: Event) -> None:
        data = event.model_dump(mode="json")
        now_s = self._clock()
        flight_id = self._event_flight(vehicle, event)
        self._store.add_event(flight_id, vehicle.vehicle_id, now_s, data)
        self._publish({"type": "event", "vehicle_id": vehicle.vehicle_id, "event": data})
        if event.level is not EventLevel.INFO:
            level = AlertLevel.CRITICAL if event.level is EventLevel.ERROR else AlertLevel.WARNING
            self._alerts.raise_event(
                vehicle, now_s, event.code, level, event.text, source="vehicle", flight_id=flight_id
            )
        if (
            event_ends_flight(event.code)
            and vehicle.mission is not None
            and event.mission_id in (None, vehicle.mission.record.mission_id)
        ):
            self._end_flight(vehicle, event.code)

    def _event_flight(self, vehicle: VehicleState, event: Event) -> str | None:
        """The flight an event belongs to: the open one, or, for an event of a mission whose
        flight has ended, that flight (the last photo's capture comes a moment after
        ``mission.completed`` ended the flight, and belongs to it)."""
        if vehicle.flight_id is not None or event.mission_id is None:
            return vehicle.flight_id
        return self._store.flight_of_mission(vehicle.vehicle_id, event.mission_id)

    def _end_flight(self, vehicle: VehicleState, reason: str) -> None:
        if vehicle.flight_id is None:
            return
        self.flush_telemetry()
        self._store.end_flight(vehicle.flight_id, self._clock(), reason)
        vehicle.flight_id = None
        # A finished mission is no longer delivered.
        for request in vehicle.queue.drop_missions():
            vehicle.fail(request.key, HubError(f"the flight ended ({reason})"))
        self._publish_vehicle(vehicle)

    # -- outbound requests -------------------------------------------------------------------

    def next_version(self, vehicle_id: str) -> tuple[str, int, str] | None:
        """(mission_id, next version, flight_id) of the vehicle's open flight, if any."""
        vehicle = self._vehicle(vehicle_id)
        if vehicle.flight_id is None or vehicle.mission is None:
            return None
        record = vehicle.mission.record
        versions = self._store.missions_of_flight(vehicle.flight_id)
        highest = max((m.version for m in versions), default=record.version)
        return record.mission_id, highest + 1, vehicle.flight_id

    def latest_telemetry(self, vehicle_id: str) -> dict[str, Any] | None:
        return self._vehicle(vehicle_id).telemetry

    def current_mission(self, vehicle_id: str) -> MissionRecord | None:
        state = self._vehicle(vehicle_id).mission
        return state.record if state else None

    def require_online(self, vehicle_id: str) -> None:
        if self._vehicle(vehicle_id).session is None:
            raise VehicleOfflineError(f"vehicle {vehicle_id!r} is offline (no open link)")

    def queue_mission(
        self, vehicle_id: str, mission: Mission, plan_id: str, plan: dict[str, Any]
    ) -> Ticket:
        """Store, queue and send one mission version; :meth:`wait` for its ack.

        Version 1 of a new mission id starts a new flight (an open one ends as ``superseded``
        once the vehicle accepts); a higher version must belong to the vehicle's open flight.
        The version is stamped with a lifetime of ``mission_ttl_s`` and supersedes any older
        queued mission version.
        """
        vehicle = self._vehicle(vehicle_id)
        self.require_online(vehicle_id)
        now_s = self._clock()
        mission = stamp(mission, now_s, self._settings.mission_ttl_s)
        if mission.version != 1:
            current = vehicle.mission
            if vehicle.flight_id is None or current is None:
                raise HubError(f"vehicle {vehicle_id!r} has no open flight to change")
            if current.record.mission_id != mission.mission_id:
                raise HubError(
                    f"mission {mission.mission_id!r} is not the one vehicle {vehicle_id!r} flies"
                )
        # Older queued versions are superseded: stop sending them (before this one is current,
        # so that falling back from them cannot touch it).
        for ended in vehicle.queue.supersede(mission, now_s):
            self._on_ended(vehicle, ended)
        if mission.version == 1:
            flight_id = "f-" + uuid.uuid4().hex[:16]
            self._store.create_flight(
                FlightRecord(flight_id, vehicle_id, mission.mission_id, now_s, None, None)
            )
        else:
            assert vehicle.flight_id is not None
            flight_id = vehicle.flight_id
        record = MissionRecord(
            mission_id=mission.mission_id,
            version=mission.version,
            vehicle_id=vehicle_id,
            plan_id=plan_id,
            flight_id=flight_id,
            body=mission.model_dump(mode="json"),
            created_s=now_s,
            ack_result=None,
            ack_error=None,
            acked_s=None,
        )
        self._store.add_mission(record)
        vehicle.flight_id = flight_id
        vehicle.mission = MissionState(record, False, plan)
        ticket = self._enqueue(vehicle, mission, f"/api/vehicles/{vehicle_id}/mission", flight_id)
        self._publish(
            {
                "type": "mission",
                "vehicle_id": vehicle_id,
                "mission": record.body,
                "plan": plan,
            }
        )
        self._publish_vehicle(vehicle)
        return ticket

    async def deliver_mission(
        self, vehicle_id: str, mission: Mission, plan_id: str, plan: dict[str, Any]
    ) -> tuple[Ack, str]:
        """:meth:`queue_mission` and :meth:`wait`: returns (ack, flight_id)."""
        ticket = self.queue_mission(vehicle_id, mission, plan_id, plan)
        assert ticket.flight_id is not None
        return await self.wait(ticket), ticket.flight_id

    def queue_command(self, vehicle_id: str, command: Command) -> Ticket:
        """Queue and send a command (lifetime ``command_ttl_s``); :meth:`wait` for its ack.

        A stop command supersedes the older queued missions and non-stop commands.
        """
        vehicle = self._vehicle(vehicle_id)
        self.require_online(vehicle_id)
        now_s = self._clock()
        command = stamp(command, now_s, self._settings.command_ttl_s)
        for ended in vehicle.queue.supersede(command, now_s):
            self._on_ended(vehicle, ended)
        ticket = self._enqueue(
            vehicle, command, f"/api/vehicles/{vehicle_id}/commands/{command.command_id}"
        )
        self._publish_vehicle(vehicle)
        return ticket

    async def send_command(self, vehicle_id: str, command: Command) -> Ack:
        """:meth:`queue_command` and :meth:`wait`."""
        return await self.wait(self.queue_command(vehicle_id, command))

    def _enqueue(
        self,
        vehicle: VehicleState,
        body: Mission | Command,
        cancel_path: str,
        flight_id: str | None = None,
    ) -> Ticket:
        request = vehicle.queue.push(body)
        future: asyncio.Future[Ack] = asyncio.get_running_loop().create_future()
        # A caller still waiting for an older copy of the same id is answered by this one.
        previous = vehicle.waiters.get(request.key)
        vehicle.waiters[request.key] = future
        if previous is not None and not previous.done():
            future.add_done_callback(lambda done: _relay(done, previous))
        self._transmit(vehicle, request)
        return Ticket(
            vehicle.vehicle_id,
            request.key,
            request.describe(),
            request.expires_s,
            request.lifetime_s,
            cancel_path,
            future,
            flight_id,
        )

    async def wait(self, ticket: Ticket) -> Ack:
        """Wait up to ``ack_timeout_s`` for the ack of a queued request.

        Raises :class:`RefusedError` for a refusal, :class:`WithdrawnError` or
        :class:`HubError` when the request ends unacknowledged, :class:`AckTimeoutError`
        (the request stays queued) when the time is up.
        """
        timeout_s = self._settings.ack_timeout_s
        try:
            ack = await asyncio.wait_for(asyncio.shield(ticket.future), timeout_s)
        except TimeoutError:
            request = self._vehicle(ticket.vehicle_id).queue.get(ticket.key)
            waiting = request.waiting if request is not None else None
            answered = f"; the vehicle answered: {waiting}" if waiting is not None else ""
            raise AckTimeoutError(
                f"vehicle {ticket.vehicle_id!r} did not acknowledge {ticket.what} within "
                f"{timeout_s:g} s{answered}; it stays queued and is sent again until the vehicle "
                f"acknowledges it, or it is withdrawn at {utc_text(ticket.expires_s)} (its "
                f"lifetime of {ticket.lifetime_s:g} s); DELETE {ticket.cancel_path} cancels it"
            ) from None
        if ack.result in (AckResult.REFUSED, AckResult.ERROR):
            raise RefusedError(
                f"vehicle {ticket.vehicle_id!r} {ack.result.value} {ticket.what}: {ack.error}",
                ack,
            )
        return ack

    def cancel_mission(self, vehicle_id: str) -> dict[str, Any]:
        """Withdraw the queued (unacknowledged) mission version; returns its ended entry.

        Raises :class:`HubError` naming the mission's state when none is queued.
        """
        vehicle = self._vehicle(vehicle_id)
        request = vehicle.queue.mission()
        if request is not None:
            return self._cancel(vehicle, request.key)
        state = vehicle.mission
        if state is not None and state.acked:
            raise HubError(
                f"no mission waits for vehicle {vehicle_id!r}: mission "
                f"{state.record.mission_id!r} v{state.record.version} was acknowledged, so "
                "cancelling cannot stop it; send an abort command"
            )
        raise HubError(f"no mission waits for vehicle {vehicle_id!r}'s acknowledgement")

    def cancel_command(self, vehicle_id: str, command_id: str) -> dict[str, Any]:
        """Withdraw a queued command; :class:`UnknownRequestError` if the id was never queued."""
        vehicle = self._vehicle(vehicle_id)
        key = (AckOf.COMMAND.value, command_id, None)
        if vehicle.queue.get(key) is not None:
            return self._cancel(vehicle, key)
        fate = vehicle.queue.command_fate(command_id)
        if fate is None:
            raise UnknownRequestError(
                f"no command {command_id!r} was queued for vehicle {vehicle_id!r}"
            )
        raise HubError(f"command {command_id!r} is no longer queued: {fate}")

    def _cancel(self, vehicle: VehicleState, key: RequestKey) -> dict[str, Any]:
        ended = vehicle.queue.cancel(key, self._clock())
        assert ended is not None, "only a queued request is cancelled"
        self._on_ended(vehicle, ended)
        return ended.view()

    # -- views and UI ------------------------------------------------------------------------

    def vehicle_view(self, vehicle_id: str) -> dict[str, Any]:
        """The JSON of ``GET /api/vehicles/{id}``."""
        vehicle = self._vehicle(vehicle_id)
        mission = None
        if vehicle.mission is not None:
            record = vehicle.mission.record
            mission = {
                "id": record.mission_id,
                "version": record.version,
                "plan_id": record.plan_id,
                "acked": vehicle.mission.acked,
            }
        silent_s = None if vehicle.last_seen_s is None else self._clock() - vehicle.last_seen_s
        return {
            "id": vehicle.vehicle_id,
            "connected": vehicle.session is not None,
            # Connected but silent: the socket may be half-open (radio loss).
            "stale": vehicle.session is not None
            and (silent_s is None or silent_s > self._settings.link_stale_s),
            "last_seen_s": vehicle.last_seen_s,
            "telemetry": vehicle.telemetry,
            "mission": mission,
            "flight_id": vehicle.flight_id,
            "queue": [r.view() for r in vehicle.queue],
            "withdrawn": [e.view() for e in vehicle.queue.ended],
            "alerts": [a.view() for a in vehicle.alerts.shown()],
        }

    def subscribe(self) -> UiSubscriber:
        """A new UI subscriber, primed with one ``vehicle`` frame per vehicle."""
        subscriber = UiSubscriber(asyncio.Queue(maxsize=self._settings.ui_queue_frames))
        for vehicle_id in self.vehicle_ids():
            subscriber.offer({"type": "vehicle", "vehicle": self.vehicle_view(vehicle_id)})
        self._subscribers.add(subscriber)
        return subscriber

    def unsubscribe(self, subscriber: UiSubscriber) -> None:
        self._subscribers.discard(subscriber)

    def _publish(self, frame: dict[str, Any]) -> None:
        for subscriber in self._subscribers:
            subscriber.offer(frame)

    def _publish_vehicle(self, vehicle: VehicleState) -> None:
        self._publish({"type": "vehicle", "vehicle": self.vehicle_view(vehicle.vehicle_id)})


def _relay(done: asyncio.Future[Ack], to: asyncio.Future[Ack]) -> None:
    if to.done():
        return
    if done.cancelled():
        to.cancel()
    elif (error := done.exception()) is not None:
        to.set_exception(error)
        to.exception()
    else:
        to.set_result(done.result())
