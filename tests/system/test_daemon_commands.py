"""Pause / resume and a mid-flight change to a new mission version, against the simulator."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from onboard_daemon.core.phases import Phase
from shared.messages import AckResult, CommandKind
from tests.onboard_daemon.adapters.daemon_harness import Harness, flying_chain

pytestmark = [pytest.mark.system, pytest.mark.timeout(240)]


def _speed(row: dict[str, float | str]) -> float:
    return math.hypot(float(row["vn_m_s"]), float(row["ve_m_s"]))


async def _progress(h: Harness) -> tuple[int, float]:
    out = h.daemon.loop.last_output
    assert out is not None
    return out.progress.segment_index, out.progress.distance_along_m


async def test_pause_holds_on_the_line_and_resume_continues_the_same_segment(
    tmp_path: Path,
) -> None:
    async with flying_chain(tmp_path) as h:
        await h.start_mission(h.piece.mission(points=4))
        await h.wait_until(
            lambda: (
                h.phase is Phase.COVERAGE
                and h.daemon.loop.last_output.progress.distance_along_m > 6.0
            ),
            90,
        )  # type: ignore[union-attr]
        segment, along = await _progress(h)
        ack = await h.command(CommandKind.PAUSE)
        assert ack.result is AckResult.ACCEPTED
        await h.wait_phase(Phase.PAUSED, timeout_s=5)
        # Brakes to rest within a few seconds and stays there.
        await h.wait_until(lambda: _speed(h.truth()[-1]) < 0.15, 15)
        rest = h.truth()[-1]
        await h.wait_until(lambda: float(h.truth()[-1]["t_s"]) > float(rest["t_s"]) + 2.0, 10)
        later = h.truth()[-1]
        drift = math.hypot(
            float(later["north_m"]) - float(rest["north_m"]),
            float(later["east_m"]) - float(rest["east_m"]),
        )
        assert drift < 0.3
        assert h.phase is Phase.PAUSED
        paused_segment, paused_along = await _progress(h)
        assert paused_segment == segment and paused_along >= along
        # Pausing twice is refused with the phase named; resume continues the same segment.
        again = await h.command(CommandKind.PAUSE)
        assert again.result is AckResult.REFUSED and "paused" in (again.error or "")
        assert (await h.command(CommandKind.RESUME)).result is AckResult.ACCEPTED
        await h.wait_phase(Phase.COVERAGE, timeout_s=5)
        resumed_segment, resumed_along = await _progress(h)
        assert resumed_segment == segment
        assert resumed_along >= paused_along - 0.5
        await h.wait_phase(Phase.DONE, timeout_s=90)
        segs = [t.segment_index for t in h.telemetry() if t.phase in ("coverage", "paused")]
        assert segs == sorted(segs) and set(segs) >= {0, 1, 2}


async def test_new_version_mid_flight_switches_smoothly_and_reports_it(tmp_path: Path) -> None:
    async with flying_chain(tmp_path) as h:
        v1 = await h.start_mission(h.piece.mission(points=6, v_max_m_s=4.0))
        await h.wait_segment(1, timeout_s=90)
        t_switch = float(h.truth()[-1]["t_s"])
        v2 = h.piece.mission(points=4, version=2, reverse=True, v_max_m_s=3.0)
        ack = await h.send_mission(v2)
        assert (ack.result, ack.version) == (AckResult.ACCEPTED, 2)
        # The old version again is refused, the new one again is a duplicate.
        old = await h.send_mission(v1)
        assert old.result is AckResult.REFUSED and "older" in (old.error or "")
        assert (await h.send_mission(v2)).result is AckResult.DUPLICATE
        await h.wait_until(lambda: any(t.mission_version == 2 for t in h.telemetry()), 10)
        await h.wait_phase(Phase.DONE, timeout_s=90)
        assert h.daemon.executor.mission_version == 2
        last = h.telemetry()[-1]
        assert last.mission_version == 2
        # Smooth: after the switch the speed never exceeds the new limit by much, and the
        # vehicle ends at v2's last turning point.
        rows = [
            r for r in h.truth() if float(r["t_s"]) > t_switch + 0.5 and r["mode"] == "OFFBOARD"
        ]
        assert rows and max(_speed(r) for r in rows) < 4.0 + 0.6
        end_n, end_e = h.path_ned_m(v2)[-1]
        final = h.truth()[-1]
        assert math.hypot(float(final["north_m"]) - end_n, float(final["east_m"]) - end_e) < 0.6
