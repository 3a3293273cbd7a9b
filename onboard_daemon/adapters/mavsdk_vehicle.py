"""The vehicle port over MAVSDK 4.x (``mavsdk.asyncio``, the ctypes binding of the C++ library).

One long-lived task per telemetry stream (``mavsdk.asyncio``'s subscriptions) writes into the
:class:`TelemetryStore`; nothing else subscribes, because a second subscription to the same stream
would replace the first. Every MAVSDK error becomes a :class:`VehicleError` naming the operation.

Commands use the synchronous plugins under the asyncio wrappers, for two reasons:

* ``Offboard.set_acceleration_ned`` only stores the setpoint and queues one MAVLink message, so
  the control loop calls it inline (microseconds). The asyncio wrapper would hop through the
  event loop's shared default thread pool, where a blocking call (an arm or takeoff waiting for
  its ack, a to_thread file write) can hold it up by hundreds of milliseconds.
* Blocking commands (offboard start, arm, takeoff, hold...) run on this adapter's own three worker
  threads, and the watchdog calls ``Action.hold`` directly from its thread: ctypes releases the
  GIL during the C call, so it works while the event loop is stuck.

Offboard start and the setpoints go through one ``Offboard`` instance: each instance repeats its
own last setpoint at 20 Hz.

Photos go through MAVSDK's ``Camera`` plugin (the MAVLink camera protocol). Since MAVSDK v2 its
calls name the camera by ``component_id``: the first camera of ``camera_list`` (kept up to date
from ``subscribe_camera_list``). ``take_photo`` blocks until the camera acknowledges, so it runs
on a thread of its own, never on the command threads a hold may need. The camera's
``capture_info`` reports arrive on MAVSDK's thread and go straight into a :class:`CaptureLog`,
which maps the camera's image index to the mission's photo index.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkError, System
from mavsdk.asyncio.plugins.offboard import AccelerationNed
from mavsdk.asyncio.plugins.telemetry import FixType, TelemetryAsync
from mavsdk.asyncio.plugins.telemetry import FlightMode as MavFlightMode
from mavsdk.plugins.action import Action
from mavsdk.plugins.camera import Camera
from mavsdk.plugins.offboard import Offboard

from onboard_daemon.adapters.daemon_pool import DaemonThreadPool
from onboard_daemon.adapters.vehicle_port import (
    CaptureLog,
    FlightMode,
    TelemetryStore,
    VehicleError,
)
from shared.geo import GeoError, GeoPoint, LocalFrame
from shared.messages import Capture

__all__ = ["MavsdkVehicle", "capture_from_mavsdk", "flight_mode_from_mavsdk"]

log = logging.getLogger(__name__)
T = TypeVar("T")
#: Longest wait for a blocking command (arm, takeoff, offboard start, hold...) to return.
COMMAND_TIMEOUT_S = 15.0

_MODES = {
    MavFlightMode.READY: FlightMode.READY,
    MavFlightMode.TAKEOFF: FlightMode.TAKEOFF,
    MavFlightMode.HOLD: FlightMode.HOLD,
    MavFlightMode.MISSION: FlightMode.MISSION,
    MavFlightMode.RETURN_TO_LAUNCH: FlightMode.RETURN,
    MavFlightMode.LAND: FlightMode.LAND,
    MavFlightMode.OFFBOARD: FlightMode.OFFBOARD,
    MavFlightMode.MANUAL: FlightMode.MANUAL,
    MavFlightMode.ALTCTL: FlightMode.ALTCTL,
    MavFlightMode.POSCTL: FlightMode.POSCTL,
    MavFlightMode.FOLLOW_ME: FlightMode.FOLLOW_ME,
    MavFlightMode.ACRO: FlightMode.ACRO,
    MavFlightMode.STABILIZED: FlightMode.STABILIZED,
    MavFlightMode.RATTITUDE: FlightMode.RATTITUDE,
    MavFlightMode.UNKNOWN: FlightMode.UNKNOWN,
}
"""Every member of MAVSDK's telemetry FlightMode (the tests enumerate them)."""


