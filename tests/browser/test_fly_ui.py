"""The flying side of the UI in Chromium, against a scripted vehicle on the real websocket link."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import GroundServer
from tests.browser.helpers import (
    COURSE_RGB,
    FENCE_RGB,
    LINE_RGB,
    TRAIL_RGB,
    VEHICLE_RGB,
    colour_centroid,
    confirm,
    expect_status,
    login,
    map_box,
    map_point,
    next_frame,
    open_fence,
    status_value,
    vehicle_over_field,
    wait_for_pixels,
)

pytestmark = pytest.mark.browser


def _send_plan(page: Page) -> None:
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    send = page.get_by_role("button", name="Send to vehicle")
    expect(send).to_be_enabled()
    send.click()
    confirm(page, "Send mission", "Send mission")
    expect(page.locator("#send-state")).to_have_text(
        re.compile(r"^Mission \S+ v1 acknowledged by uav1\.$")
    )
    expect(page.get_by_role("tab", name="Fly")).to_have_attribute("aria-selected", "true")


def test_send_watch_change_pause_and_lose_the_vehicle(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=15.0) as vehicle:
        _send_plan(page)

        expect_status(page, "Mission", r"v1 \(acknowledged\)")
        expect_status(page, "Flying", "^v1$")
        expect_status(page, "Link", "^online")
        expect_status(page, "Position", r"^-?\d+\.\d{6}, -?\d+\.\d{6}$")
        first = status_value(page, "Position")
        expect_status(page, "Position", f"^(?!{re.escape(first)}$)")  # it moves
        expect_status(page, "Course", r"^\d{1,3} °$")  # over the ground, from the velocity
        assert wait_for_pixels(page, COURSE_RGB, 10) >= 10  # and drawn ahead of the vehicle
        assert wait_for_pixels(page, TRAIL_RGB, 40) >= 40
        assert wait_for_pixels(page, VEHICLE_RGB, 40) >= 40
        assert wait_for_pixels(page, LINE_RGB, 300) >= 300  # the mission is drawn in the fly view
        # Follow keeps the vehicle in the middle of the map, until the map is dragged.
        follow = page.get_by_role("button", name="Follow")
        follow.click()
        expect(follow).to_have_attribute("aria-pressed", "true")
        next_frame(page)
        box = map_box(page)
        x, y = colour_centroid(page, VEHICLE_RGB)
        assert abs(x - box["width"] / 2) < 30 and abs(y - box["height"] / 2) < 30
        page.mouse.move(*map_point(page, 0.2, 0.6))
        page.mouse.down()
        page.mouse.move(*map_point(page, 0.45, 0.6), steps=4)
        page.mouse.up()
        expect(follow).to_have_attribute("aria-pressed", "false")

        progress = page.get_by_role("progressbar", name="Mission progress")
        page.wait_for_function("() => document.getElementById('vehicle-progress').value > 0")
        expect(progress).to_be_visible()

        # A new width in flight: a second version, re-planned from where the vehicle is.
        page.get_by_label("New width (m)").fill("30")
        page.get_by_role("button", name="Apply change").click()
        confirm(page, "Change mission", "Send change")
        expect(page.locator("#change-state")).to_have_text(
            re.compile(r"^Mission \S+ v2 acknowledged by uav1\.$")
        )
        expect_status(page, "Flying", "^v2$")
        with ground.client() as client:
            view = client.get("/api/vehicles/uav1").json()
        assert view["mission"]["version"] == 2
        assert view["mission"]["acked"] is True

        # Pause and resume, each behind a confirmation.
        page.get_by_role("button", name="Pause", exact=True).click()
        confirm(page, "Pause mission", "Pause mission")
        expect(page.locator("#command-state")).to_have_text("pause accepted by uav1.")
        expect_status(page, "Phase", "^paused$")
        page.get_by_role("button", name="Resume", exact=True).click()
        confirm(page, "Resume mission", "Resume mission")
        expect(page.locator("#command-state")).to_have_text("resume accepted by uav1.")
        expect_status(page, "Phase", "^coverage$")

        # Back to the plan made in the Plan view, as a third version.
        page.get_by_role("button", name="Fly the current plan instead").click()
        confirm(page, "Change mission", "Send change")
        expect(page.locator("#change-state")).to_have_text(
            re.compile(r"^Mission \S+ v3 acknowledged by uav1\.$")
        )
        expect_status(page, "Flying", "^v3$")

        # Cancel in the dialog sends nothing.
        page.get_by_role("button", name="Abort", exact=True).click()
        confirm(page, "Abort mission", "Cancel")
        expect(page.locator("#command-state")).to_have_text("resume accepted by uav1.")
        expect_status(page, "Phase", "^coverage$")
        assert vehicle.poll() is None

    # The vehicle process is gone: the link goes down, the commands are disabled.
    expect_status(page, "Link", "^offline$")
    expect(page.get_by_role("button", name="Pause", exact=True)).to_be_disabled()

    # The flight keeps all three versions, in the history and in its error plot.
    page.get_by_role("tab", name="Flights").click()
    page.get_by_role("list", name="Flights").get_by_role("button").first.click()
    versions = page.get_by_role("table", name="Flight statistics").get_by_role(
        "rowheader", name="Mission versions"
    )
    expect(versions.locator("xpath=following-sibling::td[1]")).to_have_text("v1, v2, v3")
    expect(page.get_by_role("img", name=re.compile("^Tracking error plot"))).to_have_attribute(
        "aria-label", re.compile(r"mission versions v1, v2, v3$")
    )


def test_flight_history_shows_planned_versus_flown(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=20.0):
        _send_plan(page)
        page.wait_for_function("() => document.getElementById('vehicle-progress').value > 0.15")

        # Opened again mid-flight (paused, so nothing new is flown): the trail is the stored one.
        page.get_by_role("button", name="Pause", exact=True).click()
        confirm(page, "Pause mission", "Pause mission")
        expect_status(page, "Phase", "^paused$")
        page.reload()
        expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")
        page.get_by_role("tab", name="Fly").click()
        expect_status(page, "Mission", r"v1 \(acknowledged\)")
        expect_status(page, "Trail", r"^([5-9]\d|\d{3,}) points$")  # at least 50
        assert wait_for_pixels(page, TRAIL_RGB, 100) >= 100

        page.get_by_role("button", name="Abort", exact=True).click()
        confirm(page, "Abort mission", "Abort mission")
        expect(page.locator("#command-state")).to_have_text("abort accepted by uav1.")
        events = page.get_by_role("list", name="Events")
        expect(events).to_contain_text("uav1: abort by the operator")

        page.get_by_role("tab", name="Flights").click()
        flights = page.get_by_role("list", name="Flights").get_by_role("button")
        expect(flights).to_have_count(1)
        flights.first.click()
        stats = page.get_by_role("table", name="Flight statistics")
        expect(stats).to_be_visible()
        samples_cell = stats.get_by_role("row", name="Samples").get_by_role("cell")
        expect(samples_cell).to_have_text(re.compile(r"^[1-9]\d*$"))
        shown = int(samples_cell.inner_text())
        with ground.client() as client:
            (flight,) = client.get("/api/flights").json()
            detail = client.get(f"/api/flights/{flight['id']}").json()
        # telemetry still arrives while hovering: the server may have more samples by now
        assert 0 < shown <= detail["stats"]["samples"]
        covered = stats.get_by_role("row", name="Field covered").get_by_role("cell")
        expect(covered).to_have_text(re.compile(r"^\d+\.\d %$"))
        assert float(covered.inner_text().split()[0]) > 0  # the lines flown swept the field
        cruise = stats.get_by_role("row", name="Lines at cruise speed").get_by_role("cell")
        expect(cruise).to_have_text(re.compile(r"^(\d+\.\d %|—) \(planned \d+\.\d %\)$"))
        plot = page.get_by_role("img", name=re.compile("^Tracking error plot"))
        expect(plot).to_have_attribute("aria-label", re.compile(r"\d+ samples over \d+ s"))
        expect(page.get_by_role("img", name="Planned versus flown plot")).to_be_visible()
        # the map shows this flight: its field, its planned lines and its flown track
        assert detail["fence"]["type"] == "Polygon" and len(detail["fence"]["coordinates"][0]) > 3
        assert wait_for_pixels(page, FENCE_RGB, 100) >= 100
        assert wait_for_pixels(page, TRAIL_RGB, 100) >= 100
        assert wait_for_pixels(page, LINE_RGB, 100) >= 100
        expect(page.get_by_role("img", name=re.compile("^Map:"))).to_have_attribute(
            "aria-label", re.compile(f"flight {flight['id']}")
        )
        # The downloads: the CSV with readable UTC times, one GeoJSON with everything.
        with page.expect_download() as info:
            page.get_by_role("button", name="Track CSV").click()
        rows = list(csv.DictReader(io.StringIO(Path(info.value.path()).read_text())))
        assert rows and re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}Z", rows[0]["time_utc"])
        with page.expect_download() as info:
            page.get_by_role("button", name="Flight GeoJSON").click()
        assert info.value.suggested_filename.endswith("flight.geojson")
        collection = json.loads(Path(info.value.path()).read_text())
        roles = [f["properties"].get("role") for f in collection["features"]]
        assert roles[0] == "fence" and "planned" in roles and roles[-1] == "flown"


def test_an_unanswered_command_waits_can_be_withdrawn_and_keys_ask_the_same(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    login(page, ground)
    with vehicle_over_field(page, ground, one_field_geojson, extra_args=("--ignore-commands",)):
        page.get_by_role("tab", name="Fly").click()
        queue = page.get_by_role("list", name="Requests waiting for the vehicle")
        expect(queue).to_have_text("Nothing waiting.")
        page.get_by_role("button", name="Pause", exact=True).click()
        confirm(page, "Pause mission", "Pause mission")
        expect(queue).to_contain_text(
            re.compile(r"pause command · pending, \d+ sent · withdrawn at \d\d:\d\d:\d\d")
        )
        queue.get_by_role("button", name="Cancel").click()
        confirm(page, "Cancel pause command", "Withdraw it")
        expect(queue).to_have_text("Nothing waiting.")
        expect(page.get_by_role("list", name="Withdrawn requests")).to_contain_text(
            "pause command cancelled: cancelled by the operator"
        )

        # The keys ask the same, from any view; a P typed into a field is typing.
        page.get_by_role("tab", name="Plan").click()
        page.get_by_label("Width (m)", exact=True).focus()
        page.keyboard.press("p")
        expect(page.get_by_role("dialog")).to_be_hidden()
        page.evaluate("document.activeElement.blur()")
        page.keyboard.press("p")
        dialog = page.get_by_role("dialog", name="Pause mission")
        expect(dialog).to_contain_text("uav1")
        page.keyboard.press("Enter")  # Cancel has the focus: nothing is sent
        expect(dialog).to_be_hidden()
        page.get_by_role("tab", name="Fly").click()
        expect(queue).to_have_text("Nothing waiting.")
        page.evaluate("document.activeElement.blur()")
        page.keyboard.press("A")
        confirm(page, "Abort mission", "Abort mission")
        expect(queue).to_contain_text(re.compile(r"abort command · pending"))
