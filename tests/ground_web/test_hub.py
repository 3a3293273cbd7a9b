"""The hub's delivery rules, driven frame by frame through its transport-free interface.

Requests are queued with ``queue_*`` (no task to start), time is a hand-driven clock and
``tick()`` stands for the resend loop: no test here sleeps. The queue's own rules are tested
without an event loop in ``test_delivery.py``.
"""

from __future__ import annotations

import asyncio
import json
import sqlite3
from collections.abc import AsyncIterator
from pathlib import Path

import pytest

from ground_web.hub import Hub
from ground_web.link import (
    AckTimeoutError,
    HubError,
    RefusedError,
    UnknownRequestError,
    UnknownVehicleError,
    VehicleOfflineError,
    VehicleSession,
    WithdrawnError,
)
from ground_web.settings import GroundSettings
from ground_web.store import Store
from shared.messages import (
    Ack,
    AckOf,
    AckResult,
    Command,
    CommandKind,
    Event,
    EventLevel,
    Hello,
    Mission,
    MissionLimits,
    Telemetry,
    make_envelope,
    parse_envelope,
)
from tests.support.bodies import event_body, hello_body, short_mission, telemetry_body

TOKEN = "vehicle-token-0123456789"


def _settings(tmp_path: Path, **overrides: object) -> GroundSettings:
    values: dict[str, object] = {
        "data_dir": tmp_path,
        "operator_token": "operator-token-0123456789",
        "resend_interval_s": 0.05,
        "ack_timeout_s": 1.0,
        "telemetry_flush_interval_s": 0.05,
        "ui_queue_frames": 4,
        **overrides,
    }
    return GroundSettings.model_validate(values)


class _Clock:
    def __init__(self, t_s: float = 1.0e9) -> None:
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


@pytest.fixture
async def hub(tmp_path: Path) -> AsyncIterator[Hub]:
    """A started hub on a clock that stands still: its resend loop never fires by itself."""
    store = Store.open(tmp_path / "g.sqlite3")
    hub = Hub(store, _settings(tmp_path), clock=_Clock())
    hub.register_vehicle("uav1", TOKEN)
    await hub.start()
    yield hub
    await hub.stop()
    store.close()


_mission = short_mission


def _frame(body: object, seq: int = 1) -> str:
    return make_envelope(body, seq=seq, sent_at_s=1.0e9).to_json()  # type: ignore[arg-type]


def _hello(mission: Mission | None = None) -> Hello:
    return hello_body("uav1", TOKEN, mission)


def _drain(session: VehicleSession) -> list[str]:
    frames: list[str] = []
    while not session.outbox.empty():
        frame = session.outbox.get_nowait()
        if frame is not None:
            frames.append(parse_envelope(frame).body.type)
    return frames


def _telemetry(
    phase: str = "coverage", mission_id: str | None = "m-1", *, resumable: bool = False
) -> Telemetry:
    return telemetry_body(
        "uav1",
        alt_m=20.0,
        velocity_ned_m_s=(1.0, 0.0, 0.0),
        mode="offboard",
        mission_id=mission_id,
        mission_version=1,
        phase=phase,
        tracking_error_m=0.2,
        resumable=resumable,
    )


def _ack(mission: Mission, result: AckResult = AckResult.ACCEPTED) -> Ack:
    return Ack.answering(mission, result, "busy" if result is AckResult.REFUSED else None)


async def _start_flight(hub: Hub) -> tuple[VehicleSession, str]:
    """uav1 attached, a mission delivered and accepted: the session and the flight id."""
    session = hub.attach(_hello(), 1)
    mission = _mission()
    ticket = hub.queue_mission("uav1", mission, "plan-1", {})
    hub.receive(session, _frame(_ack(mission)))
    await hub.wait(ticket)
    assert ticket.flight_id is not None
    return session, ticket.flight_id


async def test_authentication_is_exact(hub: Hub) -> None:
    assert hub.authenticate("uav1", TOKEN)
    assert not hub.authenticate("uav1", TOKEN + "x")
    assert not hub.authenticate("uav2", TOKEN)


