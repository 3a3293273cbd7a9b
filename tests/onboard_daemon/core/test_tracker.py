"""Trackers on the reduced closed-loop model, and their safety envelope for any input."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.plant import Plant, PlantParams, TrackingRun, fly, planar_reference
from onboard_daemon.core.timescale import TimeScaling
from onboard_daemon.core.tracker import (
    GRAVITY_M_S2,
    Measurement,
    Reference,
    TrackerError,
    TrackerGains,
    TrackerKind,
    TrackerLimits,
    TrackerOutput,
    fit_drag,
    make_tracker,
)
from shared.trajectory import (
    Limits,
    LineSegment,
    MissionSample,
    MissionTrajectory,
    TrajectorySample,
)

DT = 0.02
HOVER = Reference((0.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
LAWN = [(0.0, 0.0), (30.0, 0.0), (30.0, 4.0), (0.0, 4.0)]
# For the ticks that hold the measured position still while the velocity reads a cruise: the
# velocity filter would (rightly) take the standing position's word over the velocity's.
_STILL_POSITION_GAINS = TrackerGains(velocity_blend_rad_s=0.0)


def _lawn() -> MissionTrajectory:
    return MissionTrajectory.from_waypoints(LAWN, Limits(5.0, 3.0))


def _paper_and_improved(
    params: PlantParams, gains: TrackerGains, extra_s: float
) -> tuple[TrackingRun, TrackingRun]:
    """The lawnmower flown by the paper's tracker and by the improved one in the same plant."""
    paper = fly(_lawn(), make_tracker("paper", gains), Plant(params), dt_s=DT, extra_s=extra_s)
    improved = fly(
        _lawn(), make_tracker("improved", gains), Plant(params), dt_s=DT, extra_s=extra_s
    )
    return paper, improved


def test_paper_form_with_exact_gains() -> None:
    gains = TrackerGains(kp_per_s2=2.0, kv_per_s=3.0, ka=0.5, kp_z_per_s2=1.0, kv_z_per_s=1.5)
    tracker = make_tracker(TrackerKind.PAPER, gains)
    ref = Reference((1.0, -2.0, -10.0), (0.5, 0.0, 0.0), (1.0, 2.0, 0.0))
    out = tracker.update(ref, Measurement((0.5, -2.0, -9.0), (0.0, 0.25, 0.2)), DT)
    # a = ka a_ref + kp (p_ref - p) + kv (v_ref - v), per axis.
    assert out.acceleration_ned_m_s2 == pytest.approx(
        (0.5 + 2.0 * 0.5 + 3.0 * 0.5, 1.0 + 0.0 - 3.0 * 0.25, -1.0 - 1.5 * 0.2)
    )
    assert not out.saturated and not out.input_fault


def test_improved_form_with_drag_and_lag_lead() -> None:
    gains = TrackerGains(drag_per_s=0.2, response_lag_s=0.15)
    tracker = make_tracker(TrackerKind.IMPROVED, gains)
    ref = Reference((1.0, 0.0, -10.0), (2.0, 0.0, 0.0), (0.5, 0.0, 0.0), (4.0, -2.0, 7.0))
    out = tracker.update(ref, Measurement((0.5, 0.0, -10.0), (2.0, 0.0, 0.0)), DT)
    # First tick: no disturbance estimate yet. a = a_ref + kp e + kv e_v + drag v_ref + lag j_ref;
    # the vertical axis takes no lead.
    n, e, d = out.acceleration_ned_m_s2
    assert n == pytest.approx(0.5 + gains.kp_per_s2 * 0.5 + 0.2 * 2.0 + 0.15 * 4.0)
    assert e == pytest.approx(0.15 * -2.0)
    assert d == 0.0
    paper = make_tracker(TrackerKind.PAPER, gains).update(
        ref, Measurement((0.5, 0.0, -10.0), (2.0, 0.0, 0.0)), DT
    )
    assert paper.acceleration_ned_m_s2 == pytest.approx((0.5 + gains.kp_per_s2 * 0.5, 0.0, 0.0))


class _NoJerk:
    """A trajectory whose samples carry no jerk: the improved tracker without its lag lead."""

    def __init__(self, mission: MissionTrajectory) -> None:
        self._mission = mission
        self.duration_s = mission.duration_s

    def sample(self, t_s: float) -> TrajectorySample:
        s = self._mission.sample(t_s)
        return TrajectorySample(
            s.position_xy_m, s.velocity_xy_m_s, s.acceleration_xy_m_s2, (0.0, 0.0)
        )


def test_lag_lead_removes_most_of_the_response_lag_error() -> None:
    # A vehicle that reaches the commanded acceleration with a 0.15 s lag falls behind wherever
    # the reference acceleration changes; commanding a_ref + lag j_ref puts it back on time.
    params = PlantParams(drag_per_s=0.3, response_lag_s=0.15)
    gains = TrackerGains(drag_per_s=0.3, response_lag_s=0.15)
    lead = fly(_lawn(), make_tracker("improved", gains), Plant(params), dt_s=DT, extra_s=10.0)
    lagging = fly(
        _NoJerk(_lawn()), make_tracker("improved", gains), Plant(params), dt_s=DT, extra_s=10.0
    )
    assert lead.max_error_m < lagging.max_error_m / 2
    assert lead.rms_error_m < lagging.rms_error_m / 2
    assert lead.error_m[-1] < 1e-3


