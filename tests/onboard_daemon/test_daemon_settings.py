"""Settings: defaults, environment over TOML file, clear errors naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from onboard_daemon.adapters.fake_vehicle import FakeVehicle
from onboard_daemon.core.energy_guard import EnergyPolicy
from onboard_daemon.core.tracker import TrackerGains
from onboard_daemon.daemon import Daemon
from onboard_daemon.settings import DaemonSettings, LinkLossAction, SettingsError, load_settings


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    for key in list(os.environ):
        if key.startswith("FIELD_DAEMON_"):
            monkeypatch.delenv(key)


def test_defaults_match_the_documented_ones() -> None:
    s = DaemonSettings()
    assert s.vehicle_url == "udpin://0.0.0.0:14540"
    assert s.loop_rate_hz == 50.0
    assert s.telemetry_rate_hz == 10.0
    assert s.setpoint_timeout_s == 0.2
    assert s.telemetry_timeout_s == 0.3
    assert s.link_loss_action is LinkLossAction.CONTINUE
    assert s.loop_period_s == pytest.approx(0.02)
    assert s.vehicle_drag_per_s == 0.0
    assert s.vehicle_response_lag_s == 0.1


def test_environment_overrides_the_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    config = tmp_path / "daemon.toml"
    config.write_text(
        'vehicle_id = "from-file"\nloop_rate_hz = 40\nlink_loss_action = "hold"\n'
        f'state_dir = "{tmp_path}"\n'
    )
    monkeypatch.setenv("FIELD_DAEMON_VEHICLE_ID", "from-env")
    s = load_settings(config)
    assert s.vehicle_id == "from-env"
    assert s.loop_rate_hz == 40.0
    assert s.link_loss_action is LinkLossAction.HOLD
    assert s.state_dir == tmp_path


def test_token_is_secret_in_repr(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FIELD_DAEMON_VEHICLE_TOKEN", "s3cret")
    s = load_settings()
    assert s.vehicle_token.get_secret_value() == "s3cret"
    assert "s3cret" not in repr(s)


@pytest.mark.parametrize(
    ("content", "fragment"),
    [
        ("loop_rate_hz = 5\n", "loop_rate_hz"),
        ("vehicle_drag_per_s = -0.1\n", "vehicle_drag_per_s"),
        ("vehicle_response_lag_s = 3\n", "vehicle_response_lag_s"),
        ('ground_url = "http://x"\n', "ground_url"),
        ('vehicle_url = "com1"\n', "vehicle_url"),
        ("no_such_setting = 1\n", "no_such_setting"),
        ("reconnect_initial_s = 20\nreconnect_max_s = 1\n", "reconnect_max_s"),
    ],
)
def test_bad_values_name_the_field(tmp_path: Path, content: str, fragment: str) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(content)
    with pytest.raises(SettingsError, match=fragment) as info:
        load_settings(config)
    assert str(config) in str(info.value)


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(SettingsError, match="cannot read config file"):
        load_settings(tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("loop_rate_hz = = 3")
    with pytest.raises(SettingsError, match="not valid TOML"):
        load_settings(broken)


def test_the_energy_guard_settings_reach_its_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    assert DaemonSettings().energy_policy() == EnergyPolicy(0.7, 0.02, 2.0)  # PX4's land speed
    monkeypatch.setenv("FIELD_DAEMON_LAND_SPEED_M_S", "1.2")
    policy = load_settings(energy_margin_fraction=0.05, energy_confirm_s=3.0).energy_policy()
    assert policy == EnergyPolicy(descent_m_s=1.2, margin_fraction=0.05, confirm_s=3.0)
    with pytest.raises(SettingsError, match="land_speed_m_s"):
        load_settings(land_speed_m_s=0.0)


def test_the_camera_settings_reach_the_executor(tmp_path: Path) -> None:
    settings = load_settings(
        camera_timeout_s=3.5, camera_trigger_lead_s=0.05, state_dir=tmp_path / "state"
    )
    config = Daemon(settings, FakeVehicle()).executor.config
    assert (config.camera_timeout_s, config.photo_lead_s) == (3.5, 0.05)
    assert DaemonSettings().camera_timeout_s == 2.0
    with pytest.raises(SettingsError, match="camera_timeout_s"):
        load_settings(camera_timeout_s=0.0)


def test_the_tracker_gains_default_to_the_tracker_s_and_reach_the_control_loop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    defaults = TrackerGains()
    s = DaemonSettings()
    assert (s.tracker_kp_per_s2, s.tracker_kv_per_s, s.tracker_observer_rad_s) == (
        defaults.kp_per_s2,
        defaults.kv_per_s,
        defaults.observer_rad_s,
    )
    monkeypatch.setenv("FIELD_DAEMON_TRACKER_KP_PER_S2", "2.5")
    monkeypatch.setenv("FIELD_DAEMON_TRACKER_OBSERVER_RAD_S", "4")
    settings = load_settings(
        vehicle_drag_per_s=0.2, tracker_kv_per_s=3.5, state_dir=tmp_path / "state"
    )
    gains = Daemon(settings, FakeVehicle()).loop.config.tracker_gains
    assert (gains.kp_per_s2, gains.kv_per_s, gains.observer_rad_s) == (2.5, 3.5, 4.0)
    assert gains.drag_per_s == 0.2
    with pytest.raises(SettingsError, match="tracker_kp_per_s2"):
        load_settings(tracker_kp_per_s2=0.0)
