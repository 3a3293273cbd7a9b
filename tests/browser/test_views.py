"""Each view with a vehicle in flight, at the three screen sizes: nothing wider than the screen,
the map and the view's own controls on show. With ``UPDATE_SCREENSHOTS=1`` the laptop-size run
writes the README's screenshots (``docs/screenshots/{plan,fly,flights}.png``)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import ALL_SCREENS, ROOT, VIEWPORTS, GroundServer
from tests.browser.helpers import (
    TRAIL_RGB,
    expect_status,
    fits_screen,
    map_box,
    open_fence,
    table_value,
    vehicle_over_field,
    wait_for_pixels,
)

pytestmark = pytest.mark.browser

DOCS = ROOT / "docs" / "screenshots"
UPDATE = os.environ.get("UPDATE_SCREENSHOTS") == "1"


def _fits(page: Page, viewport: tuple[int, int]) -> None:
    """Nothing is wider than the screen, and the map is a map, not a strip."""
    assert fits_screen(page, viewport)
    box = map_box(page)
    assert box["height"] >= 200 and box["width"] >= 0.5 * min(viewport[0], 800)


def _shot(page: Page, name: str, viewport: tuple[int, int]) -> None:
    if UPDATE and viewport == VIEWPORTS["laptop"]:
        DOCS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(DOCS / f"{name}.png"))


@ALL_SCREENS
def test_each_view_fits_the_screen_with_a_vehicle_in_flight(
    ground: GroundServer, page: Page, one_field_geojson: Path, viewport: tuple[int, int]
) -> None:
    open_fence(page, ground, one_field_geojson)
    # A wind from the south-east (the air moves 1.5 m/s north, 2 m/s west), as the daemon reports.
    wind = ("--wind", "1.5,-2.0")
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=20.0, extra_args=wind):
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        # The scripted vehicle flies at 20 m/s: a plan that allows it raises no over-speed alert.
        time_at_8 = table_value(page, "Plan metrics", "Flight time")
        page.get_by_label("Speed (m/s)", exact=True).fill("20")
        time_cell = (
            page.get_by_role("table", name="Plan metrics")
            .get_by_role("rowheader", name="Flight time", exact=True)
            .locator("xpath=following-sibling::td[1]")
        )
        expect(time_cell).not_to_have_text(time_at_8)
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        _fits(page, viewport)
        _shot(page, "plan", viewport)

        send = page.get_by_role("button", name="Send to vehicle")
        send.click()
        dialog = page.get_by_role("dialog", name="Send mission")
        dialog.get_by_role("button", name="Send mission").click()
        expect_status(page, "Flying", "^v1$")
        page.wait_for_function("() => document.getElementById('vehicle-progress').value > 0.05")
        # The ground covered so far is drawn, and said to a screen reader.
        expect(page.get_by_role("img", name=re.compile("^Map"))).to_have_attribute(
            "aria-label", re.compile(r"covered: [1-9]\d* of \d+ lines")
        )
        assert wait_for_pixels(page, TRAIL_RGB, 40) >= 40
        expect(page.get_by_role("button", name="Abort", exact=True)).to_be_visible()
        expect(page.get_by_role("region", name="Alerts")).to_be_hidden()
        _fits(page, viewport)
        _shot(page, "fly", viewport)

        page.get_by_role("button", name="Abort", exact=True).click()
        page.get_by_role("dialog", name="Abort mission").get_by_role(
            "button", name="Abort mission"
        ).click()
        expect(page.locator("#command-state")).to_have_text("abort accepted by uav1.")
        page.get_by_role("tab", name="Flights").click()
        page.get_by_role("list", name="Flights").get_by_role("button").first.click()
        expect(page.get_by_role("table", name="Flight statistics")).to_be_visible()
        # Aborted after a few per cent: no working rate is claimed for the whole field.
        assert table_value(page, "Flight statistics", "Working rate") == "—"
        assert table_value(page, "Flight statistics", "Mean wind") == "2.5 m/s from 127° (SE)"
        assert wait_for_pixels(page, TRAIL_RGB, 40) >= 40
        _fits(page, viewport)
        _shot(page, "flights", viewport)
