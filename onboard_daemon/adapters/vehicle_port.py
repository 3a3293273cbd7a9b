"""What the daemon needs from a vehicle, independent of MAVSDK: the port, its telemetry, its errors.

The MAVSDK adapter and the in-process fake both implement :class:`VehiclePort`. Telemetry lands in
a :class:`TelemetryStore`, a lock-protected latest-value record written by the stream tasks and
read by the control loop and, from its own thread, by the safety watchdog. Every field carries the
monotonic time it arrived, so readers can age-check it.

Photos: the control loop triggers each of the mission's photos with :meth:`VehiclePort.take_photo`
and collects the camera's reports with :meth:`VehiclePort.take_captures`, each already a
:class:`~shared.messages.Capture` naming the mission's photo index. A :class:`CaptureLog` keeps
the camera's own image index in step with the mission's
(:class:`onboard_daemon.core.photos.CaptureMatcher`).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from pydantic import ValidationError

from onboard_daemon.core.flight_modes import FlightMode
from onboard_daemon.core.photos import MAX_PENDING_PHOTOS, CaptureMatcher
from shared.geo import GeoPoint
from shared.messages import Capture

__all__ = [
    "CaptureLog",
    "FlightMode",
    "TelemetryStore",
    "VehicleError",
    "VehiclePort",
    "VehicleTelemetry",
]

Vec3 = tuple[float, float, float]
log = logging.getLogger(__name__)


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
    #: The GNSS receiver's own ground speed (Doppler), with a 3D fix only, and when it came.
    gnss_speed_m_s: float | None = None
    gnss_t_s: float | None = None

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


class CaptureLog:
    """Thread-safe: the photos asked for, and the captures reported, mapped to the mission's
    photo index and kept until :meth:`take` (at most :data:`MAX_PENDING_PHOTOS`)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._matcher = CaptureMatcher()
        self._ready: list[Capture] = []

    def requested(self, index: int) -> None:
        """Photo ``index`` of the mission is being triggered (call before the camera is)."""
        with self._lock:
            self._matcher = self._matcher.requested(index)

    def withdrawn(self, index: int) -> None:
        """The trigger of photo ``index`` failed: the camera will not answer it."""
        with self._lock:
            self._matcher = self._matcher.withdrawn(index)

    def reported(self, camera_index: int, build: Callable[[int], Capture]) -> Capture | None:
        """The camera reported image ``camera_index``; ``build(mission_index)`` makes the
        capture. None (logged): a repeated report, an image nobody asked for, a bad report."""
        with self._lock:
            self._matcher, index = self._matcher.matched(camera_index)
        if index is None:
            log.info("camera image %d answers no photo request; ignored", camera_index)
            return None
        try:
            capture = build(index)
        except (ValidationError, ValueError, TypeError) as exc:
            log.warning("camera report of image %d unusable: %s", camera_index, exc)
            return None
        with self._lock:
            self._ready.append(capture)
            del self._ready[:-MAX_PENDING_PHOTOS]
        return capture

    def take(self) -> list[Capture]:
        """The captures reported since the last call, oldest first."""
        with self._lock:
            ready, self._ready = self._ready, []
        return ready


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

    async def take_photo(self, index: int) -> None:
        """Trigger photo ``index`` of the mission's photos (its capture comes later)."""
        ...

    def take_captures(self) -> list[Capture]:
        """The captures the camera reported since the last call, oldest first."""
        ...
