"""Wind model: steady direction, Dryden variances and correlation, Beaufort presets, gusts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.sim import wind
from onboard_daemon.sim.wind import WindError, WindParams, WindState


def simulate(
    params: WindParams,
    altitude_m: float,
    n: int,
    dt_s: float,
    *,
    seed: int,
    airspeed_m_s: float = 0.0,
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    state = WindState()
    out = np.empty((n, 3))
    for i in range(n):
        state = wind.step(state, params, altitude_m, airspeed_m_s, dt_s=dt_s, rng=rng)
        out[i] = state.wind_ned_m_s
    return out


@pytest.mark.parametrize(
    ("from_deg", "expected"), [(0.0, (-4.0, 0.0)), (90.0, (0.0, -4.0)), (270.0, (0.0, 4.0))]
)
def test_steady_wind_blows_away_from_its_bearing(
    from_deg: float, expected: tuple[float, float]
) -> None:
    n, e, d = WindParams(speed_m_s=4.0, from_deg=from_deg).steady_ned_m_s()
    assert (n, e, d) == pytest.approx((*expected, 0.0), abs=1e-12)


def test_dryden_components_have_the_model_variance() -> None:
    # Fixed seed, 4000 s of wind at 10 m flown through at 20 m/s (about 1200 correlation times
    # of u): the sample variances of u, v, w (along, across, vertical) match MIL-F-8785C sigma^2
    # within the estimator's sampling error (about 4 %).
    params = WindParams(speed_m_s=5.0, from_deg=0.0, w20_m_s=8.0)
    samples = simulate(params, 10.0, 200_000, 0.02, seed=7, airspeed_m_s=20.0)
    sigma_u, sigma_v, sigma_w, *_ = wind.dryden_scales(10.0, 8.0)
    along = -samples[:, 0] - 5.0  # wind from the north blows south: along = -north - mean
    across = -samples[:, 1]
    vertical = samples[:, 2]
    assert np.mean(along) == pytest.approx(0.0, abs=0.1)
    assert np.var(along) == pytest.approx(sigma_u**2, rel=0.1)
    assert np.var(across) == pytest.approx(sigma_v**2, rel=0.1)
    assert np.var(vertical) == pytest.approx(sigma_w**2, rel=0.1)


def test_longitudinal_turbulence_decorrelates_over_l_u_over_v() -> None:
    params = WindParams(speed_m_s=5.0, from_deg=0.0, w20_m_s=8.0)
    dt_s = 0.02
    samples = -simulate(params, 10.0, 200_000, dt_s, seed=11, airspeed_m_s=20.0)[:, 0] - 5.0
    _, _, _, l_u, _, _ = wind.dryden_scales(10.0, 8.0)
    lag = round(l_u / 20.0 / dt_s)
    x = samples - samples.mean()
    rho = float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))
    assert rho == pytest.approx(math.exp(-1.0), abs=0.08)


def test_turbulence_is_deterministic_given_the_seed() -> None:
    params = WindParams(speed_m_s=3.0, w20_m_s=5.0, gust_rate_per_s=0.5, gust_amplitude_m_s=2.0)
    a = simulate(params, 10.0, 2000, 0.004, seed=3)
    b = simulate(params, 10.0, 2000, 0.004, seed=3)
    c = simulate(params, 10.0, 2000, 0.004, seed=4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize(("number", "lo", "hi"), [(3, 3.4, 5.4), (5, 8.0, 10.7), (6, 10.8, 13.8)])
def test_beaufort_presets_lie_in_their_band_with_turbulence(
    number: int, lo: float, hi: float
) -> None:
    params = wind.wind_from_beaufort(number, from_deg=200.0)
    assert lo <= params.speed_m_s <= hi
    assert params.w20_m_s == params.speed_m_s
    assert params.gust_rate_per_s > 0.0
    assert params.from_deg == 200.0


def test_gusts_are_one_minus_cosine_pulses_bounded_by_their_amplitude() -> None:
    params = WindParams(speed_m_s=4.0, from_deg=0.0, gust_rate_per_s=0.2, gust_amplitude_m_s=3.0)
    along = -simulate(params, 10.0, 25_000, 0.004, seed=5)[:, 0] - 4.0
    assert along.max() > 1.0  # some gust came within 100 s
    assert along.max() <= 3.0 + 1e-9
    assert along.min() >= -1e-9  # a gust only adds to the mean wind


def test_unknown_beaufort_number_and_bad_speeds_are_refused() -> None:
    with pytest.raises(WindError, match="Beaufort number 13"):
        wind.wind_from_beaufort(13)
    with pytest.raises(WindError, match="speed_m_s=-1"):
        WindParams(speed_m_s=-1.0)


def test_steady_wind_follows_the_power_law_profile() -> None:
    params = WindParams(speed_m_s=6.0, from_deg=180.0)  # from the south: blows north
    at_10 = params.steady_ned_m_s(10.0)[0]
    at_40 = params.steady_ned_m_s(40.0)[0]
    assert at_10 == pytest.approx(6.0)
    assert at_40 == pytest.approx(6.0 * 4.0 ** (1.0 / 7.0))
    assert 0.0 < params.steady_ned_m_s(0.0)[0] < params.steady_ned_m_s(2.0)[0] < at_10


# --------------------------------------------------------------------------- exact discretisation
ALTITUDES_M = st.floats(min_value=0.0, max_value=300.0, allow_nan=False)
#: The simulator's supported step rates (``--rate-hz`` within [10, 2000]).
RATES_HZ = st.floats(min_value=10.0, max_value=2000.0, allow_nan=False)
AIRSPEEDS_M_S = st.floats(min_value=0.0, max_value=60.0, allow_nan=False)


def _dt_over_t(altitude_m: float, rate_hz: float, airspeed_m_s: float) -> list[float]:
    _, _, _, l_u, l_v, l_w = wind.dryden_scales(altitude_m, 5.0)
    speed = max(airspeed_m_s, 1.0)
    return [1.0 / rate_hz / (length / speed) for length in (l_u, l_v, l_w)]


@settings(max_examples=200, deadline=None)
@given(ALTITUDES_M, RATES_HZ, AIRSPEEDS_M_S)
def test_each_step_keeps_the_stationary_covariance(
    altitude_m: float, rate_hz: float, airspeed_m_s: float
) -> None:
    # Exact discretisation: the continuous filter's stationary covariance S is a fixed point of
    # the discrete step (Phi S Phi^T + Q = S) for every dt / T, so the discrete wind has exactly
    # the model's variance at any altitude and any step rate.
    s = np.array(wind.SECOND_ORDER_COVARIANCE)
    for r in _dt_over_t(altitude_m, rate_hz, airspeed_m_s):
        (a11, a12), (a21, a22) = wind.second_order_transition(r)[0]
        l11, l21, l22 = wind.second_order_transition(r)[1]
        phi = np.array([[a11, a12], [a21, a22]])
        chol = np.array([[l11, 0.0], [l21, l22]])
        after = phi @ s @ phi.T + chol @ chol.T
        np.testing.assert_allclose(after, s, atol=1e-12)
    out = np.array([wind.OUT_P, wind.OUT_Q])
    assert float(out @ s @ out) == pytest.approx(1.0, abs=1e-12)


def test_the_low_altitude_floor_holds_the_scales_at_10_ft() -> None:
    assert wind.dryden_scales(0.0, 6.0) == wind.dryden_scales(10.0 * 0.3048, 6.0)
    assert wind.dryden_scales(1.0, 6.0) == wind.dryden_scales(10.0 * 0.3048, 6.0)
    assert wind.dryden_scales(5.0, 6.0) != wind.dryden_scales(10.0 * 0.3048, 6.0)


@settings(max_examples=60, deadline=None)
@given(ALTITUDES_M, RATES_HZ, st.integers(0, 2**32 - 1))
def test_wind_stays_bounded_when_the_airspeed_feeds_back(
    altitude_m: float, rate_hz: float, seed: int
) -> None:
    # The vehicle's airspeed sets T; a fast airspeed change used to rescale a state kept in the
    # units of the old T (by T^-1.5) and a landing vehicle fed that back into 27,878 m/s of
    # wind. Here the airspeed is made to grow with the turbulence itself, the worst case, and
    # every component must stay within 7 sigma of the mean (about 1e-11 per sample).
    params = WindParams(speed_m_s=2.8, from_deg=0.0, w20_m_s=4.0)
    sigma_u, _, sigma_w, *_ = wind.dryden_scales(altitude_m, params.w20_m_s)
    rng = np.random.default_rng(seed)
    state = WindState()
    dt_s = 1.0 / rate_hz
    for _ in range(500):
        gust = math.dist(params.steady_ned_m_s(altitude_m), state.wind_ned_m_s)
        airspeed = 4.0 * gust * gust
        state = wind.step(state, params, altitude_m, airspeed, dt_s=dt_s, rng=rng)
        n, e, d = state.wind_ned_m_s
        mean_n = params.steady_ned_m_s(altitude_m)[0]
        assert abs(n - mean_n) < 7.0 * sigma_u
        assert abs(e) < 7.0 * sigma_u
        assert abs(d) < 7.0 * sigma_w


def test_an_airspeed_jump_leaves_the_wind_continuous() -> None:
    # Landing at 3.4 m: the airspeed jumps from 0 to 30 m/s in one tick. With normalised states
    # only the fresh noise of that one step moves the wind.
    params = WindParams(speed_m_s=2.8, from_deg=0.0, w20_m_s=4.0)
    rng = np.random.default_rng(5)
    state = WindState()
    for _ in range(2000):
        state = wind.step(state, params, 3.4, 0.0, dt_s=0.004, rng=rng)
    before = state.wind_ned_m_s
    after = wind.step(state, params, 3.4, 30.0, dt_s=0.004, rng=rng).wind_ned_m_s
    assert math.dist(before, after) < 1.0
