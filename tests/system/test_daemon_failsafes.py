"""Failsafes against the simulator with the default watchdog limits (200 ms / 300 ms)."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path

import pytest

from onboard_daemon.core.phases import Phase
from shared.messages import AckResult, CommandKind
from tests.onboard_daemon.adapters.daemon_harness import Harness, flying_chain

pytestmark = [pytest.mark.system, pytest.mark.timeout(240)]

DEFAULT_LIMITS = {"setpoint_timeout_s": 0.2, "telemetry_timeout_s": 0.3}


def _speed(row: dict[str, float | str]) -> float:
    return math.hypot(float(row["vn_m_s"]), float(row["ve_m_s"]))


async def _fly_to_mid_line(h: Harness) -> None:
    await h.start_mission(h.piece.mission(points=4, v_max_m_s=4.0))
    await h.wait_until(
        lambda: (
            h.phase is Phase.COVERAGE and h.daemon.loop.last_output.progress.distance_along_m > 5.0
        ),  # type: ignore[union-attr]
        90,
    )


def _first_hold_after(h: Harness, t0_s: float) -> float:
    rows = [r for r in h.truth() if float(r["t_s"]) >= t0_s]
    hold = next((float(r["t_s"]) for r in rows if r["mode"] == "HOLD"), None)
    assert hold is not None, (
        f"no Hold after t={t0_s:.2f}: modes {sorted({r['mode'] for r in rows})}"
    )
    return hold - t0_s


async def test_blocked_event_loop_holds_the_vehicle_within_half_a_second(tmp_path: Path) -> None:
    async with flying_chain(tmp_path, **DEFAULT_LIMITS) as h:
        await _fly_to_mid_line(h)
        status = await h.status()
        assert status["mode"] == "OFFBOARD"
        t_block = float(status["t_s"])
        time.sleep(3.0)  # noqa: ASYNC251 - the point: the daemon's event loop is stuck for 3 s
        await asyncio.sleep(0.5)
        latency_s = _first_hold_after(h, t_block)
        print(f"blocked loop: Hold {latency_s:.3f} s after the block began (sim time)")
        assert latency_s < 0.5, f"Hold {latency_s:.3f} s after the loop blocked"
        rows = h.truth()
        assert _speed(rows[-1]) < 0.5  # braked in Hold
        await h.wait_until(lambda: "watchdog.hold" in h.event_codes(), 15)
        trip = next(e for e in h.events() if e.code == "watchdog.hold")
        assert "switched to Hold" in trip.text
        # The daemon noticed it no longer commands, stays quiet, and the operator can resume.
        await h.wait_phase(Phase.FAILSAFE_HOLD, timeout_s=10)
        sent = h.daemon.loop.setpoints_sent
        await asyncio.sleep(1.0)
        assert h.daemon.loop.setpoints_sent == sent
        assert (await h.command(CommandKind.RESUME)).result is AckResult.ACCEPTED
        # Resumed: commanding again, back on the path. (The rest of the mission, under the
        # strict default limits on a shared machine, is what the mission tests cover.)
        await h.wait_phase(Phase.TRANSIT, Phase.COVERAGE, timeout_s=10)
        resumed = h.daemon.loop.setpoints_sent
        await h.wait_until(lambda: h.daemon.loop.setpoints_sent > resumed + 50, 10)


async def test_telemetry_dropout_holds_the_vehicle(tmp_path: Path) -> None:
    async with flying_chain(tmp_path, **DEFAULT_LIMITS) as h:
        await _fly_to_mid_line(h)
        reply = await h.sim.control.arequest({"op": "telemetry_dropout", "duration_s": 2.0})
        assert reply["ok"]
        t0 = float(reply["t_s"])
        await asyncio.sleep(3.0)
        latency_s = _first_hold_after(h, t0)
        print(f"telemetry dropout: Hold {latency_s:.3f} s after the telemetry stopped (sim time)")
        assert latency_s < 1.0, f"Hold {latency_s:.3f} s after the telemetry stopped"
        await h.wait_until(lambda: "watchdog.hold" in h.event_codes(), 15)
        trip = next(e for e in h.events() if e.code == "watchdog.hold")
        assert "telemetry_stale" in trip.text
        await h.wait_until(lambda: _speed(h.truth()[-1]) < 0.3, 15)


async def test_pilot_takeover_stops_commanding_and_never_fights_the_pilot(tmp_path: Path) -> None:
    async with flying_chain(tmp_path, **DEFAULT_LIMITS) as h:
        await _fly_to_mid_line(h)
        reply = await h.sim.control.arequest({"op": "pilot_takeover"})
        assert reply["ok"]
        t0 = float(reply["t_s"])
        await h.wait_phase(Phase.PILOT_CONTROL, timeout_s=10)
        await h.wait_until(lambda: "pilot.takeover" in h.event_codes(), 10)
        sent = h.daemon.loop.setpoints_sent
        await asyncio.sleep(3.0)
        assert h.daemon.loop.setpoints_sent == sent, "still commanding after the pilot took over"
        modes = {r["mode"] for r in h.truth() if float(r["t_s"]) > t0 + 0.1}
        assert modes == {"POSCTL"}, f"the daemon changed the pilot's mode: {modes}"
        assert "watchdog.hold" not in h.event_codes()
        # Pause makes no sense now and is refused; resume hands control back to the mission.
        paused = await h.command(CommandKind.PAUSE)
        assert paused.result is AckResult.REFUSED and "pilot_control" in (paused.error or "")
        assert (await h.command(CommandKind.RESUME)).result is AckResult.ACCEPTED
        await h.wait_phase(Phase.DONE, timeout_s=90)


async def test_a_pilot_switching_to_stabilized_while_offboard_is_pending_is_not_fought(
    tmp_path: Path,
) -> None:
    async with flying_chain(tmp_path, **DEFAULT_LIMITS) as h:
        assert (await h.sim.control.arequest({"op": "reject_offboard"}))["ok"]
        await h.start_mission(h.piece.mission(points=4, v_max_m_s=4.0))
        # Takeoff, then the offboard switch is refused: the executor waits for offboard.
        await h.wait_until(lambda: "vehicle.start_offboard_failed" in h.event_codes(), 90)
        assert h.phase is Phase.TRANSIT
        reply = await h.sim.control.arequest({"op": "pilot_takeover", "mode": "stabilized"})
        assert reply["ok"]
        t0 = float(reply["t_s"])
        await h.wait_phase(Phase.PILOT_CONTROL, timeout_s=10)
        await asyncio.sleep(5.0)  # past the 3 s offboard timeout
        modes = {r["mode"] for r in h.truth() if float(r["t_s"]) > t0 + 0.1}
        assert modes == {"STABILIZED"}, f"the daemon changed the pilot's mode: {modes}"
        assert "offboard.refused" not in h.event_codes()


async def test_an_estimate_jump_holds_names_the_guard_and_refuses_a_new_mission(
    tmp_path: Path,
) -> None:
    async with flying_chain(tmp_path, **DEFAULT_LIMITS) as h:
        await _fly_to_mid_line(h)
        # The simulator's estimate (what PX4 flies on and reports) jumps; the vehicle does not.
        reply = await h.sim.control.arequest({"op": "estimate_jump", "north_m": 3.7e10})
        assert reply["ok"]
        t0 = float(reply["t_s"])
        await h.wait_phase(Phase.FAILSAFE_HOLD, timeout_s=10)
        await h.wait_until(lambda: "guard.estimate_jump" in h.event_codes(), 10)
        trips = [e for e in h.events() if e.code == "guard.estimate_jump"]
        assert trips and trips[0].level.value == "error"
        assert "jumped 3.7e+10 m" in trips[0].text
        assert "watchdog.hold" not in h.event_codes()
        # A new mission from that estimate is refused with the distance named.
        ack = await h.send_mission(h.piece.mission(mission_id="after-jump", v_max_m_s=4.0))
        assert ack.result is AckResult.REFUSED
        assert "from the field (at most 1000 m)" in (ack.error or "")
        await asyncio.sleep(2.0)
        assert _first_hold_after(h, t0) < 1.0
        modes = {r["mode"] for r in h.truth() if float(r["t_s"]) > t0 + 1.0}
        assert modes == {"HOLD"}, modes
        assert _speed(h.truth()[-1]) < 1.0
