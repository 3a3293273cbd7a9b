"""Alert rules: the station's checks, raising, escalation, clearing, acknowledgement."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ground_web.alerts import (
    CONDITION_CODES,
    SILENCE_CODES,
    Alert,
    AlertBook,
    AlertError,
    AlertLevel,
    AlertLimits,
    Condition,
    FieldArea,
    silence_condition,
    telemetry_conditions,
)
from shared.geo import GeoPoint

FIELD = FieldArea.around([GeoPoint(52.0, 5.0), GeoPoint(52.001, 5.001)])


def _frame(**fields: Any) -> dict[str, Any]:
    frame: dict[str, Any] = {
        "lat": 52.0005,
        "lon": 5.0005,
        "phase": "coverage",
        "in_air": True,
        "velocity_ned_m_s": [3.0, 0.0, 0.0],
        "tracking_error_m": 0.3,
        "battery_fraction": 0.8,
        "eta_s": 120.0,
    }
    return {**frame, **fields}


def _codes(frame: dict[str, Any], **kw: Any) -> dict[str, str]:
    found = telemetry_conditions(frame, AlertLimits(), v_max_m_s=5.0, field=FIELD, **kw)
    return {c.code: c.level.value for c in found}


def test_a_normal_frame_raises_nothing() -> None:
    assert _codes(_frame()) == {}


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ({"tracking_error_m": 5.1}, {"tracking_error": "warning"}),
        ({"tracking_error_m": 15.1}, {"tracking_error": "critical"}),
        # Tracking is judged on the planned path only: not during take-off or on the ground.
        ({"tracking_error_m": 50.0, "phase": "taking_off"}, {}),
        ({"velocity_ned_m_s": [5.0, 4.0, 0.0]}, {"over_speed": "warning"}),
        ({"velocity_ned_m_s": [5.9, 0.0, -3.0]}, {}),  # 1 m/s margin; the climb does not count
        ({"battery_fraction": 0.29}, {"low_battery": "warning"}),
        ({"battery_fraction": 0.1}, {"low_battery": "critical"}),
        ({"eta_s": 4.0e9}, {"eta_implausible": "warning"}),
        ({"lat": 0.0, "lon": -75.0}, {"far_from_field": "critical"}),
        ({"lat": 0.0, "lon": -75.0, "in_air": False}, {"far_from_field": "warning"}),
    ],
)
def test_each_check_raises_its_condition_at_its_threshold(
    fields: dict[str, Any], expected: dict[str, str]
) -> None:
    assert _codes(_frame(**fields)) == expected


def test_the_texts_say_what_is_wrong_in_the_operators_units() -> None:
    frame = _frame(lat=0.0, lon=-75.0, eta_s=3.6e9, battery_fraction=0.12)
    texts = {
        c.code: c.text
        for c in telemetry_conditions(frame, AlertLimits(), v_max_m_s=5.0, field=FIELD)
    }
    # 52 N 5 E to the equator at 75 W, along the ellipsoid: 9,323.6 km.
    assert texts["far_from_field"] == "the vehicle is 9,323.6 km from its field"
    assert texts["eta_implausible"].startswith("estimated time to finish 1,000,000 h")
    assert texts["low_battery"] == "battery at 12 %"


def test_no_mission_means_no_speed_or_field_check() -> None:
    frame = _frame(velocity_ned_m_s=[30.0, 0.0, 0.0], lat=0.0, lon=0.0)
    assert telemetry_conditions(frame, AlertLimits(), v_max_m_s=None, field=None) == []


def test_silence_is_critical_only_while_flying() -> None:
    limits = AlertLimits(silent_s=5.0)
    assert silence_condition(4.9, in_air=True, connected=True, limits=limits) == []
    (silent,) = silence_condition(5.1, in_air=True, connected=True, limits=limits)
    assert silent.level is AlertLevel.CRITICAL
    (down,) = silence_condition(0.0, in_air=True, connected=False, limits=limits)
    assert down.text == "the link is down while the vehicle flies"
    assert silence_condition(60.0, in_air=False, connected=False, limits=limits) == []


def test_limits_must_be_finite_and_not_negative() -> None:
    with pytest.raises(ValueError, match="tracking_error_m=nan"):
        AlertLimits(tracking_error_m=float("nan"))


LOW = Condition("low_battery", AlertLevel.WARNING, "battery at 25 %")
VERY_LOW = Condition("low_battery", AlertLevel.CRITICAL, "battery at 12 %")


def _observe(book: AlertBook, t_s: float, *conditions: Condition) -> list[str]:
    changed = book.observe(t_s, conditions, CONDITION_CODES, flight_id="f-1")
    return [f"{a.code}:{a.state}:{a.level.value}" for a in changed]


def test_a_condition_is_one_alert_while_it_lasts_and_clears_after_a_pause() -> None:
    book = AlertBook("uav1", limits=AlertLimits(clear_after_s=3.0))
    assert _observe(book, 0.0, LOW) == ["low_battery:active:warning"]
    assert _observe(book, 1.0, LOW) == []
    assert _observe(book, 3.5) == []  # absent 2.5 s: not cleared yet (no flicker)
    assert _observe(book, 4.5, LOW) == []  # back: still the same alert
    assert _observe(book, 7.4) == []
    assert _observe(book, 7.5) == ["low_battery:cleared:warning"]
    # Cleared but not acknowledged: still shown, so nothing that happened is missed.
    (shown,) = book.shown()
    assert shown.state == "cleared" and shown.cleared_s == 7.5
    assert [a.state for a in book.ack(shown.id, 8.0)] == ["closed"]
    assert book.shown() == []
    # The condition comes back: a new alert.
    assert _observe(book, 9.0, LOW) == ["low_battery:active:warning"]
    assert len({a.id for a in book.shown()} | {shown.id}) == 2


def test_escalation_raises_the_level_and_asks_for_a_new_acknowledgement() -> None:
    book = AlertBook("uav1")
    _observe(book, 0.0, LOW)
    (alert,) = book.shown()
    book.ack(alert.id, 1.0)
    assert book.shown()[0].state == "acknowledged" and book.unacknowledged() == 0
    assert _observe(book, 2.0, VERY_LOW) == ["low_battery:active:critical"]
    (worse,) = book.shown()
    assert worse.id == alert.id and worse.text == "battery at 12 %" and worse.acked_s is None
    # A level going back down does not un-escalate what the operator must see.
    assert _observe(book, 3.0, LOW) == []
    assert book.shown()[0].level is AlertLevel.CRITICAL


def test_an_event_counts_up_until_acknowledged_then_raises_anew() -> None:
    book = AlertBook("uav1")
    first = book.event(0.0, "failsafe.link", AlertLevel.WARNING, "link lost", source="vehicle",
                       flight_id="f-1")  # fmt: skip
    assert first.state == "cleared" and first.count == 1
    again = book.event(5.0, "failsafe.link", AlertLevel.CRITICAL, "link lost again",
                       source="vehicle", flight_id="f-1")  # fmt: skip
    assert (again.id, again.count, again.level) == (first.id, 2, AlertLevel.CRITICAL)
    book.ack("all", 6.0)
    assert book.shown() == []
    third = book.event(9.0, "failsafe.link", AlertLevel.WARNING, "link lost", source="vehicle",
                       flight_id="f-1")  # fmt: skip
    assert third.id != first.id and third.count == 1


def test_critical_alerts_come_first_then_the_newest() -> None:
    book = AlertBook("uav1")
    book.event(0.0, "a", AlertLevel.WARNING, "old warning", source="vehicle", flight_id=None)
    book.event(1.0, "b", AlertLevel.CRITICAL, "critical", source="vehicle", flight_id=None)
    book.event(2.0, "c", AlertLevel.WARNING, "new warning", source="vehicle", flight_id=None)
    assert [a.text for a in book.shown()] == ["critical", "new warning", "old warning"]


def test_acknowledging_an_unknown_alert_says_so_and_changes_nothing() -> None:
    book = AlertBook("uav1")
    _observe(book, 0.0, LOW)
    with pytest.raises(AlertError, match="vehicle 'uav1' has no alert 'a99'"):
        book.ack("a99", 1.0)
    assert book.shown()[0].acked_s is None
    assert book.ack("all", 1.0)[0].acked_s == 1.0 and book.ack("all", 2.0) == []


def test_the_silence_check_and_the_telemetry_checks_do_not_clear_each_other() -> None:
    book = AlertBook("uav1", limits=AlertLimits(clear_after_s=0.0))
    silent = Condition("link_silent", AlertLevel.CRITICAL, "no telemetry for 6 s")
    book.observe(0.0, [silent], SILENCE_CODES, flight_id=None)
    book.observe(1.0, [], CONDITION_CODES, flight_id=None)
    assert [a.state for a in book.shown()] == ["active"]
    book.observe(2.0, [], SILENCE_CODES, flight_id=None)
    assert [a.state for a in book.shown()] == ["cleared"]


def test_alerts_survive_a_restart_of_the_station_through_their_stored_view() -> None:
    book = AlertBook("uav1", id_prefix="x-")
    _observe(book, 0.0, LOW)
    stored = [a.view() for a in book.shown()]
    again = AlertBook("uav1", id_prefix="y-", kept=[Alert.from_view(v) for v in stored])
    assert [a.view() for a in again.shown()] == stored
    assert _observe(again, 1.0, LOW) == []  # the same alert goes on
    assert _observe(again, 10.0) == ["low_battery:cleared:warning"]
    assert _observe(again, 11.0, LOW)[0].startswith("low_battery:active")
    assert again.shown()[0].id.startswith("y-")


_CONDITIONS = st.sampled_from(
    [
        LOW,
        VERY_LOW,
        Condition("tracking_error", AlertLevel.WARNING, "6 m"),
        Condition("over_speed", AlertLevel.WARNING, "7 m/s"),
    ]
)


@given(st.lists(st.tuples(st.sets(_CONDITIONS, max_size=3), st.booleans()), max_size=30))
def test_one_open_alert_per_condition_and_an_unacknowledged_one_always_shown(
    steps: list[tuple[set[Condition], bool]],
) -> None:
    book = AlertBook("uav1", limits=AlertLimits(clear_after_s=2.0))
    for i, (conditions, ack) in enumerate(steps):
        by_code = {c.code: c for c in sorted(conditions, key=lambda c: c.level.rank)}
        book.observe(float(i), by_code.values(), CONDITION_CODES, flight_id=None)
        if ack:
            book.ack("all", float(i))
        shown = book.shown()
        open_codes = [a.code for a in shown if a.cleared_s is None]
        assert len(open_codes) == len(set(open_codes))
        assert set(by_code) <= set(open_codes)
        assert all(a.shown for a in shown)
        assert book.unacknowledged() == sum(1 for a in shown if a.acked_s is None)
