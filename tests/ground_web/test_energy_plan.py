"""Energy and time of segments, take-off, transits and the way home (ground_web.energy_plan)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_web.energy_plan import (
    FlightEnergy,
    energy_table,
    home_spend,
    move_spend,
    takeoff_spend,
)
from ground_web.settings import DEFAULT_ENERGY
from shared.energy import EnergyModel
from shared.trajectory import Limits, LineSegment

LIMITS = Limits(8.0, 3.0)
FLIGHT = FlightEnergy(DEFAULT_ENERGY)


def _sampled_wh(
    length_m: float, limits: Limits, model: EnergyModel, samples: int = 20_000
) -> float:
    """The power integrated over the flown profile by the trapezoid rule, densely sampled."""
    segment = LineSegment.rest_to_rest((0.0, 0.0), (length_m, 0.0), limits)
    dt = segment.duration_s / samples
    flown = [segment.sample(k * dt) for k in range(samples + 1)]
    powers = [
        model.power_w(math.hypot(*s.velocity_xy_m_s), math.hypot(*s.acceleration_xy_m_s2))
        for s in flown
    ]
    return (sum(powers) - (powers[0] + powers[-1]) / 2.0) * dt / 3600.0


@pytest.mark.parametrize("length_m", [0.5, 6.0, 35.0, 51.6, 400.0])
@pytest.mark.parametrize(
    "model",
    [
        DEFAULT_ENERGY,
        # Cruise cheaper than hover (translational lift): the curve is clamped at cruise power.
        EnergyModel(80.0, 300.0, 250.0, 5.0),
    ],
    ids=["default", "lift"],
)
def test_segment_energy_is_the_power_over_the_flown_profile(
    length_m: float, model: EnergyModel
) -> None:
    spend = move_spend(length_m, LIMITS, model)
    segment = LineSegment.rest_to_rest((0.0, 0.0), (length_m, 0.0), LIMITS)
    assert spend.time_s == pytest.approx(segment.duration_s)
    assert spend.energy_wh == pytest.approx(_sampled_wh(length_m, LIMITS, model), rel=1e-4)


@settings(max_examples=60, deadline=None)
@given(
    length_m=st.floats(0.0, 2000.0),
    v_max_m_s=st.floats(1.0, 15.0),
    a_max_m_s2=st.floats(0.5, 6.0),
)
def test_segment_energy_lies_between_hover_and_cruise_power(
    length_m: float, v_max_m_s: float, a_max_m_s2: float
) -> None:
    limits = Limits(v_max_m_s, a_max_m_s2)
    spend = move_spend(length_m, limits, DEFAULT_ENERGY)
    low = DEFAULT_ENERGY.energy_wh(spend.time_s, 0.0)
    # At most the power of cruise while accelerating at a_max throughout.
    high_w = DEFAULT_ENERGY.power_w(v_max_m_s, a_max_m_s2)
    assert low - 1e-12 <= spend.energy_wh <= high_w * spend.time_s / 3600.0 + 1e-12


def test_accelerating_and_braking_cost_more_than_the_same_speeds_held() -> None:
    # 10 m at 8 m/s and 3 m/s^2 is mostly acceleration: the thrust factor shows.
    spend = move_spend(10.0, LIMITS, DEFAULT_ENERGY)
    segment = LineSegment.rest_to_rest((0.0, 0.0), (10.0, 0.0), LIMITS)
    dt = segment.duration_s / 2000
    level_wh = (
        sum(
            DEFAULT_ENERGY.power_w(math.hypot(*segment.sample((k + 0.5) * dt).velocity_xy_m_s))
            for k in range(2000)
        )
        * dt
        / 3600.0
    )
    assert 1.01 * level_wh < spend.energy_wh < 1.07 * level_wh


def test_takeoff_is_a_climb_at_hover_power() -> None:
    spend = takeoff_spend(FlightEnergy(DEFAULT_ENERGY, climb_m_s=2.0), 30.0)
    assert spend.time_s == pytest.approx(15.0)
    assert spend.energy_wh == pytest.approx(DEFAULT_ENERGY.hover_w * 15.0 / 3600.0)


def test_way_home_is_what_the_daemon_checks() -> None:
    spend = home_spend(FLIGHT, 500.0, 20.0, 8.0)
    assert spend.energy_wh == pytest.approx(DEFAULT_ENERGY.home_wh(500.0, 20.0, 8.0, 0.7))
    assert spend.time_s == pytest.approx(500.0 / 8.0 + 20.0 / 0.7)


def test_table_costs_every_segment_and_every_turning_point_from_home() -> None:
    points = [(0.0, 0.0), (300.0, 0.0), (300.0, 6.0), (0.0, 6.0)]
    home = (-40.0, -30.0)
    table = energy_table(
        points, ["line", "connection", "line"], home, limits=LIMITS, flight=FLIGHT, altitude_m=20
    )
    assert len(table.segments) == 3 and len(table.outbound) == len(table.inbound) == 4
    assert table.segments[0] == move_spend(300.0, LIMITS, DEFAULT_ENERGY)
    climb = takeoff_spend(FLIGHT, 20.0)
    # Turning point 0 is 50 m from home, turning point 2 farther than 3.
    assert table.outbound[0] == climb + move_spend(50.0, LIMITS, DEFAULT_ENERGY)
    assert table.inbound[0] == home_spend(FLIGHT, 50.0, 20.0, 8.0)
    assert table.inbound[2].energy_wh > table.inbound[3].energy_wh


def test_bad_inputs_are_named() -> None:
    with pytest.raises(ValueError, match="3 turning points but 1 segment kinds"):
        energy_table(
            [(0, 0), (1, 0), (2, 0)], ["line"], (0, 0), limits=LIMITS, flight=FLIGHT, altitude_m=5
        )
    with pytest.raises(ValueError, match="descent_m_s must be a finite number > 0, got -1"):
        FlightEnergy(DEFAULT_ENERGY, descent_m_s=-1.0)
