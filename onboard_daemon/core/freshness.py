"""Is a mission or command fresh from the operator? Lifetimes and replays, judged without I/O.

Two questions before the executor sees a body from the link:

1. :func:`staleness`: is it within its lifetime? The ground station stamps each body with
   ``issued_at_s`` and ``expires_at_s`` (its own clock). The vehicle's clock may differ by up to
   ``max_clock_skew_s``, so a body is refused when it expired more than that ago by the vehicle's
   clock, when it was issued more than that in the vehicle's future (the clocks disagree more than
   allowed, and every expiry would be judged wrong), or when it was issued longer ago than
   ``max_age_s`` (whatever expiry it claims). A body without a lifetime is refused unless it is a
   stop command (:data:`~shared.messages.STOP_COMMANDS`): holding, landing or returning late is
   safe, starting to fly late is not.
2. :class:`SeenRequests`: was it received before, also before a restart of the daemon? The
   accepted mission versions and command ids are kept (bounded) and stored with the daemon's state.
   A command accepted before is acknowledged ``duplicate`` and not run again; a mission version
   already received that is not the one the executor holds now is refused (the executor answers
   for its current mission itself).

Examples
--------
>>> from shared.messages import Command, CommandKind
>>> limits = FreshnessLimits(max_clock_skew_s=2.0, max_age_s=60.0)
>>> resume = Command(command_id="c1", kind=CommandKind.RESUME, issued_at_s=100.0,
...                  expires_at_s=120.0)
>>> staleness(resume, 110.0, limits) is None
True
>>> staleness(resume, 130.0, limits)
"resume command c1 expired 10.0 s ago by the vehicle's clock (at 120.0, allowed skew 2 s)"
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from onboard_daemon.core.persist import PersistError
from shared.messages import STOP_COMMANDS, Ack, AckResult, Command, Mission

__all__ = [
    "MAX_SEEN_COMMANDS",
    "MAX_SEEN_MISSIONS",
    "FreshnessLimits",
    "SeenRequests",
    "staleness",
]

MAX_SEEN_MISSIONS = 256
MAX_SEEN_COMMANDS = 1024
SEEN_FORMAT = 1


@dataclass(frozen=True, slots=True)
class FreshnessLimits:
    """How far the two clocks may disagree, and the oldest body that may still be acted on."""

    max_clock_skew_s: float = 5.0
    max_age_s: float = 300.0


def _name(body: Mission | Command) -> str:
    if isinstance(body, Mission):
        return f"mission {body.mission_id} v{body.version}"
    return f"{body.kind.value} command {body.command_id}"


def staleness(body: Mission | Command, now_s: float, limits: FreshnessLimits) -> str | None:
    """Why ``body`` must not be acted on at the vehicle's unix time ``now_s``, or None.

    Examples
    --------
    >>> from shared.messages import Command, CommandKind
    >>> staleness(Command(command_id="c2", kind=CommandKind.ABORT), 5.0, FreshnessLimits())
    >>> staleness(Command(command_id="c3", kind=CommandKind.RESUME), 5.0, FreshnessLimits())
    'resume command c3 carries no lifetime (issued_at_s, expires_at_s): refused'
    """
    issued, expires = body.issued_at_s, body.expires_at_s
    if issued is None or expires is None:
        if isinstance(body, Command) and body.kind in STOP_COMMANDS:
            return None
        return f"{_name(body)} carries no lifetime (issued_at_s, expires_at_s): refused"
    skew = limits.max_clock_skew_s
    if now_s > expires + skew:
        return (
            f"{_name(body)} expired {now_s - expires:.1f} s ago by the vehicle's clock"
            f" (at {expires:.1f}, allowed skew {skew:g} s)"
        )
    if issued > now_s + skew:
        return (
            f"{_name(body)} was issued {issued - now_s:.1f} s in the vehicle's future: the clocks"
            f" of the ground station and the vehicle differ by more than {skew:g} s; set them"
        )
    if now_s - issued > limits.max_age_s + skew:
        return (
            f"{_name(body)} was issued {now_s - issued:.1f} s ago, longer than the"
            f" {limits.max_age_s:g} s a request may live on this vehicle"
        )
    return None


class SeenRequests:
    """Accepted mission versions and command ids, oldest forgotten first (bounded)."""

    def __init__(self) -> None:
        self._missions: OrderedDict[str, int] = OrderedDict()
        self._commands: OrderedDict[str, None] = OrderedDict()

    def __len__(self) -> int:
        return len(self._missions) + len(self._commands)

    def check(self, body: Mission | Command, current: tuple[str, int] | None) -> Ack | None:
        """The answer for a body received before, or None to let the executor decide.

        ``current`` is the (mission_id, version) the executor holds.

        Examples
        --------
        >>> from shared.messages import Command, CommandKind
        >>> seen = SeenRequests()
        >>> abort = Command(command_id="c9", kind=CommandKind.ABORT)
        >>> seen.check(abort, None) is None
        True
        >>> seen.record(abort)
        >>> seen.check(abort, None).result.value
        'duplicate'
        """
        if isinstance(body, Command):
            if body.command_id not in self._commands:
                return None
            return Ack.answering(body, AckResult.DUPLICATE)
        seen = self._missions.get(body.mission_id)
        if seen is None or body.version > seen or (body.mission_id, body.version) == current:
            return None
        if body.version < seen:
            why = f"{_name(body)} is older than version {seen} already received"
        else:
            why = (
                f"{_name(body)} was received before and is not the mission held now: a repeated"
                " or replayed mission is not flown again"
            )
        return Ack.answering(body, AckResult.REFUSED, why)

    def record(self, body: Mission | Command) -> None:
        """Remember an accepted body."""
        if isinstance(body, Command):
            self._commands[body.command_id] = None
            self._commands.move_to_end(body.command_id)
            while len(self._commands) > MAX_SEEN_COMMANDS:
                self._commands.popitem(last=False)
            return
        self._missions[body.mission_id] = max(body.version, self._missions.get(body.mission_id, 0))
        self._missions.move_to_end(body.mission_id)
        while len(self._missions) > MAX_SEEN_MISSIONS:
            self._missions.popitem(last=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe, for the state store."""
        return {
            "format": SEEN_FORMAT,
            "missions": [[m, v] for m, v in self._missions.items()],
            "commands": list(self._commands),
        }

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any]) -> SeenRequests:
        """Validate stored data; raises :class:`PersistError` naming what is wrong."""
        if raw.get("format") != SEEN_FORMAT:
            raise PersistError(
                f"seen requests format {raw.get('format')!r}, expected {SEEN_FORMAT}"
            )
        seen = cls()
        missions, commands = raw.get("missions"), raw.get("commands")
        if not isinstance(missions, list) or not isinstance(commands, list):
            raise PersistError("seen requests need lists 'missions' and 'commands'")
        for item in missions[-MAX_SEEN_MISSIONS:]:
            ok = isinstance(item, list) and len(item) == 2 and isinstance(item[0], str)
            if not ok or isinstance(item[1], bool) or not isinstance(item[1], int):
                raise PersistError(f"seen mission entry {item!r} is not [mission_id, version]")
            seen._missions[item[0]] = item[1]
        for command_id in commands[-MAX_SEEN_COMMANDS:]:
            if not isinstance(command_id, str):
                raise PersistError(f"seen command id {command_id!r} is not a string")
            seen._commands[command_id] = None
        return seen