@pytest.mark.parametrize("kind", ["paper", "improved"])
def test_no_wind_error_converges_to_zero(kind: str) -> None:
    plant = Plant(PlantParams(drag_per_s=0.3, response_lag_s=0.1))
    gains = TrackerGains(drag_per_s=0.3)
    run = fly(_lawn(), make_tracker(kind, gains), plant, dt_s=DT, extra_s=15.0)
    assert run.error_m[-1] < 1e-3
    assert run.max_error_m < 1.5
    assert run.saturated_ticks == 0


@pytest.mark.parametrize(("drag", "wind"), [(0.3, 5.0), (1.0, 3.6), (0.5, 8.0)])
def test_constant_wind_paper_steady_error_and_improved_removes_it(drag: float, wind: float) -> None:
    params = PlantParams(drag_per_s=drag, wind_ned_m_s=(wind * 0.6, wind * 0.8, 0.0))
    gains = TrackerGains(drag_per_s=drag)
    hold = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 0.0), Limits(5.0, 3.0))
    paper = fly(hold, make_tracker("paper", gains), Plant(params), dt_s=DT, extra_s=30.0)
    # At rest the wind pushes with drag * wind, and only kp (p_ref - p) pushes back.
    expected_m = drag * wind / gains.kp_per_s2
    assert paper.error_m[-1] == pytest.approx(expected_m, rel=1e-3)
    improved = fly(hold, make_tracker("improved", gains), Plant(params), dt_s=DT, extra_s=30.0)
    assert improved.error_m[-1] < 1e-3 * expected_m


def test_constant_wind_along_the_mission() -> None:
    params = PlantParams(drag_per_s=1.0, wind_ned_m_s=(0.0, 3.6, 0.0), response_lag_s=0.15)
    gains = TrackerGains(drag_per_s=1.0)
    paper, improved = _paper_and_improved(params, gains, extra_s=10.0)
    assert paper.error_m[-1] == pytest.approx(3.6 / gains.kp_per_s2, rel=1e-2)
    assert improved.error_m[-1] < 1e-2
    assert improved.rms_error_m < paper.rms_error_m / 3


def test_gusts_improved_beats_paper() -> None:
    params = PlantParams(
        drag_per_s=0.5,
        wind_ned_m_s=(5.0, 0.0, 0.0),
        gust_std_m_s=1.5,
        gust_time_constant_s=3.0,
        seed=7,
    )
    gains = TrackerGains(drag_per_s=0.5)
    paper, improved = _paper_and_improved(params, gains, extra_s=5.0)
    assert improved.rms_error_m < paper.rms_error_m / 2
    assert improved.max_error_m < paper.max_error_m


@pytest.mark.parametrize("dt", [0.01, 0.1, 0.25])
def test_improved_converges_at_other_tick_rates(dt: float) -> None:
    params = PlantParams(drag_per_s=0.5, wind_ned_m_s=(0.0, 4.0, 0.0), response_lag_s=0.1)
    tracker = make_tracker("improved", TrackerGains(drag_per_s=0.5))
    run = fly(_lawn(), tracker, Plant(params), dt_s=dt, extra_s=20.0)
    assert run.error_m[-1] < 1e-3
    assert run.max_error_m < 1.0


def test_improved_stays_ahead_with_noisy_measurements() -> None:
    params = PlantParams(
        drag_per_s=0.3,
        wind_ned_m_s=(3.0, 3.0, 0.0),
        gust_std_m_s=1.0,
        seed=3,
        position_noise_m=0.3,
        velocity_noise_m_s=0.1,
    )
    gains = TrackerGains(drag_per_s=0.3)
    paper, improved = _paper_and_improved(params, gains, extra_s=5.0)
    assert improved.rms_error_m < paper.rms_error_m / 3
    assert improved.max_error_m < 0.6


def test_plant_measurement_noise_is_seeded() -> None:
    params = PlantParams(position_noise_m=0.5, velocity_noise_m_s=0.2, seed=11)
    a, b = Plant(params), Plant(params)
    assert a.measure() == b.measure()
    assert a.measure() != Plant(PlantParams(position_noise_m=0.5, seed=12)).measure()
    assert Plant(PlantParams()).measure().position_ned_m == (0.0, 0.0, 0.0)


def test_improved_is_robust_to_a_wrong_drag_model() -> None:
    # Feed-forward for drag 1.0 on a vehicle with drag 0.2 (and the reverse): still converges.
    for model, true in ((1.0, 0.2), (0.0, 1.0)):
        params = PlantParams(drag_per_s=true, wind_ned_m_s=(2.0, -2.0, 0.0), response_lag_s=0.2)
        tracker = make_tracker("improved", TrackerGains(drag_per_s=model))
        run = fly(_lawn(), tracker, Plant(params), dt_s=DT, extra_s=25.0)
        assert run.error_m[-1] < 2e-3
        assert run.max_error_m < 2.0


