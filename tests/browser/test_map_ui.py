"""The map in Chromium: works offline, and shows an XYZ tile layer when one is configured."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import GroundServer, served
from tests.browser.helpers import (
    LINE_RGB,
    colour_centroid,
    count_pixels,
    login,
    map_box,
    map_colour_share,
    map_point,
    next_frame,
    open_fence,
    poll,
    upload_fence,
)
from tests.ground_web.tiles.upstream_server import UpstreamServer, png

pytestmark = pytest.mark.browser

TILE_RGB = (40, 170, 190)


@pytest.fixture
def tiles() -> Iterator[UpstreamServer]:
    """One-colour tiles on 127.0.0.1; ``requests`` counts each z/x/y asked for."""
    with UpstreamServer(image=png(TILE_RGB, size=256)) as server:
        yield server


@pytest.fixture
def ground_with_tiles(tmp_path: Path, tiles: UpstreamServer) -> Iterator[GroundServer]:
    with served(tmp_path, tile_url=tiles.url_template) as server:
        yield server


def _deepest_zoom(tiles: UpstreamServer) -> int:
    return max((int(key.split("/")[0]) for key in tiles.requests), default=-1)


def _tile_fraction(page: Page) -> float:
    """Share of the map's pixels (from a real screenshot) that are the tile colour."""
    return map_colour_share(page, TILE_RGB)


def test_page_loads_nothing_from_elsewhere(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    hosts: list[str] = []
    page.on("request", lambda request: hosts.append(request.url))
    open_fence(page, ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    outside = [
        url for url in hosts
        if not url.startswith((ground.base_url, f"ws://{ground.host}:{ground.port}", "data:", "blob:"))
    ]  # fmt: skip
    assert hosts and not outside
    # no tile URL configured: no tile button, the metric grid alone
    expect(page.get_by_role("button", name="Background tiles")).to_be_hidden()


def test_tile_layer_from_the_configured_url(
    ground_with_tiles: GroundServer, tiles: UpstreamServer, page: Page, one_field_geojson: Path
) -> None:
    login(page, ground_with_tiles)
    toggle = page.get_by_role("button", name="Background tiles")
    expect(toggle).to_have_attribute("aria-pressed", "true")
    upload_fence(page, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert poll(page, lambda: _tile_fraction(page) > 0.2)  # tiles under fence and grid
    zoom_before = _deepest_zoom(tiles)

    # The page drew its default view (zoom 17) before it fitted the field, which is coarser on a
    # phone's small map: three steps of 1.6 go deeper than both at every screen size.
    for _ in range(3):
        page.get_by_role("button", name="Zoom in").click()
    assert poll(page, lambda: _deepest_zoom(tiles) > zoom_before)

    toggle.click()
    expect(toggle).to_have_attribute("aria-pressed", "false")
    assert _tile_fraction(page) < 0.001


def test_map_pans_and_zooms_with_mouse_and_keys(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    canvas = page.get_by_role("img", name=re.compile("^Map"))
    box = map_box(page)
    page.wait_for_function("() => document.querySelector('#plan-metrics').hidden === false")
    next_frame(page)
    x0, y0 = colour_centroid(page, LINE_RGB)

    # Drag right and up: the drawing follows the mouse. Less than the margin the field was
    # fitted with (48 px) at any screen size, so none of it leaves the map and the centroid moves
    # by the drag exactly (the arrow key's 80 px back left stays within it too). Up, because the
    # scale bar and the north arrow at the map's foot cover what moves under them.
    dx, dy = 40.0, -30.0
    cx, cy = map_point(page, 0.5, 0.5)
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + dx, cy + dy, steps=6)
    page.mouse.up()
    next_frame(page)
    x1, y1 = colour_centroid(page, LINE_RGB)
    assert x1 - x0 == pytest.approx(dx, abs=4)
    assert y1 - y0 == pytest.approx(dy, abs=4)

    # arrow keys pan by 80 px
    canvas.focus()
    page.keyboard.press("ArrowRight")
    next_frame(page)
    x2, y2 = colour_centroid(page, LINE_RGB)
    assert x2 - x1 == pytest.approx(-80.0, abs=4)
    assert y2 - y1 == pytest.approx(0.0, abs=4)

    # zoom out with "-", in with the wheel: the lines get shorter, then longer again
    before = count_pixels(page, LINE_RGB)
    page.keyboard.press("-")
    next_frame(page)
    smaller = count_pixels(page, LINE_RGB)
    assert smaller < before * 0.85
    page.mouse.move(box["x"] + x2, box["y"] + y2)
    page.mouse.wheel(0, -200)
    next_frame(page)
    assert count_pixels(page, LINE_RGB) > smaller * 1.2