def flight_mode_from_mavsdk(mode: Any) -> FlightMode:
    """Map MAVSDK's FlightMode enum to the core's; anything else is ``UNKNOWN``.

    Examples
    --------
    >>> flight_mode_from_mavsdk(MavFlightMode.OFFBOARD)
    <FlightMode.OFFBOARD: 'offboard'>
    >>> flight_mode_from_mavsdk(MavFlightMode.STABILIZED).pilot_flying
    True
    """
    return _MODES.get(mode, FlightMode.UNKNOWN)


def _angle_deg(value: Any) -> float:
    """An angle in [-180, 180] degrees (0 if the camera did not give a finite one)."""
    angle = float(value)
    if not math.isfinite(angle):
        return 0.0
    return (angle + 180.0) % 360.0 - 180.0


def capture_from_mavsdk(info: Any, index: int, *, now_s: float) -> Capture:
    """The contract's capture of a MAVSDK ``CaptureInfo``, as photo ``index`` of the mission.

    ``alt_m`` is the relative altitude (above home); ``taken_at_s`` the camera's UTC time, or
    ``now_s`` (unix time) if the camera did not set it. Raises ``ValueError`` (pydantic's
    ``ValidationError``) on a position that is not a place.

    Examples
    --------
    >>> from mavsdk.plugins.camera import CaptureInfo, EulerAngle, Position
    >>> info = CaptureInfo(position=Position(52.0, 5.0, 20.0, 10.0),
    ...                    attitude_euler_angle=EulerAngle(1.0, -2.0, 270.0),
    ...                    time_utc_us=1_700_000_000_500_000, is_success=True, index=41)
    >>> c = capture_from_mavsdk(info, 0, now_s=1.8e9)
    >>> c.index, c.taken_at_s, c.alt_m, c.yaw_deg, c.success
    (0, 1700000000.5, 10.0, -90.0, True)
    """
    position, attitude = info.position, info.attitude_euler_angle
    utc_us = int(info.time_utc_us)
    return Capture(
        index=index,
        taken_at_s=utc_us / 1e6 if utc_us > 0 else float(now_s),
        lat=float(position.latitude_deg),
        lon=float(position.longitude_deg),
        alt_m=float(position.relative_altitude_m),
        roll_deg=_angle_deg(attitude.roll_deg),
        pitch_deg=_angle_deg(attitude.pitch_deg),
        yaw_deg=_angle_deg(attitude.yaw_deg),
        success=bool(info.is_success),
    )


def _finite(value: float) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


