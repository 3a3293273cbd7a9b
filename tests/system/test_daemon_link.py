"""Ground link loss mid-mission, and a restart of the daemon with a stored mission."""

from __future__ import annotations

import asyncio
import math
from pathlib import Path

import pytest

from onboard_daemon.core.phases import Phase
from shared.messages import AckResult, CommandKind, Mission
from tests.onboard_daemon.adapters.daemon_harness import (
    Harness,
    daemon_running,
    flying_chain,
)

pytestmark = [pytest.mark.system, pytest.mark.timeout(300)]


def _visit_times(h: Harness, mission: Mission, tolerance_m: float = 0.6) -> list[float]:
    """For each turning point, the first sim time the vehicle passed it, in path order."""
    rows = [r for r in h.truth() if r["mode"] == "OFFBOARD"]
    times: list[float] = []
    after = -math.inf
    for north, east in h.path_ned_m(mission):
        hit = next(
            (
                float(r["t_s"])
                for r in rows
                if float(r["t_s"]) >= after
                and math.hypot(float(r["north_m"]) - north, float(r["east_m"]) - east) < tolerance_m
            ),
            None,
        )
        assert hit is not None, f"turning point ({north:.1f}, {east:.1f}) never reached in order"
        times.append(hit)
        after = hit
    return times


async def test_link_loss_keeps_flying_and_reconnects_without_losing_a_segment(
    tmp_path: Path,
) -> None:
    async with flying_chain(tmp_path) as h:
        mission = await h.start_mission(h.piece.mission(points=6))
        await h.wait_segment(1, timeout_s=90)
        h.ground.accepting = False
        await h.ground.drop()
        await h.wait_until(lambda: not h.daemon.link.connected, 20)
        lost_at = h.daemon.loop.last_output.progress.segment_index  # type: ignore[union-attr]
        # Keeps flying the stored mission while the ground is gone.
        await h.wait_until(
            lambda: (
                h.daemon.loop.last_output.progress.segment_index >= lost_at + 2  # type: ignore[union-attr]
                or h.phase is Phase.DONE
            ),
            60,
        )
        assert not h.daemon.link.connected
        hellos = len(h.ground.hellos)
        h.ground.accepting = True
        await h.ground.wait_for(
            lambda: len(h.ground.hellos) > hellos and h.daemon.link.connected, 20
        )
        hello = h.ground.hellos[-1]
        assert (hello.mission_id, hello.mission_version) == (mission.mission_id, 1)
        await h.wait_phase(Phase.DONE, timeout_s=90)
        # Events raised while the link was down arrive after the reconnect, in order.
        codes = h.event_codes()
        assert "link.lost" in codes and "link.restored" in codes
        assert codes.index("link.lost") < codes.index("link.restored") < codes.index("phase.done")
        # Telemetry never went backwards; the vehicle passed every turning point once, in order.
        segs = [t.segment_index for t in h.telemetry() if t.phase == "coverage"]
        assert segs == sorted(segs)
        times = _visit_times(h, mission)
        assert times == sorted(times)
        assert h.daemon.link.stats.welcomes >= 2


async def test_restart_reports_the_stored_mission_waits_and_resumes_from_it(tmp_path: Path) -> None:
    state = tmp_path / "state"
    async with flying_chain(tmp_path, state_dir=state) as h:
        mission = await h.start_mission(h.piece.mission(points=6))
        await h.wait_segment(2, timeout_s=90)
        await asyncio.sleep(0.5)
        stopped_at = h.daemon.loop.last_output.progress  # type: ignore[union-attr]
        # Stop the daemon mid-flight (a crash or an update): it leaves the vehicle in Hold.
        h.task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await h.task
        await h.wait_until(lambda: h.truth()[-1]["mode"] == "HOLD", 10)
        hold_row = h.truth()[-1]

        async with daemon_running(h.sim, h.ground, state) as (daemon, _task):
            hello = h.ground.hellos[-1]
            assert (hello.mission_id, hello.mission_version) == (mission.mission_id, 1)
            assert hello.state == "idle"
            await h.ground.wait_for(lambda: "mission.restored" in [e.code for e in h.events()], 10)
            # It waits for the operator: no take-off, no resume, the vehicle stays in Hold.
            await asyncio.sleep(3.0)
            assert daemon.executor.phase is Phase.IDLE
            row = h.truth()[-1]
            assert row["mode"] == "HOLD"
            assert (
                math.hypot(
                    float(row["north_m"]) - float(hold_row["north_m"]),
                    float(row["east_m"]) - float(hold_row["east_m"]),
                )
                < 0.5
            )
            # The same mission again is a duplicate; resume flies on from the stored progress.
            assert (await h.send_mission(mission)).result is AckResult.DUPLICATE
            resumed = await h.command(CommandKind.RESUME)
            assert resumed.result is AckResult.ACCEPTED

            def first_coverage_segment() -> int | None:
                out = daemon.loop.last_output
                if out is not None and out.phase is Phase.COVERAGE:
                    return out.progress.segment_index
                return None

            await h.wait_until(lambda: first_coverage_segment() is not None, 30)
            assert first_coverage_segment() == stopped_at.segment_index
            out = daemon.loop.last_output
            assert out is not None
            await h.wait_until(lambda: daemon.executor.phase is Phase.DONE, 90)
