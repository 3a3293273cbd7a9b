"""Fit the simulator's ``px4-sih`` airframe to recorded PX4 responses; print the replay errors.

Each excitation in the recordings (``benchmarks/px4_sysid.py``) is replayed open loop through
the simulator's physics (``onboard_daemon.sim.airframes.replay``), from 0.3 s before it to 2 s
after it, starting at the recorded velocity. The error is the recorded minus the replayed
velocity with its mean over the window removed per axis: the estimator's velocity carries a
slowly varying offset of 0.1-0.3 m/s (its integral disagrees with the position by metres per
minute), which no airframe parameter explains. Least squares (scipy) fits the latency, the
thrust lag, the linear drag and the hover-thrust error; the thrust/weight and the tilt limit
are SIH's and PX4's own values.

Beside it, as the baseline, the same replay with the ``light`` preset, and the tracker's own
calibration (``onboard_daemon.core.calibration.fit_response``: first-order lag and drag).

    .venv/bin/python benchmarks/px4_fit.py                 # tests/data/px4/*.csv, 1-2 minutes
    .venv/bin/python benchmarks/px4_fit.py --no-fit        # only the replay errors of the presets
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
from _repo import ROOT  # the repository on sys.path, for tests.support
from scipy.optimize import least_squares

from onboard_daemon.core.calibration import fit_response
from onboard_daemon.sim.airframes import (
    AIRFRAMES,
    Recording,
    parse_recording,
    replay_errors,
    segments,
)
from onboard_daemon.sim.physics import VehicleParams

DATA = ROOT / "tests" / "data" / "px4"
FIT_DT_S = 0.005
NAMES = ("latency_s", "tau_s", "drag_linear_1_s", "hover_thrust_error")


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def replay_table(recordings: dict[str, Recording], presets: dict[str, VehicleParams]) -> None:
    print(f"{'recording':16s} {'preset':8s} {'v_xy rms':>9s} {'v_z rms':>8s} {'worst seg xy':>22s}")
    for name, rec in recordings.items():
        for pname, params in presets.items():
            errs = [(seg, replay_errors(params, rec, seg)) for seg in segments(rec)]
            xy = np.concatenate([e[:, :2].ravel() for _, e in errs])
            z = np.concatenate([e[:, 2] for _, e in errs])
            worst_seg, worst = max(errs, key=lambda se: rms(se[1][:, :2]))
            print(
                f"{name:16s} {pname:8s} {rms(xy):9.3f} {rms(z):8.3f} "
                f"{worst_seg.name:>14s} {rms(worst[:, :2]):7.3f}"
            )


def fit(recordings: dict[str, Recording], start: VehicleParams) -> VehicleParams:
    def with_x(x: np.ndarray) -> VehicleParams:
        return replace(start, **{n: float(v) for n, v in zip(NAMES, x, strict=True)})

    def residuals(x: np.ndarray) -> np.ndarray:
        p = with_x(x)
        parts = [
            replay_errors(p, rec, seg, dt_s=FIT_DT_S).ravel()
            for rec in recordings.values()
            for seg in segments(rec)
        ]
        return np.concatenate(parts)

    x0 = np.array([getattr(start, n) for n in NAMES])
    result = least_squares(
        residuals,
        x0,
        bounds=([0.0, 0.005, 0.0, -0.3], [0.4, 0.5, 3.0, 0.3]),
        diff_step=1e-2,
        x_scale=[0.05, 0.05, 0.5, 0.05],
    )
    fitted = with_x(result.x)
    print("fitted px4-sih:", ", ".join(f"{n}={getattr(fitted, n):.4f}" for n in NAMES))
    print(f"  residual rms {rms(result.fun):.4f} m/s over {result.fun.size} values")
    return fitted


def calibration_table(recordings: dict[str, Recording]) -> None:
    print(f"{'recording':16s} {'lag_s':>6s} {'drag_per_s':>10s} {'residual':>9s}")
    for name, rec in recordings.items():
        cal = fit_response(rec.t_s, rec.accel_sp_ned_m_s2, rec.velocity_ned_m_s)
        print(f"{name:16s} {cal.lag_s:6.3f} {cal.drag_per_s:10.3f} {cal.residual_m_s:9.3f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("files", nargs="*", type=Path, help="recordings (default tests/data/px4)")
    p.add_argument("--no-fit", action="store_true", help="only replay the presets")
    args = p.parse_args(argv)
    files = args.files or sorted(DATA.glob("*.csv"))
    recordings = {f.stem: parse_recording(f.read_text()) for f in files}
    presets = {"light": AIRFRAMES["light"], "px4-sih": AIRFRAMES["px4-sih"]}
    if not args.no_fit:
        presets["fitted"] = fit(recordings, AIRFRAMES["px4-sih"])
    replay_table(recordings, presets)
    calibration_table(recordings)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
