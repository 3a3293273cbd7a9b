"""Reliable delivery to one vehicle as a pure core: the queue, its lifetimes, acks and supersedes.

No clock, no event loop, no network: every call that depends on time takes ``now_s``, and the
calls return what happened (the requests that ended, the request an ack answers) for the
:class:`~ground_web.hub.Hub` to act on (fail a waiting caller, store, publish, send). The rules
are those of the hub's module docstring; this module is where they are decided, so they are
tested by calling functions with times, without sleeps.

Examples
--------
>>> from shared.messages import Command, CommandKind
>>> queue = DeliveryQueue()
>>> pause = stamp(Command(command_id="c-1", kind=CommandKind.PAUSE), 100.0, 10.0)
>>> queue.supersede(pause, 100.0), queue.push(pause).describe()
([], "pause command 'c-1'")
>>> [e.state.value for e in queue.due(110.0)], len(queue)
(['withdrawn'], 0)
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from enum import StrEnum
from typing import Any, TypeVar

from shared.messages import STOP_COMMANDS, Ack, AckOf, AckResult, Command, Mission

__all__ = [
    "MAX_ENDED_COMMANDS",
    "MAX_ENDED_SHOWN",
    "DeliveryQueue",
    "Ended",
    "Request",
    "RequestKey",
    "RequestState",
    "ack_key",
    "is_accepted",
    "request_key",
    "stamp",
    "utc_text",
]

MAX_ENDED_SHOWN = 10
"""Withdrawn, cancelled and superseded requests kept per vehicle for the views."""
MAX_ENDED_COMMANDS = 256
"""Command ids whose fate is remembered, so a late cancel gets a precise answer."""

RequestKey = tuple[str, str, int | None]
"""(of_type, ref_id, version): what an ack names. Commands have no version."""

Body = TypeVar("Body", Mission, Command)


class RequestState(StrEnum):
    """Where a queued request stands; the last three end it without an ack."""

    PENDING = "pending"
    WAITING = "waiting"  # refused with retry_later: sent again while its lifetime lasts
    WITHDRAWN = "withdrawn"
    CANCELLED = "cancelled"
    SUPERSEDED = "superseded"


def utc_text(t_s: float) -> str:
    """A unix time as a person reads it.

    Examples
    --------
    >>> utc_text(1.0e9)
    '2001-09-09 01:46:40 UTC'
    """
    return datetime.fromtimestamp(t_s, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def request_key(body: Mission | Command) -> RequestKey:
    """The key an ack of ``body`` matches.

    Examples
    --------
    >>> from shared.messages import Command, CommandKind
    >>> request_key(Command(command_id="c-1", kind=CommandKind.PAUSE))
    ('command', 'c-1', None)
    """
    if isinstance(body, Mission):
        return (AckOf.MISSION.value, body.mission_id, body.version)
    return (AckOf.COMMAND.value, body.command_id, None)


def ack_key(ack: Ack) -> RequestKey:
    """The key of the request ``ack`` answers (a command ack's version is ignored).

    Examples
    --------
    >>> from shared.messages import AckResult
    >>> ack_key(Ack(of_type=AckOf.COMMAND, ref_id="c-1", version=3, result=AckResult.ACCEPTED))
    ('command', 'c-1', None)
    """
    version = ack.version if ack.of_type is AckOf.MISSION else None
    return (ack.of_type.value, ack.ref_id, version)


def stamp(body: Body, now_s: float, lifetime_s: float) -> Body:
    """``body`` with a lifetime from ``now_s``; a body already stamped keeps its own.

    Examples
    --------
    >>> from shared.messages import Command, CommandKind
    >>> c = stamp(Command(command_id="c-1", kind=CommandKind.PAUSE), 100.0, 10.0)
    >>> c.issued_at_s, c.expires_at_s, stamp(c, 200.0, 5.0).expires_at_s
    (100.0, 110.0, 110.0)
    """
    if body.expires_at_s is not None:
        return body
    return body.model_copy(update={"issued_at_s": now_s, "expires_at_s": now_s + lifetime_s})


def _identity(body: Mission | Command) -> dict[str, Any]:
    if isinstance(body, Mission):
        return {"kind": "mission", "id": body.mission_id, "version": body.version, "command": None}
    return {"kind": "command", "id": body.command_id, "version": None, "command": body.kind.value}


def _describe(body: Mission | Command) -> str:
    if isinstance(body, Mission):
        return f"mission {body.mission_id!r} v{body.version}"
    return f"{body.kind.value} command {body.command_id!r}"


@dataclass
class Request:
    """One queued request: its stamped body, the copies sent, the vehicle's retry_later note."""

    body: Mission | Command
    sent: int = 0
    waiting: str | None = None

    @property
    def key(self) -> RequestKey:
        return request_key(self.body)

    @property
    def expires_s(self) -> float:
        assert self.body.expires_at_s is not None  # checked by DeliveryQueue.add
        return self.body.expires_at_s

    @property
    def lifetime_s(self) -> float:
        assert self.body.issued_at_s is not None
        return self.expires_s - self.body.issued_at_s

    def describe(self) -> str:
        """``mission 'm-1' v2`` or ``pause command 'c-1'``."""
        return _describe(self.body)

    def view(self) -> dict[str, Any]:
        """The request as the vehicle view's ``queue`` lists it."""
        state = RequestState.WAITING if self.waiting else RequestState.PENDING
        return {
            **_identity(self.body),
            "state": state.value,
            "issued_at_s": self.body.issued_at_s,
            "expires_at_s": self.body.expires_at_s,
            "copies_sent": self.sent,
            "note": self.waiting,
        }


@dataclass(frozen=True)
class Ended:
    """A request that ended without an ack; ``fall_back`` says whether the station goes back to
    the newest mission version the vehicle accepted (not when a newer version of the same
    mission superseded it: that one continues the flight)."""

    body: Mission | Command
    state: RequestState
    reason: str
    at_s: float
    fall_back: bool = True

    @property
    def key(self) -> RequestKey:
        return request_key(self.body)

    def describe(self) -> str:
        return _describe(self.body)

    def view(self) -> dict[str, Any]:
        """The entry of the vehicle view's ``withdrawn`` list."""
        return {
            **_identity(self.body),
            "state": self.state.value,
            "reason": self.reason,
            "at_s": self.at_s,
        }

    def message(self) -> str:
        """What a caller waiting for the ack is told."""
        return f"{self.describe()} was {self.state.value}: {self.reason}"


def _supersedes(newer: Mission | Command, old: Mission | Command) -> bool:
    """Whether queuing ``newer`` ends the queued ``old`` (see the hub's delivery rules)."""
    if isinstance(newer, Command) and newer.kind not in STOP_COMMANDS:
        return False
    # A stop is never superseded; a mission leaves commands be.
    return not (
        isinstance(old, Command) and (old.kind in STOP_COMMANDS or isinstance(newer, Mission))
    )


@dataclass
class DeliveryQueue:
    """One vehicle's queued requests in the operator's order, and the ones that ended."""

    _requests: dict[RequestKey, Request] = field(default_factory=dict)
    ended: deque[Ended] = field(default_factory=lambda: deque(maxlen=MAX_ENDED_SHOWN))
    _command_fates: OrderedDict[str, str] = field(default_factory=OrderedDict)

    def __iter__(self) -> Iterator[Request]:
        return iter(list(self._requests.values()))

    def __len__(self) -> int:
        return len(self._requests)

    def get(self, key: RequestKey) -> Request | None:
        return self._requests.get(key)

    def mission(self) -> Request | None:
        """The queued mission version, if any (at most one is queued: a newer supersedes)."""
        return next((r for r in self._requests.values() if isinstance(r.body, Mission)), None)

    def next_expiry_s(self) -> float | None:
        """When the first queued request's lifetime ends."""
        return min((r.expires_s for r in self._requests.values()), default=None)

    def command_fate(self, command_id: str) -> str | None:
        """How a command that is no longer queued ended, if it is remembered."""
        return self._command_fates.get(command_id)

    def supersede(self, newer: Mission | Command, now_s: float) -> list[Ended]:
        """End the queued requests that queuing ``newer`` supersedes; returns them.

        Called before :meth:`push`, so the caller can act on them (fall back from a superseded
        mission) before ``newer`` becomes current.
        """
        what = _describe(newer)
        return [
            self._end(
                old,
                RequestState.SUPERSEDED,
                f"superseded by {what}",
                now_s,
                # A newer version of the same mission continues its flight: no fall-back.
                fall_back=not (
                    isinstance(old.body, Mission)
                    and isinstance(newer, Mission)
                    and old.body.mission_id == newer.mission_id
                ),
            )
            for old in list(self._requests.values())
            if _supersedes(newer, old.body)
        ]

    def push(self, body: Mission | Command) -> Request:
        """Queue a stamped ``body`` last (after :meth:`supersede`)."""
        if body.issued_at_s is None or body.expires_at_s is None:
            raise ValueError(f"{_describe(body)} is not stamped with a lifetime")
        request = self._requests[request_key(body)] = Request(body)
        return request

    def restore(self, body: Mission | Command) -> Request:
        """Queue ``body`` again after a restart of the station (it supersedes nothing)."""
        return self._requests.get(request_key(body)) or self.push(body)

    def answer(self, ack: Ack) -> Request | None:
        """Apply an ack; returns the queued request it answers, if any.

        A retry_later answer keeps the request queued, noting the vehicle's reason; any other
        answer removes it. A command's fate is remembered either way.
        """
        key = ack_key(ack)
        request = self._requests.get(key)
        if ack.retry_later:
            if request is not None:
                request.waiting = ack.error
            return request
        self._requests.pop(key, None)
        if request is not None and isinstance(request.body, Command):
            self._remember(request.body.command_id, f"acknowledged: {ack.result.value}")
        return request

    def due(self, now_s: float) -> list[Ended]:
        """End (withdraw) every request whose lifetime is over at ``now_s``."""
        ended: list[Ended] = []
        for request in list(self._requests.values()):
            if now_s >= request.expires_s:
                answered = f" (the vehicle answered: {request.waiting})" if request.waiting else ""
                reason = (
                    f"not acknowledged within its lifetime of {request.lifetime_s:g} s, "
                    f"withdrawn at {utc_text(request.expires_s)}{answered}"
                )
                ended.append(self._end(request, RequestState.WITHDRAWN, reason, now_s))
        return ended

    def cancel(self, key: RequestKey, now_s: float) -> Ended | None:
        """End a queued request at the operator's word; None if it is not queued."""
        request = self._requests.get(key)
        if request is None:
            return None
        reason = (
            f"cancelled by the operator ({request.sent} copies had been sent; if the vehicle "
            "received one, its late ack is still recorded)"
        )
        return self._end(request, RequestState.CANCELLED, reason, now_s)

    def drop_missions(self) -> list[Request]:
        """Stop delivering every queued mission version (its flight ended)."""
        dropped = [r for r in self._requests.values() if isinstance(r.body, Mission)]
        for request in dropped:
            del self._requests[request.key]
        return dropped

    def ended_entry(self, ack: Ack) -> Ended | None:
        """The newest ended request ``ack`` answers: a late ack of a withdrawn or cancelled one."""
        key = ack_key(ack)
        return next((e for e in self.ended if e.key == key), None)

    def _end(
        self,
        request: Request,
        state: RequestState,
        reason: str,
        now_s: float,
        *,
        fall_back: bool = True,
    ) -> Ended:
        del self._requests[request.key]
        return self.note_ended(request.body, state, reason, now_s, fall_back=fall_back)

    def note_ended(
        self,
        body: Mission | Command,
        state: RequestState,
        reason: str,
        now_s: float,
        *,
        fall_back: bool = True,
    ) -> Ended:
        """Record that ``body`` ended unacknowledged (also one found so in the store)."""
        ended = Ended(body, state, reason, now_s, fall_back)
        self.ended.appendleft(ended)
        if isinstance(body, Command):
            self._remember(body.command_id, f"{state.value}: {reason}")
        return ended

    def _remember(self, command_id: str, fate: str) -> None:
        self._command_fates[command_id] = fate
        self._command_fates.move_to_end(command_id)
        while len(self._command_fates) > MAX_ENDED_COMMANDS:
            self._command_fates.popitem(last=False)


def is_accepted(ack: Ack) -> bool:
    """Whether the vehicle holds the request (accepted now or before).

    Examples
    --------
    >>> is_accepted(Ack(of_type=AckOf.COMMAND, ref_id="c", result=AckResult.DUPLICATE))
    True
    """
    return ack.result in (AckResult.ACCEPTED, AckResult.DUPLICATE)
