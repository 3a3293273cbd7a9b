"""Control-loop pieces: deadlines on a fixed grid, bounded finite setpoints, timing statistics."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.adapters.vehicle_port import VehicleTelemetry
from onboard_daemon.control_loop import ControlLoopConfig, compute_setpoint
from onboard_daemon.core.tracker import Reference, make_tracker
from onboard_daemon.loop_timing import Deadlines, LoopTimingStats

anything = st.floats(allow_nan=True, allow_infinity=True) | st.floats(-1e6, 1e6)
vec = st.tuples(anything, anything, anything)


@settings(deadline=None, max_examples=300)
@given(
    kind=st.sampled_from(["paper", "improved"]),
    ref=st.tuples(vec, vec, vec),
    pos=vec,
    vel=vec,
    age_s=st.floats(0.0, 2.0),
    dt_s=st.none() | st.floats(-1.0, 10.0) | st.just(math.nan),
    ticks=st.integers(1, 5),
)
def test_setpoints_are_finite_and_within_the_clamp(  # noqa: PLR0917
    kind, ref, pos, vel, age_s, dt_s, ticks
) -> None:  # type: ignore[no-untyped-def]
    config = ControlLoopConfig(
        max_horizontal_m_s2=4.0, max_vertical_m_s2=2.5, telemetry_timeout_s=0.3
    )
    tracker = make_tracker(kind)
    tel = VehicleTelemetry(position_ned_m=pos, velocity_ned_m_s=vel, position_t_s=100.0)
    for _ in range(ticks):
        north, east, down = compute_setpoint(
            tracker, Reference(*ref), tel, 100.0 + age_s, dt_s=dt_s, config=config
        )
        assert all(math.isfinite(c) for c in (north, east, down))
        assert math.hypot(north, east) <= 4.0 + 1e-9
        assert abs(down) <= 2.5 + 1e-9
        if age_s > 0.3:
            assert (north, east, down) == (0.0, 0.0, 0.0)


def test_missing_telemetry_coasts() -> None:
    ref = Reference((5.0, 0.0, -5.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert compute_setpoint(
        make_tracker("improved"),
        ref,
        VehicleTelemetry(),
        1.0,
        dt_s=0.02,
        config=ControlLoopConfig(),
    ) == (0.0, 0.0, 0.0)


@settings(deadline=None, max_examples=200)
@given(
    period_s=st.sampled_from([0.02, 0.01, 0.004]),
    work=st.lists(st.floats(0.0, 0.5), min_size=1, max_size=60),
)
def test_deadlines_stay_on_the_grid_and_ahead_of_now(period_s: float, work: list[float]) -> None:
    start = 1000.0
    d = Deadlines(period_s, start)
    now = start
    previous = start
    for busy in work:
        now += busy * period_s * 3  # ticks that take from nothing to 1.5 periods
        deadline = d.next_after(now)
        k = (deadline - start) / period_s
        assert abs(k - round(k)) < 1e-6  # on the grid: sleeps never accumulate drift
        assert deadline > now - 1e-9 and deadline > previous
        previous = deadline
        now = max(now, deadline)  # slept until the deadline
    # Every slot is either used or counted as skipped.
    assert round((previous - start) / period_s) == len(work) + d.skipped


def test_deadlines_refuse_a_bad_period() -> None:
    with pytest.raises(ValueError, match="period_s"):
        Deadlines(0.0, 0.0)


def test_timing_window_keeps_the_latest_samples() -> None:
    stats = LoopTimingStats(nominal_period_s=0.02, window=10)
    for _ in range(10):
        stats.record(0.05, 0.03, 0.01)  # an old bad patch
    for _ in range(10):
        stats.record(0.02, 0.0005, 0.0002)
    s = stats.summary()
    assert s.ticks == 20
    assert s.period_error_p99_ms == pytest.approx(0.0, abs=1e-9)
    assert s.lateness_max_ms == pytest.approx(0.5)
    stats.reset()
    assert stats.summary().ticks == 0


def test_the_mission_speed_limit_reaches_the_improved_tracker() -> None:
    # 6 m/s against a 5 m/s limit: the improved tracker brakes although the reference is ahead.
    ref = Reference((20.0, 0.0, -5.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    tel = VehicleTelemetry(
        position_ned_m=(0.0, 0.0, -5.0), velocity_ned_m_s=(6.0, 0.0, 0.0), position_t_s=1.0
    )
    config = ControlLoopConfig(max_horizontal_m_s2=9.0)
    free = compute_setpoint(make_tracker("improved"), ref, tel, 1.0, dt_s=0.02, config=config)
    capped = compute_setpoint(
        make_tracker("improved"), ref, tel, 1.0, dt_s=0.02, config=config, speed_max_m_s=5.0
    )
    assert free[0] > 0.0
    assert capped[0] < 0.0  # the felt acceleration along v is -2 (5 - 6) m/s^2, drag 0 here


def test_a_fresh_gnss_ground_speed_reaches_the_speed_cap_and_a_stale_one_does_not() -> None:
    # The estimate reads 4.8 m/s, the receiver 5.3: the cap brakes on the receiver's speed.
    ref = Reference((3.0, 0.0, -5.0), (5.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    config = ControlLoopConfig(max_horizontal_m_s2=9.0)

    def north(gnss_t_s: float | None) -> float:
        tel = VehicleTelemetry(
            position_ned_m=(0.0, 0.0, -5.0),
            velocity_ned_m_s=(4.8, 0.0, 0.0),
            position_t_s=1.0,
            gnss_speed_m_s=5.3,
            gnss_t_s=gnss_t_s,
        )
        tracker = make_tracker("improved")
        return compute_setpoint(
            tracker, ref, tel, 1.0, dt_s=0.02, config=config, speed_max_m_s=5.0
        )[0]

    # Felt along v: a - 0 (no drag model) <= 2 (5 - speed): 0.4 on the estimate; -0.6 on GNSS,
    # less the first tick of the integral of the speed over v_max (2^2 * 0.3 m/s * 0.02 s).
    assert north(None) == pytest.approx(0.4)
    assert north(1.0 - config.gnss_timeout_s - 0.01) == pytest.approx(0.4)  # stale
    assert north(0.95) == pytest.approx(-0.6 - 4.0 * 0.3 * 0.02)
