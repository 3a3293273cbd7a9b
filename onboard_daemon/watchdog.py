"""A safety watchdog that does not depend on the event loop being alive.

MAVSDK repeats the last offboard setpoint at 20 Hz by itself, so a control loop that stalls (a
blocked event loop, a hung await, a crash in a task) would leave the vehicle accelerating. This
thread watches two timestamps on the monotonic clock, the last setpoint the loop sent and the last
position estimate that arrived, and while the daemon is commanding it switches the vehicle to Hold
itself when either goes stale. It trips once and stays disengaged until the loop engages it again,
so it never repeats a mode change the pilot may already have overridden.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import KW_ONLY, dataclass, field
from enum import StrEnum

from shared.checks import check_fields

__all__ = ["SafetyWatchdog", "TripReason", "WatchdogLimits", "WatchdogTrip", "check_staleness"]

log = logging.getLogger(__name__)


class TripReason(StrEnum):
    SETPOINT_LATE = "setpoint_late"
    TELEMETRY_STALE = "telemetry_stale"


@dataclass(frozen=True)
class WatchdogLimits:
    setpoint_timeout_s: float = 0.2
    telemetry_timeout_s: float = 0.3

    def __post_init__(self) -> None:
        check_fields(self, positive=True)


@dataclass(frozen=True)
class WatchdogTrip:
    """What tripped, when, how stale the inputs were, and whether the Hold command went through."""

    reason: TripReason
    t_s: float
    setpoint_age_s: float
    telemetry_age_s: float
    hold_ok: bool
    hold_error: str | None


def check_staleness(
    now_s: float,
    last_setpoint_s: float,
    last_telemetry_s: float | None,
    limits: WatchdogLimits,
) -> TripReason | None:
    """Which input (if any) is older than its limit; setpoints are checked first.

    Examples
    --------
    >>> lim = WatchdogLimits(0.2, 0.3)
    >>> check_staleness(10.0, 9.9, 9.9, lim) is None
    True
    >>> check_staleness(10.0, 9.7, 9.9, lim)
    <TripReason.SETPOINT_LATE: 'setpoint_late'>
    >>> check_staleness(10.0, 9.9, None, lim)
    <TripReason.TELEMETRY_STALE: 'telemetry_stale'>
    """
    if now_s - last_setpoint_s > limits.setpoint_timeout_s:
        return TripReason.SETPOINT_LATE
    if last_telemetry_s is None or now_s - last_telemetry_s > limits.telemetry_timeout_s:
        return TripReason.TELEMETRY_STALE
    return None


@dataclass(eq=False)
class SafetyWatchdog:
    """A daemon thread that calls ``hold()`` when an engaged control loop goes quiet.

    Parameters
    ----------
    limits
        The staleness limits.
    hold
        A blocking, thread-safe call that switches the vehicle to Hold (MAVSDK's synchronous
        ``Action.hold``); an exception from it is recorded in the trip, not raised.
    telemetry_time_s
        Returns the monotonic time of the latest position estimate, or None if none yet.
    period_s
        How often the thread checks.
    clock
        The monotonic clock the loop also stamps setpoints with (``loop.time()`` is
        ``time.monotonic()`` on the default event loop).
    """

    limits: WatchdogLimits
    hold: Callable[[], None]
    telemetry_time_s: Callable[[], float | None]
    _: KW_ONLY
    period_s: float = 0.02
    clock: Callable[[], float] = time.monotonic
    on_trip: Callable[[WatchdogTrip], None] | None = None
    _lock: threading.Lock = field(init=False, repr=False, default_factory=threading.Lock)
    _engaged: bool = field(init=False, repr=False, default=False)
    _last_setpoint_s: float = field(init=False, repr=False, default=0.0)
    _trip: WatchdogTrip | None = field(init=False, repr=False, default=None)
    _stop: threading.Event = field(init=False, repr=False, default_factory=threading.Event)
    _thread: threading.Thread | None = field(init=False, repr=False, default=None)

    # -- called from the control loop ---------------------------------------------------------
    def engage(self) -> None:
        """Start guarding: the loop is about to command the vehicle."""
        with self._lock:
            self._engaged = True
            self._last_setpoint_s = self.clock()

    def disengage(self) -> None:
        """Stop guarding: the daemon no longer commands (pilot took over, mission ended)."""
        with self._lock:
            self._engaged = False

    def feed(self, t_s: float | None = None) -> None:
        """A setpoint was just sent."""
        now = self.clock() if t_s is None else t_s
        with self._lock:
            self._last_setpoint_s = now

    @property
    def engaged(self) -> bool:
        with self._lock:
            return self._engaged

    def take_trip(self) -> WatchdogTrip | None:
        """The trip since the last call, if any (the loop reports it and stops commanding)."""
        with self._lock:
            trip, self._trip = self._trip, None
            return trip

    # -- the thread ---------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="safety-watchdog", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def check_once(self) -> WatchdogTrip | None:
        """One check; trips (calls hold) if an engaged loop is stale. Used by the thread."""
        now = self.clock()
        with self._lock:
            if not self._engaged:
                return None
            telemetry_s = self.telemetry_time_s()
            reason = check_staleness(now, self._last_setpoint_s, telemetry_s, self.limits)
            if reason is None:
                return None
            # Disengage before the (slow) hold call, so the trip happens exactly once.
            self._engaged = False
            setpoint_age = now - self._last_setpoint_s
        telemetry_age = float("inf") if telemetry_s is None else now - telemetry_s
        hold_ok, hold_error = True, None
        try:
            self.hold()
        except Exception as exc:  # the thread must survive any failure of the vehicle link
            hold_ok, hold_error = False, f"{type(exc).__name__}: {exc}"
        trip = WatchdogTrip(reason, now, setpoint_age, telemetry_age, hold_ok, hold_error)
        log.warning(
            "watchdog: %s (setpoint age %.3f s, telemetry age %.3f s) -> hold %s",
            reason.value,
            setpoint_age,
            telemetry_age,
            "sent" if hold_ok else f"failed: {hold_error}",
        )
        with self._lock:
            self._trip = trip
        if self.on_trip is not None:
            try:
                self.on_trip(trip)
            except Exception:
                log.exception("watchdog on_trip callback failed")
        return trip

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            self.check_once()
