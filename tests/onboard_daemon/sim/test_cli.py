"""Command-line flags of ``python -m onboard_daemon.sim`` turn into the right configuration."""

from __future__ import annotations

import pytest

from onboard_daemon.sim.__main__ import build_parser, config_from_args
from onboard_daemon.sim.airframes import AIRFRAMES
from onboard_daemon.sim.battery import BatteryParams
from onboard_daemon.sim.sensors import SensorParams
from onboard_daemon.sim.vehicle import SimConfig
from onboard_daemon.sim.wind import KNOT_M_S


def config(*argv: str) -> SimConfig:
    return config_from_args(build_parser().parse_args(list(argv)))


def test_defaults_are_the_paper_airframe_at_px4_sitl_home() -> None:
    c = config()
    assert c.vehicle.thrust_weight == 1.61
    assert c.vehicle.hover_thrust_error == 0.01
    assert c.dt_s == pytest.approx(1.0 / 250.0)
    assert (c.home.lat_deg, c.home.lon_deg) == (47.397742, 8.545594)
    assert c.wind.speed_m_s == 0.0 and c.wind.w20_m_s == 0.0
    assert c.sensors == SensorParams()


def test_wind_flags_combine_beaufort_turbulence_and_speed() -> None:
    c = config("--beaufort", "5", "--wind-from-deg", "200")
    assert 8.0 <= c.wind.speed_m_s <= 10.7 and c.wind.from_deg == 200.0
    c = config("--beaufort", "5", "--wind-m-s", "7", "--turbulence", "moderate")
    assert c.wind.speed_m_s == 7.0
    assert c.wind.w20_m_s == pytest.approx(30.0 * KNOT_M_S)


def test_sensor_and_vehicle_flags() -> None:
    c = config("--no-sensor-noise", "--thrust-weight", "2.0", "--seed", "9", "--home", "52,5,12")
    assert c.sensors == SensorParams.noiseless()
    assert c.vehicle.thrust_weight == 2.0 and c.seed == 9
    assert c.home.alt_m == 12.0
    c = config("--position-noise-m", "0.1", "--position-bias-m", "1.5", "--system-id", "3")
    assert c.sensors.position_noise_m == 0.1 and c.sensors.bias_horizontal_m == 1.5
    assert c.system_id == 3


def test_gnss_presets_and_overrides() -> None:
    assert config().sensors == SensorParams()
    rtk = config("--gnss", "rtk").sensors
    assert rtk.bias_horizontal_m == 0.02 and rtk.position_noise_m == 0.01
    assert rtk.bias_horizontal_m < SensorParams().bias_horizontal_m / 10
    assert config("--gnss", "rtk", "--position-bias-m", "0.05").sensors.bias_horizontal_m == 0.05


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--rate-hz", "5"], "--rate-hz 5.0"),
        (["--speed", "100"], "--speed 100.0"),
        (["--system-id", "0"], "--system-id 0"),
        (["--position-noise-m", "-1"], "--position-noise-m -1.0"),
        (["--battery-ah", "0"], "--battery-ah 0.0"),
    ],
)
def test_out_of_range_flags_name_the_flag_and_value(argv: list[str], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        config(*argv)


def test_battery_capacity() -> None:
    assert config().battery == BatteryParams()
    assert config("--battery-ah", "20").battery.capacity_ah == 20.0


def test_airframe_presets_and_overrides() -> None:
    assert config().vehicle == AIRFRAMES["light"]
    c = config("--airframe", "px4-sih")
    assert c.vehicle == AIRFRAMES["px4-sih"]
    assert c.vehicle.drag_linear_1_s == pytest.approx(1.0, abs=0.05)
    assert c.vehicle.latency_s > 0.05
    c = config("--airframe", "px4-sih", "--tau-s", "0.3")
    assert c.vehicle.tau_s == 0.3 and c.vehicle.latency_s == AIRFRAMES["px4-sih"].latency_s
