"""``python -m onboard_daemon run``: the daemon's lifecycle, and the wiring of its parts.

Start-up: read the settings, connect to the flight controller, start the safety watchdog thread,
tell systemd we are ready, then run side by side (one TaskGroup) the control loop, the ground
link, the telemetry publisher, the state saver and the systemd watchdog pinger. A mission stored by
an earlier run is restored as soon as the vehicle's position and origin are known; it is reported
to the ground and waits for the operator's resume.

Only fresh requests reach the executor (:mod:`onboard_daemon.core.freshness`): a mission or
command past its lifetime, or one accepted before (also before a restart: the accepted ids are
stored in the state directory), is refused or acknowledged as a duplicate without being run. A
request that arrives before the vehicle's home is known is refused with ``retry_later``; the
ground station keeps sending it while its lifetime lasts.

Shutdown (SIGTERM, SIGINT): if the daemon is commanding the vehicle in offboard mode it switches
it to Hold first, so no stale acceleration setpoint outlives the process; then it saves the state
and closes the links.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.metadata
import logging
import signal
import sys
import time
from collections.abc import Coroutine, Sequence
from pathlib import Path

from onboard_daemon.adapters.ground_link import GroundLink, tls_context
from onboard_daemon.adapters.mavsdk_vehicle import MavsdkVehicle
from onboard_daemon.adapters.systemd import SystemdNotifier, watchdog_interval_s
from onboard_daemon.adapters.vehicle_port import VehicleError, VehiclePort
from onboard_daemon.control_loop import ControlLoop, ControlLoopConfig
from onboard_daemon.core.executor import (
    ExecutorConfig,
    ExecutorOutput,
    MissionExecutor,
    VehicleSnapshot,
)
from onboard_daemon.core.freshness import FreshnessLimits, SeenRequests, staleness
from onboard_daemon.core.mission import (
    MissionError,
    PreparedFlight,
    limits_from_message,
    stop_free_flight,
)
from onboard_daemon.core.persist import PersistedMission, PersistError
from onboard_daemon.core.tracker import TrackerGains
from onboard_daemon.settings import DaemonSettings, SettingsError, load_settings
from onboard_daemon.state_store import StateStore, StateStoreError, StoredState
from onboard_daemon.telemetry_body import ExecutorState, telemetry_body
from onboard_daemon.ticker import every
from onboard_daemon.watchdog import SafetyWatchdog, WatchdogLimits
from shared.geo import GeoPoint, LocalFrame
from shared.messages import (
    Ack,
    AckResult,
    Command,
    Event,
    EventLevel,
    FlightStyle,
    Hello,
    Mission,
    Telemetry,
    clip_text,
)
from shared.trajectory import Limits

__all__ = ["SOFTWARE_VERSION", "Daemon", "main"]

_NO_HOME = "waiting for the vehicle's home: its position and local origin are not known yet"

log = logging.getLogger("onboard_daemon")

try:
    SOFTWARE_VERSION = importlib.metadata.version("field-inspection")
except importlib.metadata.PackageNotFoundError:  # running from a source tree
    SOFTWARE_VERSION = "0.1.0+src"


class Daemon:
    """The onboard daemon; :meth:`run` until cancelled.

    Parameters
    ----------
    settings
        The configuration.
    vehicle
        The vehicle port; default: MAVSDK on ``settings.vehicle_url``.
    notifier
        systemd notifications; default: from ``NOTIFY_SOCKET`` (a no-op outside systemd).
    """

    def __init__(
        self,
        settings: DaemonSettings,
        vehicle: VehiclePort | None = None,
        *,
        notifier: SystemdNotifier | None = None,
    ) -> None:
        self.settings = settings
        self.vehicle: VehiclePort = vehicle or MavsdkVehicle(
            settings.vehicle_url,
            connect_timeout_s=settings.connect_timeout_s,
            position_rate_hz=settings.position_rate_hz,
        )
        self.notifier = notifier or SystemdNotifier()
        self.store = StateStore(settings.state_dir)
        self.executor = MissionExecutor(
            ExecutorConfig(
                vehicle_id=settings.vehicle_id,
                link_loss_action=settings.link_loss_action,
                link_loss_timeout_s=settings.link_loss_timeout_s,
                low_battery_fraction=settings.low_battery_fraction,
                low_battery_action=settings.low_battery_action,
                plausibility=settings.plausibility_limits(),
                energy=settings.energy_policy(),
                camera_timeout_s=settings.camera_timeout_s,
                photo_lead_s=settings.camera_trigger_lead_s,
                cruise_margin_m_s=settings.cruise_margin_m_s,
            )
        )
        self.watchdog = SafetyWatchdog(
            WatchdogLimits(settings.setpoint_timeout_s, settings.telemetry_timeout_s),
            hold=self.vehicle.hold_blocking,
            telemetry_time_s=self.vehicle.telemetry.position_time_s,
            period_s=settings.watchdog_period_s,
        )
        self.link = GroundLink(
            settings.ground_url,
            self._hello,
            self._handle,
            initial_backoff_s=settings.reconnect_initial_s,
            max_backoff_s=settings.reconnect_max_s,
            telemetry_queue_size=settings.telemetry_queue_size,
            ssl_context=tls_context(settings.ground_url, settings.ground_ca_file),
        )
        self.loop = ControlLoop(
            self.vehicle,
            self.executor,
            self.watchdog,
            ControlLoopConfig(
                rate_hz=settings.loop_rate_hz,
                telemetry_timeout_s=settings.telemetry_timeout_s,
                max_horizontal_m_s2=settings.max_acceleration_m_s2,
                max_vertical_m_s2=settings.max_vertical_acceleration_m_s2,
                thrust_weight=settings.thrust_weight,
                default_tracker=settings.tracker,
                tracker_gains=TrackerGains(
                    kp_per_s2=settings.tracker_kp_per_s2,
                    kv_per_s=settings.tracker_kv_per_s,
                    drag_per_s=settings.vehicle_drag_per_s,
                    observer_rad_s=settings.tracker_observer_rad_s,
                    velocity_blend_rad_s=settings.tracker_velocity_blend_rad_s,
                    speed_margin_m_s=settings.tracker_speed_margin_m_s,
                    response_lag_s=settings.vehicle_response_lag_s,
                ),
            ),
            on_output=self._on_output,
            emit_event=self._emit,
            link_up=lambda: self.link.connected,
        )
        self.seen = SeenRequests()
        self.freshness = FreshnessLimits(settings.max_clock_skew_s, settings.max_request_age_s)
        self._seen_dirty = asyncio.Event()
        self._persist_latest: PersistedMission | None = None
        self._persist_wakeup = asyncio.Event()
        self._frames: dict[GeoPoint, LocalFrame] = {}
        self.restored = asyncio.Event()
        self.started = asyncio.Event()

    # -- lifecycle ----------------------------------------------------------------------------
    async def run(self) -> None:
        """Connect and serve until cancelled; raises VehicleError if the vehicle is unreachable."""
        self.notifier.status(f"connecting to the vehicle on {self.settings.vehicle_url}")
        await self._load_seen()
        await self.vehicle.connect()
        self.watchdog.start()
        try:
            self.notifier.ready(f"vehicle connected; ground {self.settings.ground_url}")
            self.started.set()
            async with asyncio.TaskGroup() as group:
                group.create_task(self.loop.run(), name="control-loop")
                group.create_task(self._link_after_restore(), name="ground-link")
                group.create_task(self._restore_when_ready(), name="restore")
                group.create_task(self._telemetry_task(), name="telemetry")
                group.create_task(self._persist_task(), name="persist")
                group.create_task(self._seen_task(), name="persist-seen")
                group.create_task(self._systemd_task(), name="systemd")
                group.create_task(self._stats_task(), name="loop-stats")
        finally:
            await self._shutdown()

    async def _shutdown(self) -> None:
        self.notifier.stopping()
        if self.watchdog.engaged:
            # Still commanding: leave the vehicle in Hold rather than on a repeated setpoint.
            self.watchdog.disengage()
            try:
                await asyncio.wait_for(self.vehicle.hold(), 3.0)
                log.warning("shutdown while commanding: vehicle switched to Hold")
            except (VehicleError, TimeoutError) as exc:
                log.error("shutdown while commanding and Hold failed: %s", exc)
        self.watchdog.stop()
        self._save_now()
        with contextlib.suppress(StateStoreError):
            self.store.save_seen(self.seen.to_dict())
        with contextlib.suppress(Exception):
            await self.vehicle.close()
        self.notifier.close()

    # -- link handler (synchronous: it runs in the link's reader task) ------------------------
    def _hello(self) -> Hello:
        out = self.loop.last_output
        return Hello(
            vehicle_id=self.settings.vehicle_id,
            token=self.settings.vehicle_token.get_secret_value(),
            software_version=SOFTWARE_VERSION,
            mission_id=self.executor.mission_id,
            mission_version=self.executor.mission_version,
            state=(out.phase if out is not None else self.executor.phase).value,
        )

    def _handle(self, body: Mission | Command) -> Ack | Coroutine[None, None, Ack]:
        """The ack now, or (a stop-free path to plan first) a coroutine the link awaits."""
        stale = staleness(body, time.time(), self.freshness)
        if stale is not None:
            log.warning("refused: %s", stale)
            return _refusal(body, stale)
        mission_id, version = self.executor.mission_id, self.executor.mission_version
        current = (mission_id, version) if mission_id is not None and version is not None else None
        repeated = self.seen.check(body, current)
        if repeated is not None:
            if repeated.error:
                log.warning("refused: %s", repeated.error)
            return repeated
        now_s = asyncio.get_running_loop().time()
        snap = self.loop.snapshot(now_s)
        if snap is None:
            return _refusal(body, _NO_HOME, retry_later=True)
        to_build = self.executor.flight_to_build(body, snap)
        if to_build is not None:
            return self._handle_built(body, to_build)
        return self._run(body, now_s, snap, None)

    async def _handle_built(
        self, body: Mission | Command, to_build: tuple[Mission, GeoPoint, Limits | None]
    ) -> Ack:
        # A stop-free path can take a second to plan on a large field: in a worker thread,
        # so the 50 Hz loop keeps streaming setpoints meanwhile.
        tolerance_m = self.executor.config.fence_tolerance_m
        flight = await asyncio.to_thread(_build_flight, *to_build, tolerance_m)
        now_s = asyncio.get_running_loop().time()
        snap = self.loop.snapshot(now_s)
        if snap is None:
            return _refusal(body, _NO_HOME, retry_later=True)
        return self._run(body, now_s, snap, flight)

    def _run(
        self,
        body: Mission | Command,
        now_s: float,
        snap: VehicleSnapshot,
        flight: PreparedFlight | MissionError | None,
    ) -> Ack:
        if isinstance(body, Mission):
            out = self.executor.handle_mission(body, now_s, snap, flight=flight)
        else:
            out = self.executor.handle_command(body, now_s, snap, flight=flight)
        self.loop.apply(out)
        if not out.acks:
            raise RuntimeError(f"the executor produced no ack for a {body.type}")
        ack = out.acks[0]
        if ack.result is AckResult.ACCEPTED:
            self.seen.record(body)
            self._seen_dirty.set()
        return ack

    # -- outputs ------------------------------------------------------------------------------
    def _on_output(self, out: ExecutorOutput) -> None:
        for event in out.events:
            log.info("event %s: %s", event.code, event.text)
            self.link.send_event(event)
        if out.persist is not None:
            self._persist_latest = out.persist
            self._persist_wakeup.set()

    def _emit(self, level: str, code: str, text: str) -> None:
        event = Event(
            vehicle_id=self.settings.vehicle_id,
            t_s=time.time(),
            level=EventLevel(level),
            code=code,
            text=clip_text(text),
            mission_id=self.executor.mission_id,
            mission_version=self.executor.mission_version,
        )
        log.log(logging.ERROR if level == "error" else logging.INFO, "%s: %s", code, text)
        self.link.send_event(event)

    # -- restore ------------------------------------------------------------------------------
    async def _link_after_restore(self) -> None:
        # The first hello should already name a stored mission, so the ground station does not
        # take the vehicle for empty; but a vehicle without a position must not keep it offline.
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.restored.wait(), self.settings.connect_timeout_s)
        await self.link.run()

    async def _wait_for_snapshot(self) -> VehicleSnapshot:
        while True:
            snap = self.loop.snapshot()
            if snap is not None:
                return snap
            await asyncio.sleep(0.05)

    async def _restore_when_ready(self) -> None:
        try:
            stored = await asyncio.to_thread(self.store.load)
        except StateStoreError as exc:
            self._emit("warning", "state.unreadable", str(exc))
            stored = None
        if stored is None:
            self.restored.set()
            return
        try:
            persisted = PersistedMission.from_dicts(stored.mission, stored.progress)
        except PersistError as exc:
            self._emit("warning", "state.invalid", f"stored mission ignored: {exc}")
            self.restored.set()
            return
        snap = await self._wait_for_snapshot()
        flight = None
        stored_mission = persisted.mission
        if stored_mission.flight_style is FlightStyle.STOP_FREE:  # planned off the loop
            limits = None if persisted.limits is None else limits_from_message(persisted.limits)
            tolerance_m = self.executor.config.fence_tolerance_m
            flight = await asyncio.to_thread(
                _build_flight, stored_mission, snap.origin, limits, tolerance_m
            )
            snap = await self._wait_for_snapshot()
        now_s = asyncio.get_running_loop().time()
        out = self.executor.restore(persisted, now_s, snap, flight=flight)
        self.loop.apply(out)
        log.warning(
            "restored mission %s v%s from %s",
            persisted.mission.mission_id,
            persisted.mission.version,
            self.store.path,
        )
        self.restored.set()

    async def _load_seen(self) -> None:
        try:
            raw = await asyncio.to_thread(self.store.load_seen)
            if raw is not None:
                self.seen = SeenRequests.from_dict(raw)
        except (StateStoreError, PersistError) as exc:
            # Expired requests are still refused; only a replay within its lifetime is not.
            log.error("accepted requests of the last run are unknown: %s", exc)

    async def _seen_task(self) -> None:
        while True:
            await self._seen_dirty.wait()
            self._seen_dirty.clear()
            try:
                await asyncio.to_thread(self.store.save_seen, self.seen.to_dict())
            except StateStoreError as exc:
                self._emit("error", "state.write_failed", str(exc))

    # -- periodic tasks -----------------------------------------------------------------------
    async def _persist_task(self) -> None:
        while True:
            await self._persist_wakeup.wait()
            self._persist_wakeup.clear()
            latest = self._persist_latest
            if latest is not None:
                await self._save(latest)
            await asyncio.sleep(self.settings.state_save_period_s)

    async def _save(self, persisted: PersistedMission) -> None:
        mission, progress = persisted.to_dicts()
        state = StoredState(mission=mission, progress=progress, saved_at_s=time.time())
        try:
            # fsync on an SD card can take tens of ms: keep it off the event loop.
            await asyncio.to_thread(self.store.save, state)
        except StateStoreError as exc:
            self._emit("error", "state.write_failed", str(exc))

    def _save_now(self) -> None:
        latest = self._persist_latest or self.executor.persisted()
        if latest is None:
            return
        mission, progress = latest.to_dicts()
        with contextlib.suppress(StateStoreError):
            self.store.save(StoredState(mission, progress, time.time()))

    async def _telemetry_task(self) -> None:
        async for _ in every(1.0 / self.settings.telemetry_rate_hz):
            body = self.telemetry()
            if body is not None:
                self.link.send_telemetry(body)

    def telemetry(self) -> Telemetry | None:
        """The telemetry body for now, or None until the vehicle's position is known."""
        out = self.loop.last_output
        executor = ExecutorState(
            phase=out.phase if out is not None else self.executor.phase,
            mission_id=self.executor.mission_id,
            mission_version=self.executor.mission_version,
            resumable=self.executor.resumable,
            sortie=self.executor.sortie,
        )
        return telemetry_body(
            self.settings.vehicle_id,
            time.time(),
            self.vehicle.telemetry.snapshot(),
            executor,
            out.progress if out is not None else None,
            link_rtt_ms=self.link.rtt_ms,
            frame_of=self._frame,
            wind_ned_m_s=self.loop.wind_ned_m_s,
        )

    def _frame(self, origin: GeoPoint) -> LocalFrame:
        frame = self._frames.get(origin)
        if frame is None:
            frame = self._frames[origin] = LocalFrame(origin)
        return frame

    async def _systemd_task(self) -> None:
        interval = watchdog_interval_s()
        period = interval / 3.0 if interval else 5.0
        while True:
            # Pinged from the event loop: if the loop hangs, systemd notices and restarts us.
            self.notifier.watchdog()
            out = self.loop.last_output
            phase = out.phase.value if out is not None else self.executor.phase.value
            mission = self.executor.mission_id
            self.notifier.status(
                f"phase {phase}; mission {mission or '-'} v{self.executor.mission_version or '-'}; "
                f"ground link {'up' if self.link.connected else 'down'}"
            )
            await asyncio.sleep(period)

    async def _stats_task(self) -> None:
        while True:
            await asyncio.sleep(30.0)
            s = self.loop.stats.summary()
            log.info(
                "control loop: %d ticks, period error p50 %.2f / p99 %.2f ms, compute p50 %.2f /"
                " p99 %.2f ms, skipped %d",
                s.ticks,
                s.period_error_p50_ms,
                s.period_error_p99_ms,
                s.compute_p50_ms,
                s.compute_p99_ms,
                s.skipped,
            )


