"""An operator's first minutes, as ``demo`` leaves the station: in Chromium, at three screen sizes."""

from __future__ import annotations

import json
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import ALL_SCREENS, FIELDS, GroundServer, served
from tests.browser.helpers import (
    confirm,
    expect_status,
    fits_screen,
    login,
    map_box,
    metric,
    open_fence,
    upload_fence,
    vehicle_over_field,
)

pytestmark = pytest.mark.browser


@pytest.fixture
def demo_ground(tmp_path: Path) -> Iterator[GroundServer]:
    """A station set up as ``demo`` sets it up: its vehicle has no pilot to take off."""
    with served(
        tmp_path, extra_env={"FIELD_GROUND_DEFAULT_START_BEHAVIOUR": "arm_and_takeoff"}
    ) as server:
        yield server


def _preload(ground: GroundServer) -> dict[str, Any]:
    """What ``demo`` does before it prints the URL: a real field and a plan over it."""
    with ground.client() as client, (FIELDS / "fiboa_cli.geojson").open("rb") as fh:
        fence = client.post(
            "/api/fences",
            files={"file": ("fiboa_cli.geojson", fh)},
            data={"feature": "fiboa_at_97"},
        ).json()
        body = {
            "fence_id": fence["id"],
            "width_m": 12,
            "bearing_deg": "auto",
            "v_max_m_s": 6,
            "a_max_m_s2": 3,
            "altitude_m": 15,
        }
        plan: dict[str, Any] = client.post("/api/plans", json=body).json()
        return plan


def _in_view(page: Page, selector: str) -> bool:
    """Whether the element is wholly inside the viewport as the page stands (nothing scrolled)."""
    return bool(
        page.evaluate(
            """(sel) => {
                const r = document.querySelector(sel).getBoundingClientRect();
                return r.width > 0 && r.top >= 0 && r.left >= 0 &&
                    r.bottom <= innerHeight && r.right <= innerWidth;
            }""",
            selector,
        )
    )


@ALL_SCREENS
def test_the_demos_plan_is_on_show_with_its_parameters(
    demo_ground: GroundServer, page: Page, viewport: tuple[int, int]
) -> None:
    plan = _preload(demo_ground)
    login(page, demo_ground)
    expect(page.locator("#plan-state")).to_contain_text(f"Stored plan {plan['id']}")
    expect(page.get_by_label("Fence summary")).to_contain_text("fiboa_at_97")
    for label, value in (("Width (m)", "12"), ("Speed (m/s)", "6"), ("Altitude (m)", "15")):
        expect(page.get_by_label(label, exact=True)).to_have_value(value)
    assert metric(page, "Lines") == str(plan["metrics"]["lines"])
    # The simulated vehicle has no pilot: the demo's station starts missions by arming.
    expect(page.get_by_label("At start")).to_have_value("arm_and_takeoff")
    # Sending is in sight without scrolling, and nothing is wider than the screen.
    width, height = viewport
    assert page.evaluate("document.querySelector('.sidebar').scrollTop") == 0
    assert _in_view(page, "#send-button")
    assert fits_screen(page, viewport)
    assert _in_view(page, "#token-button")
    box = map_box(page)
    assert box["height"] >= min(220, 0.25 * height)
    assert box["width"] >= 0.6 * width if width < 640 else box["width"] >= 0.5 * width


def test_a_real_station_waits_for_the_pilot_and_opens_empty(
    ground: GroundServer, page: Page
) -> None:
    login(page, ground)
    expect(page.get_by_label("At start")).to_have_value("wait_for_pilot")
    expect(page.locator("#plan-state")).to_have_text("Load or draw a fence to plan.")


