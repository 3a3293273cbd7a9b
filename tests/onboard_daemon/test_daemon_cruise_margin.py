"""The cruise margin end to end with the in-process fake vehicle: the daemon plans under the
mission's v_max by its ``cruise_margin_m_s``; its speed cap is given v_max and holds it less the
tracker's ``tracker_speed_margin_m_s``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from onboard_daemon import control_loop
from onboard_daemon.core.phases import Phase
from onboard_daemon.settings import DaemonSettings, SettingsError, load_settings
from shared.messages import AckResult, FlightStyle
from tests.onboard_daemon.test_daemon_messages import _ack, _mission, running_with_fake

pytestmark = pytest.mark.timeout(120)


async def test_the_plan_cruises_under_v_max_and_the_cap_holds_v_max(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    caps: list[float | None] = []
    real = control_loop.compute_setpoint

    def spy(*args: Any, **kwargs: Any) -> Any:
        caps.append(kwargs.get("speed_max_m_s"))
        return real(*args, **kwargs)

    monkeypatch.setattr(control_loop, "compute_setpoint", spy)
    async with running_with_fake(tmp_path, cruise_margin_m_s=0.05) as (daemon, ground, *_):
        assert daemon.executor.config.cruise_margin_m_s == 0.05
        mission = _mission()  # v_max 3 m/s
        assert (await _ack(ground, mission)).result is AckResult.ACCEPTED
        plan = daemon.executor.plan
        assert plan is not None
        assert plan.limits.v_max_m_s == pytest.approx(2.95) and plan.speed_limit_m_s == 3.0
        await ground.wait_for(lambda: daemon.executor.phase is Phase.DONE, 60)
    held = {c for c in caps if c is not None}
    assert held == {3.0}, held


async def test_the_tracker_speed_margin_setting_reaches_the_tracker(tmp_path: Path) -> None:
    async with running_with_fake(tmp_path, tracker_speed_margin_m_s=0.3) as (daemon, *_):
        assert daemon.loop.config.tracker_gains.speed_margin_m_s == 0.3
    assert DaemonSettings().tracker_speed_margin_m_s == 0.2
    with pytest.raises(SettingsError, match="tracker_speed_margin_m_s"):
        load_settings(tracker_speed_margin_m_s=-0.1)


def test_the_cruise_margin_setting_defaults_and_is_checked() -> None:
    assert DaemonSettings().cruise_margin_m_s == 0.15
    with pytest.raises(SettingsError, match="cruise_margin_m_s"):
        load_settings(cruise_margin_m_s=-0.1)


async def test_a_stop_free_mission_flies_its_path_the_cruise_margin_slower(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The path keeps v_max (the ground station's turns); the reference clock runs at
    # (v_max - margin) / v_max, so the improved tracker cruises the margin under v_max.
    rates: list[tuple[float, float]] = []
    real = control_loop.advance

    def spy(*args: Any, **kwargs: Any) -> Any:
        clock = real(*args, **kwargs)
        rates.append((kwargs["max_rate"], clock.rate))
        return clock

    monkeypatch.setattr(control_loop, "advance", spy)
    async with running_with_fake(tmp_path, cruise_margin_m_s=0.06) as (daemon, ground, *_):
        mission = _mission().model_copy(update={"flight_style": FlightStyle.STOP_FREE})
        assert (await _ack(ground, mission)).result is AckResult.ACCEPTED
        plan = daemon.executor.plan
        assert plan is not None and plan.flight is not None
        assert plan.limits.v_max_m_s == 3.0 and plan.speed_limit_m_s == 3.0
        await ground.wait_for(lambda: daemon.executor.phase is Phase.DONE, 60)
    assert rates and all(cap == pytest.approx(0.98) for cap, _ in rates)
    # From the first tick (rate 1) it slews down, and never goes back over.
    settled = next(i for i, (_, rate) in enumerate(rates) if rate <= 0.98 + 1e-12)
    assert settled <= 3 and max(rate for _, rate in rates[settled:]) <= 0.98 + 1e-12
    assert sum(rate == pytest.approx(0.98) for _, rate in rates) > len(rates) / 2
