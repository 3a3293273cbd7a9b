"""Freshness of requests: lifetimes under clock skew, and the bounded record of accepted ones."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from onboard_daemon.core.freshness import (
    MAX_SEEN_COMMANDS,
    FreshnessLimits,
    SeenRequests,
    staleness,
)
from onboard_daemon.core.persist import PersistError
from shared.messages import STOP_COMMANDS, AckResult, Command, CommandKind, Mission
from shared.messages import MissionLimits as Limits
from tests.support.bodies import short_mission

LIMITS = FreshnessLimits(max_clock_skew_s=2.0, max_age_s=60.0)


def _mission(mission_id: str = "m1", version: int = 1) -> Mission:
    limits = Limits(v_max_m_s=3.0, a_max_m_s2=1.0)
    return short_mission(version, mission_id, altitude_m=10.0, limits=limits, issued_at_s=1000.0)


@given(
    issued=st.floats(0.0, 1e4),
    lifetime=st.floats(0.01, 1e3),
    now=st.floats(0.0, 2e4),
    kind=st.sampled_from(list(CommandKind)),
)
def test_nothing_outside_its_lifetime_plus_skew_is_accepted(
    issued: float, lifetime: float, now: float, kind: CommandKind
) -> None:
    limits = (
        None if kind is not CommandKind.CHANGE_LIMITS else Limits(v_max_m_s=1.0, a_max_m_s2=1.0)
    )
    body = Command(command_id="c", kind=kind, limits=limits, issued_at_s=issued,
                   expires_at_s=issued + lifetime)  # fmt: skip
    if staleness(body, now, LIMITS) is None:
        skew = LIMITS.max_clock_skew_s
        assert issued - skew <= now <= issued + lifetime + skew
        assert now - issued <= LIMITS.max_age_s + skew


def test_reasons_name_the_request_and_the_cause() -> None:
    mission = _mission()
    assert staleness(mission, 1010.0, LIMITS) is None
    assert staleness(mission, 1022.0, LIMITS) is None  # within the allowed skew
    assert "mission m1 v1 expired 3.0 s ago" in (staleness(mission, 1023.0, LIMITS) or "")
    assert "differ by more than 2 s" in (staleness(mission, 997.0, LIMITS) or "")
    undated = mission.model_copy(update={"issued_at_s": None, "expires_at_s": None})
    assert "no lifetime" in (staleness(undated, 0.0, LIMITS) or "")
    for kind in STOP_COMMANDS:
        assert staleness(Command(command_id="s", kind=kind), 0.0, LIMITS) is None


def test_lifetime_fields_come_together_and_in_order() -> None:
    with pytest.raises(ValueError, match="together"):
        Command(command_id="c", kind=CommandKind.ABORT, issued_at_s=1.0)
    with pytest.raises(ValueError, match="not after"):
        Command(command_id="c", kind=CommandKind.ABORT, issued_at_s=2.0, expires_at_s=1.0)


def test_seen_requests_answer_repeats_and_survive_a_round_trip() -> None:
    seen = SeenRequests()
    v1, v2 = _mission(version=1), _mission(version=2)
    assert seen.check(v1, None) is None
    seen.record(v2)
    refused = seen.check(v1, None)
    assert refused is not None and refused.result is AckResult.REFUSED
    assert "older than version 2" in (refused.error or "")
    assert seen.check(v2, ("m1", 2)) is None  # the executor answers for what it holds
    again = seen.check(v2, None)
    assert again is not None and "not flown again" in (again.error or "")
    assert seen.check(_mission(version=3), None) is None
    for i in range(MAX_SEEN_COMMANDS + 5):
        seen.record(Command(command_id=f"c{i}", kind=CommandKind.PAUSE))
    restored = SeenRequests.from_dict(seen.to_dict())
    assert len(restored) == 1 + MAX_SEEN_COMMANDS
    assert (
        restored.check(Command(command_id="c0", kind=CommandKind.PAUSE), None) is None
    )  # forgotten
    dup = restored.check(Command(command_id=f"c{MAX_SEEN_COMMANDS}", kind=CommandKind.PAUSE), None)
    assert dup is not None and dup.result is AckResult.DUPLICATE
    assert restored.check(v1, None) is not None


@pytest.mark.parametrize(
    "raw",
    [
        {},
        {"format": 1, "missions": {}, "commands": []},
        {"format": 1, "missions": [["m", True]], "commands": []},
        {"format": 1, "missions": [], "commands": [3]},
    ],
)
def test_bad_stored_records_are_refused_by_name(raw: dict[str, object]) -> None:
    with pytest.raises(PersistError, match="seen"):
        SeenRequests.from_dict(raw)
