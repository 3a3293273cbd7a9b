"""Response lag and drag fit: exact on a synthetic vehicle, plausible on PX4's recordings."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.calibration import CalibrationError, ResponseFit, fit_response
from onboard_daemon.sim.airframes import parse_recording

DATA = Path(__file__).resolve().parents[2] / "data" / "px4"


def first_order_vehicle(
    t: np.ndarray, accel: np.ndarray, lag_s: float, drag_per_s: float, bias: float
) -> np.ndarray:
    """The model itself, exactly discretised per interval (held setpoints)."""
    v = np.zeros_like(accel)
    af = accel[0].copy()
    vel = np.zeros(accel.shape[1])
    for k in range(t.size - 1):
        h = (t[k + 1] - t[k]) / 10.0
        decay = math.exp(-h / lag_s)
        for _ in range(10):  # fine steps: exact lag, semi-implicit velocity
            af = accel[k] + (af - accel[k]) * decay
            vel = vel + (af - drag_per_s * vel + bias) * h
        v[k + 1] = vel
    return v


@settings(max_examples=10, deadline=None)
@given(
    st.floats(0.05, 0.5),
    st.floats(0.2, 2.0),
    st.floats(-0.5, 0.5),
    st.integers(0, 2**32 - 1),
)
def test_recovers_lag_and_drag_of_a_first_order_vehicle(
    lag_s: float, drag_per_s: float, bias: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.018, 0.022, 1000))  # 50 Hz with jitter
    # Random held steps on both horizontal axes, 0.5-3 s long.
    accel = np.zeros((t.size, 3))
    k = 0
    while k < t.size:
        n = int(rng.integers(25, 150))
        accel[k : k + n, :2] = rng.uniform(-3.0, 3.0, 2)
        k += n
    v = first_order_vehicle(t, accel, lag_s, drag_per_s, bias)
    fit = fit_response(t, accel, v)
    assert fit.lag_s == pytest.approx(lag_s, abs=0.01)
    assert fit.drag_per_s == pytest.approx(drag_per_s, rel=0.02)
    assert fit.residual_m_s < 0.01


def test_the_px4_recordings_give_px4s_lag_and_the_sih_drag() -> None:
    # SIH's drag is KDV/m = 1 /s; the estimator's velocity errors pull the fit a little below.
    # The lag folds the ~0.1 s latency and the ~0.15 s attitude lag into one first-order lag.
    for path in sorted(DATA.glob("*.csv")):
        rec = parse_recording(path.read_text())
        fit = fit_response(rec.t_s, rec.accel_sp_ned_m_s2, rec.velocity_ned_m_s)
        assert isinstance(fit, ResponseFit)
        assert 0.10 < fit.lag_s < 0.20, (path.stem, fit)
        assert 0.8 < fit.drag_per_s < 1.1, (path.stem, fit)
        assert fit.residual_m_s < 0.2, (path.stem, fit)


def test_bad_series_are_refused_with_what_is_wrong() -> None:
    t = np.arange(0.0, 5.0, 0.02)
    a = np.zeros((t.size, 3))
    with pytest.raises(CalibrationError, match="strictly increasing"):
        fit_response(t[::-1], a, a)
    with pytest.raises(CalibrationError, match="velocity_ned_m_s must have shape"):
        fit_response(t, a, a[:, :2])
    bad = a.copy()
    bad[3, 0] = np.nan
    with pytest.raises(CalibrationError, match="finite"):
        fit_response(t, bad, a)
    with pytest.raises(CalibrationError, match="shorter than window_s"):
        fit_response(t[:20], a[:20], a[:20])
    with pytest.raises(CalibrationError, match="axes"):
        fit_response(t, a, a, axes=(0, 3))
    with pytest.raises(CalibrationError, match="fewer than 3 windows"):
        fit_response(t, np.full_like(a, 20.0), a)
