"""The reference clock and its rate law: pure values, checked on their own."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.timescale import (
    ReferenceClock,
    TimeScaling,
    TimeScalingError,
    advance,
    allowed_speed_m_s,
    rate_target,
)
from onboard_daemon.core.tracker import Measurement, Reference

REF = Reference((10.0, 0.0, -5.0), (5.0, 0.0, 0.0), (0.5, 0.0, 0.0), (1.0, 0.0, 0.0))
finite = st.floats(-1e3, 1e3)


def test_identity_clock_is_exactly_the_wall_time() -> None:
    clock = ReferenceClock()
    for k in range(1, 100):
        clock = clock.with_rate(0.02 * k, 1.0)
        assert clock.reference_time_s(0.02 * k + 0.01) == 0.02 * k + 0.01
    assert clock.scale(REF) is REF


def test_clock_is_continuous_across_rate_changes() -> None:
    clock = ReferenceClock().with_rate(1.0, 0.5)
    assert clock.reference_time_s(3.0) == pytest.approx(2.0)
    clock = clock.with_rate(3.0, 0.0)
    assert clock.reference_time_s(3.0) == pytest.approx(2.0)
    assert clock.reference_time_s(10.0) == pytest.approx(2.0)  # stopped


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    rate=st.floats(-10.0, 10.0) | st.just(math.nan),
    pn=finite,
    pe=finite,
    vn=finite,
    ve=finite,
    dt=st.floats(-1.0, 1.0) | st.just(math.nan),
    allowed=st.floats(0.0, 100.0) | st.just(math.inf),
)
def test_rate_stays_in_unit_interval_and_time_never_runs_backwards(  # noqa: PLR0917
    rate: float, pn: float, pe: float, vn: float, ve: float, dt: float, allowed: float
) -> None:
    clock = ReferenceClock().with_rate(0.0, rate)
    assert 0.0 <= clock.rate <= 1.0
    nominal = Reference((0.0, 0.0, -5.0), (vn, ve, 0.0), (0.0, 0.0, 0.0))
    new = advance(clock, TimeScaling(), 1.0, dt, nominal, Measurement((pn, pe, -5.0), (0, 0, 0)))
    assert 0.0 <= new.rate <= 1.0
    assert new.reference_time_s(2.0) >= new.reference_time_s(1.0) >= clock.reference_time_s(0.0)
    if math.isfinite(dt) and dt > 0:
        s = TimeScaling()
        assert -s.slow_down_per_s * dt - 1e-12 <= new.rate - clock.rate
        assert new.rate - clock.rate <= s.speed_up_per_s * dt + 1e-12
    target = rate_target(TimeScaling(), nominal, Measurement((pn, pe, -5.0), (0, 0, 0)), allowed)
    assert 0.0 <= target <= 1.0


def test_cross_track_error_stops_the_reference_sooner_than_along_track_lag() -> None:
    s = TimeScaling()
    beside = Measurement((10.0, 0.8, -5.0), (5.0, 0.0, 0.0))
    behind = Measurement((9.2, 0.0, -5.0), (5.0, 0.0, 0.0))
    ahead = Measurement((12.0, 0.0, -5.0), (5.0, 0.0, 0.0))
    close_behind = Measurement((9.8, 0.0, -5.0), (5.0, 0.0, 0.0))
    assert rate_target(s, REF, beside) < 0.5
    # 0.8 m behind the reference waits a little (from 0.3 m), 0.8 m beside it nearly stops.
    assert rate_target(s, REF, behind) == pytest.approx((3.0 - 0.8) / (3.0 - 0.3))
    assert rate_target(s, REF, behind) > 2.5 * rate_target(s, REF, beside)
    assert rate_target(s, REF, close_behind) == 1.0
    assert rate_target(s, REF, ahead) == 1.0  # ahead: nothing to wait for


def test_wind_allowance_caps_the_rate() -> None:
    # 9 m/s^2 against drag 1 /s: a 7 m/s headwind leaves 2 m/s, so 0.85 * 2 / 5.
    allowed = allowed_speed_m_s((1.0, 0.0), 1.0, (-7.0, 0.0), 9.0)
    assert allowed == pytest.approx(2.0)
    on_ref = Measurement(REF.position_ned_m, (2.0, 0.0, 0.0))
    assert rate_target(TimeScaling(), REF, on_ref, allowed) == pytest.approx(0.34)


def test_the_plans_rate_caps_the_rate_and_the_clock_settles_on_it() -> None:
    on_ref = Measurement(REF.position_ned_m, REF.velocity_ned_m_s)
    assert rate_target(TimeScaling(), REF, on_ref, max_rate=0.97) == 0.97
    at_rest = Reference(REF.position_ned_m, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert rate_target(TimeScaling(), at_rest, on_ref, max_rate=0.97) == 0.97
    behind = Measurement((8.0, 0.0, -5.0), (5.0, 0.0, 0.0))  # the lag's own cut is lower
    assert rate_target(TimeScaling(), REF, behind, max_rate=0.97) == pytest.approx(1.0 / 2.7)
    assert rate_target(TimeScaling(), REF, on_ref, max_rate=math.nan) == 0.0  # in doubt: stop
    clock = ReferenceClock()
    for k in range(1, 51):
        clock = advance(clock, TimeScaling(), 0.02 * k, 0.02, REF, on_ref, max_rate=0.97)
    assert clock.rate == pytest.approx(0.97) and not clock.slowed


@settings(max_examples=200, deadline=None, derandomize=True)
@given(
    theta=st.floats(0.0, 2 * math.pi),
    dn=st.floats(-20.0, 20.0),
    de=st.floats(-20.0, 20.0),
    drag=st.floats(0.1, 3.0),
    limit=st.floats(0.5, 15.0),
)
def test_allowed_speed_is_the_largest_feasible_one(
    theta: float, dn: float, de: float, drag: float, limit: float
) -> None:
    u = (math.cos(theta), math.sin(theta))
    s = allowed_speed_m_s(u, drag, (dn, de), limit)

    def need(speed: float) -> float:
        return math.hypot(drag * speed * u[0] - dn, drag * speed * u[1] - de)

    assert s >= 0.0
    if s > 0.0:
        assert need(s) <= limit * (1 + 1e-9) + 1e-9
        assert need(s * 1.01 + 1e-3) > limit
    else:
        assert need(0.0) >= limit - 1e-9 or need(1e-3) > limit


def test_slow_notice_latches_once_per_slow_stretch() -> None:
    far = Measurement((7.0, 0.0, -5.0), (0.0, 0.0, 0.0))
    near = Measurement(REF.position_ned_m, (5.0, 0.0, 0.0))
    clock, notices, t = ReferenceClock(), 0, 0.0
    for measurement in (far, near, far):
        for _ in range(300):
            t += 0.02
            new = advance(clock, TimeScaling(), t, 0.02, REF, measurement)
            notices += new.slowed and not clock.slowed
            clock = new
    assert notices == 2


def test_bad_parameters_name_the_value() -> None:
    with pytest.raises(TimeScalingError, match="speed_margin must be <= 1"):
        TimeScaling(speed_margin=1.5)
    with pytest.raises(TimeScalingError, match="slow_down_per_s must be a finite number"):
        TimeScaling(slow_down_per_s=math.nan)
