"""Security headers on every response and the Origin check of /ws/ui, over real sockets."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import InvalidStatus

from tests.ground_web.api.conftest import OPERATOR_TOKEN, Ground, make_settings


def _directives(csp: str) -> dict[str, list[str]]:
    return {d.split()[0]: d.split()[1:] for d in (p.strip() for p in csp.split(";")) if d}


@pytest.mark.parametrize(
    ("path", "authorised"),
    [
        ("/", False),
        ("/js/app.js", False),
        ("/api/config", False),
        ("/api/fences", True),
        ("/api/fences", False),  # a 401 carries them too
        ("/no/such/file", False),
        ("/openapi.json", False),
    ],
)
def test_every_response_carries_the_headers(ground: Ground, path: str, authorised: bool) -> None:
    response = ground.client(token=OPERATOR_TOKEN if authorised else None).get(path)
    headers = response.headers
    assert headers["x-content-type-options"] == "nosniff"
    assert headers["referrer-policy"] == "no-referrer"
    assert headers["x-frame-options"] == "DENY"
    csp = _directives(headers["content-security-policy"])
    assert csp["frame-ancestors"] == ["'none'"]
    assert csp["script-src"] == ["'self'"] and csp["style-src"] == ["'self'"]
    assert csp["object-src"] == ["'none'"]


def test_the_ui_page_has_no_inline_script_or_style(ground: Ground) -> None:
    """The strict policy only fits while index.html keeps scripts and styles in files."""
    html = ground.client(token=None).get("/").text
    assert not re.search(r"<script(?![^>]*\bsrc=)[^>]*>", html)
    assert "<style" not in html and " style=" not in html
    assert not re.search(r"\son[a-z]+=", html)  # no inline event handlers


def test_docs_pages_allow_their_own_inline_script_by_hash(ground: Ground) -> None:
    client = ground.client(token=None)
    swagger = client.get("/docs")
    csp = _directives(swagger.headers["content-security-policy"])
    hashes = [s for s in csp["script-src"] if s.startswith("'sha256-")]
    assert len(hashes) == len(re.findall(r"<script>", swagger.text)) >= 1
    assert csp["frame-ancestors"] == ["'none'"] and "'unsafe-inline'" not in csp["script-src"]
    redoc = _directives(client.get("/redoc").headers["content-security-policy"])
    assert "'unsafe-inline'" in redoc["style-src"] and "blob:" in redoc["worker-src"]
    head = client.head("/")
    assert head.status_code == 200 and "content-security-policy" in head.headers


def test_a_tile_source_adds_no_host_to_the_policy(tmp_path: Path) -> None:
    """The browser loads tiles from the station's /tiles, which fetches them upstream."""
    ground = Ground(
        tmp_path, make_settings(tmp_path, tile_url="https://{s}.tiles.example.org/{z}/{x}/{y}.png")
    )
    ground.start()
    try:
        client = ground.client(token=None)
        csp = _directives(client.get("/").headers["content-security-policy"])
        assert csp["img-src"] == ["'self'", "data:", "blob:"]
        assert client.get("/api/config").json()["tile_url"] == "/tiles/{z}/{x}/{y}"
    finally:
        ground.stop()


async def test_ws_ui_refuses_a_foreign_origin(ground: Ground) -> None:
    with pytest.raises(InvalidStatus) as refused:
        async with connect(ground.ws_ui_url, proxy=None, origin="https://evil.example"):  # type: ignore[arg-type]
            pass
    assert refused.value.response.status_code == 403
    own = f"http://127.0.0.1:{ground.port}"
    async with connect(ground.ws_ui_url, proxy=None, origin=own) as ws:  # type: ignore[arg-type]
        assert '"type":"vehicle"' in str(await ws.recv())


async def test_ws_ui_accepts_a_configured_origin(tmp_path: Path) -> None:
    allowed = "https://field.example.org"
    ground = Ground(tmp_path, make_settings(tmp_path, ui_allowed_origins=allowed))
    ground.start()
    try:
        async with connect(ground.ws_ui_url, proxy=None, origin=allowed) as ws:  # type: ignore[arg-type]
            assert '"type":"vehicle"' in str(await ws.recv())
        with pytest.raises(InvalidStatus):
            async with connect(ground.ws_ui_url, proxy=None, origin="https://other.example"):  # type: ignore[arg-type]
                pass
    finally:
        ground.stop()
