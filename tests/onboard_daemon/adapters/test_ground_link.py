"""The ground link client against a real websocket server on 127.0.0.1."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import AsyncIterator, Coroutine

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.adapters.ground_link import GroundLink, backoff_delay_s
from shared.messages import (
    Ack,
    AckOf,
    AckResult,
    Command,
    CommandKind,
    ErrorMessage,
    Event,
    EventLevel,
    Hello,
    Mission,
    Telemetry,
)
from tests.onboard_daemon.adapters.ground_server import TestGround
from tests.support.bodies import event_body, hello_body, short_mission, telemetry_body

pytestmark = pytest.mark.timeout(60)


@settings(deadline=None, max_examples=200)
@given(attempt=st.integers(0, 100), jitter=st.floats(0.0, 1.0))
def test_backoff_is_capped_and_jittered_within_half(attempt: int, jitter: float) -> None:
    delay = backoff_delay_s(attempt, 0.5, 10.0, jitter)
    cap = min(10.0, 0.5 * 2**attempt)
    assert cap * 0.5 - 1e-12 <= delay <= cap + 1e-12
    assert delay <= 10.0


def _mission(version: int = 1) -> Mission:
    return short_mission(version, "m1", altitude_m=10.0)


def _telemetry(i: int) -> Telemetry:
    return telemetry_body("uav-1", t_s=float(i), segment_index=i)


class Vehicle:
    """Records what the link hands over and acks like an executor would."""

    def __init__(self, token: str = "secret") -> None:
        self.token = token
        self.handled: list[Mission | Command] = []
        self.versions: set[tuple[str, int]] = set()
        self.states: list[bool] = []

    def hello(self) -> Hello:
        return hello_body("uav-1", self.token)

    def handle(self, body: Mission | Command) -> Ack:
        self.handled.append(body)
        if isinstance(body, Mission):
            key = (body.mission_id, body.version)
            result = AckResult.DUPLICATE if key in self.versions else AckResult.ACCEPTED
            self.versions.add(key)
            return Ack(
                of_type=AckOf.MISSION, ref_id=body.mission_id, version=body.version, result=result
            )
        if body.kind is CommandKind.LAND:
            raise RuntimeError("boom")
        return Ack(of_type=AckOf.COMMAND, ref_id=body.command_id, result=AckResult.ACCEPTED)


@contextlib.asynccontextmanager
async def running(link: GroundLink) -> AsyncIterator[asyncio.Task[None]]:
    task = asyncio.create_task(link.run())
    try:
        yield task
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task


@contextlib.asynccontextmanager
async def connected(vehicle: Vehicle) -> AsyncIterator[tuple[TestGround, GroundLink]]:
    """A test ground and the running link of ``vehicle`` to it, once connected."""
    async with TestGround() as ground:
        link = _link(ground, vehicle)
        async with running(link):
            await ground.wait_for(lambda: link.connected)
            yield ground, link


def _link(ground: TestGround, vehicle: Vehicle, **kw: object) -> GroundLink:
    return GroundLink(
        ground.url,
        vehicle.hello,
        vehicle.handle,
        initial_backoff_s=0.05,
        max_backoff_s=0.2,
        on_state=vehicle.states.append,
        **kw,  # type: ignore[arg-type]
    )


async def test_hello_welcome_and_exact_acks() -> None:
    async with TestGround() as ground:
        vehicle = Vehicle()
        link = _link(ground, vehicle)
        async with running(link):
            await ground.wait_for(lambda: ground.connected and link.connected)
            assert ground.hellos[0].vehicle_id == "uav-1"
            seq = await ground.send(_mission(3))
            ack = await ground.wait_ack(seq)
            assert (ack.of_type, ack.ref_id, ack.version, ack.result) == (
                AckOf.MISSION,
                "m1",
                3,
                AckResult.ACCEPTED,
            )
            seq2 = await ground.send(_mission(3))
            assert (await ground.wait_ack(seq2)).result is AckResult.DUPLICATE
            seq3 = await ground.send(Command(command_id="c-9", kind=CommandKind.PAUSE))
            ack3 = await ground.wait_ack(seq3)
            assert (ack3.of_type, ack3.ref_id, ack3.version) == (AckOf.COMMAND, "c-9", None)
        assert vehicle.states[0] is True


async def test_handler_failure_becomes_an_error_ack_and_the_link_survives() -> None:
    vehicle = Vehicle()
    async with connected(vehicle) as (ground, _):
        seq = await ground.send(Command(command_id="c-1", kind=CommandKind.LAND))
        ack = await ground.wait_ack(seq)
        assert ack.result is AckResult.ERROR and "boom" in (ack.error or "")
        seq = await ground.send(Command(command_id="c-2", kind=CommandKind.PAUSE))
        assert (await ground.wait_ack(seq)).result is AckResult.ACCEPTED


class SlowPlanner(Vehicle):
    """Plans missions off the loop: the ack of a mission comes from a coroutine."""

    def handle(self, body: Mission | Command) -> Ack | Coroutine[None, None, Ack]:  # type: ignore[override]
        if not isinstance(body, Mission):
            return super().handle(body)

        async def planned() -> Ack:
            await asyncio.sleep(0.3)  # a worker thread planning a stop-free path
            if body.version == 2:
                raise RuntimeError("planner bug")
            return super(SlowPlanner, self).handle(body)

        return planned()


async def test_a_slow_ack_is_awaited_in_order_and_its_failure_is_an_error_ack() -> None:
    vehicle = SlowPlanner()
    async with connected(vehicle) as (ground, _):
        first = await ground.send(_mission(1))
        failing = await ground.send(_mission(2))
        command = await ground.send(Command(command_id="c-1", kind=CommandKind.PAUSE))
        acks = [await ground.wait_ack(seq) for seq in (first, failing, command)]
        assert [a.result for a in acks] == [
            AckResult.ACCEPTED,
            AckResult.ERROR,
            AckResult.ACCEPTED,
        ]
        assert "planner bug" in (acks[1].error or "")
        # The command was handed over only after the missions before it were answered.
        assert [type(b).__name__ for b in vehicle.handled] == ["Mission", "Command"]


@pytest.mark.parametrize(
    "frame",
    [
        "not json",
        "[1, 2]",
        '{"protocol": 2, "seq": 1, "sent_at_s": 0, "body": {"type": "command"}}',
        '{"protocol": 1, "seq": 5, "sent_at_s": 0, "body": {"type": "launch"}}',
        '{"protocol": 1, "seq": 6, "sent_at_s": 0, "body": {"type": "command", "command_id": "x", "kind": "fly"}}',
        '{"protocol": 1, "seq": 7, "sent_at_s": 0, "body": {"type": "telemetry"}}',
    ],
)
async def test_bad_frames_get_an_error_back_never_a_crash(frame: str) -> None:
    vehicle = Vehicle()
    async with connected(vehicle) as (ground, _):
        await ground.send_raw(frame)
        errors = await ground.wait_for(lambda: ground.bodies(ErrorMessage))
        expected_seq = json.loads(frame).get("seq") if frame.startswith("{") else None
        assert errors[0].ref_seq == expected_seq
        assert errors[0].error
        # Still alive and answering.
        seq = await ground.send(Command(command_id="after", kind=CommandKind.PAUSE))
        assert (await ground.wait_ack(seq)).ref_id == "after"
        assert vehicle.handled[-1].command_id == "after"  # type: ignore[union-attr]


async def test_a_ground_that_sends_vehicle_messages_gets_an_error() -> None:
    async with connected(Vehicle()) as (ground, _):
        seq = await ground.send(_telemetry(0))
        errors = await ground.wait_for(lambda: ground.bodies(ErrorMessage))
        assert errors[0].ref_seq == seq and "telemetry" in errors[0].error


async def test_bad_token_is_refused_and_retried_with_backoff() -> None:
    async with TestGround(token="right") as ground:
        link = _link(ground, Vehicle(token="wrong"))
        async with running(link):
            await ground.wait_for(lambda: ground.refusals >= 3, timeout_s=20)
            assert not link.connected
            assert link.stats.auth_refusals >= 2
            assert link.stats.welcomes == 0


async def test_reconnects_after_an_abrupt_drop_and_keeps_acks_and_events() -> None:
    vehicle = Vehicle()
    async with connected(vehicle) as (ground, link):
        await ground.drop()
        await ground.wait_for(lambda: not link.connected, timeout_s=20)
        assert link.down_for_s() >= 0.0
        # Queued while down: events must arrive after the reconnect, none lost.
        for i in range(5):
            link.send_event(event_body("uav-1", "test", str(i)))
        await ground.wait_for(lambda: ground.connections >= 2 and link.connected, timeout_s=20)
        events = await ground.wait_for(
            lambda: len(ground.bodies(Event)) >= 5 and ground.bodies(Event)
        )
        assert [e.text for e in events] == ["0", "1", "2", "3", "4"]
        assert len(ground.hellos) == 2
        assert vehicle.states[:3] == [True, False, True]


async def test_telemetry_queue_drops_oldest_while_down() -> None:
    async with TestGround() as ground:
        vehicle = Vehicle()
        link = _link(ground, vehicle, telemetry_queue_size=5)
        for i in range(12):  # before any connection
            link.send_telemetry(_telemetry(i))
        link.send_event(event_body("uav-1", "kept", "x", EventLevel.WARNING, t_s=1.0))
        assert link.pending() == (1, 5)
        assert link.stats.telemetry_dropped == 7
        async with running(link):
            got = await ground.wait_for(
                lambda: len(ground.bodies(Telemetry)) >= 5 and ground.bodies(Telemetry)
            )
            assert [t.segment_index for t in got] == [7, 8, 9, 10, 11]
            # The event went first.
            kinds = [env.body.type for env in ground.received]
            assert kinds.index("event") < kinds.index("telemetry")
            seqs = [env.seq for env in ground.received]
            assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


async def test_unreachable_ground_keeps_retrying_quietly() -> None:
    vehicle = Vehicle()
    link = GroundLink(
        "ws://127.0.0.1:9/ws/vehicle",
        vehicle.hello,
        vehicle.handle,
        initial_backoff_s=0.01,
        max_backoff_s=0.02,
    )
    async with running(link) as task:
        for _ in range(50):
            await asyncio.sleep(0.01)
        assert not task.done()
        assert not link.connected and link.down_for_s() > 0.0


@settings(deadline=None, max_examples=100)
@given(
    ops=st.lists(st.sampled_from(["telemetry", "event"]), max_size=80),
    size=st.integers(1, 10),
)
def test_queues_never_drop_events_and_keep_the_newest_telemetry(ops: list[str], size: int) -> None:
    vehicle = Vehicle()
    link = GroundLink(
        "ws://127.0.0.1:9/ws/vehicle", vehicle.hello, vehicle.handle, telemetry_queue_size=size
    )
    sent_telemetry = []
    for i, op in enumerate(ops):
        if op == "telemetry":
            link.send_telemetry(_telemetry(i))
            sent_telemetry.append(i)
        else:
            link.send_event(event_body("uav-1", "e", str(i), t_s=float(i)))
    events, telemetry = link.pending()
    assert events == ops.count("event")
    assert telemetry == min(len(sent_telemetry), size)
    assert link.stats.telemetry_dropped == max(len(sent_telemetry) - size, 0)
    # The newest samples, oldest first (inspected directly: nothing is connected).
    kept = [t.segment_index for t in link._telemetry]
    assert kept == sent_telemetry[len(sent_telemetry) - telemetry :]
