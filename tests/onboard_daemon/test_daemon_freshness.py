"""The daemon acts only on fresh requests: expired, undated, replayed and repeated missions and
commands are answered precisely and never fly, also across a restart of the daemon."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from onboard_daemon.core.phases import Phase
from onboard_daemon.state_store import StateStore
from shared.messages import Ack, AckResult, Command, CommandKind, Mission, Telemetry
from tests.onboard_daemon.adapters.ground_server import TestGround
from tests.onboard_daemon.test_daemon_messages import _mission, running_with_fake

pytestmark = pytest.mark.timeout(120)


def _aged(body: Mission | Command, *, issued_ago_s: float, lifetime_s: float) -> Mission | Command:
    issued = time.time() - issued_ago_s
    return body.model_copy(update={"issued_at_s": issued, "expires_at_s": issued + lifetime_s})


async def _ack(ground: TestGround, body: Mission | Command, lifetime_s: float | None = 30.0) -> Ack:
    return await ground.wait_ack(await ground.send(body, lifetime_s=lifetime_s))


def _never_armed(ground: TestGround) -> bool:
    return not any(t.armed for t in ground.bodies(Telemetry))


async def test_a_mission_past_its_lifetime_is_refused_and_nothing_arms(tmp_path: Path) -> None:
    async with running_with_fake(tmp_path) as (daemon, ground, vehicle, _task):
        # What a ground station that kept a frozen daemon's mission would send after a restart.
        stale = _aged(_mission(), issued_ago_s=40.0, lifetime_s=20.0)
        ack = await _ack(ground, stale)
        assert ack.result is AckResult.REFUSED and "expired 20." in (ack.error or "")
        resume = _aged(
            Command(command_id="c-r", kind=CommandKind.RESUME), issued_ago_s=40.0, lifetime_s=20.0
        )
        assert (await _ack(ground, resume)).result is AckResult.REFUSED
        undated = await _ack(ground, _mission(mission_id="m-undated"), lifetime_s=None)
        assert undated.result is AckResult.REFUSED and "no lifetime" in (undated.error or "")
        ahead = _aged(_mission(mission_id="m-ahead"), issued_ago_s=-60.0, lifetime_s=20.0)
        skewed = await _ack(ground, ahead)
        assert skewed.result is AckResult.REFUSED and "clocks" in (skewed.error or "")
        old = _aged(_mission(mission_id="m-old"), issued_ago_s=400.0, lifetime_s=1000.0)
        too_old = await _ack(ground, old)
        assert too_old.result is AckResult.REFUSED and "400." in (too_old.error or "")
        # A stop command without a lifetime is still obeyed (holding late is safe).
        hold = await _ack(ground, Command(command_id="c-abort", kind=CommandKind.ABORT), None)
        assert "lifetime" not in (hold.error or "")
        await asyncio.sleep(0.5)
        assert daemon.executor.mission_id is None and daemon.executor.phase is Phase.IDLE
        assert vehicle.setpoint_count == 0 and _never_armed(ground)


async def test_accepted_requests_are_remembered_across_a_restart(tmp_path: Path) -> None:
    first = _mission(mission_id="m-first")
    second = _mission(mission_id="m-second", version=1)
    abort = Command(command_id="c-abort", kind=CommandKind.ABORT)
    async with running_with_fake(tmp_path) as (daemon, ground, _vehicle, _task):
        assert (await _ack(ground, first)).result is AckResult.ACCEPTED
        assert (await _ack(ground, abort)).result is AckResult.ACCEPTED
        assert (await _ack(ground, second)).result is AckResult.ACCEPTED
        await ground.wait_for(lambda: "m-second" in str(StateStore(tmp_path / "state").load_seen()))
    async with running_with_fake(tmp_path) as (daemon, ground, vehicle, _task):
        # The first mission again, in its lifetime, with a fresh envelope: not flown again.
        again = await _ack(ground, first)
        assert again.result is AckResult.REFUSED and "received before" in (again.error or "")
        repeated = await _ack(ground, abort)
        assert repeated.result is AckResult.DUPLICATE
        # The mission held now (restored, waiting for resume) is acknowledged as held.
        held = await _ack(ground, second)
        assert held.result is AckResult.DUPLICATE
        assert daemon.executor.mission_id == "m-second"
        await asyncio.sleep(0.5)
        assert daemon.executor.phase is Phase.IDLE and vehicle.setpoint_count == 0