async def test_offline_and_unknown_vehicles_fail_fast(hub: Hub) -> None:
    with pytest.raises(VehicleOfflineError, match="offline"):
        await hub.deliver_mission("uav1", _mission(), "plan-1", {})
    with pytest.raises(UnknownVehicleError, match="uav9"):
        await hub.send_command("uav9", Command(command_id="c1", kind=CommandKind.PAUSE))


async def test_mission_is_resent_until_acked_then_flight_recorded(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    assert _drain(session) == ["welcome"]
    mission = _mission()
    ticket = hub.queue_mission("uav1", mission, "plan-1", {})
    hub.tick()
    hub.tick()  # two resend intervals, no ack
    assert _drain(session) == ["mission"] * 3
    hub.receive(session, _frame(_ack(mission), seq=5))
    ack = await hub.wait(ticket)
    assert ack.result is AckResult.ACCEPTED
    view = hub.vehicle_view("uav1")
    assert view["mission"] == {"id": "m-1", "version": 1, "plan_id": "plan-1", "acked": True}
    assert view["flight_id"] == ticket.flight_id
    hub.tick()
    assert "mission" not in _drain(session)  # no more re-sends after the ack


async def test_refusal_raises_with_reason_and_ends_the_new_flight(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    mission = _mission()
    ticket = hub.queue_mission("uav1", mission, "plan-1", {})
    hub.receive(session, _frame(_ack(mission, AckResult.REFUSED)))
    with pytest.raises(RefusedError, match="busy"):
        await hub.wait(ticket)
    assert hub.vehicle_view("uav1")["mission"] is None
    assert hub.vehicle_view("uav1")["flight_id"] is None


async def test_timeout_keeps_the_mission_pending_for_redelivery_on_reconnect(
    tmp_path: Path,
) -> None:
    store = Store.open(tmp_path / "g.sqlite3")
    hub = Hub(store, _settings(tmp_path, ack_timeout_s=0.01))
    hub.register_vehicle("uav1", TOKEN)
    session = hub.attach(_hello(), 1)
    mission = _mission()
    with pytest.raises(AckTimeoutError, match="did not acknowledge"):
        await hub.deliver_mission("uav1", mission, "plan-1", {})
    hub.detach(session)
    # The vehicle comes back without the mission: it gets it again right after the welcome.
    again = hub.attach(_hello(), 1)
    assert _drain(again)[:2] == ["welcome", "mission"]
    hub.receive(again, _frame(_ack(mission)))
    assert hub.vehicle_view("uav1")["mission"]["acked"] is True
    await hub.stop()
    store.close()


async def test_hello_with_the_current_version_counts_as_ack(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    mission = _mission()
    hub.queue_mission("uav1", mission, "plan-1", {})
    hub.detach(session)
    again = hub.attach(_hello(mission), 1)
    assert _drain(again) == ["welcome"]
    assert hub.vehicle_view("uav1")["mission"]["acked"] is True


async def test_newer_version_supersedes_and_old_ack_is_ignored(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    v1 = _mission(1)
    ticket = hub.queue_mission("uav1", v1, "plan-1", {})
    hub.receive(session, _frame(_ack(v1)))
    await hub.wait(ticket)
    v2 = _mission(2)
    ticket2 = hub.queue_mission("uav1", v2, "plan-2", {})
    hub.receive(session, _frame(_ack(v1)))  # a late copy of the old ack
    assert hub.vehicle_view("uav1")["mission"]["acked"] is False
    hub.receive(session, _frame(_ack(v2)))
    await hub.wait(ticket2)
    assert hub.vehicle_view("uav1")["mission"]["version"] == 2


async def test_done_phase_ends_the_flight_and_stores_the_track(hub: Hub, tmp_path: Path) -> None:
    session, flight_id = await _start_flight(hub)
    for _ in range(5):
        hub.receive(session, _frame(_telemetry()))
    hub.receive(session, _frame(_telemetry("done")))
    assert hub.vehicle_view("uav1")["flight_id"] is None
    store = hub._store
    flight = store.get_flight(flight_id)
    assert flight is not None and flight.end_reason == "done"
    assert len(store.track(flight_id)) == 6
    # Telemetry after the flight is shown but not stored with it.
    hub.receive(session, _frame(_telemetry("idle")))
    hub.flush_telemetry()
    assert len(store.track(flight_id)) == 6


async def test_an_abort_ends_the_flight_at_done_and_the_completion_event_ends_it(hub: Hub) -> None:
    session, flight_id = await _start_flight(hub)
    # What the executor sends on an abort: the command's event, then phase done.
    event = Event(vehicle_id="uav1", t_s=1.0e9, level=EventLevel.INFO, code="command.abort",
                  text="abort by the operator", mission_id="m-1", mission_version=1)  # fmt: skip
    hub.receive(session, _frame(event))
    flight = hub._store.get_flight(flight_id)
    assert flight is not None and flight.end_reason is None
    hub.receive(session, _frame(_telemetry("done")))
    flight = hub._store.get_flight(flight_id)
    assert flight is not None and flight.end_reason == "done"


async def test_a_missions_events_after_its_flight_ended_stay_with_that_flight(hub: Hub) -> None:
    session, flight_id = await _start_flight(hub)

    def event(code: str, mission_id: str | None) -> Event:
        version = None if mission_id is None else 1
        return Event(vehicle_id="uav1", t_s=1.0e9, level=EventLevel.INFO, code=code, text=code,
                     mission_id=mission_id, mission_version=version)  # fmt: skip

    hub.receive(session, _frame(event("mission.completed", "m-1")))
    assert hub.vehicle_view("uav1")["flight_id"] is None
    # The last photo's capture comes a moment after the completion: it is this flight's.
    hub.receive(session, _frame(event("camera.captured", "m-1")))
    # Events of no mission, or of a mission this vehicle was never sent, belong to no flight.
    hub.receive(session, _frame(event("link.restored", None)))
    hub.receive(session, _frame(event("camera.captured", "m-unknown")))
    codes = [e["code"] for e in hub._store.events(flight_id)]
    assert codes == ["mission.completed", "camera.captured"]


async def test_command_ack_and_expiry(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    command = Command(command_id="c-1", kind=CommandKind.PAUSE)
    ticket = hub.queue_command("uav1", command)
    ack = Ack(of_type=AckOf.COMMAND, ref_id="c-1", result=AckResult.ACCEPTED)
    hub.receive(session, _frame(ack))
    assert (await hub.wait(ticket)).result is AckResult.ACCEPTED
    unanswered = hub.queue_command("uav1", Command(command_id="c-2", kind=CommandKind.RESUME))
    with pytest.raises(AckTimeoutError, match="DELETE /api/vehicles/uav1/commands/c-2"):
        await asyncio.wait_for(hub.wait(unanswered), 5.0)


async def test_a_command_outlives_a_disconnect_and_is_sent_on_reconnect(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    ticket = hub.queue_command("uav1", Command(command_id="c-1", kind=CommandKind.ABORT))
    hub.detach(session)
    again = hub.attach(_hello(), 1)
    assert _drain(again) == ["welcome", "command"]
    hub.receive(again, _frame(Ack(of_type=AckOf.COMMAND, ref_id="c-1", result=AckResult.ACCEPTED)))
    assert (await hub.wait(ticket)).result is AckResult.ACCEPTED
    assert hub.vehicle_view("uav1")["queue"] == []


async def test_bad_frames_get_an_error_and_change_nothing(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    _drain(session)
    hub.receive(session, "{not json")
    other = _telemetry().model_copy(update={"vehicle_id": "uav2"})
    hub.receive(session, _frame(other))
    assert _drain(session) == ["error", "error"]
    assert hub.vehicle_view("uav1")["telemetry"] is None


async def test_a_second_connection_replaces_the_first(hub: Hub) -> None:
    first = hub.attach(_hello(), 1)
    second = hub.attach(_hello(), 1)
    assert first.closed and first.close_code == 4409
    hub.detach(first)  # the old socket closing must not take the new one down
    assert hub.vehicle_view("uav1")["connected"] is True
    hub.detach(second)
    assert hub.vehicle_view("uav1")["connected"] is False


async def test_slow_ui_subscriber_drops_oldest_frames(hub: Hub) -> None:
    subscriber = hub.subscribe()  # queue of 4, primed with one vehicle frame
    session = hub.attach(_hello(), 1)
    for i in range(20):
        hub.receive(session, _frame(_telemetry().model_copy(update={"t_s": 1.0e9 + i})))
    assert subscriber.queue.qsize() == 4
    assert subscriber.dropped > 0
    frames = [subscriber.queue.get_nowait() for _ in range(4)]
    assert frames[-1]["telemetry"]["t_s"] == 1.0e9 + 19  # the newest survives
    json.dumps(frames)  # JSON-able as sent to browsers


async def test_restart_restores_pending_mission(tmp_path: Path) -> None:
    store = Store.open(tmp_path / "g.sqlite3")
    hub = Hub(store, _settings(tmp_path, ack_timeout_s=0.1))
    hub.register_vehicle("uav1", TOKEN)
    await hub.start()
    hub.attach(_hello(), 1)
    hub.queue_mission("uav1", _mission(), "plan-1", {})
    await hub.stop()
    store.close()

    store = Store.open(tmp_path / "g.sqlite3")
    hub = Hub(store, _settings(tmp_path))
    await hub.start()
    try:
        view = hub.vehicle_view("uav1")
        assert view["mission"]["acked"] is False and view["flight_id"] is not None
        session = hub.attach(_hello(), 1)
        assert _drain(session)[:2] == ["welcome", "mission"]
    finally:
        await hub.stop()
        store.close()


async def test_idle_after_flying_ends_the_flight_but_idle_before_does_not(hub: Hub) -> None:
    session, flight_id = await _start_flight(hub)
    hub.receive(session, _frame(_telemetry("idle")))  # sampled before the mission started
    assert hub.vehicle_view("uav1")["flight_id"] == flight_id
    hub.receive(session, _frame(_telemetry("waiting_for_pilot")))
    hub.receive(session, _frame(_telemetry("idle")))  # aborted while waiting for the pilot
    flight = hub._store.get_flight(flight_id)
    assert flight is not None and flight.end_reason == "aborted before take-off"


async def test_idle_with_the_mission_resumable_keeps_the_flight_open(hub: Hub) -> None:
    # A daemon restarted mid-mission (or landed with it unfinished) reports idle and waits for
    # resume: the flight and everything flown after the resume stay in one record.
    session, flight_id = await _start_flight(hub)
    hub.receive(session, _frame(_telemetry("coverage")))
    hub.receive(session, _frame(_telemetry("idle", resumable=True)))
    assert hub.vehicle_view("uav1")["flight_id"] == flight_id
    flight = hub._store.get_flight(flight_id)
    assert flight is not None and flight.ended_s is None
    hub.receive(session, _frame(_telemetry("coverage")))
    hub.receive(session, _frame(_telemetry("done")))
    flight = hub._store.get_flight(flight_id)
    assert flight is not None and flight.ended_s is not None and flight.end_reason == "done"


async def test_a_new_mission_ends_the_previous_flight_only_once_accepted(hub: Hub) -> None:
    session = hub.attach(_hello(), 1)
    first = _mission(1, "m-1")
    ticket = hub.queue_mission("uav1", first, "plan-1", {})
    hub.receive(session, _frame(_ack(first)))
    await hub.wait(ticket)
    first_flight = ticket.flight_id
    refused = _mission(1, "m-2")
    ticket = hub.queue_mission("uav1", refused, "plan-2", {})
    hub.receive(session, _frame(_ack(refused, AckResult.REFUSED)))
    with pytest.raises(RefusedError):
        await hub.wait(ticket)
    # Refused: the vehicle still flies the first mission, in the first flight.
    assert hub.vehicle_view("uav1")["flight_id"] == first_flight
    assert hub.vehicle_view("uav1")["mission"]["id"] == "m-1"
    second = _mission(1, "m-3")
    ticket = hub.queue_mission("uav1", second, "plan-3", {})
    hub.receive(session, _frame(_ack(second)))
    await hub.wait(ticket)
    second_flight = ticket.flight_id
    assert first_flight is not None
    old = hub._store.get_flight(first_flight)
    assert old is not None and old.end_reason == "superseded"
    assert hub.vehicle_view("uav1")["flight_id"] == second_flight != first_flight


async def test_telemetry_is_kept_while_the_database_fails(tmp_path: Path) -> None:
    store = Store.open(tmp_path / "g.sqlite3")
    hub = Hub(store, _settings(tmp_path, telemetry_flush_interval_s=60.0))
    hub.register_vehicle("uav1", TOKEN)
    session = hub.attach(_hello(), 1)
    mission = _mission()
    ticket = hub.queue_mission("uav1", mission, "plan-1", {})
    hub.receive(session, _frame(_ack(mission)))
    await hub.wait(ticket)
    for _ in range(3):
        hub.receive(session, _frame(_telemetry()))
    store.close()  # every write fails from now on
    with pytest.raises(sqlite3.Error):
        hub.flush_telemetry()
    hub.receive(session, _frame(_telemetry("done")))  # ending the flight fails to store too
    assert hub.vehicle_view("uav1")["telemetry"]["phase"] == "done"  # the link keeps working
    assert len(hub._telemetry) == 4
    await hub.stop()  # shutting down with a broken database logs, does not raise


# -- lifetimes, supersede, cancel: time passed in, no sleeps -----------------------------------


@pytest.fixture
async def timed(tmp_path: Path) -> AsyncIterator[tuple[Hub, _Clock]]:
    """A hub on a hand-driven clock (its background tasks not started: tick() by hand)."""
    store = Store.open(tmp_path / "g.sqlite3")
    clock = _Clock()
    hub = Hub(store, _settings(tmp_path, mission_ttl_s=20.0, command_ttl_s=10.0), clock=clock)
    hub.register_vehicle("uav1", TOKEN)
    yield hub, clock
    await hub.stop()
    store.close()


@pytest.fixture
async def linked(timed: tuple[Hub, _Clock]) -> tuple[Hub, _Clock, VehicleSession]:
    """The hub on a hand-driven clock with uav1 attached: the hub, its clock, uav1's session."""
    hub, clock = timed
    return hub, clock, hub.attach(_hello(), 1)


def _command_ack(command_id: str, result: AckResult = AckResult.ACCEPTED) -> Ack:
    return Ack(of_type=AckOf.COMMAND, ref_id=command_id, result=result)


def _sent(session: VehicleSession) -> list[Mission | Command]:
    bodies: list[Mission | Command] = []
    while not session.outbox.empty():
        frame = session.outbox.get_nowait()
        if frame is not None:
            body = parse_envelope(frame).body
            if isinstance(body, Mission | Command):
                bodies.append(body)
    return bodies


async def test_requests_carry_their_lifetime_and_are_withdrawn_when_it_ends(
    linked: tuple[Hub, _Clock, VehicleSession],
) -> None:
    hub, clock, session = linked
    ticket = hub.queue_mission("uav1", _mission(), "plan-1", {})
    (sent,) = _sent(session)
    assert isinstance(sent, Mission)
    assert (sent.issued_at_s, sent.expires_at_s) == (clock.t_s, clock.t_s + 20.0)
    clock.t_s += 19.9
    hub.tick()
    assert _sent(session) == [sent]  # re-sent, the very same body
    assert hub.vehicle_view("uav1")["queue"][0]["copies_sent"] == 2
    clock.t_s += 0.1
    hub.tick()
    with pytest.raises(WithdrawnError, match="lifetime of 20 s"):
        await hub.wait(ticket)
    view = hub.vehicle_view("uav1")
    assert view["queue"] == [] and view["mission"] is None and view["flight_id"] is None
    assert view["withdrawn"][0]["state"] == "withdrawn"
    hub.tick()
    assert _sent(session) == []  # never again
    # A copy the vehicle accepted late is reported as a warning, not ignored.
    subscriber = hub.subscribe()
    hub.receive(session, _frame(_ack(sent)))
    frames = [subscriber.queue.get_nowait() for _ in range(subscriber.queue.qsize())]
    assert [f["event"]["code"] for f in frames if f["type"] == "event"] == ["late_ack"]


async def test_a_stop_command_supersedes_the_queued_mission_and_is_never_dropped(
    linked: tuple[Hub, _Clock, VehicleSession],
) -> None:
    hub, clock, session = linked
    fly = hub.queue_mission("uav1", _mission(), "plan-1", {})
    change = hub.queue_command(
        "uav1",
        Command(
            command_id="c-lim",
            kind=CommandKind.CHANGE_LIMITS,
            limits=MissionLimits(v_max_m_s=2.0, a_max_m_s2=1.0),
        ),
    )
    abort = hub.queue_command("uav1", Command(command_id="c-abort", kind=CommandKind.ABORT))
    for superseded in (fly, change):
        with pytest.raises(HubError, match="superseded by abort command 'c-abort'"):
            await hub.wait(superseded)
    # A later mission does not supersede the abort: both stay, in order.
    later = hub.queue_mission("uav1", _mission(1, "m-2"), "plan-2", {})
    assert [q["id"] for q in hub.vehicle_view("uav1")["queue"]] == ["c-abort", "m-2"]
    _sent(session)
    clock.t_s += 5.0
    hub.tick()
    assert [type(b).__name__ for b in _sent(session)] == ["Command", "Mission"]
    hub.receive(session, _frame(_command_ack("c-abort")))
    hub.receive(session, _frame(_ack(_mission(1, "m-2"))))
    assert (await hub.wait(abort)).result is AckResult.ACCEPTED
    await hub.wait(later)


async def test_waiting_for_home_keeps_the_mission_queued_until_it_is_accepted(
    linked: tuple[Hub, _Clock, VehicleSession],
) -> None:
    hub, clock, session = linked
    mission = _mission()
    ticket = hub.queue_mission("uav1", mission, "plan-1", {})
    not_ready = Ack(of_type=AckOf.MISSION, ref_id="m-1", version=1, result=AckResult.REFUSED,
                    error="waiting for the vehicle's home", retry_later=True)  # fmt: skip
    hub.receive(session, _frame(not_ready))
    (queued,) = hub.vehicle_view("uav1")["queue"]
    assert queued["state"] == "waiting" and "home" in queued["note"]
    assert not ticket.future.done()
    clock.t_s += 3.0
    hub.tick()
    hub.receive(session, _frame(_ack(mission)))
    ack = await hub.wait(ticket)
    assert ack.result is AckResult.ACCEPTED and hub.vehicle_view("uav1")["mission"]["acked"]


async def test_cancel_withdraws_queued_requests_with_clear_answers(
    linked: tuple[Hub, _Clock, VehicleSession],
) -> None:
    hub, _clock, session = linked
    ticket = hub.queue_mission("uav1", _mission(), "plan-1", {})
    resume = hub.queue_command("uav1", Command(command_id="c-1", kind=CommandKind.RESUME))
    ended = hub.cancel_command("uav1", "c-1")
    assert ended["state"] == "cancelled" and ended["command"] == "resume"
    with pytest.raises(HubError, match="cancelled"):
        await hub.wait(resume)
    with pytest.raises(HubError, match="no longer queued: cancelled"):
        hub.cancel_command("uav1", "c-1")
    with pytest.raises(UnknownRequestError):
        hub.cancel_command("uav1", "c-never")
    assert hub.cancel_mission("uav1")["id"] == "m-1"
    with pytest.raises(HubError, match="cancelled"):
        await hub.wait(ticket)
    assert hub.vehicle_view("uav1")["flight_id"] is None
    with pytest.raises(HubError, match="no mission waits"):
        hub.cancel_mission("uav1")
    _sent(session)
    hub.tick()
    assert _sent(session) == []


async def test_restart_past_the_lifetime_marks_the_mission_withdrawn(tmp_path: Path) -> None:
    store = Store.open(tmp_path / "g.sqlite3")
    clock = _Clock()
    hub = Hub(store, _settings(tmp_path, ack_timeout_s=0.05, mission_ttl_s=20.0), clock=clock)
    hub.register_vehicle("uav1", TOKEN)
    hub.attach(_hello(), 1)
    with pytest.raises(AckTimeoutError, match="withdrawn at 2001-09-09 01:47:00 UTC"):
        await hub.deliver_mission("uav1", _mission(), "plan-1", {})
    await hub.stop()
    store.close()

    store = Store.open(tmp_path / "g.sqlite3")
    clock.t_s += 20.0
    hub = Hub(store, _settings(tmp_path), clock=clock)
    await hub.start()
    try:
        view = hub.vehicle_view("uav1")
        assert view["mission"] is None and view["queue"] == [] and view["flight_id"] is None
        assert "while the ground station was down" in view["withdrawn"][0]["reason"]
        session = hub.attach(_hello(), 1)
        assert _drain(session) == ["welcome"]
        record = store.missions_of_flight(store.list_flights()[0].id)[0]
        assert record.withdrawn_s == clock.t_s and store.list_flights()[0].end_reason == "withdrawn"
    finally:
        await hub.stop()
        store.close()


# -- alerts ------------------------------------------------------------------------------------


async def test_alerts_from_telemetry_events_and_silence_are_shown_acked_and_recorded(
    timed: tuple[Hub, _Clock],
) -> None:
    hub, clock = timed
    session, flight_id = await _start_flight(hub)
    low = _telemetry().model_copy(update={"battery_fraction": 0.2})
    hub.receive(session, _frame(low))
    hub.receive(session, _frame(low))  # the same condition: still one alert
    failsafe = event_body("uav1", "failsafe.geofence", "outside the fence: holding",
                          EventLevel.ERROR)  # fmt: skip
    hub.receive(session, _frame(failsafe))
    alerts = hub.vehicle_view("uav1")["alerts"]
    assert [(a["code"], a["level"], a["state"]) for a in alerts] == [
        ("failsafe.geofence", "critical", "cleared"),
        ("low_battery", "warning", "active"),
    ]
    # The vehicle falls silent in the air: the station's own check raises a critical alert.
    clock.t_s += 6.0
    hub.tick(resend=False)
    assert hub.vehicle_view("uav1")["alerts"][0]["code"] == "link_silent"
    with pytest.raises(UnknownRequestError, match="no alert 'nope'"):
        hub.acknowledge_alert("uav1", "nope")
    acked = hub.acknowledge_alert("uav1", "all")
    assert {a["code"] for a in acked} == {"failsafe.geofence", "low_battery", "link_silent"}
    # Acknowledged and cleared: gone from the view; acknowledged but active: still listed.
    hub.receive(session, _frame(_telemetry()))
    clock.t_s += 5.0
    hub.receive(session, _frame(_telemetry()))
    assert [a["state"] for a in hub.vehicle_view("uav1")["alerts"]] == []
    record = hub._store.alerts(flight_id)
    assert {(a["code"], a["state"]) for a in record} == {
        ("low_battery", "closed"),
        ("failsafe.geofence", "closed"),
        ("link_silent", "closed"),
    }
    assert record[-1]["code"] == "link_silent"  # oldest first
