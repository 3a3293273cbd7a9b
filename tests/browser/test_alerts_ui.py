"""The alert area: raised by the station's own checks while a vehicle flies, unmissable in every
view and at every screen size, acknowledged by the operator, kept in the flight record."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import ALL_SCREENS, GroundServer
from tests.browser.helpers import fits_screen, open_fence, vehicle_over_field

pytestmark = pytest.mark.browser


@ALL_SCREENS
def test_a_low_battery_is_an_alert_until_acknowledged_and_stays_in_the_flight_record(
    ground: GroundServer, page: Page, one_field_geojson: Path, viewport: tuple[int, int]
) -> None:
    open_fence(page, ground, one_field_geojson)
    alerts = page.get_by_role("region", name="Alerts")
    expect(alerts).to_be_hidden()  # nothing to see: no empty banner
    # 0.9 -> below 0.3 after 6 s of coverage, below 0.15 after 7.5 s.
    drain = ("--battery-drain", "0.1")
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=3.0, extra_args=drain):
        page.get_by_role("button", name="Send to vehicle").click()
        page.get_by_role("dialog", name="Send mission").get_by_role(
            "button", name="Send mission"
        ).click()
        # Raised as a warning, escalated to critical, one alert all along.
        battery = alerts.get_by_role("listitem").filter(has_text="battery at")
        expect(battery).to_have_count(1, timeout=20_000)
        expect(battery.locator(".alert-level")).to_have_text("Critical", timeout=20_000)
        expect(battery).to_have_count(1)
        expect(page).to_have_title(re.compile(r"^\(1\) "))
        assert fits_screen(page, viewport)
        # It is above every view, not only the Fly view.
        page.get_by_role("tab", name="Plan").click()
        expect(battery).to_be_visible()
        battery.get_by_role("button", name=re.compile("^Acknowledge")).click()
        # Acknowledged, but the battery is still low: listed, no longer counted.
        expect(battery).to_contain_text("acknowledged, still active")
        expect(battery.get_by_role("button")).to_have_count(0)
        expect(page).not_to_have_title(re.compile(r"^\("))
        page.get_by_role("tab", name="Flights").click()
        page.get_by_role("list", name="Flights").get_by_role("button").first.click()
        record = page.get_by_role("list", name="Alerts of the flight")
        expect(record).to_contain_text("Critical: battery at")
        expect(record).to_contain_text("acknowledged")
        assert fits_screen(page, viewport)
