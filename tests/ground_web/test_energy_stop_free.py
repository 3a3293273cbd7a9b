"""The energy of a stop-free plan is the energy of the trajectory the daemon flies.

The station's table (:func:`ground_web.energy_plan.energy_table` with a stop-free path) is checked
against the power integrated over the references the real executor flies, sortie by sortie, with
a perfect vehicle: the coverage of each sortie (the run-up or the turn from rest that joins the
path, the segments, the braking at a break) must cost what the table says.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_web.energy_plan import FlightEnergy, energy_table, move_spend, segment_spend
from ground_web.settings import DEFAULT_ENERGY
from onboard_daemon.core.phases import Phase
from shared.energy import EnergyModel
from shared.trajectory import (
    TURN_JERK_M_S3,
    Limits,
    LineSegment,
    Segment,
    plan_turn,
    stop_free_path,
)
from shared.trajectory.stop_free_entry import entry
from shared.trajectory.stop_free_transit import approach
from tests.onboard_daemon.core.test_executor_stop_free import _mission
from tests.support.executor_harness import ZIGZAG, Record, swap_and_resume, zigzag_flight

V, A, DT = 8.0, 3.0, 0.02
LIMITS = Limits(V, A)
KINDS = ["line", "connection", "line", "connection", "line"]
LIFT = EnergyModel(80.0, 300.0, 250.0, 5.0)  # cruise cheaper than hover: a clamped power curve


def _dense_wh(segment: Segment, model: EnergyModel, samples: int = 20_000) -> float:
    dt = segment.duration_s / samples
    powers = []
    for k in range(samples + 1):
        s = segment.sample(k * dt)
        powers.append(model.power_w(s.speed_m_s, math.hypot(*s.acceleration_xy_m_s2)))
    return (sum(powers) - (powers[0] + powers[-1]) / 2.0) * dt / 3600.0


@settings(max_examples=25, deadline=None)
@given(
    speed_in=st.floats(0.0, V),
    speed_out=st.floats(0.5, V),
    across_m=st.floats(1.0, 30.0),
    model=st.sampled_from([DEFAULT_ENERGY, LIFT]),
)
def test_a_turn_costs_its_power_over_its_own_speed_and_acceleration(
    speed_in: float, speed_out: float, across_m: float, model: EnergyModel
) -> None:
    turn = plan_turn(
        (0.0, 0.0),
        (speed_in, 0.0),
        (0.0, across_m),
        (-speed_out, 0.0),
        LIMITS,
        jerk_max_m_s3=TURN_JERK_M_S3,
    )
    spend = segment_spend(turn, model)
    assert spend.time_s == turn.duration_s
    # Smooth within each section; a power curve clamped at cruise speed has a kink in it.
    tolerance = 1e-4 if model is LIFT else 1e-8
    assert spend.energy_wh == pytest.approx(_dense_wh(turn, model), rel=tolerance)


def test_a_whole_sortie_costs_the_take_off_transit_the_path_and_the_way_home() -> None:
    path = stop_free_path(ZIGZAG, KINDS, LIMITS)
    flight = FlightEnergy(DEFAULT_ENERGY)
    home = (0.0, -8.0)
    table = energy_table(
        ZIGZAG, KINDS, home, limits=LIMITS, flight=flight, altitude_m=10.0, stop_free=path
    )
    whole = table.outbound[0] + sum(table.segments[1:], table.segments[0]) + table.inbound[5]
    rest = energy_table(ZIGZAG, KINDS, home, limits=LIMITS, flight=flight, altitude_m=10.0)
    assert path.run_up is not None
    climb = table.outbound[0].time_s - segment_spend(path.run_up, DEFAULT_ENERGY).time_s
    transit_s = move_spend(math.dist(home, path.start_xy_m), LIMITS, DEFAULT_ENERGY).time_s
    assert climb == pytest.approx(10.0 / flight.climb_m_s + transit_s)
    home_s = math.dist(home, path.end_xy_m) / V + 10.0 / flight.descent_m_s
    assert whole.time_s == pytest.approx(
        10.0 / flight.climb_m_s + transit_s + path.duration_s + home_s
    )
    # Over the same segments stop-free is quicker than rest to rest (here the run-up and the
    # run-out take most of that back: three short lines).
    assert sum(s.time_s for s in table.segments) < sum(s.time_s for s in rest.segments) - 5.0


def _flown_coverage(records: Sequence[Record], model: EnergyModel) -> tuple[float, float]:
    """Energy (Wh) and time (s) of the references flown in the coverage phase."""
    refs = [r.out.reference for r in records if r.out.phase is Phase.COVERAGE]
    powers = [
        model.power_w(math.hypot(*r.velocity_ned_m_s[:2]), math.hypot(*r.acceleration_ned_m_s2[:2]))
        for r in refs
        if r is not None
    ]
    return sum(powers) * DT / 3600.0, len(powers) * DT


def test_each_sortie_costs_what_the_executor_flies() -> None:
    """Three sorties (segments 0-1, 2-3, 4) flown stop-free by the real executor: the first from
    a home on line 0's axis, which meets the run-up at speed; the others stop before it."""
    path = stop_free_path(ZIGZAG, KINDS, LIMITS)
    home = (0.0, 0.0)
    table = energy_table(
        ZIGZAG,
        KINDS,
        home,
        limits=LIMITS,
        flight=FlightEnergy(DEFAULT_ENERGY),
        altitude_m=10.0,
        stop_free=path,
    )
    climb = FlightEnergy(DEFAULT_ENERGY).climb_m_s
    flight = zigzag_flight(DT)
    flight.mission(_mission(sortie_starts=(2, 4)))
    for n, (first, last) in enumerate([(0, 1), (2, 3), (4, 4)], start=1):
        start = len(flight.records)
        flight.run(
            lambda o: (
                o.phase is Phase.DONE or (o.phase is Phase.IDLE and not flight.vehicle.in_air)
            ),
            600.0,
        )
        flown_wh, flown_s = _flown_coverage(flight.records[start:], DEFAULT_ENERGY)
        # Predicted: what joining the path adds, the segments, and (last sortie) the run-out.
        # The transit is not coverage: the flown coverage starts where it ends.
        joined_at = entry(path, first, 0.0)
        assert joined_at.run_up is not None
        stopping = LineSegment.rest_to_rest(home, joined_at.rest_xy_m, LIMITS)
        at_speed = approach(
            (home, (0.0, 0.0)), joined_at.run_up, stopping, LIMITS, jerk_max_m_s3=TURN_JERK_M_S3
        )
        assert (at_speed is not None) is (n == 1)
        transit = (
            segment_spend(at_speed, DEFAULT_ENERGY)
            if at_speed is not None
            else move_spend(stopping.length_m, LIMITS, DEFAULT_ENERGY)
        )
        takeoff_wh = DEFAULT_ENERGY.energy_wh(10.0 / climb, 0.0)
        joined = table.outbound[first].energy_wh - takeoff_wh - transit.energy_wh
        predicted_wh = joined + sum(s.energy_wh for s in table.segments[first : last + 1])
        joined_s = table.outbound[first].time_s - 10.0 / climb - transit.time_s
        predicted_s = joined_s + sum(s.time_s for s in table.segments[first : last + 1])
        if n == 3:
            assert path.run_out is not None
            predicted_wh += segment_spend(path.run_out, DEFAULT_ENERGY).energy_wh
            predicted_s += path.run_out_s
        assert flown_s == pytest.approx(predicted_s, abs=3 * DT), n
        assert flown_wh == pytest.approx(predicted_wh, rel=5e-3), n
        if n < 3:
            swap_and_resume(flight, f"resume-{n}")
