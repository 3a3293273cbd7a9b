"""Configurable failsafe policies and shutdown, with the in-process fake vehicle."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

from onboard_daemon.adapters.fake_vehicle import FakeVehicle
from onboard_daemon.adapters.vehicle_port import FlightMode
from onboard_daemon.core.phases import Phase
from onboard_daemon.daemon import Daemon
from shared.messages import AckResult, Event
from tests.onboard_daemon.adapters.ground_server import TestGround
from tests.onboard_daemon.test_daemon_messages import _ack, _mission, running_with_fake

pytestmark = pytest.mark.timeout(120)


@contextlib.asynccontextmanager
async def flying(
    tmp_path: Path, **overrides: Any
) -> AsyncIterator[tuple[Daemon, TestGround, FakeVehicle, asyncio.Task[None]]]:
    async with running_with_fake(tmp_path, **overrides) as (daemon, ground, vehicle, task):
        assert (await _ack(ground, _mission())).result is AckResult.ACCEPTED
        await ground.wait_for(lambda: daemon.executor.phase is Phase.COVERAGE, 30)
        yield daemon, ground, vehicle, task


async def test_link_loss_with_the_hold_policy_holds_after_the_timeout(tmp_path: Path) -> None:
    async with flying(tmp_path, link_loss_action="hold", link_loss_timeout_s=1.0) as (
        daemon,
        ground,
        vehicle,
        _,
    ):
        ground.accepting = False
        await ground.drop()
        await ground.wait_for(lambda: vehicle.truth()[2] is FlightMode.HOLD, 15)
        assert daemon.executor.phase is Phase.FAILSAFE_HOLD
        ground.accepting = True
        await ground.wait_for(
            lambda: "link.lost_hold" in [e.code for e in ground.bodies(Event)], 15
        )


async def test_link_loss_with_the_default_policy_keeps_flying(tmp_path: Path) -> None:
    async with flying(tmp_path, link_loss_timeout_s=1.0) as (daemon, ground, vehicle, _):
        ground.accepting = False
        await ground.drop()
        await ground.wait_for(lambda: daemon.executor.phase is Phase.DONE, 60)
        assert FlightMode.HOLD not in [m for _, m in vehicle.mode_log[:-1]]


async def test_low_battery_lands_when_configured(tmp_path: Path) -> None:
    async with flying(tmp_path, low_battery_fraction=0.3, low_battery_action="land") as (
        daemon,
        ground,
        vehicle,
        _,
    ):
        vehicle.battery_fraction = 0.25
        await ground.wait_for(lambda: vehicle.truth()[2] in (FlightMode.LAND, FlightMode.READY), 15)
        await ground.wait_for(lambda: "battery.low" in [e.code for e in ground.bodies(Event)], 10)
        assert daemon.executor.phase in (Phase.ENDING, Phase.DONE)


async def test_shutdown_while_commanding_leaves_the_vehicle_in_hold(tmp_path: Path) -> None:
    async with flying(tmp_path) as (_daemon, _ground, vehicle, task):
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        assert vehicle.truth()[2] is FlightMode.HOLD
        assert (tmp_path / "state" / "mission-state.json").exists()
