"""A camera flight's photos in the Flights view: rows against the API, footprints on the map,
the two photo downloads, in real Chromium at three screen sizes."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import ALL_SCREENS, GroundServer
from tests.browser.helpers import (
    count_pixels,
    field_centroid,
    open_fence,
    poll,
    scripted_vehicle,
    table_value,
    wait_for_pixels,
)

pytestmark = pytest.mark.browser

FOOTPRINT_RGB = (0xFF, 0x8F, 0x00)  # layers.js COLORS.footprint
CAMERA = {"name": "dji-mavic-3e", "altitude_m": 40.0, "front_overlap": 0.75, "side_overlap": 0.65}


def _percent(fraction: float) -> str:
    return f"{fraction * 100:.1f} %"


@ALL_SCREENS
def test_flights_view_shows_the_photos_their_overlap_and_footprints(
    ground: GroundServer, page: Page, one_field_geojson: Path, viewport: tuple[int, int]
) -> None:
    open_fence(page, ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    with ground.client() as client:
        (fence,) = client.get("/api/fences").json()
        body = {"fence_id": fence["id"], "camera": CAMERA, "bearing_deg": 0.0}
        plan = client.post("/api/plans", json=body).json()
    # A photo inside a line is not taken: one missing, the front overlap short across the gap.
    lines = [p["segment"] for p in plan["camera"]["trigger_points"]]
    skip = next(i for i in range(1, len(lines) - 1) if lines[i - 1] == lines[i + 1])
    extra = ("--skip-photos", str(skip))
    with (
        scripted_vehicle(ground, *field_centroid(one_field_geojson), 200.0, extra),
        ground.client() as client,
    ):
        assert poll(page, lambda: client.get("/api/vehicles/uav1").json()["connected"])
        sent = client.post("/api/vehicles/uav1/mission", json={"plan_id": plan["id"]})
        assert sent.status_code == 200, sent.text
        flight_id = sent.json()["flight_id"]

        def ended() -> bool:
            return client.get(f"/api/flights/{flight_id}").json()["ended_at"] is not None

        assert poll(page, ended, tries=600)
        detail = client.get(f"/api/flights/{flight_id}").json()
    captures = detail["captures"]
    assert captures["missing"] == [skip] and captures["shortfalls"]

    page.get_by_role("tab", name="Flights").click()
    flights = page.get_by_role("list", name="Flights").get_by_role("button")
    expect(flights).to_have_count(1)
    assert count_pixels(page, FOOTPRINT_RGB) == 0  # nothing of this colour before the flight
    flights.first.click()
    stats = page.get_by_role("table", name="Flight statistics")
    expect(stats).to_be_visible()
    planned = captures["planned"]
    assert table_value(page, "Flight statistics", "Photos") == (
        f"{planned - 1} / {planned} · 1 missing"
    )
    front = table_value(page, "Flight statistics", "Front overlap (min)")
    side = table_value(page, "Flight statistics", "Side overlap (min)")
    assert front == f"{_percent(captures['front_overlap_min'])} (planned 75.0 %)"
    assert side == f"{_percent(captures['side_overlap_min'])} (planned 65.0 %)"
    # The shortfalls are highlighted, a row that keeps to the plan is not.
    kinds = {s["kind"] for s in captures["shortfalls"]}
    for label, short in (
        ("Photos", True),
        ("Front overlap (min)", "front" in kinds),
        ("Side overlap (min)", "side" in kinds),
        ("Samples", False),
    ):
        header = page.get_by_role("rowheader", name=label, exact=True)
        row = stats.get_by_role("row").filter(has=header)
        if short:
            expect(row).to_have_class(re.compile(r"\bshortfall\b"))
        else:
            expect(row).not_to_have_class(re.compile(r"\bshortfall\b"))
    assert "front" in kinds
    # The footprints are drawn, and the map says how many.
    assert wait_for_pixels(page, FOOTPRINT_RGB, 200) >= 200
    expect(page.get_by_role("img", name=re.compile("^Map:"))).to_have_attribute(
        "aria-label", re.compile(f"{planned - 1} photo footprints")
    )
    # The photo downloads beside the others.
    with page.expect_download() as info:
        page.get_by_role("button", name="Photos geo.txt").click()
    geo = Path(info.value.path()).read_text().splitlines()
    assert geo[0] == "EPSG:4326" and len(geo) == planned
    assert not any(line.startswith(f"IMG_{skip + 1:04d}.JPG ") for line in geo)
    with page.expect_download() as info:
        page.get_by_role("button", name="Captures CSV").click()
    rows = Path(info.value.path()).read_text().splitlines()
    assert rows[0].startswith("index,image,time_utc,lat,lon") and len(rows) == planned
