"""The delivery queue's rules, with time passed in: no event loop, no sleeps."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ground_web.delivery import (
    MAX_ENDED_COMMANDS,
    MAX_ENDED_SHOWN,
    DeliveryQueue,
    RequestState,
    stamp,
)
from shared.messages import (
    STOP_COMMANDS,
    Ack,
    AckOf,
    AckResult,
    Command,
    CommandKind,
    Mission,
    MissionLimits,
)
from tests.support.bodies import short_mission

T0_S = 1.0e9


def _mission(version: int = 1, mission_id: str = "m-1", now_s: float = T0_S) -> Mission:
    return short_mission(version, mission_id, issued_at_s=now_s, lifetime_s=20.0)


def _command(command_id: str, kind: CommandKind, now_s: float = T0_S) -> Command:
    limits = MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0)
    body = Command(
        command_id=command_id,
        kind=kind,
        limits=limits if kind is CommandKind.CHANGE_LIMITS else None,
    )
    return stamp(body, now_s, 10.0)


def _queue(queue: DeliveryQueue, body: Mission | Command, now_s: float = T0_S) -> list[str]:
    """Queue ``body`` as the hub does; the ids of what it superseded."""
    ended = queue.supersede(body, now_s)
    queue.push(body)
    return [e.view()["id"] for e in ended]


def _ids(queue: DeliveryQueue) -> list[str]:
    return [r.view()["id"] for r in queue]


def _ack(body: Mission | Command, **fields: object) -> Ack:
    values: dict[str, object] = {"result": AckResult.ACCEPTED, **fields}
    if isinstance(body, Mission):
        return Ack.model_validate(
            {"of_type": AckOf.MISSION, "ref_id": body.mission_id, "version": body.version, **values}
        )
    return Ack.model_validate({"of_type": AckOf.COMMAND, "ref_id": body.command_id, **values})


def test_a_request_lives_until_its_expiry_and_not_a_moment_longer() -> None:
    queue = DeliveryQueue()
    _queue(queue, _mission())
    assert queue.next_expiry_s() == T0_S + 20.0
    assert queue.due(T0_S + 19.999) == [] and len(queue) == 1
    (ended,) = queue.due(T0_S + 20.0)
    assert ended.state is RequestState.WITHDRAWN and ended.fall_back
    assert ended.reason == (
        "not acknowledged within its lifetime of 20 s, withdrawn at 2001-09-09 01:47:00 UTC"
    )
    assert len(queue) == 0 and queue.next_expiry_s() is None
    assert queue.ended[0] is ended and ended.view()["state"] == "withdrawn"


def test_a_request_already_stamped_keeps_its_lifetime_and_an_unstamped_one_is_refused() -> None:
    mission = _mission()
    assert stamp(mission, T0_S + 100.0, 5.0) is mission
    bare = Command(command_id="c-1", kind=CommandKind.PAUSE)
    with pytest.raises(ValueError, match="pause command 'c-1' is not stamped"):
        DeliveryQueue().push(bare)


def test_retry_later_keeps_the_request_and_its_reason_reaches_the_withdrawal() -> None:
    queue = DeliveryQueue()
    mission = _mission()
    _queue(queue, mission)
    home = "waiting for the vehicle's home"
    answered = queue.answer(_ack(mission, result=AckResult.REFUSED, error=home, retry_later=True))
    assert answered is not None and answered.waiting == home
    assert [r.view()["state"] for r in queue] == ["waiting"]
    (ended,) = queue.due(T0_S + 20.0)
    assert ended.reason.endswith(f"(the vehicle answered: {home})")


def test_an_ack_of_any_copy_answers_the_request_once() -> None:
    queue = DeliveryQueue()
    pause = _command("c-1", CommandKind.PAUSE)
    _queue(queue, pause)
    # A command ack's version is not part of what it names.
    request = queue.answer(_ack(pause, version=7))
    assert request is not None and request.body == pause and len(queue) == 0
    assert queue.answer(_ack(pause)) is None  # the second copy's ack: nothing queued
    assert queue.command_fate("c-1") == "acknowledged: accepted"


def test_cancel_names_the_copies_sent_and_leaves_the_fate_for_a_late_question() -> None:
    queue = DeliveryQueue()
    resume = _command("c-1", CommandKind.RESUME)
    request = queue.push(resume)
    request.sent = 3
    ended = queue.cancel(request.key, T0_S + 1.0)
    assert ended is not None and ended.state is RequestState.CANCELLED
    assert "3 copies had been sent" in ended.reason and ended.at_s == T0_S + 1.0
    assert queue.cancel(request.key, T0_S + 2.0) is None
    fate = queue.command_fate("c-1")
    assert fate is not None and fate.startswith("cancelled: cancelled by the operator")
    # A late ack of it is found among the ended requests (the hub warns the operator).
    late = queue.ended_entry(_ack(resume))
    assert late is ended and queue.ended_entry(_ack(_command("c-2", CommandKind.PAUSE))) is None


def test_a_newer_version_supersedes_the_older_one_without_a_fall_back() -> None:
    queue = DeliveryQueue()
    _queue(queue, _mission(1))
    (ended,) = queue.supersede(_mission(2), T0_S)
    assert ended.view()["version"] == 1 and ended.state is RequestState.SUPERSEDED
    assert not ended.fall_back  # version 2 continues the flight
    assert ended.reason == "superseded by mission 'm-1' v2"
    _queue(queue, _mission(2))
    (other,) = queue.supersede(_mission(1, "m-9"), T0_S)
    assert other.fall_back  # another mission: the station goes back to what was accepted


def test_a_stop_supersedes_missions_and_other_commands_but_never_a_stop() -> None:
    queue = DeliveryQueue()
    _queue(queue, _mission())
    _queue(queue, _command("c-lim", CommandKind.CHANGE_LIMITS))
    assert _queue(queue, _command("c-land", CommandKind.LAND)) == ["m-1", "c-lim"]
    assert _queue(queue, _command("c-resume", CommandKind.RESUME)) == []
    assert _queue(queue, _command("c-abort", CommandKind.ABORT)) == ["c-resume"]
    assert _ids(queue) == ["c-land", "c-abort"]
    # A mission after the stops leaves them be, in the operator's order.
    assert _queue(queue, _mission(1, "m-2")) == []
    assert _ids(queue) == ["c-land", "c-abort", "m-2"]
    assert queue.mission() is not None and [r.view()["id"] for r in queue.drop_missions()] == [
        "m-2"
    ]
    assert _ids(queue) == ["c-land", "c-abort"]


def test_what_is_remembered_is_bounded() -> None:
    queue = DeliveryQueue()
    for i in range(MAX_ENDED_COMMANDS + 5):
        request = queue.push(_command(f"c-{i}", CommandKind.PAUSE))
        queue.cancel(request.key, T0_S)
    assert len(queue.ended) == MAX_ENDED_SHOWN
    assert queue.ended[0].view()["id"] == f"c-{MAX_ENDED_COMMANDS + 4}"  # newest first
    assert queue.command_fate("c-0") is None
    assert queue.command_fate("c-5") is not None


_KINDS = list(CommandKind)


@st.composite
def _requests(draw: st.DrawFn) -> list[Mission | Command]:
    bodies: list[Mission | Command] = []
    for i in range(draw(st.integers(1, 12))):
        now_s = T0_S + i
        if draw(st.booleans()):
            mission_id = draw(st.sampled_from(["m-1", "m-2"]))
            bodies.append(_mission(i + 1, mission_id, now_s))
        else:
            bodies.append(_command(f"c-{i}", draw(st.sampled_from(_KINDS)), now_s))
    return bodies


@given(_requests(), st.floats(0.0, 40.0))
def test_queue_invariants_hold_for_any_sequence_of_requests(
    bodies: list[Mission | Command], later_s: float
) -> None:
    queue = DeliveryQueue()
    stops_queued: list[str] = []
    for body in bodies:
        ended = queue.supersede(body, body.issued_at_s or T0_S)
        # A stop is never superseded.
        assert not any(isinstance(e.body, Command) and e.body.kind in STOP_COMMANDS for e in ended)
        queue.push(body)
        if isinstance(body, Command) and body.kind in STOP_COMMANDS:
            stops_queued.append(body.command_id)
        # At most one mission version is ever queued, and the newest request is last.
        assert sum(isinstance(r.body, Mission) for r in queue) <= 1
        assert list(queue)[-1].body == body
    # Every stop is still queued, in the operator's order.
    queued_stops = [
        r.body.command_id
        for r in queue
        if isinstance(r.body, Command) and r.body.kind in STOP_COMMANDS
    ]
    assert queued_stops == stops_queued
    # Whatever is due at a time is exactly what has expired by then, and it leaves the queue.
    now_s = T0_S + later_s
    expected = {r.key for r in queue if r.expires_s <= now_s}
    assert {e.key for e in queue.due(now_s)} == expected
    assert all(r.expires_s > now_s for r in queue)
