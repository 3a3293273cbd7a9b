"""The fixed-rate control loop: telemetry -> executor -> tracker -> clamp -> acceleration setpoint.

Every tick (default 50 Hz, on absolute deadlines of the event loop's monotonic clock):

1. take the latest telemetry and check its age;
2. ``executor.tick`` gives the reference (or None: the vehicle is not ours to command);
3. the tracker turns reference and measurement into an acceleration, which the safety clamp
   bounds once more, and ``set_acceleration_ned`` sends it; with the improved tracker the
   reference is flown on the executor's reference clock, which this loop slows when the vehicle
   cannot follow (:mod:`onboard_daemon.core.timescale`, event ``tracker.slowed``);
4. the watchdog is fed, and the executor's one-shot requests (arm, takeoff, offboard, hold...)
   go to a worker task, in order, so a slow command never delays the next setpoint;
5. the wind readout (:mod:`onboard_daemon.core.wind_estimate`) takes the tracker's disturbance
   estimate while the vehicle flies this loop's setpoints in offboard, and is cleared otherwise;
6. photos: the captures the camera reported since the last tick go into ``executor.tick`` (which
   turns each into a ``camera.captured`` event and watches for a silent camera), and the photos
   the executor asks for go to a camera worker task of their own, in order, so a slow or broken
   camera never delays a setpoint or a flight request. Any failure in the camera path is logged
   and reported as an event (``camera.error``, once until the camera works again); it never
   stops the loop.

The loop never raises out of a tick: an exception is logged, reported once as an event, and the
tick sends nothing (the watchdog holds the vehicle if that goes on). It measures its own period
jitter and compute time.

After the watchdog has switched the vehicle to Hold the loop stays silent: it does not re-engage
until the executor starts a new offboard session (a resume), so it never fights a pilot who took
the sticks in between.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from onboard_daemon.adapters.vehicle_port import (
    FlightMode,
    VehicleError,
    VehiclePort,
    VehicleTelemetry,
)
from onboard_daemon.core.executor import (
    ExecutorOutput,
    MissionExecutor,
    RequestKind,
    VehicleRequest,
    VehicleSnapshot,
)
from onboard_daemon.core.safety import clamp_acceleration
from onboard_daemon.core.timescale import TimeScaling, advance, allowed_speed_m_s
from onboard_daemon.core.tracker import (
    DragFit,
    Measurement,
    Reference,
    Tracker,
    TrackerError,
    TrackerGains,
    TrackerKind,
    TrackerLimits,
    make_tracker,
)
from onboard_daemon.core.wind_estimate import WindFilter, wind_of
from onboard_daemon.loop_timing import Deadlines, LoopTimingStats
from onboard_daemon.watchdog import SafetyWatchdog, WatchdogTrip
from shared.messages import CAMERA_ERROR, Capture, clip_text

__all__ = [
    "ControlLoop",
    "ControlLoopConfig",
    "compute_setpoint",
    "snapshot_from_telemetry",
]

log = logging.getLogger(__name__)
#: A drag fit from fewer settled cruise ticks (5 s at 50 Hz) is not worth reporting.
MIN_DRAG_FIT_SAMPLES = 250
Vec3 = tuple[float, float, float]
EventSink = Callable[[str, str, str], None]  # (level, code, text)


# --- the loop --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ControlLoopConfig:
    rate_hz: float = 50.0
    telemetry_timeout_s: float = 0.3
    max_horizontal_m_s2: float = 6.0
    max_vertical_m_s2: float = 3.0
    thrust_weight: float = 1.61
    default_tracker: TrackerKind = TrackerKind.IMPROVED
    tracker_gains: TrackerGains = field(default_factory=TrackerGains)
    offboard_setpoint_wait_s: float = 1.0
    max_extrapolation_s: float = 0.05
    #: A GNSS ground speed older than this is not used by the speed cap (a receiver sends 5-10 Hz).
    gnss_timeout_s: float = 0.5
    time_scaling: TimeScaling = field(default_factory=TimeScaling)

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


def snapshot_from_telemetry(
    tel: VehicleTelemetry, now_s: float, link_up: bool, wall_time_s: float | None = None
) -> VehicleSnapshot | None:
    """The executor's view of the vehicle, or None until position and origin are known.

    Examples
    --------
    >>> from shared.geo import GeoPoint
    >>> snapshot_from_telemetry(VehicleTelemetry(), 1.0, True) is None
    True
    >>> tel = VehicleTelemetry(position_ned_m=(1.0, 2.0, -3.0), velocity_ned_m_s=(0.0, 0.0, 0.0),
    ...                        flight_mode=FlightMode.OFFBOARD, origin=GeoPoint(52.0, 5.0))
    >>> snapshot_from_telemetry(tel, 1.0, True).offboard
    True
    """
    if tel.position_ned_m is None or tel.velocity_ned_m_s is None or tel.origin is None:
        return None
    return VehicleSnapshot(
        t_s=now_s if tel.position_t_s is None else tel.position_t_s,
        position_ned_m=tel.position_ned_m,
        velocity_ned_m_s=tel.velocity_ned_m_s,
        armed=tel.armed,
        in_air=tel.in_air,
        flight_mode=tel.flight_mode,
        battery_fraction=tel.battery_fraction,
        link_up=link_up,
        origin=tel.origin,
        wall_time_s=wall_time_s,
    )


def compute_setpoint(
    tracker: Tracker,
    reference: Reference,
    tel: VehicleTelemetry,
    now_s: float,
    *,
    dt_s: float | None,
    config: ControlLoopConfig,
    speed_max_m_s: float | None = None,
) -> Vec3:
    """The acceleration setpoint for one tick: tracker output, then the hard clamp.

    Telemetry older than ``config.telemetry_timeout_s`` (or missing) gives zero acceleration:
    coast rather than steer on stale data (the watchdog holds the vehicle if it stays stale).
    The result is always finite and within the clamp, whatever the inputs.

    Examples
    --------
    >>> from onboard_daemon.core.tracker import Reference, make_tracker
    >>> tel = VehicleTelemetry(position_ned_m=(0.0, 0.0, -5.0), velocity_ned_m_s=(0.0, 0.0, 0.0),
    ...                        position_t_s=10.0)
    >>> ref = Reference((100.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    >>> cfg = ControlLoopConfig(max_horizontal_m_s2=2.0)
    >>> compute_setpoint(make_tracker("paper"), ref, tel, 10.01, dt_s=0.02, config=cfg)
    (2.0, 0.0, 0.0)
    >>> # telemetry 1 s old: coast
    >>> compute_setpoint(make_tracker("paper"), ref, tel, 11.0, dt_s=0.02, config=cfg)
    (0.0, 0.0, 0.0)
    """
    age_s = tel.position_age_s(now_s)
    fresh = age_s <= config.telemetry_timeout_s
    if fresh and tel.position_ned_m is not None and tel.velocity_ned_m_s is not None:
        # The estimate arrived up to a stream period (plus queueing) before this tick: at 4 m/s
        # 20 ms is 8 cm, as much as the error budget. Carry it forward to now.
        lead_s = min(max(age_s, 0.0), config.max_extrapolation_s)
        p, v = tel.position_ned_m, tel.velocity_ned_m_s
        position = (p[0] + v[0] * lead_s, p[1] + v[1] * lead_s, p[2] + v[2] * lead_s)
        measurement = Measurement(position, v)
        # A long gap (the loop was late) must not look like one huge integration step.
        step = 0.0 if dt_s is None else min(dt_s, 4.0 * config.period_s)
        gnss_fresh = tel.gnss_t_s is not None and now_s - tel.gnss_t_s <= config.gnss_timeout_s
        accel = tracker.update(
            reference,
            measurement,
            step,
            speed_max_m_s=speed_max_m_s,
            ground_speed_m_s=tel.gnss_speed_m_s if gnss_fresh else None,
        ).acceleration_ned_m_s2
    else:
        accel = (0.0, 0.0, 0.0)
    setpoint, _ = clamp_acceleration(accel, config.max_horizontal_m_s2, config.max_vertical_m_s2)
    return setpoint


class ControlLoop:
    """Runs the executor and the tracker at a fixed rate and applies what they produce.

    Parameters
    ----------
    vehicle
        The vehicle port (MAVSDK or the fake).
    executor
        The pure mission executor.
    watchdog
        The safety watchdog (its thread is started and stopped by the owner).
    on_output
        Called with every executor output (from ticks and from :meth:`apply`), for acks, events,
        persistence and telemetry; must not block.
    emit_event
        Reports the loop's own events (watchdog trips, failed requests).
    link_up
        Whether the ground link is up, for the executor's link-loss policy.
    """

    def __init__(
        self,
        vehicle: VehiclePort,
        executor: MissionExecutor,
        watchdog: SafetyWatchdog,
        config: ControlLoopConfig,
        *,
        on_output: Callable[[ExecutorOutput], None],
        emit_event: EventSink,
        link_up: Callable[[], bool],
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.vehicle = vehicle
        self.executor = executor
        self.watchdog = watchdog
        self.config = config
        self._on_output = on_output
        self._emit = emit_event
        self._link_up = link_up
        self._wall = wall_clock
        limits = TrackerLimits.from_thrust_weight(config.thrust_weight)
        # The tracker knows the hard clamp too, so its saturation flag and the time scaling see it.
        self._tracker_limits = dataclasses.replace(
            limits, horizontal_m_s2=min(limits.horizontal_m_s2, config.max_horizontal_m_s2)
        )
        self.tracker: Tracker = make_tracker(
            config.default_tracker, config.tracker_gains, self._tracker_limits
        )
        self.stats = LoopTimingStats(config.period_s)
        self.last_output: ExecutorOutput | None = None
        self.last_setpoint_ned_m_s2: Vec3 | None = None
        self.last_drag_fit: DragFit | None = None  # from the last completed mission
        self.wind = WindFilter()  # the operator's wind readout; its estimate is None if unknown
        self.setpoints_sent = 0
        self._last_tick_s: float | None = None
        self._reset_pending = True
        self._tripped: WatchdogTrip | None = None
        self._requests: asyncio.Queue[VehicleRequest] = asyncio.Queue()
        self._photos: asyncio.Queue[int] = asyncio.Queue()
        self._camera_error_reported = False
        self._setpoint_sent = asyncio.Event()
        self._offboard_pending = False
        self._tick_error_reported = False

    # -- entry points from the daemon ---------------------------------------------------------
    def snapshot(self, now_s: float | None = None) -> VehicleSnapshot | None:
        now = time.monotonic() if now_s is None else now_s
        return snapshot_from_telemetry(
            self.vehicle.telemetry.snapshot(), now, self._link_up(), self._wall()
        )

    def apply(self, out: ExecutorOutput) -> None:
        """Take over the side effects of an output produced outside a tick (mission, command)."""
        if out.reset_tracker:
            self._reset_pending = True
        self._queue_requests(out.requests)
        self._queue_photos(out.photo_requests)
        self.last_output = out
        self._on_output(out)

    async def run(self) -> None:
        """Tick forever on absolute deadlines; returns only when cancelled."""
        loop = asyncio.get_running_loop()
        worker = asyncio.create_task(self._request_worker(), name="vehicle-requests")
        camera = asyncio.create_task(self._camera_worker(), name="camera-requests")
        try:
            start = loop.time()
            deadlines = Deadlines(self.config.period_s, start)
            deadline = start
            last_wake: float | None = None
            while True:
                woke = loop.time()
                await self.tick(woke)
                done = loop.time()
                self.stats.record(
                    None if last_wake is None else woke - last_wake, woke - deadline, done - woke
                )
                last_wake = woke
                deadline = deadlines.next_after(done)
                self.stats.skipped = deadlines.skipped
                await asyncio.sleep(max(deadline - loop.time(), 0.0))
        finally:
            worker.cancel()
            camera.cancel()
            await asyncio.gather(worker, camera, return_exceptions=True)

    # -- one tick -----------------------------------------------------------------------------
    async def tick(self, now_s: float) -> None:
        try:
            await self._tick(now_s)
            self._tick_error_reported = False
        except Exception as exc:
            log.exception("control tick failed")
            if not self._tick_error_reported:
                self._tick_error_reported = True
                self._emit("error", "control.tick_failed", f"{type(exc).__name__}: {exc}")

    async def _tick(self, now_s: float) -> None:
        trip = self.watchdog.take_trip()
        if trip is not None:
            self._on_trip(trip)
        tel = self.vehicle.telemetry.snapshot()
        snap = snapshot_from_telemetry(tel, now_s, self._link_up(), self._wall())
        dt_s = None if self._last_tick_s is None else now_s - self._last_tick_s
        self._last_tick_s = now_s
        if snap is None:
            return
        out = self.executor.tick(now_s, snap, self._take_captures())
        self.last_output = out
        if out.reset_tracker:
            self._reset_pending = True
        self._select_tracker(out)
        if out.reference is None or any(r.kind is RequestKind.START_OFFBOARD for r in out.requests):
            # The executor has noticed (it stopped commanding) or starts a new offboard session:
            # the latch after a watchdog trip has done its job.
            self._tripped = None
        if out.reference is not None and self._tripped is None:
            await self._command(out, tel, now_s, dt_s)
        elif self.watchdog.engaged:
            # Not ours to command any more (pilot, PX4 mode, mission over): stop guarding.
            self.watchdog.disengage()
        commanded = out.reference is not None and self._tripped is None
        self._update_wind(tel, now_s, dt_s, commanded=commanded)
        self._queue_requests(out.requests)
        self._queue_photos(out.photo_requests)
        if out.mission_completed:
            # Before the completion goes out: the ground station closes the flight on it.
            self._report_drag_fit()
        self._on_output(out)

    @property
    def wind_ned_m_s(self) -> tuple[float, float] | None:
        """The smoothed wind estimate (north, east) in m/s for telemetry, or None."""
        return self.wind.wind_ned_m_s

    def _update_wind(
        self, tel: VehicleTelemetry, now_s: float, dt_s: float | None, *, commanded: bool
    ) -> None:
        # The disturbance estimate means something only while PX4 flies the setpoints the
        # tracker computed: not while the pilot flies (the waiting-for-pilot stream), not on
        # stale telemetry (the tracker was not updated), not on the ground.
        tracking = (
            commanded
            and tel.flight_mode is FlightMode.OFFBOARD
            and tel.armed
            and tel.in_air
            and tel.position_age_s(now_s) <= self.config.telemetry_timeout_s
        )
        self.wind = self.wind.update(wind_of(self.tracker, tracking=tracking), dt_s)

    def _report_drag_fit(self) -> None:
        """After a mission, say what drag the improved tracker's observer saw in cruise.

        The figure is for the operator to configure (``vehicle_drag_per_s``), never applied by
        itself: wind gusts or a payload change make one flight's fit a measurement, not a fact.
        """
        tracker = self.tracker
        calibration = tracker.take_drag_calibration()
        if tracker.kind is not TrackerKind.IMPROVED:
            return
        if calibration.samples < MIN_DRAG_FIT_SAMPLES:
            log.info(
                "no drag fit from this flight: %d ticks of settled cruise, %d needed",
                calibration.samples,
                MIN_DRAG_FIT_SAMPLES,
            )
            return
        configured = tracker.gains.drag_per_s
        try:
            fit = calibration.fit(model_drag_per_s=configured)
        except TrackerError as exc:
            log.info("no drag fit from this flight: %s", exc)
            return
        self.last_drag_fit = fit
        wind_n, wind_e = fit.wind_ne_m_s
        self._emit(
            "info",
            "tracker.drag_fit",
            f"linear drag fitted in cruise: {fit.drag_per_s:.3f} /s (configured {configured:.3f}"
            f" /s, vehicle_drag_per_s); steady wind {wind_n:+.1f} m/s north {wind_e:+.1f} m/s"
            f" east; {fit.samples} samples",
        )

    async def _command(
        self, out: ExecutorOutput, tel: VehicleTelemetry, now_s: float, dt_s: float | None
    ) -> None:
        assert out.reference is not None
        if self._reset_pending and tel.position_age_s(now_s) <= self.config.telemetry_timeout_s:
            self.tracker.reset(keep_disturbance=False)
            self._reset_pending = False
        plan = self.executor.plan
        # The cap holds the mission's v_max less the tracker's speed margin (the error of the
        # speed it reads); the plan cruises under v_max by the cruise margin.
        speed_max = None if plan is None else plan.speed_limit_m_s
        clock = self.executor.reference_clock
        setpoint = compute_setpoint(
            self.tracker,
            clock.scale(out.reference),
            tel,
            now_s,
            dt_s=dt_s,
            config=self.config,
            speed_max_m_s=speed_max,
        )
        self._advance_reference_clock(out.reference, tel, now_s, dt_s)
        try:
            await self.vehicle.set_acceleration_ned(*setpoint)
        except VehicleError as exc:
            log.warning("setpoint not sent: %s", exc)
            return
        self.last_setpoint_ned_m_s2 = setpoint
        self.setpoints_sent += 1
        self._setpoint_sent.set()
        self.watchdog.feed()
        if tel.flight_mode is FlightMode.OFFBOARD or self._offboard_pending:
            if not self.watchdog.engaged:
                self.watchdog.engage()
        elif self.watchdog.engaged:
            self.watchdog.disengage()

    def _advance_reference_clock(
        self, nominal: Reference, tel: VehicleTelemetry, now_s: float, dt_s: float | None
    ) -> None:
        """Set the rate of the executor's reference clock for the next tick (improved tracker).

        The paper's tracker flies the reference in wall time, as published.
        """
        clock = self.executor.reference_clock
        fresh = tel.position_age_s(now_s) <= self.config.telemetry_timeout_s
        p, v = tel.position_ned_m, tel.velocity_ned_m_s
        if self.tracker.kind is not TrackerKind.IMPROVED or p is None or v is None or not fresh:
            # No scaling without the tracking state: stale telemetry is the watchdog's business.
            self.executor.reference_clock = clock.with_rate(now_s, 1.0, slowed=False)
            return
        tracker = self.tracker
        v_ref = nominal.velocity_ned_m_s
        dist = tracker.disturbance_ned_m_s2
        h_max = min(tracker.limits.horizontal_m_s2, self.config.max_horizontal_m_s2)
        allowed = allowed_speed_m_s(
            (v_ref[0], v_ref[1]), tracker.gains.drag_per_s, (dist[0], dist[1]), h_max
        )
        step = math.nan if dt_s is None else dt_s
        plan = self.executor.plan
        new = advance(
            clock,
            self.config.time_scaling,
            now_s,
            step,
            nominal,
            Measurement(p, v),
            allowed,
            max_rate=1.0 if plan is None else plan.reference_rate,
        )
        self.executor.reference_clock = new
        if new.slowed and not clock.slowed:
            nominal_m_s = math.hypot(v_ref[0], v_ref[1])
            wind = "no limit from the wind" if math.isinf(allowed) else f"{allowed:.1f} m/s"
            self._emit(
                "warning",
                "tracker.slowed",
                f"the vehicle cannot follow the planned {nominal_m_s:.1f} m/s here: the reference"
                f" slowed to {new.rate * nominal_m_s:.1f} m/s to keep it on the path (speed the"
                f" wind and the {h_max:.1f} m/s^2 limit allow: {wind}; estimated push"
                f" {dist[0]:+.1f} m/s^2 north {dist[1]:+.1f} m/s^2 east)",
            )

    def _select_tracker(self, out: ExecutorOutput) -> None:
        wanted = out.tracker
        if wanted is not None and wanted is not self.tracker.kind:
            self.tracker = make_tracker(wanted, self.config.tracker_gains, self._tracker_limits)
            self._reset_pending = True

    def _on_trip(self, trip: WatchdogTrip) -> None:
        text = (
            f"{trip.reason.value}: setpoint age {trip.setpoint_age_s * 1e3:.0f} ms, telemetry age "
            f"{trip.telemetry_age_s * 1e3:.0f} ms; "
            + ("switched to Hold" if trip.hold_ok else f"Hold FAILED: {trip.hold_error}")
        )
        self._emit("error", "watchdog.hold", text)
        if trip.hold_ok:
            # Stay silent until a new offboard session; see the module docstring.
            self._tripped = trip
        else:
            self._reset_pending = True

    # -- photos -------------------------------------------------------------------------------
    def _take_captures(self) -> list[Capture]:
        try:
            return self.vehicle.take_captures()
        except Exception as exc:  # the camera path never stops the flight
            self._camera_failed(f"reading the captures failed: {type(exc).__name__}: {exc}")
            return []

    def _queue_photos(self, indices: tuple[int, ...]) -> None:
        for index in indices:
            self._photos.put_nowait(index)

    async def _camera_worker(self) -> None:
        while True:
            index = await self._photos.get()
            try:
                await self.vehicle.take_photo(index)
            except Exception as exc:  # VehicleError or anything the camera raised
                self._camera_failed(f"photo {index} not triggered: {type(exc).__name__}: {exc}")
            else:
                self._camera_error_reported = False

    def _camera_failed(self, text: str) -> None:
        if self._camera_error_reported:
            log.debug("camera: %s", text)  # reported already; every tick would flood the log
            return
        log.warning("camera: %s", text)
        self._camera_error_reported = True
        self._emit("error", CAMERA_ERROR, clip_text(text))

    # -- one-shot requests --------------------------------------------------------------------
    def _queue_requests(self, requests: tuple[VehicleRequest, ...]) -> None:
        for request in requests:
            if request.kind is RequestKind.START_OFFBOARD:
                self._offboard_pending = True
                self._setpoint_sent.clear()
            self._requests.put_nowait(request)

    async def _request_worker(self) -> None:
        while True:
            request = await self._requests.get()
            try:
                await self._run_request(request)
            except VehicleError as exc:
                log.warning("%s request failed: %s", request.kind.value, exc)
                self._emit(
                    "error",
                    f"vehicle.{request.kind.value}_failed",
                    clip_text(f"{exc} (requested because: {request.reason})"),
                )
            finally:
                if request.kind is RequestKind.START_OFFBOARD:
                    self._offboard_pending = False

    async def _run_request(self, request: VehicleRequest) -> None:
        vehicle = self.vehicle
        kind = request.kind
        log.info("vehicle request %s (%s)", kind.value, request.reason)
        if kind is RequestKind.ARM:
            await vehicle.arm()
        elif kind is RequestKind.TAKEOFF:
            # The executor always names the mission's altitude; never guess one.
            altitude = request.altitude_m
            if altitude is None or not (math.isfinite(altitude) and altitude > 0):
                raise VehicleError("takeoff", f"bad takeoff altitude {altitude!r}")
            await vehicle.takeoff(altitude)
        elif kind is RequestKind.START_OFFBOARD:
            # PX4 accepts offboard only with a setpoint stream running: wait for this session's
            # first setpoint from the loop.
            try:
                await asyncio.wait_for(
                    self._setpoint_sent.wait(), self.config.offboard_setpoint_wait_s
                )
            except TimeoutError:
                raise VehicleError("offboard start", "no setpoint was sent to start with") from None
            await vehicle.start_offboard()
            self.watchdog.engage()
        elif kind is RequestKind.HOLD:
            self.watchdog.disengage()
            await vehicle.hold()
        elif kind is RequestKind.LAND:
            self.watchdog.disengage()
            await vehicle.land()
        elif kind is RequestKind.RETURN:
            self.watchdog.disengage()
            await vehicle.return_to_launch()
