"""What the daemon needs from a vehicle, independent of MAVSDK: the port, its telemetry, its errors.

The MAVSDK adapter and the in-process fake both implement :class:`VehiclePort`. Telemetry lands in
a :class:`TelemetryStore`, a lock-protected latest-value record written by the stream tasks and
read by the control loop and, from its own thread, by the safety watchdog. Every field carries the
monotonic time it arrived, so readers can age-check it.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from onboard_daemon.core.flight_modes import FlightMode
from shared.geo import GeoPoint

__all__ = [
    "FlightMode",
    "TelemetryStore",
    "VehicleError",
    "VehiclePort",
    "VehicleTelemetry",
]

Vec3 = tuple[float, float, float]


class VehicleError(RuntimeError):
    """A vehicle command failed or the vehicle is unreachable; the message says which and why."""

    def __init__(self, operation: str, reason: str) -> None:
        super().__init__(f"vehicle {operation} failed: {reason}")
        self.operation = operation
        self.reason = reason


@dataclass(frozen=True)
class VehicleTelemetry:
    """The latest value of every stream, with monotonic arrival times (None: not yet received)."""

    position_ned_m: Vec3 | None = None
    velocity_ned_m_s: Vec3 | None = None
    position_t_s: float | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    abs_alt_m: float | None = None
    rel_alt_m: float | None = None
    global_t_s: float | None = None
    heading_deg: float | None = None
    flight_mode: FlightMode = FlightMode.UNKNOWN
    flight_mode_t_s: float | None = None
    armed: bool = False
    in_air: bool = False
    battery_fraction: float | None = None
    health_ok: bool = False
    armable: bool = False
    home: GeoPoint | None = None
    origin: GeoPoint | None = None

    def position_age_s(self, now_s: float) -> float:
        """Seconds since the last local position arrived (inf if never)."""
        return float("inf") if self.position_t_s is None else now_s - self.position_t_s


class TelemetryStore:
    """Thread-safe latest values; writers replace fields, readers take an immutable snapshot."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._value = VehicleTelemetry()

    def update(self, **fields: Any) -> None:
        with self._lock:
            self._value = dataclasses.replace(self._value, **fields)

    def snapshot(self) -> VehicleTelemetry:
        with self._lock:
            return self._value

    def position_time_s(self) -> float | None:
        with self._lock:
            return self._value.position_t_s


@runtime_checkable
class VehiclePort(Protocol):
    """A vehicle the daemon can fly. All coroutines raise :class:`VehicleError` on failure."""

    telemetry: TelemetryStore

    async def connect(self) -> None: ...

    async def close(self) -> None: ...

    async def set_acceleration_ned(
        self, north_m_s2: float, east_m_s2: float, down_m_s2: float
    ) -> None:
        """Set the offboard acceleration setpoint (kinematic, gravity compensated by PX4)."""
        ...

    async def start_offboard(self) -> None:
        """Enter offboard mode; a setpoint must have been set first."""
        ...

    async def arm(self) -> None: ...

    async def takeoff(self, altitude_m: float) -> None: ...

    async def hold(self) -> None: ...

    async def land(self) -> None: ...

    async def return_to_launch(self) -> None: ...

    def hold_blocking(self) -> None:
        """Switch to Hold from any thread, without the event loop (for the watchdog)."""
        ...
