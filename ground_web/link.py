"""The vehicle link's transport-free parts: sessions, UI subscribers, the hub's errors.

A websocket endpoint (``ground_web/api/ws.py``) hands the hub a :class:`VehicleSession` after
authenticating the hello and drains its ``outbox`` into the socket; a browser gets a
:class:`UiSubscriber`. Neither awaits the network, so a slow peer cannot stall another.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from dataclasses import dataclass, field
from typing import Any

from shared.messages import Ack, Envelope, Hello, MessageError, parse_envelope

__all__ = [
    "MAX_OUTBOX_FRAMES",
    "AckTimeoutError",
    "HubError",
    "RefusedError",
    "UiSubscriber",
    "UnknownRequestError",
    "UnknownVehicleError",
    "VehicleOfflineError",
    "VehicleSession",
    "WithdrawnError",
    "hello_from",
]

log = logging.getLogger(__name__)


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


class UnknownRequestError(HubError):
    """No request with that id was queued for the vehicle."""


class WithdrawnError(AckTimeoutError):
    """The request's lifetime ended before the vehicle acknowledged it."""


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


def hello_from(text: str | bytes) -> tuple[Hello, Envelope]:
    """Parse a first frame that must be a hello; :class:`MessageError` otherwise."""
    envelope = parse_envelope(text)
    if not isinstance(envelope.body, Hello):
        raise MessageError(f"the first frame must be a hello, got {envelope.body.type!r}")
    return envelope.body, envelope
