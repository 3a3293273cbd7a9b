"""The MAVSDK adapter keeps the GNSS receiver's ground speed, with a 3D fix only."""

from __future__ import annotations

import math
from types import SimpleNamespace

from mavsdk.asyncio.plugins.telemetry import FixType

from onboard_daemon.adapters.mavsdk_vehicle import MavsdkVehicle


async def test_the_receiver_speed_is_kept_with_a_3d_fix_and_dropped_without() -> None:
    vehicle = MavsdkVehicle("udpin://0.0.0.0:14540")
    try:
        # No fix reported yet: a speed is not trusted.
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=5.2))
        assert vehicle.telemetry.snapshot().gnss_speed_m_s is None
        vehicle._on_gps_info(SimpleNamespace(fix_type=FixType.RTK_FIXED))
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=5.2))
        tel = vehicle.telemetry.snapshot()
        assert tel.gnss_speed_m_s == 5.2 and tel.gnss_t_s is not None
        # Garbage and a lost fix both clear it, so the speed cap falls back to the estimate.
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=math.nan))
        assert vehicle.telemetry.snapshot().gnss_speed_m_s is None
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=5.1))
        vehicle._on_gps_info(SimpleNamespace(fix_type=FixType.NO_FIX))
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=5.1))
        assert vehicle.telemetry.snapshot().gnss_speed_m_s is None
        vehicle._on_gps_info(SimpleNamespace(fix_type=None))  # garbage: no fix
        vehicle._on_raw_gps(SimpleNamespace(velocity_m_s=5.1))
        assert vehicle.telemetry.snapshot().gnss_speed_m_s is None
    finally:
        await vehicle.close()
