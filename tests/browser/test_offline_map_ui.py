"""Offline maps in Chromium: every tile comes from the station, with its attribution on the map.

The upstream is a real tile server on 127.0.0.1 (``tests/ground_web/tiles/upstream_server.py``);
the station is ``python -m ground_web serve`` as an operator starts it. The browser's own cache
is switched off, so a tile that shows after the upstream has stopped came from the station.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import GroundServer, served
from tests.browser.helpers import (
    login,
    map_colour_share,
    mbtiles_around,
    open_fence,
    poll,
    upload_fence,
)
from tests.ground_web.tiles.upstream_server import UpstreamServer, png

pytestmark = pytest.mark.browser

UPSTREAM_RGB = (40, 170, 190)
MBTILES_RGB = (200, 120, 40)
ATTRIBUTION = "© Test Tiles contributors"


@pytest.fixture
def upstream() -> Iterator[UpstreamServer]:
    with UpstreamServer(image=png(UPSTREAM_RGB, size=256, compressed=True)) as server:
        yield server


@pytest.fixture
def proxying_ground(tmp_path: Path, upstream: UpstreamServer) -> Iterator[GroundServer]:
    with served(
        tmp_path,
        extra_env={
            "FIELD_GROUND_TILE_SOURCE_URL": upstream.url_template,
            "FIELD_GROUND_TILE_SOURCE_ATTRIBUTION": ATTRIBUTION,
            "FIELD_GROUND_TILE_SOURCE_RETRY_S": "0",
        },
    ) as server:
        yield server


def _no_browser_cache(page: Page) -> None:
    """Route the tile requests through Playwright, which turns Chromium's HTTP cache off."""
    page.route("**/tiles/**", lambda route: route.continue_())


def test_tiles_come_from_the_station_and_stay_when_the_network_goes(
    proxying_ground: GroundServer, upstream: UpstreamServer, page: Page, one_field_geojson: Path
) -> None:
    _no_browser_cache(page)
    urls: list[str] = []
    sources: list[str] = []
    page.on("request", lambda request: urls.append(request.url))
    page.on(
        "response",
        lambda response: (
            "/tiles/" in response.url
            and response.ok
            and sources.append(response.headers.get("x-tile-source", ""))
        ),
    )
    open_fence(page, proxying_ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert poll(page, lambda: map_colour_share(page, UPSTREAM_RGB) > 0.2)
    attribution = page.get_by_label("Map tiles attribution")
    expect(attribution).to_be_visible()
    expect(attribution).to_have_text(ATTRIBUTION)

    tile_urls = [u for u in urls if "/tiles/" in u]
    assert tile_urls and all(u.startswith(f"{proxying_ground.base_url}/tiles/") for u in tile_urls)
    assert not [u for u in urls if f":{upstream.port}" in u]  # the browser never asks upstream
    assert upstream.total() > 0 and "upstream" in sources
    assert all(ua.startswith("field-inspection-ground/") for ua in upstream.user_agents)

    toggle = page.get_by_role("button", name="Background tiles")
    toggle.click()
    expect(attribution).to_be_hidden()
    toggle.click()
    expect(attribution).to_be_visible()

    upstream.stop()  # the field: no network; the station serves what it has cached
    sources.clear()
    page.reload()
    expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")
    assert poll(page, lambda: map_colour_share(page, UPSTREAM_RGB) > 0.2)
    assert sources and set(sources) == {"cache"}
    expect(attribution).to_have_text(ATTRIBUTION)


def test_an_uploaded_mbtiles_file_is_the_map_with_no_upstream_at_all(
    ground: GroundServer, page: Page, one_field_geojson: Path, tmp_path: Path
) -> None:
    mbtiles = mbtiles_around(
        tmp_path / "farm.mbtiles", one_field_geojson, range(12, 17), MBTILES_RGB, "Farm survey"
    )
    with ground.client() as client:
        loaded = client.put("/api/tiles/mbtiles", content=mbtiles.read_bytes())
    assert loaded.status_code == 200, loaded.text
    assert loaded.json()["tiles"]["max_zoom"] == 16
    zooms: list[int] = []
    page.on(
        "request",
        lambda request: (m := re.search(r"/tiles/(\d+)/", request.url)) and zooms.append(int(m[1])),
    )
    login(page, ground)
    expect(page.get_by_role("button", name="Background tiles")).to_have_attribute(
        "aria-pressed", "true"
    )
    upload_fence(page, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    # the view is deeper than zoom 16: the file's deepest tiles are drawn scaled up
    assert poll(page, lambda: map_colour_share(page, MBTILES_RGB) > 0.2)
    assert zooms and max(zooms) == 16
    expect(page.get_by_label("Map tiles attribution")).to_have_text("© Farm Survey 2024")
