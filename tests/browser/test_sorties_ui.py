"""Battery sorties and a camera's photos as the operator sees them: the Plan view's metrics
and the Fly view's sortie, against what the API says, in real Chromium."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import ALL_SCREENS, GroundServer, served
from tests.browser.helpers import expect_status, login, metric, upload_fence, vehicle_over_field

pytestmark = pytest.mark.browser

# A 30 Wh pack: the field needs several sorties at the Plan view's defaults.
SMALL_PACK_WH = 30.0


@pytest.fixture
def small_pack_ground(tmp_path: Path) -> Iterator[GroundServer]:
    with served(
        tmp_path, extra_env={"FIELD_GROUND_ENERGY_USABLE_WH": str(SMALL_PACK_WH)}
    ) as server:
        yield server


@ALL_SCREENS
def test_plan_shows_its_sorties_and_the_fly_view_the_one_flown(
    small_pack_ground: GroundServer, page: Page, one_field_geojson: Path, viewport: tuple[int, int]
) -> None:
    ground = small_pack_ground
    login(page, ground)
    with vehicle_over_field(page, ground, one_field_geojson, speed_m_s=80.0):
        upload_fence(page, one_field_geojson)
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        with ground.client() as client:
            plan = client.get("/api/plans", params={"limit": 1}).json()[0]
            plan = client.get(f"/api/plans/{plan['id']}").json()
        count = plan["energy"]["sortie_count"]
        assert count >= 2, plan["energy"]
        shares = " · ".join(
            f"{math.floor(100 * s['energy_fraction'] + 0.5)} %" for s in plan["sorties"]
        )
        expect(page.get_by_role("table", name="Plan metrics")).to_be_visible()
        assert metric(page, "Battery sorties") == f"{count}: {shares} of a pack"
        page.get_by_role("button", name="Send to vehicle").click()
        dialog = page.get_by_role("dialog", name="Send mission")
        dialog.get_by_role("button", name="Send mission").click()
        expect(page.get_by_role("tab", name="Fly")).to_have_attribute("aria-selected", "true")
        # The scripted vehicle flies on through the sorties' breaks (it never lands).
        expect_status(page, "Sortie", rf"^1 / {count}$")
        expect_status(page, "Sortie", rf"^2 / {count}$")


def test_a_camera_plan_shows_its_photos(
    small_pack_ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    ground = small_pack_ground
    login(page, ground)
    with ground.client() as client:
        fence = client.post(
            "/api/fences",
            files={"file": (one_field_geojson.name, one_field_geojson.read_bytes())},
        ).json()
        camera = {"name": "micasense-rededge-mx", "altitude_m": 60.0}
        response = client.post("/api/plans", json={"fence_id": fence["id"], "camera": camera})
        assert response.status_code == 201, response.text
        photos = response.json()["camera"]
    page.reload()
    expect(page.get_by_role("table", name="Plan metrics")).to_be_visible()
    assert metric(page, "Camera") == "micasense-rededge-mx, 4.17 cm/px at 60.0 m"
    assert re.fullmatch(
        rf"{photos['trigger_count']}, every [\d.]+ k?m on a line", metric(page, "Photos")
    )
    assert metric(page, "Image coverage").endswith("%")