class MavsdkVehicle:
    """A PX4 vehicle reached through MAVSDK.

    Parameters
    ----------
    url
        MAVSDK connection URL (``udpin://0.0.0.0:14540``, ``serial:///dev/serial0:921600``).
    connect_timeout_s
        How long :meth:`connect` waits for an autopilot heartbeat.
    position_rate_hz
        Requested rate of the local position/velocity stream the loop feeds on.
    """

    def __init__(
        self,
        url: str,
        *,
        connect_timeout_s: float = 30.0,
        position_rate_hz: float = 50.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        self.telemetry = TelemetryStore()
        self._connect_timeout_s = connect_timeout_s
        self._position_rate_hz = position_rate_hz
        self._clock = clock
        self._mavsdk: Mavsdk | None = None
        self._system: System | None = None
        self._telemetry_plugin: TelemetryAsync | None = None
        self._gnss_3d_fix = False
        self._offboard: Offboard | None = None
        self._action: Action | None = None
        self._commands = DaemonThreadPool(3, "mavsdk-command")
        self._streams: asyncio.Task[None] | None = None
        self._camera: Camera | None = None
        self._camera_thread = DaemonThreadPool(1, "mavsdk-camera")
        self._camera_id: int | None = None  # the camera's MAVLink component id, once seen
        self._camera_lock = threading.Lock()
        self._captures = CaptureLog()

    # -- lifecycle ----------------------------------------------------------------------------
    async def connect(self) -> None:
        """Connect, wait for the autopilot, start the telemetry streams."""
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        self._mavsdk = Mavsdk(config)
        try:
            await self._mavsdk.add_any_connection(self.url)
        except MavsdkError as exc:
            raise VehicleError("connect", f"cannot open {self.url}: {exc}") from exc
        system = await self._mavsdk.first_autopilot(timeout_s=self._connect_timeout_s)
        if system is None:
            raise VehicleError(
                "connect", f"no autopilot heard on {self.url} within {self._connect_timeout_s} s"
            )
        self._system = system
        self._telemetry_plugin = TelemetryAsync(system)
        # The synchronous plugins take the C-level System, which the asyncio wrapper keeps in
        # ``_system`` (its own plugins are built the same way).
        self._offboard = Offboard(system._system)
        self._action = Action(system._system)
        self._start_camera(Camera(system._system))
        await self._set_rates()
        self._streams = asyncio.create_task(self._run_streams(), name="mavsdk-streams")

    async def close(self) -> None:
        if self._streams is not None:
            self._streams.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._streams
            self._streams = None
        self._commands.shutdown(wait=False, cancel_futures=True)
        self._camera_thread.shutdown(wait=False, cancel_futures=True)
        if self._mavsdk is not None:
            self._mavsdk.destroy()
            self._mavsdk = None

    async def _set_rates(self) -> None:
        tel = self._require(self._telemetry_plugin)
        rates: list[tuple[str, Callable[[float], Awaitable[Any]], float]] = [
            ("position_velocity_ned", tel.set_rate_position_velocity_ned, self._position_rate_hz),
            ("position", tel.set_rate_position, 10.0),
            ("battery", tel.set_rate_battery, 1.0),
        ]
        for name, setter, rate_hz in rates:
            try:
                await setter(rate_hz)
            except MavsdkError as exc:
                # Not fatal: the autopilot's default rate may still be enough; the loop's
                # age check will tell if it is not.
                log.warning("could not set %s rate to %.0f Hz: %s", name, rate_hz, exc)

    # -- telemetry streams --------------------------------------------------------------------
    async def _run_streams(self) -> None:
        tel = self._require(self._telemetry_plugin)
        async with asyncio.TaskGroup() as group:
            group.create_task(self._stream(tel.subscribe_position_velocity_ned(), self._on_pv))
            group.create_task(self._stream(tel.subscribe_position(), self._on_position))
            group.create_task(self._stream(tel.subscribe_flight_mode(), self._on_mode))
            group.create_task(self._stream(tel.subscribe_armed(), self._on_armed))
            group.create_task(self._stream(tel.subscribe_in_air(), self._on_in_air))
            group.create_task(self._stream(tel.subscribe_battery(), self._on_battery))
            group.create_task(self._stream(tel.subscribe_health(), self._on_health))
            group.create_task(self._stream(tel.subscribe_home(), self._on_home))
            group.create_task(self._stream(tel.subscribe_heading(), self._on_heading))
            group.create_task(self._stream(tel.subscribe_gps_info(), self._on_gps_info))
            group.create_task(self._stream(tel.subscribe_raw_gps(), self._on_raw_gps))
            group.create_task(self._resolve_origin())

    async def _stream(self, source: AsyncIterator[T], handle: Callable[[T], None]) -> None:
        try:
            async for item in source:
                try:
                    handle(item)
                except Exception:
                    log.exception("bad telemetry item %r", item)
        except MavsdkError as exc:
            # The store keeps the last value with its time; readers see it age.
            log.warning("telemetry stream ended: %s", exc)

    def _on_pv(self, pv: Any) -> None:
        p, v = pv.position, pv.velocity
        self.telemetry.update(
            position_ned_m=(float(p.north_m), float(p.east_m), float(p.down_m)),
            velocity_ned_m_s=(float(v.north_m_s), float(v.east_m_s), float(v.down_m_s)),
            position_t_s=self._clock(),
        )

    def _on_position(self, pos: Any) -> None:
        self.telemetry.update(
            lat_deg=_finite(pos.latitude_deg),
            lon_deg=_finite(pos.longitude_deg),
            abs_alt_m=_finite(pos.absolute_altitude_m),
            rel_alt_m=_finite(pos.relative_altitude_m),
            global_t_s=self._clock(),
        )

    def _on_gps_info(self, info: Any) -> None:
        try:
            self._gnss_3d_fix = int(info.fix_type) >= FixType.FIX_3D.value  # DGPS, RTK above
        except (TypeError, ValueError):
            self._gnss_3d_fix = False

    def _on_raw_gps(self, raw: Any) -> None:
        # GPS_RAW_INT: the receiver's Doppler ground speed, independent of the estimator's; with
        # a 3D fix only (GPS_RAW_INT's fix type reaches MAVSDK's GpsInfo, not its RawGps).
        speed = _finite(raw.velocity_m_s)
        usable = self._gnss_3d_fix and speed is not None and speed >= 0.0
        self.telemetry.update(gnss_speed_m_s=speed if usable else None, gnss_t_s=self._clock())

    def _on_mode(self, mode: Any) -> None:
        self.telemetry.update(
            flight_mode=flight_mode_from_mavsdk(mode), flight_mode_t_s=self._clock()
        )

    def _on_armed(self, armed: bool) -> None:
        self.telemetry.update(armed=bool(armed))

    def _on_in_air(self, in_air: bool) -> None:
        self.telemetry.update(in_air=bool(in_air))

    def _on_battery(self, battery: Any) -> None:
        percent = _finite(battery.remaining_percent)
        # MAVSDK 2+ reports 0..100.
        fraction = None if percent is None else min(max(percent / 100.0, 0.0), 1.0)
        self.telemetry.update(battery_fraction=fraction)

    def _on_health(self, health: Any) -> None:
        ok = bool(health.is_local_position_ok and health.is_global_position_ok)
        self.telemetry.update(health_ok=ok, armable=bool(health.is_armable))

    def _on_home(self, home: Any) -> None:
        with contextlib.suppress(GeoError, TypeError):
            self.telemetry.update(
                home=GeoPoint(home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
            )

    def _on_heading(self, heading: Any) -> None:
        self.telemetry.update(heading_deg=_finite(heading.heading_deg))

    async def _resolve_origin(self) -> None:
        """Find the WGS84 point of the local NED origin, to convert the mission into NED."""
        tel = self._require(self._telemetry_plugin)
        try:
            origin = await asyncio.wait_for(tel.get_gps_global_origin(), timeout=5.0)
            point = GeoPoint(origin.latitude_deg, origin.longitude_deg, origin.altitude_m)
            self.telemetry.update(origin=point)
            return
        except (MavsdkError, TimeoutError, GeoError) as exc:
            log.info("no GPS_GLOBAL_ORIGIN (%s); deriving the origin from position", exc)
        # Fallback: place the origin so that the current global and local positions agree.
        while True:
            snap = self.telemetry.snapshot()
            if (
                snap.position_ned_m is not None
                and snap.lat_deg is not None
                and snap.lon_deg is not None
                and snap.position_t_s is not None
                and snap.global_t_s is not None
                and abs(snap.position_t_s - snap.global_t_s) < 0.2
            ):
                here = LocalFrame(GeoPoint(snap.lat_deg, snap.lon_deg))
                north, east, down = snap.position_ned_m
                # The local origin is where the vehicle would be at minus its position.
                origin = here.point_from_ned(-north, -east)
                alt = (snap.abs_alt_m or 0.0) + down
                self.telemetry.update(origin=GeoPoint(origin.lat_deg, origin.lon_deg, alt))
                return
            await asyncio.sleep(0.1)

    # -- commands -----------------------------------------------------------------------------
    @staticmethod
    def _require(plugin: T | None) -> T:
        if plugin is None:
            raise VehicleError("command", "not connected (call connect() first)")
        return plugin

    async def _call(self, operation: str, call: Callable[[], Any]) -> None:
        """Run a blocking MAVSDK call on the command threads, waiting at most COMMAND_TIMEOUT_S."""
        loop = asyncio.get_running_loop()
        try:
            async with asyncio.timeout(COMMAND_TIMEOUT_S):
                await loop.run_in_executor(self._commands, call)
        except MavsdkError as exc:
            raise VehicleError(operation, str(exc)) from exc
        except TimeoutError:
            # MAVSDK retries and times out a command by itself within a few seconds; a call that
            # outlives that is stuck in the library (the link went away mid-call). Its thread
            # stays behind; the others serve the next requests.
            raise VehicleError(operation, f"no answer within {COMMAND_TIMEOUT_S:.0f} s") from None

    async def set_acceleration_ned(
        self, north_m_s2: float, east_m_s2: float, down_m_s2: float
    ) -> None:
        offboard = self._require(self._offboard)
        setpoint = AccelerationNed(float(north_m_s2), float(east_m_s2), float(down_m_s2))
        try:
            offboard.set_acceleration_ned(setpoint)  # non-blocking, see the module docstring
        except MavsdkError as exc:
            raise VehicleError("set_acceleration_ned", str(exc)) from exc

    async def start_offboard(self) -> None:
        # PX4 refuses offboard without a setpoint (NO_SETPOINT_SET, raised as VehicleError):
        # the control loop requests offboard only after its first setpoint went out.
        offboard = self._require(self._offboard)
        await self._call("offboard start", offboard.start)

    async def _act(self, operation: str, command: Callable[[Action], Any]) -> None:
        """Run ``command`` of the Action plugin as :meth:`_call` runs a call."""
        action = self._require(self._action)
        await self._call(operation, lambda: command(action))

    async def arm(self) -> None:
        await self._act("arm", Action.arm)

    async def takeoff(self, altitude_m: float) -> None:
        await self._act(
            "set takeoff altitude", lambda action: action.set_takeoff_altitude(altitude_m)
        )
        await self._act("takeoff", Action.takeoff)

    async def hold(self) -> None:
        await self._act("hold", Action.hold)

    async def land(self) -> None:
        await self._act("land", Action.land)

    async def return_to_launch(self) -> None:
        await self._act("return to launch", Action.return_to_launch)

    def hold_blocking(self) -> None:
        action = self._require(self._action)
        try:
            action.hold()
        except MavsdkError as exc:
            raise VehicleError("hold", str(exc)) from exc

    # -- camera -------------------------------------------------------------------------------
    def _start_camera(self, camera: Camera) -> None:
        """Follow the camera list and the capture reports (callbacks on MAVSDK's thread)."""
        self._camera = camera
        camera.subscribe_camera_list(lambda cameras, _data: self._on_camera_list(cameras))
        camera.subscribe_capture_info(lambda info, _data: self._on_capture(info))

    def _on_camera_list(self, cameras: Any) -> None:
        ids = [int(c.component_id) for c in getattr(cameras, "cameras", [])]
        with self._camera_lock:
            if self._camera_id not in ids:
                self._camera_id = ids[0] if ids else None
                log.info("camera component id: %s (of %s)", self._camera_id, ids)

    def _on_capture(self, info: Any) -> None:
        try:
            self._captures.reported(
                int(info.index), lambda index: capture_from_mavsdk(info, index, now_s=time.time())
            )
        except Exception:  # on MAVSDK's thread: never let it raise there
            log.exception("bad capture report %r", info)

    def _camera_component(self, camera: Camera) -> int:
        with self._camera_lock:
            known = self._camera_id
        if known is None:
            self._on_camera_list(camera.camera_list())
            with self._camera_lock:
                known = self._camera_id
        if known is None:
            raise VehicleError("take photo", "no camera found (MAVSDK's camera_list is empty)")
        return known

    async def take_photo(self, index: int) -> None:
        camera = self._require(self._camera)

        def shoot() -> None:
            component_id = self._camera_component(camera)
            self._captures.requested(index)
            try:
                camera.take_photo(component_id)
            except MavsdkError:
                self._captures.withdrawn(index)
                raise

        loop = asyncio.get_running_loop()
        try:
            async with asyncio.timeout(COMMAND_TIMEOUT_S):
                await loop.run_in_executor(self._camera_thread, shoot)
        except MavsdkError as exc:
            raise VehicleError(f"take photo {index}", str(exc)) from exc
        except TimeoutError:
            raise VehicleError(
                f"take photo {index}", f"no answer within {COMMAND_TIMEOUT_S:.0f} s"
            ) from None

    def take_captures(self) -> list[Capture]:
        return self._captures.take()
