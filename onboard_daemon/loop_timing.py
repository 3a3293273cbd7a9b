"""Loop timing, pure: absolute deadlines on a fixed grid and per-tick statistics.

No clock is read here: the control loop passes the times in, so tests need no event loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Deadlines", "LoopTimingStats", "TimingSummary"]


class Deadlines:
    """Absolute wake-up times ``start + k * period``.

    A tick that ends late keeps the grid; a loop more than a period behind (blocked) skips the
    missed slots instead of running them back to back: a burst of stale setpoints is worse than
    none.

    Examples
    --------
    >>> d = Deadlines(period_s=0.02, start_s=10.0)
    >>> d.next_after(10.0)
    10.02
    >>> d.next_after(10.021)   # ran late: the next slot keeps the grid
    10.04
    >>> round(d.next_after(10.5), 6), d.skipped  # blocked for 0.46 s: skip, do not catch up
    (10.52, 23)
    """

    def __init__(self, period_s: float, start_s: float) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.period_s = period_s
        self._start_s = start_s
        self._k = 0
        self.skipped = 0

    def next_after(self, now_s: float) -> float:
        """The deadline to sleep until, given that it is ``now_s`` after finishing a tick."""
        self._k += 1
        deadline = self._start_s + self._k * self.period_s
        if deadline <= now_s:
            k_now = int((now_s - self._start_s) / self.period_s) + 1
            self.skipped += k_now - self._k
            self._k = k_now
            deadline = self._start_s + self._k * self.period_s
        return round(deadline, 9)


@dataclass(frozen=True)
class TimingSummary:
    """Milliseconds over the window; ``lateness`` is wake-up minus deadline."""

    ticks: int
    period_error_p50_ms: float
    period_error_p99_ms: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    compute_p50_ms: float
    compute_p99_ms: float
    compute_max_ms: float
    skipped: int

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in self.__dict__.items()}


class LoopTimingStats:
    """A ring buffer of per-tick period, lateness and compute time.

    Examples
    --------
    >>> stats = LoopTimingStats(nominal_period_s=0.02, window=100)
    >>> for k in range(10):
    ...     stats.record(0.02 + (0.001 if k == 5 else 0.0), lateness_s=0.0002, compute_s=0.0005)
    >>> s = stats.summary()
    >>> s.ticks, round(s.lateness_p50_ms, 3), round(s.compute_max_ms, 3)
    (10, 0.2, 0.5)
    >>> round(s.period_error_p50_ms, 6), s.period_error_p99_ms > 0.9
    (0.0, True)
    """

    def __init__(self, nominal_period_s: float, window: int = 6000) -> None:
        self.nominal_period_s = nominal_period_s
        self._period = np.full(window, np.nan)
        self._lateness = np.zeros(window)
        self._compute = np.zeros(window)
        self._n = 0
        self._window = window
        self.skipped = 0

    def record(self, period_s: float | None, lateness_s: float, compute_s: float) -> None:
        i = self._n % self._window
        self._period[i] = np.nan if period_s is None else period_s
        self._lateness[i] = lateness_s
        self._compute[i] = compute_s
        self._n += 1

    def reset(self) -> None:
        self._period[:] = np.nan
        self._n = 0
        self.skipped = 0

    def summary(self) -> TimingSummary:
        n = min(self._n, self._window)
        if n == 0:
            return TimingSummary(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, self.skipped)
        period = self._period[:n]
        period = period[np.isfinite(period)]
        err = np.abs(period - self.nominal_period_s) * 1e3 if period.size else np.zeros(1)
        late = self._lateness[:n] * 1e3
        comp = self._compute[:n] * 1e3
        return TimingSummary(
            ticks=self._n,
            period_error_p50_ms=float(np.percentile(err, 50)),
            period_error_p99_ms=float(np.percentile(err, 99)),
            lateness_p50_ms=float(np.percentile(late, 50)),
            lateness_p99_ms=float(np.percentile(late, 99)),
            lateness_max_ms=float(late.max()),
            compute_p50_ms=float(np.percentile(comp, 50)),
            compute_p99_ms=float(np.percentile(comp, 99)),
            compute_max_ms=float(comp.max()),
            skipped=self.skipped,
        )