def test_integral_variant_removes_wind_without_the_observer() -> None:
    gains = TrackerGains(drag_per_s=0.3, observer_rad_s=0.0, ki_per_s3=0.4, integral_max_m_s2=3.0)
    params = PlantParams(drag_per_s=0.3, wind_ned_m_s=(4.0, 0.0, 0.0))
    hold = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 0.0), Limits(5.0, 3.0))
    run = fly(hold, make_tracker("improved", gains), Plant(params), dt_s=DT, extra_s=60.0)
    assert run.error_m[-1] < 1e-3


def test_integral_does_not_wind_up_while_saturated() -> None:
    # The measured position jumps here, which the velocity filter would (rightly) read as motion.
    gains = TrackerGains(
        observer_rad_s=0.0, ki_per_s3=1.0, integral_max_m_s2=2.0, velocity_blend_rad_s=0.0
    )
    tracker = make_tracker("improved", gains)
    far = Reference((500.0, 0.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    here = Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0))
    for _ in range(500):
        out = tracker.update(far, here, DT)
        assert out.saturated
    # Back near the reference: no stored integral pushes the vehicle on.
    near = tracker.update(HOVER, Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0)), DT)
    assert near.acceleration_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # A moderate error integrates, and the integral is clamped.
    for _ in range(5000):
        tracker.update(HOVER, Measurement((-1.0, 0.0, -10.0), (0.0, 0.0, 0.0)), DT)
    out = tracker.update(HOVER, Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0)), DT)
    assert out.acceleration_ned_m_s2[0] == pytest.approx(2.0, rel=1e-9)


def test_reset_keeps_the_wind_estimate_unless_asked() -> None:
    params = PlantParams(drag_per_s=0.5, wind_ned_m_s=(3.0, 0.0, 0.0))
    tracker = make_tracker("improved", TrackerGains(drag_per_s=0.5))
    hold = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 0.0), Limits(5.0, 3.0))
    fly(hold, tracker, Plant(params), dt_s=DT, extra_s=20.0)
    estimate = tracker.disturbance_ned_m_s2
    assert estimate[0] == pytest.approx(1.5, rel=1e-3)  # drag * wind
    tracker.reset()
    assert tracker.disturbance_ned_m_s2 == estimate
    tracker.reset(keep_disturbance=False)
    assert tracker.disturbance_ned_m_s2 == (0.0, 0.0, 0.0)
    assert make_tracker("paper").disturbance_ned_m_s2 == (0.0, 0.0, 0.0)


def test_invalid_dt_skips_the_state_update() -> None:
    tracker = make_tracker("improved")
    moving = Measurement((0.0, 0.0, -10.0), (1.0, 0.0, 0.0))
    tracker.update(HOVER, moving, DT)
    tracker.update(HOVER, moving, DT)
    before = tracker.disturbance_ned_m_s2
    for dt in (0.0, -1.0, math.nan, math.inf, 10.0):
        out = tracker.update(HOVER, Measurement((0.0, 0.0, -10.0), (3.0, 0.0, 0.0)), dt)
        assert all(math.isfinite(c) for c in out.acceleration_ned_m_s2)
    assert tracker.disturbance_ned_m_s2 == before


def test_limits_from_thrust_weight() -> None:
    lim = TrackerLimits.from_thrust_weight(1.61, margin=0.8)
    r = 0.8 * 1.61
    assert lim.horizontal_m_s2 == pytest.approx(GRAVITY_M_S2 * math.sqrt(r * r - 1))
    assert lim.up_m_s2 == pytest.approx(GRAVITY_M_S2 * (r - 1))
    assert lim.max_thrust_m_s2 == pytest.approx(GRAVITY_M_S2 * r)
    with pytest.raises(TrackerError, match="must be > 1"):
        TrackerLimits.from_thrust_weight(1.2, margin=0.8)
    with pytest.raises(TrackerError, match="horizontal_m_s2"):
        TrackerLimits(math.nan, 1.0, 1.0)
    with pytest.raises(TrackerError, match="kind"):
        make_tracker("pid")


def test_horizontal_clamp_keeps_direction_and_leaves_thrust_for_the_vertical() -> None:
    lim = TrackerLimits.from_thrust_weight(1.61)
    tracker = make_tracker("paper", limits=lim)
    ref = Reference((300.0, 400.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    out = tracker.update(ref, Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0)), DT)
    n, e, d = out.acceleration_ned_m_s2
    assert out.saturated
    assert math.hypot(n, e) == pytest.approx(lim.horizontal_m_s2)
    assert e / n == pytest.approx(400.0 / 300.0)
    climbing = tracker.update(ref, Measurement((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), DT)
    n, e, d = climbing.acceleration_ned_m_s2
    assert d == pytest.approx(-lim.up_m_s2)
    thrust = math.hypot(n, e, GRAVITY_M_S2 - d)
    assert thrust <= lim.max_thrust_m_s2 * (1 + 1e-12)  # type: ignore[operator]


anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
)
vec3 = st.tuples(anything, anything, anything)


