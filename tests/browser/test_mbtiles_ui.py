"""Loading an MBTiles file from the UI (the map's Offline map dialog), at every screen size.

The station is ``python -m ground_web serve`` with no tile source at all: the map starts as the
metric grid, and every tile it draws afterwards comes from the file the operator chose. Tile
requests go through Playwright, which turns Chromium's HTTP cache off, so a tile drawn after a
reload was served by the station again.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, Response, expect

from tests.browser.conftest import ALL_SCREENS, GroundServer
from tests.browser.helpers import fits_screen, map_colour_share, mbtiles_around, open_fence, poll

pytestmark = pytest.mark.browser

FARM_RGB = (200, 120, 40)
TILE_URL = re.compile(r"/tiles/\d+/\d+/\d+")


@ALL_SCREENS
def test_an_mbtiles_file_loaded_in_the_ui_is_the_map_and_a_corrupt_one_changes_nothing(
    ground: GroundServer,
    page: Page,
    one_field_geojson: Path,
    tmp_path: Path,
    viewport: tuple[int, int],
) -> None:
    farm = mbtiles_around(
        tmp_path / "farm.mbtiles", one_field_geojson, range(12, 17), FARM_RGB, "Farm survey"
    )
    corrupt = tmp_path / "corrupt.mbtiles"
    corrupt.write_bytes(farm.read_bytes()[:1024])  # an SQLite header, then nothing whole
    sources: list[str] = []
    page.route(TILE_URL, lambda route: route.continue_())

    def note_source(response: Response) -> None:
        if TILE_URL.search(response.url) and response.ok:
            sources.append(response.headers["x-tile-source"])

    page.on("response", note_source)
    open_fence(page, ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    toggle = page.get_by_role("button", name="Background tiles")
    expect(toggle).to_be_hidden()  # no tile source yet: the metric grid alone
    # No tiles yet: at most a few anti-aliased pixels of the orange turns come near the farm's
    # colour (loaded, its tiles fill more than a fifth of the map).
    assert map_colour_share(page, FARM_RGB) < 1e-3

    offline_map = page.get_by_role("button", name="Offline map")
    offline_map.click()
    dialog = page.get_by_role("dialog", name="Offline map")
    sources_list = dialog.get_by_label("Map tile sources")
    expect(sources_list).to_contain_text("none loaded")
    dialog.get_by_label("MBTiles file").set_input_files(str(farm))
    expect(dialog.get_by_role("status")).to_have_text(
        "Loaded farm.mbtiles: Farm survey (zoom 12-16, png)."
    )
    expect(sources_list).to_contain_text("Farm survey (zoom 12-16, png)")
    assert fits_screen(page, viewport)
    dialog.get_by_role("button", name="Close").click()
    expect(dialog).to_be_hidden()
    # Drawn at once, without a reload: the view is deeper than 16, so scaled up.
    assert poll(page, lambda: map_colour_share(page, FARM_RGB) > 0.2)
    assert sources and set(sources) == {"mbtiles"}
    expect(toggle).to_have_attribute("aria-pressed", "true")
    expect(page.get_by_label("Map tiles attribution")).to_have_text("© Farm Survey 2024")

    offline_map.click()
    with page.expect_response(lambda r: r.url.endswith("/api/tiles/mbtiles")) as answer:
        dialog.get_by_label("MBTiles file").set_input_files(str(corrupt))
    assert answer.value.status == 422
    with ground.client() as client:  # the API's own words for the same bytes
        refused = client.put("/api/tiles/mbtiles", content=corrupt.read_bytes())
    assert refused.status_code == 422
    detail = refused.json()["detail"]
    assert "not a readable MBTiles file" in detail and ".part" not in detail
    expect(dialog.get_by_role("alert")).to_have_text(
        f"corrupt.mbtiles was not loaded: {detail}. The map keeps the tiles it had."
    )
    expect(sources_list).to_contain_text("Farm survey (zoom 12-16, png)")
    assert fits_screen(page, viewport)
    dialog.get_by_role("button", name="Close").click()

    # The file loaded before still serves, also to a page opened afresh.
    sources.clear()
    page.reload()
    expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")
    expect(page.get_by_role("img", name=re.compile("^Map: fence fiboa_nl_24"))).to_be_visible()
    assert poll(page, lambda: map_colour_share(page, FARM_RGB) > 0.2)
    assert sources and set(sources) == {"mbtiles"}
