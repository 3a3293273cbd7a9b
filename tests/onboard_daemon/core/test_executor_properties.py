"""Random sequences of missions, commands and vehicle changes: the executor never raises, answers
every message once, and its references stay finite, within the limits and continuous."""

from __future__ import annotations

import itertools
import math
from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.core.executor import EVENT_CODES, ExecutorConfig, MissionExecutor
from onboard_daemon.core.legs import LegState, VerticalMove, brake_target
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.safety import LinkLossAction
from shared.messages import AckOf, CommandKind, MissionLimits
from shared.trajectory import Limits
from tests.support.executor_harness import (
    Flight,
    PerfectVehicle,
    mission_from_ned,
)

DT = 0.05
PATHS = [
    [(10.0, 0.0), (40.0, 0.0), (40.0, 6.0), (10.0, 6.0)],
    [(20.0, 30.0), (50.0, 30.0)],
    [(-10.0, -10.0), (-10.0, 25.0), (-4.0, 25.0), (-4.0, -10.0)],
]

_op = st.one_of(
    st.tuples(st.just("tick"), st.floats(0.05, 15.0)),
    st.tuples(
        st.just("mission"),
        st.sampled_from(["a", "b"]),
        st.integers(1, 4),
        st.integers(0, len(PATHS) - 1),
        st.sampled_from([2.0, 5.0, 8.0]),
        st.sampled_from(["arm_and_takeoff", "wait_for_pilot"]),
    ),
    st.tuples(st.just("command"), st.sampled_from(list(CommandKind)), st.integers(0, 6)),
    st.tuples(st.just("mode"), st.sampled_from(["posctl", "offboard", "hold"])),
    st.tuples(st.just("link"), st.booleans()),
    st.tuples(st.just("battery"), st.floats(0.1, 1.0)),
)


@settings(deadline=None, max_examples=40)
@given(ops=st.lists(_op, min_size=1, max_size=25))
def test_random_operations_keep_the_executor_sane(ops: list[tuple[Any, ...]]) -> None:
    executor = MissionExecutor(
        ExecutorConfig(
            vehicle_id="uav-1", link_loss_action=LinkLossAction.HOLD, link_loss_timeout_s=5.0
        )
    )
    flight = Flight(executor, PerfectVehicle(), dt_s=DT)
    # Start in the air on a mission, where most of the interesting transitions are.
    flight.mission(mission_from_ned(PATHS[0], mission_id="a", start_behaviour="arm_and_takeoff"))
    flight.until_phase(Phase.COVERAGE, max_s=60.0)
    v_max_seen = 5.0
    for op in ops:
        kind = op[0]
        if kind == "tick":
            flight.run_for(op[1])
        elif kind == "mission":
            _, mid, version, path, v_max, start = op
            v_max_seen = max(v_max_seen, v_max)
            body = mission_from_ned(
                PATHS[path], mission_id=mid, version=version, v_max=v_max, start_behaviour=start
            )
            out = flight.mission(body)
            assert len(out.acks) == 1
            assert out.acks[0].of_type is AckOf.MISSION
            assert (out.acks[0].ref_id, out.acks[0].version) == (mid, version)
        elif kind == "command":
            _, ck, n = op
            limits = MissionLimits(v_max_m_s=3.0, a_max_m_s2=2.0)
            if ck is CommandKind.CHANGE_LIMITS:
                v_max_seen = max(v_max_seen, 3.0)
            out = flight.command(ck, f"c{n}", limits if ck is CommandKind.CHANGE_LIMITS else None)
            assert len(out.acks) == 1 and out.acks[0].ref_id == f"c{n}"
            if out.acks[0].result.value == "refused":
                assert out.acks[0].error
        elif kind == "mode":
            if flight.vehicle.in_air:
                flight.vehicle.flight_mode = op[1]
            elif op[1] == "posctl":
                flight.vehicle.pilot_takes_off()
        elif kind == "link":
            flight.vehicle.link_up = op[1]
        else:
            flight.vehicle.battery_fraction = op[1]

    guards = [e.text for e in flight.events() if e.code.startswith("guard.")]
    assert guards == [], "a plausibility guard fired on a plausible flight"
    for event in flight.events():
        prefix, _, rest = event.code.partition(".")
        assert (
            event.code in EVENT_CODES
            or (prefix == "phase" and rest in set(Phase))
            or (prefix == "command" and rest in set(CommandKind))
        ), event.code
    for record in flight.records:
        out = record.out
        assert out.phase in Phase
        assert 0.0 <= out.progress.progress_fraction <= 1.0
        if out.progress.eta_s is not None:
            assert math.isfinite(out.progress.eta_s) and out.progress.eta_s >= 0.0
        ref = out.reference
        if ref is None:
            continue
        values = (*ref.position_ned_m, *ref.velocity_ned_m_s, *ref.acceleration_ned_m_s2)
        assert all(math.isfinite(v) for v in values)
        if out.phase is not Phase.WAITING_FOR_PILOT:
            # A switch starting faster than a new, lower limit may keep its starting speed.
            assert math.hypot(*ref.velocity_ned_m_s[:2]) <= max(v_max_seen, 0.0) + 1e-6
    # While the vehicle flies the references itself, consecutive ones never jump.
    for a, b in itertools.pairwise(flight.records):
        ra, rb = a.out.reference, b.out.reference
        if (
            ra is None
            or rb is None
            or b.out.reset_tracker
            or a.out.phase is Phase.WAITING_FOR_PILOT
        ):
            continue
        if b.t_s - a.t_s > DT + 1e-9:
            continue
        assert math.dist(ra.position_ned_m[:2], rb.position_ned_m[:2]) <= v_max_seen * DT + 1e-6


@settings(deadline=None, max_examples=100)
@given(
    down=st.floats(-50, 0),
    v_down=st.floats(-3, 3),
    target=st.floats(-50, 0),
)
def test_vertical_moves_end_at_rest_on_target(down: float, v_down: float, target: float) -> None:
    move = VerticalMove.plan(down, v_down, target, Limits(2.0, 1.0))
    assert move.sample(0.0)[0] == down or move.duration_s == 0.0
    end = move.sample(move.duration_s)
    assert abs(end[0] - target) < 1e-6 and abs(end[1]) < 1e-6


@settings(deadline=None, max_examples=100)
@given(
    vx=st.floats(-10, 10),
    vy=st.floats(-10, 10),
    along=st.sampled_from([None, (1.0, 0.0), (0.6, 0.8)]),
)
def test_brake_target_is_ahead_and_on_the_line(
    vx: float, vy: float, along: tuple[float, float] | None
) -> None:
    state = LegState((1.0, 2.0, -5.0), (vx, vy, 0.0), (0.0, 0.0, 0.0))
    x, y = brake_target(state, Limits(10.0, 3.0), along)
    dx, dy = x - 1.0, y - 2.0
    assert dx * vx + dy * vy >= -1e-9  # never behind the vehicle's motion
    if along is not None:
        assert abs(dx * along[1] - dy * along[0]) < 1e-9  # on the line
