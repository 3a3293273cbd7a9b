"""The wire contract: round trips, strict validation, readable errors, schema snapshot."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from shared.messages import (
    CAMERA_CAPTURED,
    MAX_MESSAGE_BYTES,
    MAX_TURNING_POINTS,
    MISSION_COMPLETED,
    PROTOCOL_VERSION,
    SORTIE_COMPLETED,
    SORTIE_ENERGY_LOW,
    SORTIE_RETURNING,
    Ack,
    AckOf,
    AckResult,
    Command,
    CommandKind,
    EndBehaviour,
    Envelope,
    ErrorMessage,
    Event,
    EventLevel,
    Hello,
    MessageError,
    Mission,
    MissionLimits,
    SegmentKind,
    StartBehaviour,
    Telemetry,
    TrackerChoice,
    Welcome,
    envelope_json_schema,
    make_envelope,
    parse_envelope,
)

SCHEMA_PATH = Path(__file__).resolve().parents[1] / "data" / "schema" / "messages.schema.json"


def _mission_dict(**overrides: Any) -> dict[str, Any]:
    body: dict[str, Any] = {
        "type": "mission",
        "mission_id": "m-1",
        "version": 1,
        "turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.001, "lon": 5.0}],
        "segment_kinds": ["line"],
        "altitude_m": 10,
        "limits": {"v_max_m_s": 8, "a_max_m_s2": 3},
    }
    body.update(overrides)
    return body


def _frame(body: dict[str, Any], **overrides: Any) -> str:
    env: dict[str, Any] = {"protocol": 1, "seq": 5, "sent_at_s": 1.7e9, "body": body}
    env.update(overrides)
    return json.dumps(env)


def _all_bodies() -> list[Any]:
    limits = MissionLimits(v_max_m_s=8.0, a_max_m_s2=3.0)
    return [
        Hello(vehicle_id="uav1", token="s3cret", software_version="0.1.0", state="idle"),
        Hello(
            vehicle_id="uav1",
            token="t",
            software_version="0.1.0",
            mission_id="m-1",
            mission_version=3,
            state="coverage",
        ),
        Welcome(vehicle_id="uav1", server_time_s=1.7e9),
        Mission.model_validate(
            _mission_dict(
                tracker="paper",
                start_behaviour="arm_and_takeoff",
                end_behaviour="land",
                fence=[{"lat": 52, "lon": 5}, {"lat": 52.01, "lon": 5}, {"lat": 52, "lon": 5.01}],
                fence_margin_m=2.5,
            )
        ),
        Command(command_id="c-1", kind=CommandKind.PAUSE),
        Command(command_id="c-2", kind=CommandKind.CHANGE_LIMITS, limits=limits),
        Ack(of_type=AckOf.MISSION, ref_id="m-1", version=2, result=AckResult.ACCEPTED),
        Ack(of_type=AckOf.COMMAND, ref_id="c-1", result=AckResult.REFUSED, error="phase idle"),
        Telemetry(
            vehicle_id="uav1",
            t_s=1.7e9,
            lat=52.0,
            lon=5.0,
            alt_m=10.0,
            velocity_ned_m_s=(1.0, 2.0, -0.5),
            heading_deg=90.0,
            mode="offboard",
            armed=True,
            in_air=True,
            battery_fraction=0.8,
            mission_id="m-1",
            mission_version=1,
            phase="coverage",
            segment_index=3,
            segment_count=10,
            distance_along_m=12.5,
            progress_fraction=0.31,
            eta_s=120.0,
            tracking_error_m=0.05,
            link_rtt_ms=12.0,
            reference_lat=52.0,
            reference_lon=5.0,
        ),
        Event(
            vehicle_id="uav1",
            t_s=1.7e9,
            level=EventLevel.WARNING,
            code="link.lost",
            text="ground link lost",
        ),
        ErrorMessage(error="unknown message type 'x'", ref_seq=4),
    ]


@pytest.mark.parametrize("body", _all_bodies(), ids=lambda b: b.type)
def test_every_body_round_trips_through_json(body: Any) -> None:
    env = make_envelope(body, seq=9, sent_at_s=1.7e9, ack_of=3)
    parsed = parse_envelope(env.to_json())
    assert parsed == env
    assert parsed.body.type == body.type
    assert parse_envelope(env.to_json().encode()) == env


def test_mission_defaults_and_enums() -> None:
    env = parse_envelope(_frame(_mission_dict()))
    mission = env.body
    assert isinstance(mission, Mission)
    assert mission.tracker is TrackerChoice.IMPROVED
    assert mission.start_behaviour is StartBehaviour.WAIT_FOR_PILOT
    assert mission.end_behaviour is EndBehaviour.HOLD
    assert mission.segment_kinds == (SegmentKind.LINE,)
    assert mission.altitude_m == 10.0 and isinstance(mission.altitude_m, float)
    assert env.protocol == PROTOCOL_VERSION and env.ack_of is None


@pytest.mark.parametrize(
    ("override", "fragment"),
    [
        ({"version": 0}, "body.version"),
        ({"version": "1"}, "body.version"),
        ({"version": 1.0}, "body.version"),
        ({"turning_points": [{"lat": 52.0, "lon": 5.0}], "segment_kinds": []}, "at least 2"),
        (
            {"turning_points": [{"lat": 91.0, "lon": 5.0}, {"lat": 0, "lon": 0}]},
            "turning_points.0.lat",
        ),
        (
            {"turning_points": [{"lat": 1.0, "lon": 5.0}, {"lat": 0, "lon": 181}]},
            "turning_points.1.lon",
        ),
        ({"segment_kinds": ["line", "line"]}, "segment_kinds has 2 entries"),
        ({"segment_kinds": ["jump"]}, "segment_kinds.0"),
        ({"altitude_m": "10"}, "body.altitude_m"),
        ({"altitude_m": True}, "body.altitude_m"),
        ({"altitude_m": -1}, "body.altitude_m"),
        ({"limits": {"v_max_m_s": 0, "a_max_m_s2": 3}}, "limits.v_max_m_s"),
        ({"limits": {"v_max_m_s": 8, "a_max_m_s2": -3}}, "limits.a_max_m_s2"),
        ({"limits": {"v_max_m_s": 8, "a_max_m_s2": 25}}, "limits.a_max_m_s2"),
        ({"tracker": "pid"}, "body.tracker"),
        ({"end_behaviour": "crash"}, "body.end_behaviour"),
        ({"fence": [{"lat": 1, "lon": 1}]}, "body.fence"),
        ({"fence_margin_m": -2}, "body.fence_margin_m"),
        ({"mission_id": ""}, "body.mission_id"),
        ({"mission_id": "a/b"}, "body.mission_id"),
        ({"mission_id": "x" * 200}, "body.mission_id"),
        ({"speed": 3}, "body.speed"),
    ],
)
def test_bad_mission_fields_are_named(override: dict[str, Any], fragment: str) -> None:
    text = _frame(_mission_dict(**override))
    with pytest.raises(MessageError, match="invalid message") as info:
        parse_envelope(text)
    assert fragment in str(info.value)


def test_too_many_turning_points_refused() -> None:
    n = MAX_TURNING_POINTS + 1
    points = [{"lat": 52.0 + i * 1e-6, "lon": 5.0} for i in range(n)]
    text = _frame(_mission_dict(turning_points=points, segment_kinds=["line"] * (n - 1)))
    with pytest.raises(MessageError, match="turning_points"):
        parse_envelope(text)


def test_largest_mission_fits_in_a_frame() -> None:
    n = MAX_TURNING_POINTS
    points = [{"lat": 52.123456789012 + i * 1e-7, "lon": -5.123456789012} for i in range(n)]
    body = _mission_dict(turning_points=points, segment_kinds=["line"] * (n - 1), fence=points)
    text = _frame(body)
    assert len(text) < MAX_MESSAGE_BYTES
    mission = parse_envelope(text).body
    assert isinstance(mission, Mission) and len(mission.turning_points) == n


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "not JSON"),
        ("{", "not JSON"),
        ("[1, 2]", "must be a JSON object, got list"),
        ('"hello"', "got str"),
        ('{"seq": 1}', "'protocol' must be an integer"),
        ('{"protocol": true, "body": {}}', "'protocol' must be an integer"),
        ('{"protocol": 2, "body": {"type": "hello"}}', "unsupported protocol version 2"),
        ('{"protocol": 1, "seq": 1, "sent_at_s": 0}', "'body' must be a JSON object"),
        ('{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {}}', "'body.type' must be a string"),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "fly"}}',
            "unknown message type 'fly'",
        ),
        (
            '{"protocol": 1, "seq": -1, "sent_at_s": 0, "body": {"type": "error", "error": "x"}}',
            "'seq'",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": NaN, "body": {"type": "error", "error": "x"}}',
            "NaN",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": Infinity, "body": {"type": "error", "error": "x"}}',
            "Infinity",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "command", "command_id": "c", "kind": "pause", "limits": {"v_max_m_s": 1, "a_max_m_s2": 1}}}',
            "takes no limits",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "command", "command_id": "c", "kind": "change_limits"}}',
            "needs limits",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "ack", "of_type": "command", "ref_id": "c", "result": "refused"}}',
            "needs an error text",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "ack", "of_type": "mission", "ref_id": "m", "result": "accepted"}}',
            "needs the mission version",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "hello", "vehicle_id": "u", "token": "t", "software_version": "1", "mission_id": "m", "state": "idle"}}',
            "given together",
        ),
        (
            '{"protocol": 1, "seq": 1, "sent_at_s": 0, "body": {"type": "telemetry", "vehicle_id": "u"}}',
            "'body.t_s'",
        ),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ],
)
def test_bad_frames_get_a_readable_reason(text: str, fragment: str) -> None:
    with pytest.raises(MessageError) as info:
        parse_envelope(text)
    assert fragment in str(info.value)


def test_size_limit_counts_utf8_bytes_and_odd_inputs_are_refused() -> None:
    wide = "\u00e9" * (MAX_MESSAGE_BYTES // 2 + 1)  # fewer characters than the limit, more bytes
    with pytest.raises(MessageError, match="exceeds the limit"):
        parse_envelope(wide)
    with pytest.raises(MessageError, match="text or bytes"):
        parse_envelope(None)  # type: ignore[arg-type]


def test_non_utf8_and_oversized_frames() -> None:
    with pytest.raises(MessageError, match="not UTF-8"):
        parse_envelope(b'{"protocol": 1, "x": "\xff"}')
    with pytest.raises(MessageError, match="exceeds the limit"):
        parse_envelope(" " * (MAX_MESSAGE_BYTES + 1))


def test_unknown_fields_ignored_in_informational_bodies_only() -> None:
    hello = {"type": "hello", "vehicle_id": "u", "token": "t", "software_version": "1"}
    env = parse_envelope(_frame({**hello, "state": "idle", "new_field": 1}, future=True))
    assert isinstance(env.body, Hello)
    with pytest.raises(MessageError, match=r"body\.extra"):
        parse_envelope(_frame({"type": "command", "command_id": "c", "kind": "pause", "extra": 1}))


_OLD_TELEMETRY = {
    # A telemetry body as vehicles sent it before the wind estimate existed.
    "type": "telemetry",
    "vehicle_id": "uav1",
    "t_s": 1.7e9,
    "lat": 52.0,
    "lon": 5.0,
    "alt_m": 10.0,
    "velocity_ned_m_s": [1.0, 2.0, -0.5],
    "heading_deg": 90.0,
    "mode": "offboard",
    "armed": True,
    "in_air": True,
    "phase": "coverage",
}


def test_telemetry_carries_the_wind_estimate_and_old_frames_still_parse() -> None:
    old = parse_envelope(_frame(_OLD_TELEMETRY))
    assert isinstance(old.body, Telemetry) and old.body.wind_ned_m_s is None
    windy = parse_envelope(_frame({**_OLD_TELEMETRY, "wind_ned_m_s": [2.2, -1]}))
    assert isinstance(windy.body, Telemetry) and windy.body.wind_ned_m_s == (2.2, -1.0)
    again = parse_envelope(make_envelope(windy.body, seq=1, sent_at_s=1.7e9).to_json())
    assert again.body == windy.body
    # A receiver that predates the field ignores it (informational bodies ignore extras).
    assert json.loads(again.to_json())["body"]["wind_ned_m_s"] == [2.2, -1.0]


@pytest.mark.parametrize(
    ("wind", "fragment"),
    [
        ([40.0, 40.0], "field 'body.wind_ned_m_s': wind speed 56.6 m/s exceeds 50 m/s"),
        ([60.0, 0.0], "field 'body.wind_ned_m_s.0': Input should be less than or equal to 50"),
        ([1.0], "field 'body.wind_ned_m_s.1': Field required"),
        ([1.0, "2"], "field 'body.wind_ned_m_s.1': Input should be a valid number"),
        ([1.0, 2.0, 3.0], "field 'body.wind_ned_m_s'"),
    ],
)
def test_a_bad_wind_estimate_is_refused_with_the_field_named(wind: Any, fragment: str) -> None:
    with pytest.raises(MessageError, match=re.escape(fragment)):
        parse_envelope(_frame({**_OLD_TELEMETRY, "wind_ned_m_s": wind}))


def test_telemetry_carries_the_battery_sortie_and_old_frames_still_parse() -> None:
    old = parse_envelope(_frame(_OLD_TELEMETRY))
    assert isinstance(old.body, Telemetry)
    assert old.body.sortie_index is None and old.body.sortie_count is None
    sortie = parse_envelope(_frame({**_OLD_TELEMETRY, "sortie_index": 2, "sortie_count": 3}))
    assert isinstance(sortie.body, Telemetry)
    assert (sortie.body.sortie_index, sortie.body.sortie_count) == (2, 3)
    again = parse_envelope(make_envelope(sortie.body, seq=1, sent_at_s=1.7e9).to_json())
    assert again.body == sortie.body
    with pytest.raises(MessageError, match=re.escape("body.sortie_index")):
        parse_envelope(_frame({**_OLD_TELEMETRY, "sortie_index": 0}))


def test_the_sortie_event_codes_are_distinct_from_the_completion() -> None:
    codes = {SORTIE_RETURNING, SORTIE_ENERGY_LOW, SORTIE_COMPLETED}
    assert len(codes) == 3 and MISSION_COMPLETED not in codes
    assert all(code.startswith("sortie.") for code in codes)


def test_make_envelope_validates_header() -> None:
    with pytest.raises(MessageError, match="seq"):
        make_envelope(ErrorMessage(error="x"), seq=-1, sent_at_s=0.0)
    with pytest.raises(MessageError, match="sent_at_s"):
        make_envelope(ErrorMessage(error="x"), seq=1, sent_at_s=float("nan"))


def test_bodies_are_immutable() -> None:
    cmd = Command(command_id="c", kind=CommandKind.ABORT)
    with pytest.raises(ValueError, match="frozen"):
        cmd.kind = CommandKind.PAUSE  # type: ignore[misc]


_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
_keys = st.sampled_from(
    ["type", "kind", "version", "turning_points", "lat", "lon", "limits", "mission_id", "seq"]
)


@settings(deadline=None, max_examples=200)
@given(
    body=st.dictionaries(_keys | st.text(max_size=6), _json_values, max_size=6),
    body_type=st.sampled_from(["hello", "mission", "command", "ack", "telemetry", "event", "x"]),
    seq=_json_values,
)
def test_parse_raises_only_message_error(body: dict[str, Any], body_type: str, seq: Any) -> None:
    text = json.dumps(
        {"protocol": 1, "seq": seq, "sent_at_s": 0, "body": {**body, "type": body_type}}
    )
    try:
        env = parse_envelope(text)
    except MessageError as exc:
        assert str(exc)
    else:
        assert isinstance(env, Envelope)


@settings(deadline=None, max_examples=200)
@given(st.binary(max_size=64) | st.text(max_size=64))
def test_parse_arbitrary_bytes_raises_only_message_error(data: bytes | str) -> None:
    with pytest.raises(MessageError):
        parse_envelope(data)


@settings(deadline=None, max_examples=100)
@given(
    lat=st.floats(-90, 90),
    lon=st.floats(-180, 180),
    v=st.floats(1e-3, 30),
    a=st.floats(1e-3, 20),
    version=st.integers(1, 2**31 - 1),
    seq=st.integers(0, 2**53 - 1),
)
def test_valid_missions_round_trip_exactly(  # noqa: PLR0917 (one argument per strategy)
    lat: float, lon: float, v: float, a: float, version: int, seq: int
) -> None:
    body = _mission_dict(
        version=version,
        turning_points=[{"lat": lat, "lon": lon}, {"lat": -lat, "lon": -lon}],
        limits={"v_max_m_s": v, "a_max_m_s2": a},
    )
    env = parse_envelope(_frame(body, seq=seq))
    assert parse_envelope(env.to_json()) == env
    mission = env.body
    assert isinstance(mission, Mission)
    assert mission.turning_points[0].lat == lat and mission.limits.v_max_m_s == v


def test_json_schema_snapshot() -> None:
    """Any change to the wire schema must be deliberate: rerun with UPDATE_SCHEMA=1 and commit."""
    current = json.dumps(envelope_json_schema(), indent=2, sort_keys=True) + "\n"
    if os.environ.get("UPDATE_SCHEMA") == "1":
        SCHEMA_PATH.parent.mkdir(parents=True, exist_ok=True)
        SCHEMA_PATH.write_text(current, encoding="utf-8")
    assert SCHEMA_PATH.exists(), f"{SCHEMA_PATH} missing: run with UPDATE_SCHEMA=1"
    assert SCHEMA_PATH.read_text(encoding="utf-8") == current, (
        "the message schema changed; if intended (and compatible, or PROTOCOL_VERSION bumped), "
        "regenerate with UPDATE_SCHEMA=1"
    )


def test_schema_names_every_body_type() -> None:
    schema = envelope_json_schema()
    mapping = schema["properties"]["body"]["discriminator"]["mapping"]
    assert set(mapping) == {
        "hello",
        "welcome",
        "mission",
        "command",
        "ack",
        "telemetry",
        "event",
        "error",
    }


THREE_SEGMENTS = {
    "turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.001, "lon": 5.0},
                       {"lat": 52.001, "lon": 5.001}, {"lat": 52.0, "lon": 5.001}],
    "segment_kinds": ["line", "connection", "line"],
}  # fmt: skip


def test_photos_are_on_lines_in_flight_order() -> None:
    photos = [{"segment": 0, "along_m": 0.0}, {"segment": 0, "along_m": 50.0},
              {"segment": 2, "along_m": 0.0}]  # fmt: skip
    mission = Mission.model_validate(_mission_dict(**THREE_SEGMENTS, photos=photos))
    assert [p.segment for p in mission.photos] == [0, 0, 2]
    for bad, message in (
        ([{"segment": 1, "along_m": 0.0}], "photos are taken on lines only"),
        ([{"segment": 3, "along_m": 0.0}], "the mission has 3 segments"),
        ([{"segment": 2, "along_m": 0.0}, {"segment": 0, "along_m": 5.0}], "in flight order"),
        ([{"segment": 0, "along_m": -1.0}], "greater than or equal to 0"),
    ):
        with pytest.raises(ValidationError, match=message):
            Mission.model_validate(_mission_dict(**THREE_SEGMENTS, photos=bad))


def test_a_capture_rides_on_an_event() -> None:
    capture = {"index": 3, "taken_at_s": 1.7e9, "lat": 52.0, "lon": 5.0, "alt_m": 40.0,
               "roll_deg": 0.5, "pitch_deg": -1.0, "yaw_deg": 90.0, "success": True}  # fmt: skip
    event = {"type": "event", "vehicle_id": "v", "t_s": 1.7e9, "level": "info",
             "code": CAMERA_CAPTURED, "text": "photo 4", "capture": capture}  # fmt: skip
    parsed = parse_envelope(_frame(event))
    assert isinstance(parsed.body, Event) and parsed.body.capture is not None
    assert parsed.body.capture.index == 3


def test_flight_style_turn_margin_and_point_speeds() -> None:
    mission = Mission.model_validate(
        _mission_dict(flight_style="stop-free", turn_margin_m=12.5, point_speeds_m_s=[8.0, 2.5])
    )
    assert mission.flight_style.value == "stop-free" and mission.point_speeds_m_s == (8.0, 2.5)
    assert Mission.model_validate(_mission_dict()).flight_style.value == "rest-to-rest"
    for bad, fragment in (
        ({"point_speeds_m_s": [8.0]}, "1 entries but there are 2 turning points"),
        ({"point_speeds_m_s": [8.0, -1.0]}, "point_speeds_m_s"),
        ({"flight_style": "zigzag"}, "flight_style"),
        ({"turn_margin_m": -1.0}, "turn_margin_m"),
    ):
        with pytest.raises(ValidationError, match=fragment):
            Mission.model_validate(_mission_dict(**bad))
