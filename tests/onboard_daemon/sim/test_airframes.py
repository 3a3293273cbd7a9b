"""Airframe presets against PX4: the recorded setpoints replayed through the physics.

The recordings in tests/data/px4 are PX4 v1.16.0 SITL's SIH quadrotor answering offboard
acceleration setpoints (benchmarks/px4_sysid.py). Replayed open loop, the px4-sih preset must
stay close to each of them; the light preset must not (that is what makes the bound mean
something).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from onboard_daemon.sim.airframes import (
    AIRFRAMES,
    Recording,
    parse_recording,
    replay,
    replay_errors,
    segments,
)
from onboard_daemon.sim.physics import GRAVITY_M_S2, PhysicsError, VehicleParams

DATA = Path(__file__).resolve().parents[2] / "data" / "px4"
RECORDINGS = sorted(DATA.glob("*.csv"))
#: The fitted preset's horizontal velocity RMS error is 0.14-0.16 m/s on each recording
#: (benchmarks/px4_fit.py); the light preset's is 0.70-1.81 m/s.
XY_RMS_BOUND_M_S = 0.22
Z_RMS_BOUND_M_S = 0.22
WORST_SEGMENT_BOUND_M_S = 0.40
LIGHT_AT_LEAST_M_S = 0.5


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _errors(params: VehicleParams, rec: Recording) -> list[np.ndarray]:
    return [replay_errors(params, rec, seg, dt_s=0.005) for seg in segments(rec)]


@pytest.fixture(scope="module", params=RECORDINGS, ids=lambda p: p.stem)
def recording(request: pytest.FixtureRequest) -> Recording:
    path: Path = request.param
    return parse_recording(path.read_text())


def test_there_are_recordings_calm_and_in_wind() -> None:
    names = {p.stem for p in RECORDINGS}
    assert {"hover_calm", "hover_wind", "cruise_calm"} <= names


def test_every_recording_excites_the_axes_up_to_the_tilt_limit(recording: Recording) -> None:
    segs = segments(recording)
    assert len(segs) >= 5
    peak = max(
        float(np.abs(recording.accel_sp_ned_m_s2[s.start : s.stop, s.axis]).max()) for s in segs
    )
    assert peak > GRAVITY_M_S2  # beyond what 45 deg of tilt gives


def test_the_px4_sih_preset_replays_each_recording_within_bounds(recording: Recording) -> None:
    errs = _errors(AIRFRAMES["px4-sih"], recording)
    xy = np.concatenate([e[:, :2].ravel() for e in errs])
    z = np.concatenate([e[:, 2] for e in errs])
    assert _rms(xy) < XY_RMS_BOUND_M_S
    assert _rms(z) < Z_RMS_BOUND_M_S
    assert max(_rms(e[:, :2]) for e in errs) < WORST_SEGMENT_BOUND_M_S


def test_the_light_preset_does_not_replay_px4(recording: Recording) -> None:
    errs = _errors(AIRFRAMES["light"], recording)
    xy = np.concatenate([e[:, :2].ravel() for e in errs])
    assert _rms(xy) > LIGHT_AT_LEAST_M_S


def test_replay_settles_at_setpoint_over_drag_and_is_capped_by_the_tilt_limit() -> None:
    p = AIRFRAMES["px4-sih"]
    t = np.arange(0.0, 8.0, 0.02)
    acc = np.tile([1.5, 0.0, 0.0], (t.size, 1))
    v = replay(p, t, acc, (0.0, 0.0, 0.0))
    assert v[-1, 0] == pytest.approx(1.5 / p.drag_linear_1_s, rel=0.02)
    acc[:, 0] = 30.0
    v = replay(p, t, acc, (0.0, 0.0, 0.0))
    cap = (1.0 + p.hover_thrust_error) * GRAVITY_M_S2 * math.tan(math.radians(p.tilt_max_deg))
    assert v[-1, 0] == pytest.approx(cap / p.drag_linear_1_s, rel=0.02)


def test_replay_latency_delays_the_response_by_exactly_the_latency() -> None:
    base = VehicleParams(drag_linear_1_s=1.0, drag_quadratic_1_m=0.0, tau_s=0.05)
    t = np.arange(0.0, 4.0, 0.02)
    acc = np.zeros((t.size, 3))
    acc[t >= 1.0, 1] = 2.0
    v0 = replay(base, t, acc, (0.0, 0.0, 0.0))
    v1 = replay(
        VehicleParams(drag_linear_1_s=1.0, drag_quadratic_1_m=0.0, tau_s=0.05, latency_s=0.2),
        t,
        acc,
        (0.0, 0.0, 0.0),
    )
    np.testing.assert_allclose(v1[10:, 1], v0[:-10, 1], atol=1e-9)


def test_replay_rejects_bad_series() -> None:
    p = AIRFRAMES["px4-sih"]
    t = np.array([0.0, 0.1, 0.1])
    with pytest.raises(PhysicsError, match="strictly increasing"):
        replay(p, t, np.zeros((3, 3)), (0.0, 0.0, 0.0))
    with pytest.raises(PhysicsError, match=r"shape \(3, 3\)"):
        replay(p, np.array([0.0, 0.1, 0.2]), np.zeros((3, 2)), (0.0, 0.0, 0.0))
    with pytest.raises(PhysicsError, match="finite"):
        replay(p, np.array([0.0, 0.1, 0.2]), np.full((3, 3), np.nan), (0.0, 0.0, 0.0))


def test_parse_recording_names_a_missing_column() -> None:
    with pytest.raises(ValueError, match="pos_n"):
        parse_recording("t_s,segment,excited,acc_sp_n,acc_sp_e,acc_sp_d\n0,hold,0,0,0,0\n")
