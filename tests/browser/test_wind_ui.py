"""The wind readout of the Fly view, against a scripted vehicle that reports a wind estimate."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from playwright.sync_api import Locator, Page, expect

from tests.browser.conftest import VIEWPORTS, GroundServer
from tests.browser.helpers import (
    expect_status,
    fits_screen,
    open_fence,
    table_value,
    vehicle_over_field,
)

pytestmark = pytest.mark.browser


def _wind_value(page: Page) -> Locator:
    dt = page.locator("#vehicle-status dt", has_text=re.compile("^Wind$"))
    return dt.locator("xpath=following-sibling::dd[1]")


@pytest.mark.parametrize(
    "viewport", [VIEWPORTS["laptop"], VIEWPORTS["phone"]], ids=["laptop", "phone"], indirect=True
)
def test_the_fly_and_flights_views_show_the_vehicles_wind_estimate(
    ground: GroundServer, page: Page, one_field_geojson: Path, viewport: tuple[int, int]
) -> None:
    open_fence(page, ground, one_field_geojson)
    # 2.2 m/s north and 2.2 m/s east: the air moves to the north-east, from the south-west.
    wind = ("--wind", "2.2,2.2")
    with vehicle_over_field(page, ground, one_field_geojson, extra_args=wind):
        page.get_by_role("tab", name="Fly").click()
        expect_status(page, "Link", "^online")
        expect_status(page, "Wind", "^—$")  # not flying: the vehicle has no estimate
        value = _wind_value(page)
        expect(value.locator("span")).to_have_attribute(
            "title", re.compile(r"vehicle's estimate of the wind, from its tracking")
        )

        page.get_by_role("tab", name="Plan").click()
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        page.get_by_role("button", name="Send to vehicle").click()
        dialog = page.get_by_role("dialog", name="Send mission")
        dialog.get_by_role("button", name="Send mission").click()
        expect(page.get_by_role("tab", name="Fly")).to_have_attribute("aria-selected", "true")

        expect_status(page, "Wind", r"^3\.1 m/s from 225° \(SW\)$")
        expect(value.locator("span")).to_have_attribute("title", re.compile("estimate"))
        # The longer readout still fits the screen, on a phone too.
        assert fits_screen(page, viewport)

        # The Flights view sums the flight's wind up: the same steady wind, mean and top.
        page.get_by_role("tab", name="Flights").click()
        page.get_by_role("list", name="Flights").get_by_role("button").first.click()
        stats = page.get_by_role("table", name="Flight statistics")
        expect(stats.get_by_role("rowheader", name="Mean wind", exact=True)).to_be_visible()
        assert table_value(page, "Flight statistics", "Mean wind") == "3.1 m/s from 225° (SW)"
        assert table_value(page, "Flight statistics", "Max wind") == "3.1 m/s"
        with ground.client() as client:
            (flight,) = client.get("/api/flights").json()
            detail = client.get(f"/api/flights/{flight['id']}").json()["stats"]
        assert detail["wind_samples"] > 0
        assert detail["wind_from_deg"] == pytest.approx(225.0)
        assert detail["wind_mean_m_s"] == pytest.approx(3.11, abs=0.01)
        assert fits_screen(page, viewport)