Vec3 = tuple[float, float, float]


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    st.sampled_from(["paper", "improved"]),
    st.lists(st.tuples(vec3, vec3, vec3, vec3, vec3, vec3, anything), min_size=1, max_size=6),
)
def test_output_finite_and_clamped_for_any_input(
    kind: str, steps: list[tuple[Vec3, Vec3, Vec3, Vec3, Vec3, Vec3, float]]
) -> None:
    lim = TrackerLimits.from_thrust_weight(1.61)
    tracker = make_tracker(kind, TrackerGains(drag_per_s=0.5, ki_per_s3=0.2), lim)
    for p_ref, v_ref, a_ref, j_ref, p, v, dt in steps:
        out = tracker.update(Reference(p_ref, v_ref, a_ref, j_ref), Measurement(p, v), dt)
        n, e, d = out.acceleration_ned_m_s2
        assert all(math.isfinite(c) for c in (n, e, d))
        assert math.hypot(n, e) <= lim.horizontal_m_s2 * (1 + 1e-12)
        assert -lim.up_m_s2 * (1 + 1e-12) <= d <= lim.down_m_s2 * (1 + 1e-12)
        bad = not all(math.isfinite(c) for vec in (p_ref, v_ref, a_ref, j_ref, p, v) for c in vec)
        if bad:
            assert out.input_fault and out.acceleration_ned_m_s2 == (0.0, 0.0, 0.0)
        assert all(math.isfinite(c) for c in tracker.disturbance_ned_m_s2)


@pytest.mark.parametrize("model_drag", [0.0, 0.2])
def test_fit_drag_recovers_drag_and_wind_from_a_flight(model_drag: float) -> None:
    # Fly the lawn pattern (lines both ways) and log velocity and the observer's estimate in
    # cruise, as a calibration flight would.
    params = PlantParams(drag_per_s=0.6, wind_ned_m_s=(2.0, -1.0, 0.0), response_lag_s=0.15)
    plant = Plant(params)
    tracker = make_tracker("improved", TrackerGains(drag_per_s=model_drag))
    mission = MissionTrajectory.from_waypoints(
        [(0, 0), (60, 0), (60, 5), (0, 5), (0, 65), (0, 0)], Limits(5.0, 3.0)
    )
    velocities, estimates = [], []
    state = plant.state
    for k in range(int(mission.duration_s / DT) + 1):
        ref = mission.sample(k * DT)
        (rn, re), (vn, ve), (an, ae) = (
            ref.position_xy_m,
            ref.velocity_xy_m_s,
            ref.acceleration_xy_m_s2,
        )
        out = tracker.update(
            Reference((rn, re, 0.0), (vn, ve, 0.0), (an, ae, 0.0)),
            Measurement(state.position_ned_m, state.velocity_ned_m_s),
            DT,
        )
        if k * DT > 5.0 and math.hypot(vn, ve) > 4.99 and math.hypot(an, ae) < 1e-9:
            velocities.append(state.velocity_ned_m_s[:2])
            estimates.append(tracker.disturbance_ned_m_s2[:2])
        state = plant.step(out.acceleration_ned_m_s2, DT)
    fit = fit_drag(velocities, estimates, model_drag_per_s=model_drag)
    assert fit.samples > 100
    assert fit.drag_per_s == pytest.approx(0.6, rel=0.05)
    assert fit.wind_ne_m_s == pytest.approx((2.0, -1.0), abs=0.2)


@pytest.mark.parametrize("model_drag", [0.0, 0.2])
def test_tracker_calibrates_the_drag_in_settled_cruise(model_drag: float) -> None:
    params = PlantParams(drag_per_s=0.6, wind_ned_m_s=(2.0, -1.0, 0.0), response_lag_s=0.15)
    mission = MissionTrajectory.from_waypoints(
        [(0, 0), (60, 0), (60, 5), (0, 5), (0, 65), (0, 0)], Limits(5.0, 3.0)
    )
    gains = TrackerGains(drag_per_s=model_drag, response_lag_s=0.15)
    tracker = make_tracker("improved", gains)
    fly(mission, tracker, Plant(params), dt_s=DT)
    fit = tracker.calibration.fit(model_drag_per_s=model_drag)
    # Every tick of cruise after the first 1.5 s of it, on each line.
    settled_s = sum(max(seg.profile.cruise_s - 1.5, 0.0) for seg in mission.segments)  # type: ignore[attr-defined]
    assert abs(fit.samples - settled_s / DT) <= 2 * len(mission.segments)
    assert fit.drag_per_s == pytest.approx(0.6, rel=0.03)
    assert fit.wind_ne_m_s == pytest.approx((2.0, -1.0), abs=0.1)
    paper = make_tracker("paper", gains)
    fly(mission, paper, Plant(params), dt_s=DT)
    assert paper.calibration.samples == 0  # the paper's tracker has no estimate to log


