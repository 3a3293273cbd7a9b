"""What the browser tests do again and again: log in, upload, read the map's pixels, fly a vehicle."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypedDict, Unpack

from playwright.sync_api import Page, expect

from tests.browser.conftest import ROOT, GroundServer, stop_process
from tests.ground_web.tiles.upstream_server import png, write_mbtiles

# The layer colours of ground_web/static/js/layers.js, as RGB.
LINE_RGB = (0x15, 0x65, 0xC0)
CONNECTION_RGB = (0xEF, 0x6C, 0x00)
TRAIL_RGB = (0xC2, 0x18, 0x5B)
VEHICLE_RGB = (0xD3, 0x2F, 0x2F)
COURSE_RGB = (0x00, 0x83, 0x8F)
FENCE_RGB = (0x2E, 0x7D, 0x32)


def login(page: Page, ground: GroundServer) -> None:
    """Open the UI and give it the operator token through its own dialog."""
    page.goto(ground.base_url)
    dialog = page.get_by_role("dialog", name="Operator token")
    expect(dialog).to_be_visible()
    page.get_by_label("Token", exact=True).fill(ground.operator_token)
    page.get_by_role("button", name="Save token").click()
    expect(dialog).to_be_hidden()
    expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")


def fits_screen(page: Page, viewport: tuple[int, int]) -> bool:
    """Whether nothing on the page is wider than the screen (no sideways scrolling)."""
    return bool(page.evaluate("document.documentElement.scrollWidth") <= viewport[0])


def confirm(page: Page, title: str, button: str) -> str:
    """Answer the confirmation dialog ``title`` with ``button``; returns the dialog's text."""
    dialog = page.get_by_role("dialog", name=title)
    expect(dialog).to_be_visible()
    text = dialog.locator("#confirm-text").inner_text()
    dialog.get_by_role("button", name=button).click()
    expect(dialog).to_be_hidden()
    return text


def map_box(page: Page) -> dict[str, float]:
    """The map canvas's box in page pixels (x, y, width, height): it differs at each screen size."""
    box = page.get_by_role("img", name=re.compile("^Map")).bounding_box()
    assert box is not None, "the map is not on the page"
    return {"x": box["x"], "y": box["y"], "width": box["width"], "height": box["height"]}


def map_point(page: Page, fx: float, fy: float) -> tuple[float, float]:
    """The page point at fractions ``fx`` of the map's width and ``fy`` of its height."""
    assert 0.0 <= fx <= 1.0 and 0.0 <= fy <= 1.0, f"({fx}, {fy}) is outside the map"
    box = map_box(page)
    return box["x"] + box["width"] * fx, box["y"] + box["height"] * fy


def upload_fence(page: Page, path: Path) -> None:
    page.get_by_label("Fence file").set_input_files(str(path))


def open_fence(page: Page, ground: GroundServer, path: Path) -> None:
    """Log in, then upload the fence file ``path``: where most browser tests begin."""
    login(page, ground)
    upload_fence(page, path)


def table_value(page: Page, table: str, name: str) -> str:
    """The value cell of the row headed ``name`` in a labelled table."""
    header = page.get_by_role("table", name=table).get_by_role("rowheader", name=name, exact=True)
    return header.locator("xpath=following-sibling::td[1]").inner_text()


def metric(page: Page, name: str) -> str:
    """The text of one row of the plan metrics table."""
    return table_value(page, "Plan metrics", name)


def status_value(page: Page, term: str) -> str:
    """The value shown for a term of the vehicle status list."""
    return str(
        page.evaluate(
            """(term) => {
                const dts = [...document.querySelectorAll('#vehicle-status dt')];
                const dt = dts.find((d) => d.textContent === term);
                return dt ? dt.nextElementSibling.textContent : null;
            }""",
            term,
        )
    )


def expect_status(page: Page, term: str, pattern: str) -> None:
    """Wait until a vehicle status value matches a regular expression."""
    dd = page.locator("#vehicle-status dt", has_text=re.compile(f"^{re.escape(term)}$"))
    expect(dd.locator("xpath=following-sibling::dd[1]")).to_have_text(re.compile(pattern))


# Counts the map canvas's pixels within a tolerance of a colour: what is really drawn.
_COUNT_PIXELS_JS = """(r, g, b, tol) => {
    const c = document.getElementById('map');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) {
        if (Math.abs(d[i] - r) <= tol && Math.abs(d[i + 1] - g) <= tol &&
            Math.abs(d[i + 2] - b) <= tol) n++;
    }
    return n;
}"""


def count_pixels(page: Page, rgb: tuple[int, int, int], tolerance: int = 24) -> int:
    """Pixels of the map canvas within ``tolerance`` of a colour (what is really drawn)."""
    return int(
        page.evaluate(f"([r, g, b, tol]) => ({_COUNT_PIXELS_JS})(r, g, b, tol)", [*rgb, tolerance])
    )


def wait_for_pixels(page: Page, rgb: tuple[int, int, int], at_least: int) -> int:
    """Poll the canvas (bounded by Playwright's timeout) until a colour shows."""
    page.wait_for_function(
        f"([r, g, b, tol, want]) => ({_COUNT_PIXELS_JS})(r, g, b, tol) >= want",
        arg=[*rgb, 24, at_least],
        polling=250,
    )
    return count_pixels(page, rgb)


def field_centroid(path: Path) -> tuple[float, float]:
    """(lat, lon) of the first feature of a project field file (its ``centroid_*`` properties)."""
    props: dict[str, Any] = json.loads(path.read_text())["features"][0]["properties"]
    return float(props["centroid_lat"]), float(props["centroid_lon"])


