"""PX4's flight modes as the core sees them, and who flies the vehicle in each.

One enum for the whole daemon: the MAVSDK adapter maps every mode MAVSDK reports onto it, the
fake vehicle and the executor use it, and the pilot-takeover rule reads
:attr:`FlightMode.authority`.
A mode nobody could decode is :attr:`FlightMode.UNKNOWN`, which is not a pilot mode: the executor
treats it as PX4's own choice.

Examples
--------
>>> FlightMode.STABILIZED.pilot_flying, FlightMode.HOLD.pilot_flying
(True, False)
>>> FlightMode.FOLLOW_ME.authority
<ModeAuthority.AUTOPILOT: 'autopilot'>
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["FlightMode", "ModeAuthority"]


class ModeAuthority(StrEnum):
    """Who commands the vehicle in a mode."""

    PILOT = "pilot"  # the sticks: hand over, never fight
    EXECUTOR = "executor"  # offboard: the daemon's setpoints
    AUTOPILOT = "autopilot"  # PX4's own guidance (hold, land, return...): its choice stands
    UNKNOWN = "unknown"  # not decoded


class FlightMode(StrEnum):
    """Every PX4 flight mode MAVSDK's telemetry reports, by MAVSDK's name (lower case)."""

    UNKNOWN = "unknown"
    READY = "ready"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    MISSION = "mission"
    RETURN = "return"
    LAND = "land"
    OFFBOARD = "offboard"
    FOLLOW_ME = "follow_me"
    MANUAL = "manual"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    ACRO = "acro"
    STABILIZED = "stabilized"
    RATTITUDE = "rattitude"

    @property
    def authority(self) -> ModeAuthority:
        """Who flies the vehicle in this mode."""
        return _AUTHORITY[self]

    @property
    def pilot_flying(self) -> bool:
        """A manual mode: the pilot has the sticks."""
        return _AUTHORITY[self] is ModeAuthority.PILOT

    @property
    def offboard(self) -> bool:
        return self is FlightMode.OFFBOARD


_AUTHORITY: dict[FlightMode, ModeAuthority] = {
    FlightMode.UNKNOWN: ModeAuthority.UNKNOWN,
    FlightMode.READY: ModeAuthority.AUTOPILOT,
    FlightMode.TAKEOFF: ModeAuthority.AUTOPILOT,
    FlightMode.HOLD: ModeAuthority.AUTOPILOT,
    FlightMode.MISSION: ModeAuthority.AUTOPILOT,
    FlightMode.RETURN: ModeAuthority.AUTOPILOT,
    FlightMode.LAND: ModeAuthority.AUTOPILOT,
    FlightMode.FOLLOW_ME: ModeAuthority.AUTOPILOT,
    FlightMode.OFFBOARD: ModeAuthority.EXECUTOR,
    FlightMode.MANUAL: ModeAuthority.PILOT,
    FlightMode.ALTCTL: ModeAuthority.PILOT,
    FlightMode.POSCTL: ModeAuthority.PILOT,
    FlightMode.ACRO: ModeAuthority.PILOT,
    FlightMode.STABILIZED: ModeAuthority.PILOT,
    FlightMode.RATTITUDE: ModeAuthority.PILOT,
}
if set(_AUTHORITY) != set(FlightMode):  # a new mode must say who flies in it
    raise RuntimeError(f"flight modes without an authority: {set(FlightMode) - set(_AUTHORITY)}")
