"""Fit the vehicle's response lag and drag from a recorded setpoint/response series.

The model is the tracker's (and :mod:`onboard_daemon.core.plant`'s): the vehicle flies the
acceleration setpoint through a first-order lag ``lag_s``, and linear drag ``drag_per_s`` acts
on its velocity, plus an acceleration per axis that is constant over blocks of
``bias_block_s`` (the wind's drag, the estimator's slowly varying velocity offset), fitted and
not returned::

    a_f' = (a_sp - a_f) / lag_s,        v' = a_f - drag_per_s * v + c

A pure delay (transport, estimator) is folded into ``lag_s``: a first-order lag is what the
tracker's lag lead compensates. Each setpoint holds until the next sample (as sent).

For a trial lag the filtered setpoint is exact (per interval), and integrating the velocity
equation over sliding windows of ``window_s`` makes it linear in ``drag_per_s`` and ``c``:
``v(t+W) - v(t) = int a_f - drag_per_s int v + c W``; integration over a window averages out the
velocity noise that differentiating it would amplify. Linear least squares gives the drag for
each lag; the lag is scanned on a grid, then refined by golden section. Pure numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.golden import golden_section

__all__ = ["CalibrationError", "ResponseFit", "fit_response"]

ArrayLike = npt.ArrayLike


class CalibrationError(ValueError):
    """The series cannot be fitted; the message says what is wrong with it."""


@dataclass(frozen=True, slots=True)
class ResponseFit:
    """Fitted response: first-order lag, linear drag per unit mass, and the fit's quality.

    ``residual_m_s`` is the RMS error of the windowed velocity change the model predicts.
    """

    lag_s: float
    drag_per_s: float
    residual_m_s: float


def _as_series(t_s: ArrayLike, accel: ArrayLike, velocity: ArrayLike) -> tuple[np.ndarray, ...]:
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(accel, dtype=float)
    v = np.asarray(velocity, dtype=float)
    if t.ndim != 1 or t.size < 10:
        raise CalibrationError(f"t_s must be a 1-D series of at least 10 times, got {t.shape}")
    for name, x in (("accel_sp_ned_m_s2", a), ("velocity_ned_m_s", v)):
        if x.shape != (t.size, 3):
            raise CalibrationError(f"{name} must have shape ({t.size}, 3), got {x.shape}")
    if not (np.isfinite(t).all() and np.isfinite(a).all() and np.isfinite(v).all()):
        raise CalibrationError("the series must be finite (no NaN or inf)")
    if np.any(np.diff(t) <= 0.0):
        raise CalibrationError("t_s must be strictly increasing")
    return t, a, v


def _lagged_integral(t: np.ndarray, a: np.ndarray, lag_s: float) -> np.ndarray:
    """Exact integral over each interval of the setpoint (held) through the first-order lag."""
    dt = np.diff(t)
    out = np.empty((dt.size, a.shape[1]))
    if lag_s <= 0.0:
        held: np.ndarray = a[:-1] * dt[:, None]
        return held
    decay = np.exp(-dt / lag_s)
    f = a[0].copy()  # the lag starts settled on the first setpoint
    for k in range(dt.size):
        # a_f(t) = a_k + (f - a_k) exp(-(t - t_k)/lag) over the interval.
        out[k] = a[k] * dt[k] + (f - a[k]) * lag_s * (1.0 - decay[k])
        f = a[k] + (f - a[k]) * decay[k]
    return out


def _solve(
    t: np.ndarray,
    a: np.ndarray,
    v: np.ndarray,
    lag_s: float,
    *,
    width: int,
    keep: np.ndarray,
    bias_block_s: float,
) -> tuple[float, float]:
    """Drag and RMS window error for one lag, over the windows ``keep`` marks."""
    acc_int = np.concatenate(
        [np.zeros((1, a.shape[1])), np.cumsum(_lagged_integral(t, a, lag_s), 0)]
    )
    dt = np.diff(t)[:, None]
    vel_int = np.concatenate([np.zeros((1, v.shape[1])), np.cumsum(0.5 * (v[1:] + v[:-1]) * dt, 0)])
    lo, hi = np.arange(t.size - width)[keep], np.arange(width, t.size)[keep]
    dv = v[hi] - v[lo]
    da = acc_int[hi] - acc_int[lo]
    dx = vel_int[hi] - vel_int[lo]
    span = (t[hi] - t[lo])[:, None]
    n_axes = a.shape[1]
    # Unknowns: drag (shared), then one constant per axis and block of time. Rows: every
    # window on every axis.
    block = np.floor((t[lo] - t[0]) / bias_block_s).astype(int)
    _, block = np.unique(block, return_inverse=True)
    n_blocks = int(block.max()) + 1
    design = np.zeros((n_axes * lo.size, 1 + n_axes * n_blocks))
    for i in range(n_axes):
        r = slice(i * lo.size, (i + 1) * lo.size)
        design[r, 0] = -dx[:, i]
        design[np.arange(lo.size) + i * lo.size, 1 + i * n_blocks + block] = span[:, 0]
    target = np.concatenate([dv[:, i] - da[:, i] for i in range(n_axes)])
    coef, *_ = np.linalg.lstsq(design, target, rcond=None)
    drag = max(float(coef[0]), 0.0)
    if drag != coef[0]:
        coef, *_ = np.linalg.lstsq(design[:, 1:], target, rcond=None)
        coef = np.concatenate([[0.0], coef])
    err = target - design @ coef
    return drag, float(np.sqrt(np.mean(err * err)))


def fit_response(
    t_s: ArrayLike,
    accel_sp_ned_m_s2: ArrayLike,
    velocity_ned_m_s: ArrayLike,
    *,
    axes: Sequence[int] = (0, 1),
    window_s: float = 1.0,
    max_lag_s: float = 1.0,
    accel_limit_m_s2: float = 8.0,
    bias_block_s: float = 10.0,
) -> ResponseFit:
    """Fit ``lag_s`` and ``drag_per_s`` to a setpoint/response series (horizontal by default).

    Parameters
    ----------
    t_s
        Sample times, strictly increasing, shape ``(n,)``.
    accel_sp_ned_m_s2
        The acceleration setpoint sent right after each sample (held until the next), ``(n, 3)``.
    velocity_ned_m_s
        The measured velocity at each sample, ``(n, 3)``.
    axes
        Which NED axes to fit on (one lag and drag shared by them).
    window_s
        Integration window; longer averages out more noise, shorter resolves faster dynamics.
    max_lag_s
        Upper end of the lag search.

    Windows across a gap in ``t_s`` (over three sample intervals) are left out, so a series
    may be several pieces put together.
    accel_limit_m_s2
        Windows holding a setpoint larger than this (on the fitted axes) are left out; PX4's
        45 deg tilt limit caps the horizontal acceleration at about g.
    bias_block_s
        The constant acceleration per axis is fitted afresh for each block of this length: the
        wind changes, and so does the estimator's velocity offset, over minutes.

    Examples
    --------
    A vehicle with a 0.2 s lag and 0.5 /s drag flies a square wave north:

    >>> t = np.arange(0.0, 30.0, 0.02)
    >>> a = np.zeros((t.size, 3)); a[:, 0] = np.where(np.sin(0.8 * t) > 0, 2.0, -2.0)
    >>> v = np.zeros((t.size, 3)); af, vn = -2.0, 0.0
    >>> for k in range(1, t.size):  # the true system, in fine Euler steps
    ...     for _ in range(20):
    ...         af += (a[k - 1, 0] - af) * 0.001 / 0.2
    ...         vn += (af - 0.5 * vn) * 0.001
    ...     v[k, 0] = vn
    >>> fit = fit_response(t, a, v)
    >>> round(fit.lag_s, 2), round(fit.drag_per_s, 2), fit.residual_m_s < 0.01
    (0.2, 0.5, True)
    """
    t, a, v = _as_series(t_s, accel_sp_ned_m_s2, velocity_ned_m_s)
    cols = list(axes)
    if not cols or any(i not in (0, 1, 2) for i in cols) or len(set(cols)) != len(cols):
        raise CalibrationError(f"axes must be distinct NED indices 0, 1, 2, got {tuple(axes)}")
    if not (window_s > 0.0 and math.isfinite(window_s)):
        raise CalibrationError(f"window_s={window_s!r} must be a positive finite number")
    if not (bias_block_s > 0.0 and math.isfinite(bias_block_s)):
        raise CalibrationError(f"bias_block_s={bias_block_s!r} must be a positive finite number")
    if not (max_lag_s > 0.0 and math.isfinite(max_lag_s)):
        raise CalibrationError(f"max_lag_s={max_lag_s!r} must be a positive finite number")
    step = float(np.median(np.diff(t)))
    width = max(1, round(window_s / step))
    if width >= t.size:
        raise CalibrationError(
            f"the series ({t[-1] - t[0]:.2f} s) is shorter than window_s={window_s}"
        )
    a, v = a[:, cols], v[:, cols]
    # Windows with a setpoint beyond the limit are left out: the vehicle flies the tilt or
    # thrust limit there, not the setpoint, which no lag or drag describes.
    # So are windows across a gap in the series (over three times the usual sample interval).
    bad = np.linalg.norm(a, axis=1) > accel_limit_m_s2
    bad[:-1] |= np.diff(t) > 3.0 * step
    over = np.concatenate([[0], np.cumsum(bad)])
    keep = over[width : t.size] - over[: t.size - width] == 0
    if np.count_nonzero(keep) < 3:
        raise CalibrationError(
            f"fewer than 3 windows of {window_s} s with setpoints within {accel_limit_m_s2} m/s2"
        )

    def cost(lag: float) -> float:
        return _solve(t, a, v, lag, width=width, keep=keep, bias_block_s=bias_block_s)[1]

    grid = np.linspace(0.0, max_lag_s, 51)
    costs = [cost(float(g)) for g in grid]
    best = int(np.argmin(costs))
    lo, hi = float(grid[max(best - 1, 0)]), float(grid[min(best + 1, grid.size - 1)])
    # Golden-section refinement inside the grid cell pair around the best point.
    lo, hi = golden_section(cost, lo, hi, 30)
    lag = 0.5 * (lo + hi)
    drag, residual = _solve(t, a, v, lag, width=width, keep=keep, bias_block_s=bias_block_s)
    return ResponseFit(lag_s=lag, drag_per_s=drag, residual_m_s=residual)
