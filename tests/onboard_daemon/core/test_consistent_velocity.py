"""The velocity filter that takes the slow part from the position, alone and in the tracker."""

from __future__ import annotations

import dataclasses
import math

from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.consistent_velocity import ConsistentVelocity, VelocityBlend
from onboard_daemon.core.plant import Plant, PlantParams, fly, planar_reference
from onboard_daemon.core.tracker import (
    Measurement,
    TrackerGains,
    TrackerLimits,
    make_tracker,
)
from shared.trajectory import Limits, MissionTrajectory

DT = 0.02


def _run(
    blend: VelocityBlend,
    position: list[tuple[float, float]],
    velocity: list[tuple[float, float]],
) -> list[tuple[float, float]]:
    f = ConsistentVelocity(blend)
    return [f.update(p, v, DT) for p, v in zip(position, velocity, strict=True)]


def test_a_velocity_bias_the_position_does_not_show_is_removed_within_two_seconds() -> None:
    # 1 m/s north of bias on a vehicle cruising east at 5 m/s (EKF2 on SIH reached 0.9 m/s).
    n = 300
    position = [(0.0, 5.0 * k * DT) for k in range(n)]
    velocity = [(1.0, 5.0)] * n
    out = _run(VelocityBlend(rate_rad_s=3.0), position, velocity)
    late = out[int(2.0 / DT) :]
    assert max(abs(v[0]) for v in late) < 0.03
    assert max(abs(v[1] - 5.0) for v in late) < 0.03


def test_a_consistent_estimate_is_left_alone_through_turns_and_braking() -> None:
    # A 10 m radius circle at 4 m/s, then a straight brake at 3 m/s^2: consistent p and v.
    position, velocity = [], []
    turn_ticks = int(2 * math.pi * 10.0 / 4.0 / DT)
    for k in range(turn_ticks):
        a = 0.4 * k * DT
        position.append((10.0 * math.sin(a), 10.0 - 10.0 * math.cos(a)))
        velocity.append((4.0 * math.cos(a), 4.0 * math.sin(a)))
    a = 0.4 * turn_ticks * DT  # the brake goes on from where the turn would be next
    (n0, e0), (un, ue) = (10.0 * math.sin(a), 10.0 - 10.0 * math.cos(a)), (math.cos(a), math.sin(a))
    for k in range(int(4.0 / 3.0 / DT)):
        t = k * DT
        s = 4.0 * t - 1.5 * t * t
        position.append((n0 + un * s, e0 + ue * s))
        velocity.append((un * (4.0 - 3.0 * t), ue * (4.0 - 3.0 * t)))
    out = _run(VelocityBlend(), position, velocity)
    worst = max(math.dist(o, v) for o, v in zip(out, velocity, strict=True))
    assert worst < 0.01


def test_an_estimator_reset_does_not_reach_the_controller_as_a_velocity() -> None:
    f = ConsistentVelocity(VelocityBlend(jump_m=2.0))
    for _ in range(50):
        f.update((0.0, 0.0), (0.0, 0.0), DT)
    # The position jumps 5 m (a new origin): the velocity stays what was measured.
    assert f.update((5.0, 0.0), (0.0, 0.0), DT) == (0.0, 0.0)
    assert max(abs(c) for c in f.update((5.0, 0.0), (0.0, 0.0), DT)) < 1e-9


def test_rate_zero_passes_the_velocity_through() -> None:
    f = ConsistentVelocity(VelocityBlend(rate_rad_s=0.0))
    assert f.update((0.0, 0.0), (0.3, -0.2), DT) == (0.3, -0.2)
    assert f.update((9.0, 9.0), (0.3, -0.2), DT) == (0.3, -0.2)


def test_a_tick_out_of_range_restarts_from_that_sample_and_keeps_the_bias() -> None:
    f = ConsistentVelocity(VelocityBlend())
    for _ in range(200):
        f.update((0.0, 0.0), (0.5, 0.0), DT)
    bias = f.bias_ne_m_s
    assert bias[0] < -0.45
    # A 2 s stall: no update from the gap, the learnt bias still applies.
    assert f.update((1.0, 0.0), (0.5, 0.0), 2.0) == (0.5 + bias[0], bias[1])
    f.reset(keep_bias=False)
    assert f.update((1.0, 0.0), (0.5, 0.0), DT) == (0.5, 0.0)


finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.tuples(finite, finite, finite, finite), min_size=1, max_size=60),
    st.floats(0.0, 20.0),
)
def test_the_correction_is_bounded_and_finite_for_any_input(
    samples: list[tuple[float, float, float, float]], rate: float
) -> None:
    f = ConsistentVelocity(VelocityBlend(rate_rad_s=rate, bias_max_m_s=1.5))
    for pn, pe, vn, ve in samples:
        out = f.update((pn, pe), (vn, ve), DT)
        assert all(math.isfinite(c) for c in out)
        assert math.hypot(out[0] - vn, out[1] - ve) <= 1.5 + 1e-9


class _BiasedVelocityPlant(Plant):
    """A vehicle whose estimate's velocity reads ``bias`` off, its position right (EKF2 on SIH)."""

    def __init__(self, params: PlantParams, bias_ne_m_s: tuple[float, float]) -> None:
        super().__init__(params)
        self.bias = bias_ne_m_s

    def measure(self) -> Measurement:
        m = super().measure()
        v = m.velocity_ned_m_s
        return Measurement(m.position_ned_m, (v[0] + self.bias[0], v[1] + self.bias[1], v[2]))


def _line_error_m(blend_rad_s: float) -> float:
    """The worst true distance from the line in its last 6 s, 0.5 m/s of bias across it."""
    line = MissionTrajectory.from_waypoints([(0.0, 0.0), (0.0, 60.0)], Limits(5.0, 2.5))
    gains = dataclasses.replace(
        TrackerGains(drag_per_s=1.0, response_lag_s=0.1), velocity_blend_rad_s=blend_rad_s
    )
    tracker = make_tracker("improved", gains, TrackerLimits.from_thrust_weight(2.0))
    plant = _BiasedVelocityPlant(PlantParams.px4_sih(), (0.5, 0.0))
    run = fly(line, tracker, plant, dt_s=DT, speed_max_m_s=5.0)
    late = [abs(p[0]) for t, p in zip(run.t_s, run.position_ne_m, strict=True) if t > 8.0]
    return max(late)


def test_the_improved_tracker_holds_the_line_on_a_biased_velocity() -> None:
    # Without the filter the velocity feedback holds the vehicle off by about kv * bias / kp
    # (plus what the observer makes of it); with it the position decides.
    assert _line_error_m(0.0) > 0.4
    assert _line_error_m(3.0) < 0.05


class _SlowEstimatePlant(Plant):
    """An estimate that reads ``under_m_s`` slower along north than the vehicle flies, position
    and velocity alike (a drifting EKF), with the true ground speed as a GNSS receiver's."""

    def __init__(self, params: PlantParams, under_m_s: float) -> None:
        super().__init__(params)
        self.under = under_m_s

    def measure(self) -> Measurement:
        s = self.state
        (pn, pe, pd), (vn, ve, vd) = s.position_ned_m, s.velocity_ned_m_s
        return Measurement((pn - self.under * s.t_s, pe, pd), (vn - self.under, ve, vd))

    def gnss_speed_m_s(self) -> float:
        v = self.state.velocity_ned_m_s
        return math.hypot(v[0], v[1])


def _top_true_speed_m_s(*, with_gnss: bool) -> float:
    line = MissionTrajectory.from_waypoints([(0.0, 0.0), (80.0, 0.0)], Limits(5.0, 2.5))
    tracker = make_tracker(
        "improved",
        TrackerGains(drag_per_s=1.0, response_lag_s=0.1),
        TrackerLimits.from_thrust_weight(2.0),
    )
    plant = _SlowEstimatePlant(PlantParams.px4_sih(), 0.3)
    top = 0.0
    for k in range(int(line.duration_s / DT)):
        out = tracker.update(
            planar_reference(line.sample(k * DT)),
            plant.measure(),
            DT,
            speed_max_m_s=5.0,
            ground_speed_m_s=plant.gnss_speed_m_s() if with_gnss else None,
        )
        plant.step(out.acceleration_ned_m_s2, DT)
        top = max(top, plant.gnss_speed_m_s())
    return top


def test_a_gnss_ground_speed_keeps_a_slow_reading_estimate_from_running_past_v_max() -> None:
    # The estimate under-reads by 0.3 m/s: capped on it alone, the vehicle flies 5.3 m/s.
    assert _top_true_speed_m_s(with_gnss=False) > 5.25
    assert _top_true_speed_m_s(with_gnss=True) < 5.02
