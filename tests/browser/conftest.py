"""Fixtures of the browser tests: a real ground station process and Debian's headless Chromium.

The server runs as ``python -m ground_web serve`` on 127.0.0.1 with a free port and a temporary
data directory, exactly as an operator starts it. Chromium is Debian's ``/usr/bin/chromium``,
driven by Playwright with a fresh profile per test. A missing Chromium fails the tests: a browser
test that skips would pass without having run.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from tests.support.processes import stop_process

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ROOT / "tests" / "data" / "fields"
SCREENSHOTS = Path(__file__).resolve().parent / "screenshots"
CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
]
OPERATOR_TOKEN = "operator-token-for-browser-tests-0123456789"
VEHICLE_ID = "uav1"
VEHICLE_TOKEN = "vehicle-token-for-browser-tests-0123456789"
# Generous: two shared cores run the server, the browser and the vehicle at once.
UI_TIMEOUT_MS = 30_000


@dataclass(frozen=True)
class GroundServer:
    base_url: str
    host: str
    port: int
    data_dir: Path
    operator_token: str
    vehicle_id: str
    vehicle_token: str
    log_path: Path

    @property
    def ws_vehicle_url(self) -> str:
        return f"ws://{self.host}:{self.port}/ws/vehicle"

    def client(self) -> httpx.Client:
        return httpx.Client(
            base_url=self.base_url,
            headers={"Authorization": f"Bearer {self.operator_token}"},
            timeout=30.0,
        )


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_healthy(base_url: str, proc: subprocess.Popen[bytes], log_path: Path) -> None:
    # Bounded: at most 600 tries a tenth of a second apart, then the log explains why.
    for _ in range(600):
        if proc.poll() is not None:
            raise RuntimeError(
                f"ground station exited with {proc.returncode}:\n{log_path.read_text()[-4000:]}"
            )
        try:
            if httpx.get(f"{base_url}/healthz", timeout=1.0).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"ground station never became healthy:\n{log_path.read_text()[-4000:]}")


def start_server(
    data_dir: Path,
    log_path: Path,
    *,
    tile_url: str | None = None,
    port: int | None = None,
    extra_env: dict[str, str] | None = None,
) -> tuple[GroundServer, subprocess.Popen[bytes]]:
    """Start ``python -m ground_web serve`` and wait until ``/healthz`` answers."""
    port = port or _free_port()
    host = "127.0.0.1"
    env = dict(os.environ)
    env.update(
        {
            "FIELD_GROUND_OPERATOR_TOKEN": OPERATOR_TOKEN,
            "FIELD_GROUND_VEHICLE_TOKENS": json.dumps({VEHICLE_ID: VEHICLE_TOKEN}),
            "PYTHONUNBUFFERED": "1",
        }
    )
    if tile_url is not None:
        env["FIELD_GROUND_TILE_URL"] = tile_url
    env.update(extra_env or {})
    log = log_path.open("ab")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ground_web",
            "serve",
            "--host",
            host,
            "--port",
            str(port),
            "--data-dir",
            str(data_dir),
        ],
        cwd=ROOT,
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    log.close()
    server = GroundServer(
        base_url=f"http://{host}:{port}",
        host=host,
        port=port,
        data_dir=data_dir,
        operator_token=OPERATOR_TOKEN,
        vehicle_id=VEHICLE_ID,
        vehicle_token=VEHICLE_TOKEN,
        log_path=log_path,
    )
    try:
        _wait_healthy(server.base_url, proc, log_path)
    except BaseException:
        stop_process(proc)
        raise
    return server, proc


@contextlib.contextmanager
def served(
    tmp_path: Path, *, tile_url: str | None = None, extra_env: dict[str, str] | None = None
) -> Iterator[GroundServer]:
    """A ground station with its data and log in ``tmp_path``, stopped when the block ends."""
    server, proc = start_server(
        tmp_path / "ground-data", tmp_path / "ground.log", tile_url=tile_url, extra_env=extra_env
    )
    try:
        yield server
    finally:
        stop_process(proc)


@pytest.fixture
def ground(tmp_path: Path) -> Iterator[GroundServer]:
    """A ground station of its own for each test: nothing leaks between tests."""
    with served(tmp_path) as server:
        yield server


@pytest.fixture(scope="session")
def playwright_instance() -> Iterator[object]:
    if not CHROMIUM.exists():
        pytest.fail(
            f"{CHROMIUM} is missing: install Debian's chromium package (apt-get install chromium)"
        )
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        yield p


#: The screens the UI is checked at: a laptop, a small laptop or tablet, a phone.
VIEWPORTS = {"laptop": (1440, 900), "small": (1024, 768), "phone": (390, 844)}

#: Runs a test once at each of the :data:`VIEWPORTS` (through the ``viewport`` fixture).
ALL_SCREENS = pytest.mark.parametrize(
    "viewport", list(VIEWPORTS.values()), ids=list(VIEWPORTS), indirect=True
)


@pytest.fixture
def viewport(request: pytest.FixtureRequest) -> tuple[int, int]:
    """The page's size; parametrize ``viewport`` indirectly to check another screen."""
    # BROWSER_VIEWPORT=phone runs every single-size test at another screen size.
    default = VIEWPORTS[os.environ.get("BROWSER_VIEWPORT", "laptop")]
    size: tuple[int, int] = getattr(request, "param", default)
    return size


@pytest.fixture
def page(
    playwright_instance: object,
    tmp_path: Path,
    request: pytest.FixtureRequest,
    viewport: tuple[int, int],
) -> Iterator[object]:
    """A page in a fresh Chromium profile; its screenshot is kept, pass or fail."""
    from playwright.sync_api import Playwright, expect

    p: Playwright = playwright_instance  # type: ignore[assignment]
    width, height = viewport
    context = p.chromium.launch_persistent_context(
        str(tmp_path / "chromium-profile"),
        executable_path=str(CHROMIUM),
        args=CHROMIUM_ARGS,
        headless=True,
        viewport={"width": width, "height": height},
        accept_downloads=True,
    )
    context.set_default_timeout(UI_TIMEOUT_MS)
    expect.set_options(timeout=UI_TIMEOUT_MS)
    pg = context.pages[0] if context.pages else context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.errors = errors  # type: ignore[attr-defined]
    try:
        yield pg
    finally:
        SCREENSHOTS.mkdir(exist_ok=True)
        try:
            pg.screenshot(path=str(SCREENSHOTS / f"{request.node.name}.png"))
        finally:
            context.close()
    assert not errors, f"uncaught errors in the page: {errors}"


@pytest.fixture
def one_field_geojson(tmp_path: Path) -> Path:
    """A real field (Dutch parcel from the fiboa test data) as a one-feature GeoJSON file."""
    collection = json.loads((FIELDS / "fiboa_cli.geojson").read_text())
    feature = next(f for f in collection["features"] if f["properties"]["name"] == "fiboa_nl_24")
    path = tmp_path / "fiboa_nl_24.geojson"
    path.write_text(json.dumps({"type": "FeatureCollection", "features": [feature]}))
    return path
