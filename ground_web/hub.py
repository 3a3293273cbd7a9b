"""The vehicle hub: link sessions, reliable mission delivery, commands, UI fan-out.

The hub is transport-agnostic (no web framework here): a websocket endpoint hands it a
:class:`VehicleSession` after authenticating the hello, feeds it the frames it receives and
drains ``session.outbox`` into the socket. The hub never awaits the network, so a slow vehicle or
browser cannot stall another.

Delivery rules
--------------
* A mission version is stored, then sent, then re-sent every ``resend_interval_s`` while the
  vehicle is connected and has not acknowledged it. Acks are matched by (mission_id, version),
  so an ack of any of the copies counts.
* On a hello the hub compares the vehicle's (mission_id, version) with the newest version it
  should fly; if they differ and that flight is still open, the newest version is sent again.
* Callers wait for the ack with :meth:`Hub.deliver_mission` / :meth:`Hub.send_command`, which
  raise :class:`VehicleOfflineError`, :class:`RefusedError` or :class:`AckTimeoutError`. A
  timed-out mission stays pending and keeps being re-sent; a timed-out command is dropped.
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
from dataclasses import dataclass, field
from typing import Any

from ground_web.settings import GroundSettings
from ground_web.store import FlightRecord, MissionRecord, Store, TelemetryRow, hash_token
from shared.messages import (
    Ack,
    AckOf,
    AckResult,
    Command,
    Envelope,
    ErrorMessage,
    Event,
    Hello,
    MessageError,
    Mission,
    Telemetry,
    Welcome,
    make_envelope,
    parse_envelope,
)

__all__ = [
    "FINISHED_EVENT_CODES",
    "FINISHED_PHASES",
    "AckTimeoutError",
    "Hub",
    "HubError",
    "RefusedError",
    "UiSubscriber",
    "UnknownVehicleError",
    "VehicleOfflineError",
    "VehicleSession",
]

log = logging.getLogger(__name__)
MAX_BUFFERED_ROWS = 100_000
"""Telemetry rows kept in memory while the database cannot be written."""

# How the daemon says a mission is over; matched case-insensitively.
FINISHED_PHASES = frozenset({"done", "finished", "completed", "complete", "aborted"})
FINISHED_EVENT_CODES = frozenset(
    {
        "mission_done",
        "mission_finished",
        "mission_completed",
        "mission_complete",
        "mission_aborted",
        "mission.done",
        "mission.finished",
        "mission.completed",
        "mission.aborted",
    }
)


class HubError(Exception):
    """A request to a vehicle could not be completed; the message says why."""


class UnknownVehicleError(HubError):
    """No vehicle with that id is registered."""


class VehicleOfflineError(HubError):
    """The vehicle has no open link."""


class RefusedError(HubError):
    """The vehicle answered with refused or error; ``ack`` holds its answer."""

    def __init__(self, message: str, ack: Ack) -> None:
        super().__init__(message)
        self.ack = ack


class AckTimeoutError(HubError):
    """The vehicle did not acknowledge in time."""


# Frames waiting for one vehicle's socket. A vehicle that reads nothing while the station keeps
# sending (acks, errors, resends) fills it; then the link is closed instead of growing memory.
MAX_OUTBOX_FRAMES = 512


def _bounded_outbox() -> asyncio.Queue[str | None]:
    return asyncio.Queue(MAX_OUTBOX_FRAMES + 1)  # room for the closing None


@dataclass
class VehicleSession:
    """One open link of one vehicle; the endpoint drains ``outbox`` into its socket."""

    vehicle_id: str
    outbox: asyncio.Queue[str | None] = field(default_factory=_bounded_outbox)
    closed: bool = False
    close_code: int = 1000
    close_reason: str = ""
    # Set with ``closed``: the endpoint stops reading even while a send is stuck.
    closing: asyncio.Event = field(default_factory=asyncio.Event)

    def offer(self, frame: str) -> bool:
        """Queue a frame for the socket; a full outbox closes the link (the vehicle is not
        reading). Returns whether the frame was queued."""
        if self.closed:
            return False
        if self.outbox.qsize() >= MAX_OUTBOX_FRAMES:
            log.warning(
                "vehicle %r has %d frames unread: closing its link", self.vehicle_id,
                MAX_OUTBOX_FRAMES,
            )  # fmt: skip
            self.close(1008, f"{MAX_OUTBOX_FRAMES} frames unread: the vehicle does not read")
            return False
        self.outbox.put_nowait(frame)
        return True

    def close(self, code: int, reason: str) -> None:
        """Ask the endpoint to close the socket (a ``None`` in the outbox)."""
        if not self.closed:
            self.closed = True
            self.close_code, self.close_reason = code, reason
            self.outbox.put_nowait(None)
            self.closing.set()


@dataclass(eq=False)
class UiSubscriber:
    """A browser: a bounded queue of JSON-able frames, oldest dropped when full."""

    queue: asyncio.Queue[dict[str, Any]]
    dropped: int = 0

    def offer(self, frame: dict[str, Any]) -> None:
        while True:
            try:
                self.queue.put_nowait(frame)
                return
            except asyncio.QueueFull:
                with contextlib.suppress(asyncio.QueueEmpty):
                    self.queue.get_nowait()
                    self.dropped += 1


@dataclass
class _Pending:
    key: tuple[str, str, int | None]  # (of_type, ref_id, version)
    body: Mission | Command
    future: asyncio.Future[Ack]
    expires_at: float | None  # loop time; None = until acked or superseded
    sent: int = 0


@dataclass
class _MissionState:
    record: MissionRecord
    acked: bool
    plan: dict[str, Any] | None = None
    # The vehicle reported a phase other than idle for this mission.
    active_seen: bool = False


@dataclass
class _Vehicle:
    vehicle_id: str
    session: VehicleSession | None = None
    last_seen_s: float | None = None
    telemetry: dict[str, Any] | None = None
    hello: dict[str, Any] | None = None
    mission: _MissionState | None = None
    flight_id: str | None = None
    pending: dict[tuple[str, str, int | None], _Pending] = field(default_factory=dict)
    seq: int = 0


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
        self._vehicles: dict[str, _Vehicle] = {}
        self._subscribers: set[UiSubscriber] = set()
        self._telemetry_buffer: list[TelemetryRow] = []
        self._tasks: list[asyncio.Task[None]] = []
        for vehicle_id in store.vehicle_ids():
            self._restore(vehicle_id)

    # -- lifecycle ---------------------------------------------------------------------------

    def _restore(self, vehicle_id: str) -> _Vehicle:
        vehicle = _Vehicle(vehicle_id)
        record = self._store.latest_mission(vehicle_id)
        flight = self._store.open_flight(vehicle_id)
        if record is not None:
            acked = record.ack_result in (AckResult.ACCEPTED, AckResult.DUPLICATE)
            vehicle.mission = _MissionState(record, acked)
            plan = self._store.get_plan(record.plan_id)
            vehicle.mission.plan = plan.result if plan else None
        vehicle.flight_id = flight.id if flight else None
        self._vehicles[vehicle_id] = vehicle
        return vehicle

    async def start(self) -> None:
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
            for pending in vehicle.pending.values():
                if not pending.future.done():
                    pending.future.set_exception(
                        VehicleOfflineError("ground station shutting down")
                    )
                    pending.future.exception()  # mark retrieved
        try:
            self.flush_telemetry()
        except sqlite3.Error as exc:
            log.error("lost %d telemetry rows at shutdown: %s", len(self._telemetry_buffer), exc)

    async def _resend_loop(self) -> None:
        while True:
            await asyncio.sleep(self._settings.resend_interval_s)
            self.resend_due()

    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self._settings.telemetry_flush_interval_s)
            try:
                self.flush_telemetry()
            except sqlite3.Error as exc:  # disk full, locked: keep the rows, try again
                log.error("cannot store %d telemetry rows: %s", len(self._telemetry_buffer), exc)

    def flush_telemetry(self) -> int:
        """Write buffered telemetry in one transaction; returns the number of rows.

        On a database error the rows stay buffered (up to :data:`MAX_BUFFERED_ROWS`, oldest
        dropped beyond that) and the error propagates.
        """
        rows, self._telemetry_buffer = self._telemetry_buffer, []
        try:
            return self._store.append_telemetry(rows)
        except sqlite3.Error:
            self._telemetry_buffer = (rows + self._telemetry_buffer)[-MAX_BUFFERED_ROWS:]
            raise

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

    def _vehicle(self, vehicle_id: str) -> _Vehicle:
        try:
            return self._vehicles[vehicle_id]
        except KeyError:
            raise UnknownVehicleError(f"no vehicle {vehicle_id!r} is registered") from None

    # -- link --------------------------------------------------------------------------------

    def _send(self, vehicle: _Vehicle, body: Any, ack_of: int | None = None) -> int:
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

    def _reconcile(self, vehicle: _Vehicle, mission_id: str | None, version: int | None) -> None:
        state = vehicle.mission
        if state is None or vehicle.flight_id != state.record.flight_id:
            return  # nothing to fly, or that flight is over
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
            return
        key = (AckOf.MISSION.value, record.mission_id, record.version)
        pending = vehicle.pending.get(key)
        if pending is None:
            body = Mission.model_validate(record.body)
            future: asyncio.Future[Ack] = asyncio.get_running_loop().create_future()
            pending = _Pending(key, body, future, None)
            vehicle.pending[key] = pending
        self._transmit(vehicle, pending)

    def detach(self, session: VehicleSession) -> None:
        """The socket of ``session`` closed."""
        session.closed = True
        vehicle = self._vehicles.get(session.vehicle_id)
        if vehicle is None or vehicle.session is not session:
            return
        vehicle.session = None
        for key, pending in list(vehicle.pending.items()):
            if isinstance(pending.body, Command) and not pending.future.done():
                pending.future.set_exception(
                    VehicleOfflineError(
                        f"vehicle {vehicle.vehicle_id!r} disconnected before acking"
                    )
                )
                pending.future.exception()
                del vehicle.pending[key]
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
            self._send(vehicle, ErrorMessage(error=str(exc)[:1000]))
            return
        try:
            self._dispatch(vehicle, envelope)
        except sqlite3.Error as exc:
            # Keep the link up: the vehicle must still get acks and commands.
            log.error("database error handling %s from %r: %s", envelope.body.type,
                      vehicle.vehicle_id, exc)  # fmt: skip

    def _dispatch(self, vehicle: _Vehicle, envelope: Envelope) -> None:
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

    def _transmit(self, vehicle: _Vehicle, pending: _Pending) -> None:
        if self._send(vehicle, pending.body) >= 0:
            pending.sent += 1

    def resend_due(self) -> None:
        """Re-send everything unacknowledged; drop expired commands."""
        now = asyncio.get_running_loop().time()
        for vehicle in self._vehicles.values():
            for key, pending in list(vehicle.pending.items()):
                expired = pending.expires_at is not None and now >= pending.expires_at
                if pending.future.done() or expired:
                    del vehicle.pending[key]
                elif vehicle.session is not None:
                    self._transmit(vehicle, pending)

    # -- inbound bodies ----------------------------------------------------------------------

    def _on_ack(self, vehicle: _Vehicle, ack: Ack) -> None:
        key = (ack.of_type.value, ack.ref_id, ack.version if ack.of_type is AckOf.MISSION else None)
        pending = vehicle.pending.pop(key, None)
        ok = ack.result in (AckResult.ACCEPTED, AckResult.DUPLICATE)
        if ack.of_type is AckOf.MISSION and ack.version is not None:
            self._on_mission_ack(vehicle, ack, ok)
        if pending is not None and not pending.future.done():
            pending.future.set_result(ack)

    def _on_mission_ack(self, vehicle: _Vehicle, ack: Ack, ok: bool) -> None:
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
            if state.record.version == 1:
                self.flush_telemetry()
                self._store.end_flight(state.record.flight_id, self._clock(), "refused")
            # Fall back to the newest version the vehicle did not refuse, if any.
            previous = self._store.latest_mission(vehicle.vehicle_id)
            vehicle.mission = None
            vehicle.flight_id = None
            if previous is not None:
                plan = self._store.get_plan(previous.plan_id)
                vehicle.mission = _MissionState(
                    previous, previous.acked_s is not None, plan.result if plan else None
                )
                flight = self._store.get_flight(previous.flight_id)
                if flight is not None and flight.ended_s is None:
                    vehicle.flight_id = flight.id
        self._publish_vehicle(vehicle)

    def _on_telemetry(self, vehicle: _Vehicle, telemetry: Telemetry) -> None:
        now_s = self._clock()
        data = telemetry.model_dump(mode="json")
        vehicle.telemetry = data
        flight_id = vehicle.flight_id
        if flight_id is not None:
            self._telemetry_buffer.append(
                TelemetryRow(
                    flight_id=flight_id,
                    received_s=now_s,
                    t_s=telemetry.t_s,
                    lat=telemetry.lat,
                    lon=telemetry.lon,
                    alt_m=telemetry.alt_m,
                    mission_version=telemetry.mission_version,
                    tracking_error_m=telemetry.tracking_error_m,
                    reference_lat=telemetry.reference_lat,
                    reference_lon=telemetry.reference_lon,
                    body=data,
                )
            )
            if len(self._telemetry_buffer) >= self._settings.telemetry_flush_rows:
                self.flush_telemetry()
        self._publish({"type": "telemetry", "vehicle_id": vehicle.vehicle_id, "telemetry": data})
        state = vehicle.mission
        if flight_id is None or state is None or telemetry.mission_id != state.record.mission_id:
            return
        phase = telemetry.phase.lower()
        if phase in FINISHED_PHASES:
            self._end_flight(vehicle, phase)
        elif phase == "idle":
            # Back to idle after flying it: aborted before take-off (the executor goes from
            # waiting_for_pilot or arming straight to idle on abort).
            if state.active_seen:
                self._end_flight(vehicle, "aborted before take-off")
        else:
            state.active_seen = True

    def _on_event(self, vehicle: _Vehicle, event: Event) -> None:
        data = event.model_dump(mode="json")
        self._store.add_event(vehicle.flight_id, vehicle.vehicle_id, self._clock(), data)
        self._publish({"type": "event", "vehicle_id": vehicle.vehicle_id, "event": data})
        if (
            event.code in FINISHED_EVENT_CODES
            and vehicle.mission is not None
            and event.mission_id in (None, vehicle.mission.record.mission_id)
        ):
            self._end_flight(vehicle, event.code)

    def _end_flight(self, vehicle: _Vehicle, reason: str) -> None:
        if vehicle.flight_id is None:
            return
        self.flush_telemetry()
        self._store.end_flight(vehicle.flight_id, self._clock(), reason)
        vehicle.flight_id = None
        # A finished mission is no longer delivered.
        for key in [k for k, p in vehicle.pending.items() if isinstance(p.body, Mission)]:
            pending = vehicle.pending.pop(key)
            if not pending.future.done():
                pending.future.set_exception(HubError(f"the flight ended ({reason})"))
                pending.future.exception()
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

    async def deliver_mission(
        self, vehicle_id: str, mission: Mission, plan_id: str, plan: dict[str, Any]
    ) -> tuple[Ack, str]:
        """Store and send one mission version; wait for its ack. Returns (ack, flight_id).

        Version 1 of a new mission id starts a new flight (an open one ends as ``superseded``
        once the vehicle accepts); a higher version must belong to the vehicle's open flight.
        """
        vehicle = self._vehicle(vehicle_id)
        self.require_online(vehicle_id)
        now_s = self._clock()
        if mission.version == 1:
            flight_id = "f-" + uuid.uuid4().hex[:16]
            self._store.create_flight(
                FlightRecord(flight_id, vehicle_id, mission.mission_id, now_s, None, None)
            )
            vehicle.flight_id = flight_id
        else:
            current = vehicle.mission
            if vehicle.flight_id is None or current is None:
                raise HubError(f"vehicle {vehicle_id!r} has no open flight to change")
            if current.record.mission_id != mission.mission_id:
                raise HubError(
                    f"mission {mission.mission_id!r} is not the one vehicle {vehicle_id!r} flies"
                )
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
        # Older versions are superseded: stop re-sending them.
        for key in [k for k, p in vehicle.pending.items() if isinstance(p.body, Mission)]:
            old = vehicle.pending.pop(key)
            if not old.future.done():
                old.future.set_exception(HubError("superseded by a newer mission version"))
                old.future.exception()
        vehicle.mission = _MissionState(record, False, plan)
        key = (AckOf.MISSION.value, mission.mission_id, mission.version)
        future: asyncio.Future[Ack] = asyncio.get_running_loop().create_future()
        pending = _Pending(key, mission, future, None)
        vehicle.pending[key] = pending
        self._transmit(vehicle, pending)
        self._publish(
            {
                "type": "mission",
                "vehicle_id": vehicle_id,
                "mission": record.body,
                "plan": plan,
            }
        )
        self._publish_vehicle(vehicle)
        ack = await self._wait(
            vehicle_id,
            future,
            f"mission {mission.mission_id!r} v{mission.version}",
            "; it stays queued and is re-sent until the vehicle acknowledges it",
        )
        return ack, flight_id

    async def send_command(self, vehicle_id: str, command: Command) -> Ack:
        """Send a command and wait for its ack (re-sent while waiting)."""
        vehicle = self._vehicle(vehicle_id)
        self.require_online(vehicle_id)
        loop = asyncio.get_running_loop()
        key = (AckOf.COMMAND.value, command.command_id, None)
        future: asyncio.Future[Ack] = loop.create_future()
        pending = _Pending(key, command, future, loop.time() + self._settings.ack_timeout_s)
        vehicle.pending[key] = pending
        self._transmit(vehicle, pending)
        try:
            return await self._wait(vehicle_id, future, f"command {command.kind.value!r}")
        finally:
            vehicle.pending.pop(key, None)

    async def _wait(
        self, vehicle_id: str, future: asyncio.Future[Ack], what: str, after_timeout: str = ""
    ) -> Ack:
        timeout_s = self._settings.ack_timeout_s
        try:
            ack = await asyncio.wait_for(asyncio.shield(future), timeout_s)
        except TimeoutError:
            raise AckTimeoutError(
                f"vehicle {vehicle_id!r} did not acknowledge {what} within {timeout_s:g} s"
                + after_timeout
            ) from None
        if ack.result in (AckResult.REFUSED, AckResult.ERROR):
            raise RefusedError(
                f"vehicle {vehicle_id!r} {ack.result.value} {what}: {ack.error}", ack
            )
        return ack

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

    def _publish_vehicle(self, vehicle: _Vehicle) -> None:
        self._publish({"type": "vehicle", "vehicle": self.vehicle_view(vehicle.vehicle_id)})


def hello_from(text: str | bytes) -> tuple[Hello, Envelope]:
    """Parse a first frame that must be a hello; :class:`MessageError` otherwise."""
    envelope = parse_envelope(text)
    if not isinstance(envelope.body, Hello):
        raise MessageError(f"the first frame must be a hello, got {envelope.body.type!r}")
    return envelope.body, envelope