def _refusal(body: Mission | Command, reason: str, *, retry_later: bool = False) -> Ack:
    return Ack.answering(body, AckResult.REFUSED, reason, retry_later=retry_later)


# --- command line ----------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m onboard_daemon run",
        description="Fly field-inspection missions: MAVSDK offboard to PX4, websocket to ground.",
        epilog="Settings: FIELD_DAEMON_* environment variables over the --config TOML file "
        "(see deploy/raspberry-pi.md).",
    )
    parser.add_argument("--config", type=Path, default=None, help="TOML settings file")
    parser.add_argument("-v", "--verbose", action="store_true", help="log at debug level")
    return parser


async def _serve(settings: DaemonSettings) -> int:
    daemon = Daemon(settings)
    task = asyncio.create_task(daemon.run())
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, task.cancel)
    try:
        await task
    except asyncio.CancelledError:
        log.info("stopped by signal")
        return 0
    except VehicleError as exc:
        log.error("%s", exc)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m onboard_daemon run``; returns the exit code."""
    args = _parser().parse_args(list(argv) if argv is not None else None)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    try:
        settings = load_settings(args.config)
    except SettingsError as exc:
        print(f"field-daemon: {exc}", file=sys.stderr)
        return 2
    if not settings.vehicle_token.get_secret_value():
        print(
            "field-daemon: no vehicle token: set FIELD_DAEMON_VEHICLE_TOKEN or vehicle_token in "
            "the config file",
            file=sys.stderr,
        )
        return 2
    return asyncio.run(_serve(settings))


def _build_flight(
    mission: Mission, origin: GeoPoint, limits: Limits | None, fence_tolerance_m: float
) -> PreparedFlight | MissionError:
    """The checked stop-free path, or the error that says why there is none (for the ack)."""
    try:
        prepared = stop_free_flight(mission, origin, limits, fence_tolerance_m=fence_tolerance_m)
    except MissionError as exc:
        return exc
    assert prepared is not None  # only stop-free missions are built
    return prepared
