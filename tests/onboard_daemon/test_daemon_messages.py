"""The daemon's link handling end to end with the in-process fake vehicle: bad, out-of-order,
duplicate and impossible messages get precise answers and change nothing that flies."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

from onboard_daemon.adapters.fake_vehicle import FakeVehicle, FakeVehicleConfig
from onboard_daemon.core.phases import Phase
from onboard_daemon.daemon import Daemon, main
from onboard_daemon.settings import load_settings
from shared.geo import GeoPoint, LocalFrame
from shared.messages import (
    AckResult,
    Command,
    CommandKind,
    ErrorMessage,
    LatLon,
    Mission,
    MissionLimits,
    Telemetry,
)
from tests.onboard_daemon.adapters.ground_server import TestGround

pytestmark = pytest.mark.timeout(120)
ORIGIN = GeoPoint(52.0, 5.0, 10.0)


def _mission(version: int = 1, *, far: bool = False, mission_id: str = "m1") -> Mission:
    frame = LocalFrame(GeoPoint(ORIGIN.lat_deg, ORIGIN.lon_deg))
    ne = [(3.0, 0.0), (13.0, 0.0), (13.0, 4.0), (3.0, 4.0)]
    if far:
        ne = [(n + 30_000.0, e) for n, e in ne]
    lat, lon = frame.to_geo([e for _, e in ne], [n for n, _ in ne])
    return Mission(
        mission_id=mission_id,
        version=version,
        turning_points=tuple(
            LatLon(lat=float(a), lon=float(b)) for a, b in zip(lat, lon, strict=True)
        ),
        segment_kinds=("line", "connection", "line"),
        altitude_m=4.0,
        limits=MissionLimits(v_max_m_s=3.0, a_max_m_s2=2.0),
        start_behaviour="arm_and_takeoff",  # type: ignore[arg-type]
    )


@contextlib.asynccontextmanager
async def running_with_fake(
    tmp_path: Path, **overrides: Any
) -> AsyncIterator[tuple[Daemon, TestGround, FakeVehicle, asyncio.Task[None]]]:
    """A daemon on the fake vehicle, linked to a test ground; the task is cancelled on exit."""
    async with TestGround(token="tok") as ground:
        settings = load_settings(
            ground_url=ground.url,
            vehicle_token="tok",
            vehicle_id="uav-fake",
            state_dir=tmp_path / "state",
            reconnect_initial_s=0.05,
            reconnect_max_s=0.2,
            setpoint_timeout_s=0.5,
            telemetry_timeout_s=0.6,
            **overrides,
        )
        vehicle = FakeVehicle(FakeVehicleConfig(origin=ORIGIN))
        daemon = Daemon(settings, vehicle)
        task = asyncio.create_task(daemon.run())
        try:
            await ground.wait_for(lambda: daemon.link.connected and daemon.restored.is_set(), 20)
            yield daemon, ground, vehicle, task
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task


@contextlib.asynccontextmanager
async def daemon_with_fake(tmp_path: Path) -> AsyncIterator[tuple[Daemon, TestGround, FakeVehicle]]:
    async with running_with_fake(tmp_path) as (daemon, ground, vehicle, _):
        yield daemon, ground, vehicle


async def _ack(ground: TestGround, body: Mission | Command):  # type: ignore[no-untyped-def]
    return await ground.wait_ack(await ground.send(body))


async def test_commands_without_a_mission_are_refused_with_the_phase(tmp_path: Path) -> None:
    async with daemon_with_fake(tmp_path) as (daemon, ground, vehicle):
        for kind in (CommandKind.PAUSE, CommandKind.RESUME, CommandKind.ABORT):
            ack = await _ack(ground, Command(command_id=f"c-{kind.value}", kind=kind))
            assert ack.result is AckResult.REFUSED, kind
            assert "idle" in (ack.error or "")
        again = await _ack(ground, Command(command_id="c-pause", kind=CommandKind.PAUSE))
        assert again.result is AckResult.REFUSED  # a repeated id gets the same answer
        assert daemon.executor.phase is Phase.IDLE
        assert vehicle.setpoint_count == 0


async def test_malformed_frames_get_errors_and_the_daemon_keeps_serving(tmp_path: Path) -> None:
    async with daemon_with_fake(tmp_path) as (daemon, ground, _vehicle):
        good = json.loads(
            '{"protocol": 1, "seq": 900, "sent_at_s": 1.0, "body": {"type": "command", "command_id": "x", "kind": "pause"}}'
        )
        frames = [
            "{not json",
            json.dumps({**good, "protocol": 7}),
            json.dumps({**good, "body": {**good["body"], "kind": "selfdestruct"}}),
            json.dumps({**good, "body": {**good["body"], "sneaky": True}}),
            json.dumps({**good, "body": {"type": "mission", "mission_id": "m", "version": 0}}),
        ]
        for frame in frames:
            await ground.send_raw(frame)
        errors = await ground.wait_for(
            lambda: len(ground.bodies(ErrorMessage)) >= len(frames) and ground.bodies(ErrorMessage)
        )
        texts = [e.error for e in errors]
        assert "not JSON" in texts[0]
        assert "protocol version 7" in texts[1]
        assert "kind" in texts[2]
        assert "sneaky" in texts[3]
        assert "version" in texts[4]
        assert [e.ref_seq for e in errors[1:]] == [900] * 4
        assert daemon.executor.phase is Phase.IDLE
        ack = await _ack(ground, _mission())
        assert ack.result is AckResult.ACCEPTED


async def test_out_of_order_versions_duplicates_and_impossible_missions(tmp_path: Path) -> None:
    async with daemon_with_fake(tmp_path) as (daemon, ground, vehicle):
        far = await _ack(ground, _mission(far=True))
        assert far.result is AckResult.REFUSED and "km" in (far.error or "")
        assert daemon.executor.mission_id is None
        assert (await _ack(ground, _mission(2))).result is AckResult.ACCEPTED
        older = await _ack(ground, _mission(1))
        assert older.result is AckResult.REFUSED and "older" in (older.error or "")
        dup = await _ack(ground, _mission(2))
        assert (dup.result, dup.version) == (AckResult.DUPLICATE, 2)
        assert daemon.executor.mission_version == 2
        await ground.wait_for(lambda: daemon.executor.phase is Phase.DONE, 60)
        # The flown version is the one telemetry reports.
        flown = [t for t in ground.bodies(Telemetry) if t.phase == "coverage"]
        assert flown and {t.mission_version for t in flown} == {2}
        x, _, _ = vehicle.truth()
        assert abs(x[0] - 3.0) < 0.5 and abs(x[1] - 4.0) < 0.5  # ended at the last turning point


async def test_telemetry_describes_the_vehicle(tmp_path: Path) -> None:
    async with daemon_with_fake(tmp_path) as (_daemon, ground, _vehicle):
        await ground.wait_for(lambda: len(ground.bodies(Telemetry)) >= 5, 10)
        samples = ground.bodies(Telemetry)
        assert [t.t_s for t in samples] == sorted(t.t_s for t in samples)
        last = samples[-1]
        assert last.vehicle_id == "uav-fake" and last.phase == "idle" and not last.in_air
        assert abs(last.lat - ORIGIN.lat_deg) < 1e-6 and abs(last.lon - ORIGIN.lon_deg) < 1e-6
        assert last.mission_id is None and last.tracking_error_m is None


def test_cli_refuses_bad_settings_and_a_missing_token(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("FIELD_DAEMON_VEHICLE_TOKEN", raising=False)
    assert main(["--config", str(tmp_path / "none.toml")]) == 2
    assert "cannot read config file" in capsys.readouterr().err
    config = tmp_path / "d.toml"
    config.write_text(f'state_dir = "{tmp_path}"\n')
    assert main(["--config", str(config)]) == 2
    assert "no vehicle token" in capsys.readouterr().err
