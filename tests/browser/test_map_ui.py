"""The map in Chromium: works offline, and shows an XYZ tile layer when one is configured."""

from __future__ import annotations

import re
import struct
import threading
import zlib
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import GroundServer, start_server, stop_process
from tests.browser.helpers import (
    LINE_RGB,
    colour_centroid,
    count_pixels,
    login,
    map_colour_share,
    next_frame,
    poll,
    upload_fence,
)

pytestmark = pytest.mark.browser

TILE_RGB = (40, 170, 190)


def _png(rgb: tuple[int, int, int], size: int = 256) -> bytes:
    """A plain PNG of one colour (no imaging library needed)."""
    row = b"\x00" + bytes(rgb) * size
    raw = zlib.compress(row * size)

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", size, size, 8, 2, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", raw) + chunk(b"IEND", b"")


class _TileServer:
    """Serves one-colour tiles on 127.0.0.1 and remembers which z/x/y were asked for."""

    def __init__(self) -> None:
        tile = _png(TILE_RGB)
        requested: list[tuple[int, int, int]] = []
        self.requested = requested

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                m = re.fullmatch(r"/tiles/(\d+)/(\d+)/(\d+)\.png", self.path)
                if not m:
                    self.send_error(404)
                    return
                requested.append((int(m[1]), int(m[2]), int(m[3])))
                self.send_response(200)
                self.send_header("Content-Type", "image/png")
                self.send_header("Content-Length", str(len(tile)))
                self.end_headers()
                self.wfile.write(tile)

            def log_message(self, format: str, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    @property
    def url_template(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/tiles/{{z}}/{{x}}/{{y}}.png"

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=10)


@pytest.fixture
def tiles() -> Iterator[_TileServer]:
    server = _TileServer()
    try:
        yield server
    finally:
        server.close()


@pytest.fixture
def ground_with_tiles(tmp_path: Path, tiles: _TileServer) -> Iterator[GroundServer]:
    server, proc = start_server(
        tmp_path / "ground-data", tmp_path / "ground.log", tile_url=tiles.url_template
    )
    try:
        yield server
    finally:
        stop_process(proc)


def _tile_fraction(page: Page) -> float:
    """Share of the map's pixels (from a real screenshot) that are the tile colour."""
    return map_colour_share(page, TILE_RGB)


def test_page_loads_nothing_from_elsewhere(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    hosts: list[str] = []
    page.on("request", lambda request: hosts.append(request.url))
    login(page, ground)
    upload_fence(page, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    outside = [
        url for url in hosts
        if not url.startswith((ground.base_url, f"ws://{ground.host}:{ground.port}", "data:", "blob:"))
    ]  # fmt: skip
    assert hosts and not outside
    # no tile URL configured: no tile button, the metric grid alone
    expect(page.get_by_role("button", name="Background tiles")).to_be_hidden()


def test_tile_layer_from_the_configured_url(
    ground_with_tiles: GroundServer, tiles: _TileServer, page: Page, one_field_geojson: Path
) -> None:
    login(page, ground_with_tiles)
    toggle = page.get_by_role("button", name="Background tiles")
    expect(toggle).to_have_attribute("aria-pressed", "true")
    upload_fence(page, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert poll(page, lambda: _tile_fraction(page) > 0.2)  # tiles under fence and grid
    zoom_before = max(z for z, _, _ in tiles.requested)

    page.get_by_role("button", name="Zoom in").click()
    page.get_by_role("button", name="Zoom in").click()
    assert poll(page, lambda: max(z for z, _, _ in tiles.requested) > zoom_before)

    toggle.click()
    expect(toggle).to_have_attribute("aria-pressed", "false")
    assert _tile_fraction(page) < 0.001


def test_map_pans_and_zooms_with_mouse_and_keys(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    login(page, ground)
    upload_fence(page, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    canvas = page.get_by_role("img", name=re.compile("^Map"))
    box = canvas.bounding_box()
    assert box is not None
    page.wait_for_function("() => document.querySelector('#plan-metrics').hidden === false")
    next_frame(page)
    x0, y0 = colour_centroid(page, LINE_RGB)

    # drag 150 px right and 60 px down: the drawing follows the mouse
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 150, cy + 60, steps=6)
    page.mouse.up()
    next_frame(page)
    x1, y1 = colour_centroid(page, LINE_RGB)
    assert x1 - x0 == pytest.approx(150.0, abs=4)
    assert y1 - y0 == pytest.approx(60.0, abs=4)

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