def plan_via_api(ground: GroundServer, body: dict[str, Any]) -> dict[str, Any]:
    """The same plan asked directly of the REST API, to compare with what the page shows."""
    with ground.client() as client:
        response = client.post("/api/plans", json=body)
        response.raise_for_status()
        result: dict[str, Any] = response.json()
        return result


@contextmanager
def scripted_vehicle(
    ground: GroundServer,
    lat: float,
    lon: float,
    speed_m_s: float = 12.0,
    extra_args: tuple[str, ...] = (),
    *,
    waits_for_pilot: bool = False,
) -> Iterator[subprocess.Popen[bytes]]:
    """The scripted vehicle as a process of its own, linked over the real websocket."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tests.support.scripted_daemon",
            "--url",
            ground.ws_vehicle_url,
            "--vehicle",
            ground.vehicle_id,
            "--token",
            ground.vehicle_token,
            "--speed",
            str(speed_m_s),
            "--lat",
            str(lat),
            "--lon",
            str(lon),
            "--max-seconds",
            "240",
            *extra_args,
            *(["--waits-for-pilot"] if waits_for_pilot else []),
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield proc
    finally:
        stop_process(proc)


def wait_for_vehicle(page: Page) -> None:
    """Wait until the fly panel offers the linked vehicle ``uav1``."""
    expect(page.get_by_label("Vehicle", exact=True).first).to_have_value("uav1")


class VehicleOptions(TypedDict, total=False):
    """How :func:`scripted_vehicle` flies, as its keywords (its defaults apply to those left out)."""

    speed_m_s: float
    extra_args: tuple[str, ...]
    waits_for_pilot: bool


@contextmanager
def vehicle_over_field(
    page: Page, ground: GroundServer, field: Path, **options: Unpack[VehicleOptions]
) -> Iterator[subprocess.Popen[bytes]]:
    """The scripted vehicle at the centroid of the project field file ``field``, once the page
    offers it (see :func:`scripted_vehicle`)."""
    lat, lon = field_centroid(field)
    with scripted_vehicle(ground, lat, lon, **options) as proc:
        wait_for_vehicle(page)
        yield proc


def next_frame(page: Page) -> None:
    """Wait until the map has drawn what the last input asked for (it draws on animation frames)."""
    page.evaluate("new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r)))")


def colour_centroid(page: Page, rgb: tuple[int, int, int]) -> tuple[float, float]:
    """Mean position (CSS pixels) of the map's pixels of one colour."""
    x, y = page.evaluate(
        """([r, g, b]) => {
            const c = document.getElementById('map');
            const k = c.width / c.clientWidth;
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let sx = 0, sy = 0, n = 0;
            for (let i = 0; i < d.length; i += 4) {
                if (Math.abs(d[i] - r) <= 8 && Math.abs(d[i + 1] - g) <= 8 &&
                    Math.abs(d[i + 2] - b) <= 8) {
                    const p = i / 4;
                    sx += p % c.width; sy += Math.floor(p / c.width); n++;
                }
            }
            return n ? [sx / n / k, sy / n / k] : [NaN, NaN];
        }""",
        list(rgb),
    )
    return float(x), float(y)


def map_colour_share(page: Page, rgb: tuple[int, int, int]) -> float:
    """Share of the map's pixels (from a real screenshot) within 6 of one colour."""
    import io

    import matplotlib.image as mpimg
    import numpy as np

    shot = page.get_by_role("img", name=re.compile("^Map")).screenshot()
    pixels = (mpimg.imread(io.BytesIO(shot), format="png")[..., :3] * 255).round()
    return float(np.all(np.abs(pixels - np.array(rgb)) <= 6, axis=-1).mean())


def poll(page: Page, condition: Callable[[], bool], tries: int = 150) -> bool:
    """Check a condition outside the page repeatedly (bounded), letting the page run between."""
    for _ in range(tries):
        if condition():
            return True
        page.wait_for_timeout(100)
    return condition()


def _lonlat_tile(lon_deg: float, lat_deg: float, z: int) -> tuple[int, int]:
    n = 2**z
    lat = math.radians(lat_deg)
    x = int((lon_deg + 180.0) / 360.0 * n)
    y = int((1.0 - math.asinh(math.tan(lat)) / math.pi) / 2.0 * n)
    return x, y


def mbtiles_around(
    path: Path, geojson: Path, zooms: range, rgb: tuple[int, int, int], name: str
) -> Path:
    """An MBTiles file of one colour covering a field file's first feature with a wide margin
    (SQLite, rows in TMS order), crediting "Farm Survey 2024"."""
    ring = json.loads(geojson.read_text())["features"][0]["geometry"]["coordinates"][0]
    lons, lats = [p[0] for p in ring], [p[1] for p in ring]
    margin_deg = 0.03
    image = png(rgb, size=256, compressed=True)
    tiles = {}
    for z in zooms:
        x0, y0 = _lonlat_tile(min(lons) - margin_deg, max(lats) + margin_deg, z)
        x1, y1 = _lonlat_tile(max(lons) + margin_deg, min(lats) - margin_deg, z)
        for x in range(x0, x1 + 1):
            for y in range(y0, y1 + 1):
                tiles[(z, x, 2**z - 1 - y)] = image
    metadata = {
        "name": name,
        "format": "png",
        "minzoom": str(zooms.start),
        "maxzoom": str(zooms.stop - 1),
        "attribution": "<a href='https://farm.example'>&copy; Farm Survey 2024</a>",
    }
    return write_mbtiles(path, tiles, metadata)
