"""Ground station settings from the environment (as docker compose and systemd set them)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from ground_web.settings import GroundSettings


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        ("sitl-1=change-me-sitl-token", {"sitl-1": "change-me-sitl-token"}),
        (
            " a=0123456789abcdef , b=fedcba9876543210 ",
            {"a": "0123456789abcdef", "b": "fedcba9876543210"},
        ),
        ('{"uav1": "0123456789abcdef"}', {"uav1": "0123456789abcdef"}),
        ("", {}),
    ],
)
def test_vehicle_tokens_from_environment(
    monkeypatch: pytest.MonkeyPatch, raw: str, expected: dict[str, str]
) -> None:
    monkeypatch.setenv("FIELD_GROUND_VEHICLE_TOKENS", raw)
    assert GroundSettings().vehicle_tokens == expected


@pytest.mark.parametrize(
    ("raw", "fragment"),
    [("uav1", "id=token"), ("uav1=short", "shorter than 16"), ("{nope", "vehicle_tokens")],
)
def test_bad_vehicle_tokens_are_refused(
    monkeypatch: pytest.MonkeyPatch, raw: str, fragment: str
) -> None:
    monkeypatch.setenv("FIELD_GROUND_VEHICLE_TOKENS", raw)
    with pytest.raises(ValidationError, match=fragment):
        GroundSettings()


def test_other_settings_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FIELD_GROUND_PORT", "9001")
    monkeypatch.setenv("FIELD_GROUND_TILE_URL", "http://tiles.local/{z}/{x}/{y}.png")
    monkeypatch.setenv("FIELD_GROUND_OPERATOR_TOKEN", "x" * 8)
    with pytest.raises(ValidationError, match="operator_token"):
        GroundSettings()
    monkeypatch.setenv("FIELD_GROUND_OPERATOR_TOKEN", "x" * 20)
    settings = GroundSettings()
    assert settings.port == 9001 and settings.tile_url.startswith("http://tiles.local")  # type: ignore[union-attr]


def test_default_start_behaviour_is_the_pilots_unless_set(monkeypatch: pytest.MonkeyPatch) -> None:
    assert GroundSettings().default_start_behaviour.value == "wait_for_pilot"
    monkeypatch.setenv("FIELD_GROUND_DEFAULT_START_BEHAVIOUR", "arm_and_takeoff")
    assert GroundSettings().default_start_behaviour.value == "arm_and_takeoff"
    monkeypatch.setenv("FIELD_GROUND_DEFAULT_START_BEHAVIOUR", "jump")
    with pytest.raises(ValidationError, match="default_start_behaviour"):
        GroundSettings()
