"""Whether offboard mode is the executor's: not asked for, asked for, or confirmed by PX4.

One value instead of a flag, a request time and a mode that must agree with each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from onboard_daemon.core.flight_modes import FlightMode

__all__ = ["Offboard", "OffboardState"]


class OffboardState(Enum):
    """Where the hand-over to offboard mode stands."""

    NOT_ASKED = "not_asked"
    ASKED = "asked"
    CONFIRMED = "confirmed"


@dataclass(frozen=True)
class Offboard:
    """The executor's hold on offboard mode.

    ``asked_s`` and ``asked_from`` (the mode the vehicle was in when offboard was requested)
    matter only while ``state`` is ``ASKED``: a pilot who switches to another manual mode then
    takes over, and the request times out after the configured time.

    Examples
    --------
    >>> o = Offboard.asked(12.0, FlightMode.HOLD)
    >>> o.state.value, o.asked_s, Offboard.confirmed().state.value
    ('asked', 12.0, 'confirmed')
    """

    state: OffboardState = OffboardState.NOT_ASKED
    asked_s: float = 0.0
    asked_from: FlightMode = FlightMode.UNKNOWN

    @staticmethod
    def asked(now_s: float, mode: FlightMode) -> Offboard:
        """Requested at ``now_s`` with the vehicle in ``mode``."""
        return Offboard(OffboardState.ASKED, now_s, mode)

    @staticmethod
    def confirmed() -> Offboard:
        """PX4 reports offboard: the executor's setpoints fly the vehicle."""
        return Offboard(OffboardState.CONFIRMED)

    @property
    def is_confirmed(self) -> bool:
        return self.state is OffboardState.CONFIRMED