def test_send_asks_first_and_a_waiting_vehicle_takes_off_when_asked(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    with vehicle_over_field(page, ground, one_field_geojson, waits_for_pilot=True):
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        send = page.get_by_role("button", name="Send to vehicle")
        expect(send).to_be_enabled()

        # Cancel sends nothing.
        send.click()
        text = confirm(page, "Send mission", "Cancel")
        assert "to uav1?" in text and "waits for the pilot" in text and "holds position" in text
        with ground.client() as client:
            assert client.get("/api/vehicles/uav1").json()["mission"] is None

        send.click()
        confirm(page, "Send mission", "Send mission")
        expect_status(page, "Phase", "^waiting_for_pilot$")

        # No pilot comes: send again, arming this time. The waiting mission is aborted first.
        page.get_by_role("tab", name="Plan").click()
        page.get_by_label("At start").select_option("arm_and_takeoff")
        send.click()
        text = confirm(page, "Send mission", "Abort and send")
        assert "arms and takes off by itself" in text
        assert re.search(r"uav1 is waiting for a pilot under mission \S+ v1", text), text
        expect(page.locator("#send-state")).to_have_text(
            re.compile(r"^Mission \S+ v1 acknowledged by uav1\.$")
        )
        expect_status(page, "Phase", "^coverage$")
        with ground.client() as client:
            flights = client.get("/api/flights").json()
        assert len(flights) == 2  # the aborted wait and the flight asked for


def test_results_and_follow_do_not_outlive_their_mission(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=8.0):
        page.get_by_role("tab", name="Fly").click()
        # No mission yet: no segment counter, no progress text.
        expect_status(page, "Link", "^online")
        expect_status(page, "Segment", "^—$")
        expect(page.locator("#vehicle-progress-text")).to_have_text("")

        page.get_by_role("tab", name="Plan").click()
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        page.get_by_role("button", name="Send to vehicle").click()
        confirm(page, "Send mission", "Send mission")
        expect(page.get_by_role("tab", name="Fly")).to_have_attribute("aria-selected", "true")
        expect_status(page, "Segment", r"^[1-9]\d* / [1-9]\d*$")
        expect(page.locator("#vehicle-progress-text")).to_have_text(
            re.compile(r"^\d+ % of the path · [\d.]+ k?m into segment \d+$")
        )

        # Follow belongs to the Fly view: leaving it switches Follow off.
        follow = page.get_by_role("button", name="Follow")
        follow.click()
        expect(follow).to_have_attribute("aria-pressed", "true")
        page.get_by_role("tab", name="Flights").click()
        page.get_by_role("tab", name="Fly").click()
        expect(follow).to_have_attribute("aria-pressed", "false")

        # A refused change and an abort leave their results on show...
        page.get_by_role("button", name="Apply change").click()
        expect(page.locator("#change-state")).to_contain_text("Enter at least one new value")
        page.get_by_role("button", name="Abort", exact=True).click()
        confirm(page, "Abort mission", "Abort mission")
        expect(page.locator("#command-state")).to_have_text("abort accepted by uav1.")

        # ...until the next mission, which they say nothing about.
        page.get_by_role("tab", name="Plan").click()
        page.get_by_role("button", name="Send to vehicle").click()
        confirm(page, "Send mission", "Send mission")
        expect_status(page, "Phase", "^coverage$")
        expect(page.locator("#command-state")).to_have_text("")
        expect(page.locator("#change-state")).to_have_text("")


def test_segment_counter_never_runs_past_the_count(ground: GroundServer, page: Page) -> None:
    login(page, ground)
    shown = page.evaluate(
        """async () => {
            const { segmentText } = await import("/js/fly_panel.js");
            return [
                segmentText({ mission_id: "m", segment_index: 0, segment_count: 26 }),
                segmentText({ mission_id: "m", segment_index: 25, segment_count: 26 }),
                segmentText({ mission_id: "m", segment_index: 26, segment_count: 26 }),
                segmentText({ mission_id: null, segment_index: 0, segment_count: 0 }),
                segmentText(null),
            ];
        }"""
    )
    assert shown == ["1 / 26", "26 / 26", "26 / 26", "—", "—"]


def test_simplify_that_removes_nothing_warns_nothing(
    ground: GroundServer, page: Page, tmp_path: Path
) -> None:
    square = [[5.0, 52.0], [5.002, 52.0], [5.002, 52.0015], [5.0, 52.0015], [5.0, 52.0]]
    path = tmp_path / "square.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [square]}))
    login(page, ground)
    expect(page.get_by_label("Simplify (m)")).not_to_have_value("")  # on by default
    upload_fence(page, path)
    expect(page.get_by_label("Fence summary")).to_contain_text(re.compile(r"Vertices\s*4"))
    expect(page.get_by_role("list", name="Fence warnings").get_by_role("listitem")).to_have_count(0)


@ALL_SCREENS
def test_a_hovered_tab_stays_readable(
    ground: GroundServer, page: Page, viewport: tuple[int, int]
) -> None:
    login(page, ground)
    tab = page.get_by_role("tab", name="Fly")
    tab.hover()
    ratio = page.evaluate(
        """() => {
            const el = document.getElementById("tab-fly");
            const rgba = (s) => s.match(/[\\d.]+/g).map(Number);
            const [r, g, b, a = 1] = rgba(getComputedStyle(el).backgroundColor);
            const [br, bg, bb] = rgba(getComputedStyle(document.querySelector(".topbar")).backgroundColor);
            const back = [r * a + br * (1 - a), g * a + bg * (1 - a), b * a + bb * (1 - a)];
            const fore = rgba(getComputedStyle(el).color);
            const lum = (c) => {
                const [x, y, z] = c.slice(0, 3).map((v) => {
                    v /= 255;
                    return v <= 0.03928 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4;
                });
                return 0.2126 * x + 0.7152 * y + 0.0722 * z;
            };
            const [hi, lo] = [lum(fore), lum(back)].sort((p, q) => q - p);
            return (hi + 0.05) / (lo + 0.05);
        }"""
    )
    assert ratio >= 4.5, ratio