def test_calibration_waits_for_the_estimate_to_settle_again_after_a_reset() -> None:
    tracker = make_tracker("improved", _STILL_POSITION_GAINS)
    cruise = Reference((0.0, 0.0, -10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    moving = Measurement((0.0, 0.0, -10.0), (5.0, 0.0, 0.0))
    for _ in range(100):  # 2 s of cruise: the last 0.5 s feeds the calibration
        tracker.update(cruise, moving, DT)
    assert tracker.calibration.samples == 26
    tracker.reset(keep_disturbance=False)  # e.g. a pilot took over: the estimate is gone
    for _ in range(70):  # 1.4 s: not settled yet
        tracker.update(cruise, moving, DT)
    taken = tracker.take_drag_calibration()
    assert taken.samples == 26
    assert tracker.calibration.samples == 0


def test_fit_drag_rejects_unusable_samples() -> None:
    with pytest.raises(TrackerError, match="different velocities"):
        fit_drag([(5.0, 0.0)] * 10, [(-1.0, 0.0)] * 10)
    with pytest.raises(TrackerError, match="one disturbance per velocity"):
        fit_drag([(5.0, 0.0)], [])


@pytest.mark.parametrize("true_lag_s", [0.05, 0.2, 0.4])
def test_improved_is_robust_to_a_wrong_response_lag(true_lag_s: float) -> None:
    # The observer assumes 0.1 s; the vehicle responds faster or much slower.
    params = PlantParams(drag_per_s=0.3, wind_ned_m_s=(3.0, 0.0, 0.0), response_lag_s=true_lag_s)
    gains = TrackerGains(drag_per_s=0.3, response_lag_s=0.1)
    paper, improved = _paper_and_improved(params, gains, extra_s=20.0)
    assert improved.error_m[-1] < 1e-3
    assert improved.max_error_m < paper.max_error_m


# --- PX4 SIH-like plant: drag 1 /s, open-loop acceleration feed-forward, 45 degree tilt ----------

PX4_V_MAX = 5.0
#: A margin for the speed bound: the vehicle's response lag lets it overshoot a little.
SPEED_MARGIN_M_S = 0.1
PX4_LIMITS = TrackerLimits(9.0, 3.0, 3.0)
PX4_LINES = [(0.0, 0.0), (40.0, 0.0), (40.0, 10.0), (0.0, 10.0)]


class _AfterHover:
    """A trajectory that first holds its start for ``hover_s``: the observer settles on the wind
    there, as it does during the daemon's transit before coverage."""

    def __init__(self, inner: MissionTrajectory, hover_s: float) -> None:
        self.inner, self.hover_s = inner, hover_s

    @property
    def duration_s(self) -> float:
        return self.inner.duration_s + self.hover_s

    def sample(self, t_s: float) -> MissionSample:
        return self.inner.sample(max(t_s - self.hover_s, 0.0))


def _distance_to_polyline(p: tuple[float, float], path: list[tuple[float, float]]) -> float:
    best = math.inf
    for (ax, ay), (bx, by) in itertools.pairwise(path):
        dx, dy = bx - ax, by - ay
        u = max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(p[0] - ax - u * dx, p[1] - ay - u * dy))
    return best


def _px4_run(
    kind: str, wind_ne: tuple[float, float], *, lag_s: float = 0.1
) -> tuple[TrackingRun, list[float], _AfterHover]:
    hover_s = 6.0
    trajectory = _AfterHover(
        MissionTrajectory.from_waypoints(PX4_LINES, Limits(PX4_V_MAX, 2.5)), hover_s
    )
    tracker = make_tracker(kind, TrackerGains(drag_per_s=1.0, response_lag_s=lag_s), PX4_LIMITS)
    plant = Plant(PlantParams.px4_sih(wind_ned_m_s=(*wind_ne, 0.0), response_lag_s=lag_s))
    improved = kind == "improved"
    run = fly(
        trajectory,
        tracker,
        plant,
        dt_s=DT,
        time_scaling=TimeScaling() if improved else None,
        speed_max_m_s=PX4_V_MAX if improved else None,
        max_duration_s=200.0,
    )
    start = int(hover_s / DT)
    deviation = [_distance_to_polyline(p, PX4_LINES) for p in run.position_ne_m[start:]]
    return run, deviation, trajectory


def test_px4_plant_tilt_limit_cuts_the_horizontal_command() -> None:
    plant = Plant(PlantParams.px4_sih(response_lag_s=0.0))
    state = plant.step((30.0, 0.0, 0.0), DT)
    assert state.acceleration_ned_m_s2[0] == pytest.approx(GRAVITY_M_S2, rel=1e-9)  # tan 45 = 1


@pytest.mark.parametrize("wind", [0.0, 3.0, 5.0])
def test_px4_plant_improved_stays_on_the_path_and_under_v_max(wind: float) -> None:
    w = wind / math.sqrt(2.0)
    run, deviation, _ = _px4_run("improved", (w, w))
    assert run.max_speed_m_s <= PX4_V_MAX + SPEED_MARGIN_M_S
    assert max(deviation) < (0.25 if wind <= 3.0 else 0.5)
    assert sum(deviation) / len(deviation) < 0.05


def test_px4_plant_paper_tracker_is_the_baseline_it_was() -> None:
    w = 3.0 / math.sqrt(2.0)
    paper, paper_dev, _ = _px4_run("paper", (w, w))
    _, improved_dev, _ = _px4_run("improved", (w, w))
    # No drag feed-forward, no wind estimate: the wind across each line (w, drag 1 /s) leaves a
    # steady error of drag * w / kp.
    assert max(paper_dev) == pytest.approx(w / TrackerGains().kp_per_s2, rel=0.1)
    assert max(improved_dev) < max(paper_dev) / 10.0
    assert paper.rate == () or set(paper.rate) == {1.0}


def test_px4_plant_headwind_it_cannot_beat_slows_the_reference() -> None:
    # 5 m/s into a 6 m/s headwind needs 11 m/s^2 of a 9 m/s^2 limit: the plan cannot be flown;
    # 3 m/s can, and 0.85 of that is what the reference slows to.
    run, deviation, trajectory = _px4_run("improved", (-6.0, 0.0))
    assert min(run.rate) == pytest.approx(0.85 * 3.0 / PX4_V_MAX, abs=0.05)
    assert max(deviation) < 0.5  # ... so the vehicle stayed on the path
    assert run.max_speed_m_s <= PX4_V_MAX + SPEED_MARGIN_M_S
    assert run.reference_end_s >= trajectory.duration_s  # and still finished it
    assert run.t_s[-1] > trajectory.duration_s + 5.0  # later than planned: it slowed down


@settings(max_examples=12, deadline=None, derandomize=True)
@given(
    wind=st.floats(0.0, 5.5),
    bearing=st.floats(0.0, 2.0 * math.pi),
    lag=st.floats(0.05, 0.2),
)
def test_px4_plant_improved_never_exceeds_v_max_and_cross_track_is_bounded(
    wind: float, bearing: float, lag: float
) -> None:
    run, deviation, trajectory = _px4_run(
        "improved", (wind * math.cos(bearing), wind * math.sin(bearing)), lag_s=lag
    )
    assert run.max_speed_m_s <= PX4_V_MAX + SPEED_MARGIN_M_S
    assert max(deviation) < 0.5
    assert run.reference_end_s >= trajectory.duration_s


def test_speed_cap_brakes_a_vehicle_above_v_max_and_leaves_the_cross_axis() -> None:
    # A resting target 20 m ahead (the end of a transit): the position feedback asks for all the
    # acceleration there is, the cap for braking.
    tracker = make_tracker("improved", TrackerGains(drag_per_s=1.0), PX4_LIMITS)
    ref = Reference((20.0, 1.0, -10.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    fast = Measurement((0.0, 0.0, -10.0), (6.0, 0.0, -0.0))
    capped = tracker.update(ref, fast, DT, speed_max_m_s=5.0)
    free = make_tracker("improved", TrackerGains(drag_per_s=1.0), PX4_LIMITS).update(ref, fast, DT)
    # Felt along the velocity: a - drag v <= gain (v_max - v) = -2, so a_n <= 6 - 2 = 4, less
    # the first tick of the integral of the speed over v_max (gain^2 * 1 m/s * DT).
    gain = TrackerGains().speed_gain_per_s
    assert capped.acceleration_ned_m_s2[0] == pytest.approx(4.0 - gain**2 * DT)
    assert capped.saturated
    assert math.hypot(*free.acceleration_ned_m_s2[:2]) == pytest.approx(9.0)  # at the limit
    kp = TrackerGains().kp_per_s2
    assert capped.acceleration_ned_m_s2[1] == pytest.approx(kp)  # kp * 1 m across: untouched


def test_cruise_at_v_max_with_the_speed_cap_still_feeds_the_drag_calibration() -> None:
    # Estimate noise around v_max makes the cap trim small amounts on and off; that is cruise.
    tracker = make_tracker("improved", _STILL_POSITION_GAINS)
    cruise = Reference((0.0, 0.0, -10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(100):  # 2 s of cruise, the speed 2 cm/s either side of v_max
        moving = Measurement((0.0, 0.0, -10.0), (5.0 + (0.02 if k % 2 else -0.02), 0.0, 0.0))
        tracker.update(cruise, moving, DT, speed_max_m_s=5.0)
    assert tracker.calibration.samples == 26
    # The GNSS ground speed reads 5.6 m/s while the estimate reads v_max: the cap cuts metres per
    # second squared, and that braking is not cruise, whatever the estimate says.
    on_time = Measurement((0.0, 0.0, -10.0), (5.0, 0.0, 0.0))
    assert tracker.update(cruise, on_time, DT, speed_max_m_s=5.0, ground_speed_m_s=5.6).saturated
    for _ in range(10):
        tracker.update(cruise, on_time, DT, speed_max_m_s=5.0, ground_speed_m_s=5.6)
    assert tracker.calibration.samples == 26


def test_a_vehicle_lagging_its_reference_at_v_max_still_feeds_the_drag_calibration() -> None:
    # A stop-free line after a gust: the vehicle at v_max, half a metre behind. With no room
    # left to v_max there is no lag to chase: nothing is asked beyond holding the speed, and the
    # velocity is steady: cruise.
    tracker = make_tracker("improved", _STILL_POSITION_GAINS)
    ahead = Reference((0.5, 0.0, -10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    at_v_max = Measurement((0.0, 0.0, -10.0), (5.0, 0.0, 0.0))
    for _ in range(100):
        out = tracker.update(ahead, at_v_max, DT, speed_max_m_s=5.0)
    assert not out.saturated and out.acceleration_ned_m_s2[0] == pytest.approx(0.0, abs=1e-9)
    assert tracker.calibration.samples == 26


def test_catching_up_aims_halfway_from_the_reference_speed_to_v_max() -> None:
    gains = TrackerGains(drag_per_s=1.0, velocity_blend_rad_s=0.0)
    kp, kv = gains.kp_per_s2, gains.kv_per_s
    ref_v = 4.85  # cruise under v_max 5 by the cruise margin
    bound_m = kv / kp * (5.0 - ref_v) / 2.0
    outs = []
    for behind_m in (bound_m / 2.0, bound_m, 0.7, 3.0):
        tracker = make_tracker("improved", gains, PX4_LIMITS)
        ref = Reference((behind_m, 0.3, -10.0), (ref_v, 0.0, 0.0), (0.0, 0.0, 0.0))
        vehicle = Measurement((0.0, 0.0, -10.0), (ref_v, 0.0, 0.0))
        outs.append(tracker.update(ref, vehicle, DT, speed_max_m_s=5.0).acceleration_ned_m_s2)
    # Within the bound the lag is fed back as it is; beyond it, no more than the bound.
    assert outs[0][0] == pytest.approx(kp * bound_m / 2.0 + 1.0 * ref_v)
    assert outs[1][0] == outs[2][0] == outs[3][0] == pytest.approx(kp * bound_m + ref_v)
    # The speed that feedback aims at, v_ref + kp e / kv, is halfway to v_max.
    assert ref_v + kp * bound_m / kv == pytest.approx(4.925)
    # Across the path nothing is bounded; without a speed limit nothing is either.
    assert {round(o[1], 9) for o in outs} == {round(kp * 0.3, 9)}
    free = make_tracker("improved", gains, PX4_LIMITS).update(
        Reference((1.0, 0.0, -10.0), (ref_v, 0.0, 0.0), (0.0, 0.0, 0.0)),
        Measurement((0.0, 0.0, -10.0), (ref_v, 0.0, 0.0)),
        DT,
    )
    assert free.acceleration_ned_m_s2[0] == pytest.approx(kp * 1.0 + ref_v)


def test_the_speed_cap_integrates_a_persisting_overspeed_and_bleeds_it_off_below_v_max() -> None:
    # The estimate holds v_max, the GNSS says 0.2 m/s over it: what the observer's model misses
    # would leave the speed over v_max for good without the integral.
    gains = TrackerGains(drag_per_s=1.0, velocity_blend_rad_s=0.0)
    gain = gains.speed_gain_per_s
    tracker = make_tracker("improved", gains, PX4_LIMITS)
    cruise = Reference((0.0, 0.0, -10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    at_v_max = Measurement((0.0, 0.0, -10.0), (5.0, 0.0, 0.0))

    def felt(out: TrackerOutput, speed_m_s: float = 5.0) -> float:
        """The acceleration along the velocity by the observer's model, as the cap bounds it."""
        return out.acceleration_ned_m_s2[0] - 1.0 * speed_m_s + tracker.disturbance_ned_m_s2[0]

    allowed = []
    for _ in range(50):  # 1 s over v_max
        out = tracker.update(cruise, at_v_max, DT, speed_max_m_s=5.0, ground_speed_m_s=5.2)
        allowed.append(felt(out))
    assert allowed[0] == pytest.approx(-gain * 0.2 - gain**2 * 0.2 * DT)
    assert allowed[-1] == pytest.approx(-gain * 0.2 - gain**2 * 0.2 * 50 * DT)
    # Back under v_max (both read 4.9 m/s): the integral bleeds off at gain^2 * 0.1 m/s, in 2 s,
    # and the cap allows gain * 0.1 again.
    slower = Measurement((0.0, 0.0, -10.0), (4.9, 0.0, 0.0))
    for _ in range(90):
        out = tracker.update(cruise, slower, DT, speed_max_m_s=5.0, ground_speed_m_s=4.9)
    assert felt(out, 4.9) < gain * 0.1 - 0.01
    for _ in range(20):
        out = tracker.update(cruise, slower, DT, speed_max_m_s=5.0, ground_speed_m_s=4.9)
    assert felt(out, 4.9) == pytest.approx(gain * 0.1)


def test_the_velocity_correction_shows_what_the_position_does_not_bear_out() -> None:
    """An estimate whose velocity reads 0.5 m/s east while its position stands still: the
    improved tracker's correction grows toward -0.5 m/s east; the paper's has none."""
    limits = TrackerLimits.from_thrust_weight(2.0)
    improved = make_tracker(TrackerKind.IMPROVED, TrackerGains(), limits)
    paper = make_tracker(TrackerKind.PAPER, TrackerGains(), limits)
    still = Measurement((0.0, 0.0, -10.0), (0.0, 0.5, 0.0))
    for _ in range(150):  # 3 s, several of the blend's 1 / 3 s time constants
        improved.update(HOVER, still, DT)
        paper.update(HOVER, still, DT)
    north_m_s, east_m_s = improved.velocity_correction_ne_m_s
    assert abs(north_m_s) < 1e-9
    assert -0.5 <= east_m_s < -0.45
    assert paper.velocity_correction_ne_m_s == (0.0, 0.0)


def _top_true_speed_with_a_low_reading_estimate(speed_margin_m_s: float) -> float:
    """A 120 m line cruising at 4.85 m/s under v_max 5 on the PX4-like plant, flown on an
    estimate that reads 6 % low (position and velocity alike, so the velocity filter cannot see
    it: EKF2's position advancing slower than the truth) and a GNSS speed that is the truth 0.2 s
    late, at 5 Hz. Returns the top true ground speed."""
    trajectory = MissionTrajectory.from_waypoints([(0.0, 0.0), (120.0, 0.0)], Limits(4.85, 2.5))
    gains = TrackerGains(drag_per_s=1.0, speed_margin_m_s=speed_margin_m_s)
    tracker = make_tracker("improved", gains, PX4_LIMITS)
    plant = Plant(PlantParams.px4_sih())
    scale, delay_ticks, gnss_every = 0.94, 10, 10
    true_speeds: list[float] = []
    gnss_m_s: float | None = None
    for k in range(int(trajectory.duration_s / DT)):
        truth = plant.measure()
        p, v = truth.position_ned_m, truth.velocity_ned_m_s
        true_speeds.append(math.hypot(v[0], v[1]))
        if k % gnss_every == 0 and k >= delay_ticks:
            gnss_m_s = true_speeds[k - delay_ticks]
        estimate = Measurement(
            (p[0] * scale, p[1] * scale, p[2]), (v[0] * scale, v[1] * scale, v[2])
        )
        reference = planar_reference(trajectory.sample(k * DT), -10.0)
        out = tracker.update(reference, estimate, DT, speed_max_m_s=5.0, ground_speed_m_s=gnss_m_s)
        plant.step(out.acceleration_ned_m_s2, DT)
    return max(true_speeds)


def test_the_speed_margin_keeps_the_true_speed_under_v_max_on_a_low_reading_estimate() -> None:
    # As on PX4 SITL: capped at v_max itself, the vehicle runs past it, pushed by feedback on a
    # speed that reads low, until the late GNSS speed shows the overspeed.
    assert _top_true_speed_with_a_low_reading_estimate(0.0) > 5.05
    assert _top_true_speed_with_a_low_reading_estimate(0.15) <= 5.0
    # With a true estimate the cap bounds the felt acceleration as it would at v_max, but from
    # v_max less the margin: 4.95 m/s is 0.1 over 4.85 (plus the integral's first tick).
    gain = TrackerGains().speed_gain_per_s
    for margin, excess in ((0.0, -0.05), (0.15, 0.1)):
        gains = TrackerGains(drag_per_s=1.0, speed_margin_m_s=margin)
        tracker = make_tracker("improved", gains, PX4_LIMITS)
        to_v_max = Reference((1.0, 0.0, -10.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        fast = Measurement((0.0, 0.0, -10.0), (4.95, 0.0, 0.0))
        out = tracker.update(to_v_max, fast, DT, speed_max_m_s=5.0)
        felt = out.acceleration_ned_m_s2[0] - 1.0 * 4.95
        assert out.saturated
        assert felt == pytest.approx(-gain * excess - gain**2 * max(excess, 0.0) * DT)


def test_a_speed_margin_over_v_max_holds_the_vehicle_rather_than_reversing_it() -> None:
    tracker = make_tracker("improved", TrackerGains(speed_margin_m_s=1.0), PX4_LIMITS)
    crawl = Reference((5.0, 0.0, -10.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    at_rest = Measurement((0.0, 0.0, -10.0), (0.0, 0.0, 0.0))
    # v_max 0.5 less a 1 m/s margin caps at 0, not at -0.5: at rest there is nothing to cut.
    assert tracker.update(crawl, at_rest, DT, speed_max_m_s=0.5).acceleration_ned_m_s2[0] > 0.0
