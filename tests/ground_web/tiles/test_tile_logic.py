"""The pure decisions of the offline map: addresses, the TMS flip, upstream answers, LRU."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydantic import ValidationError

from ground_web.settings import GroundSettings
from ground_web.tiles.errors import (
    MBTilesError,
    TileAddressError,
    TileMissingError,
    UpstreamFailedError,
    UpstreamUnavailableError,
)
from ground_web.tiles.grid import (
    MAX_ZOOM,
    TileAddress,
    expand_template,
    parse_tile_address,
    plain_attribution,
    template_host,
    tms_row,
)
from ground_web.tiles.lru import eviction_plan
from ground_web.tiles.metadata import parse_metadata
from ground_web.tiles.policy import judge_answer, retry_wait_s
from tests.ground_web.tiles.upstream_server import JPEG, png
from tests.test_purity import FORBIDDEN, ROOT, _imported_roots

PURE = ["errors.py", "grid.py", "lru.py", "metadata.py", "policy.py"]
TILE = TileAddress(3, 4, 2)


@pytest.mark.parametrize("name", PURE)
def test_the_tile_decisions_do_no_io(name: str) -> None:
    bad = _imported_roots(ROOT / "ground_web" / "tiles" / name) & (FORBIDDEN | {"os", "pathlib"})
    assert not bad, f"ground_web/tiles/{name} imports {sorted(bad)}"


@st.composite
def tiles(draw: st.DrawFn) -> TileAddress:
    z = draw(st.integers(0, MAX_ZOOM))
    last = 2**z - 1
    return TileAddress(z, draw(st.integers(0, last)), draw(st.integers(0, last)))


@given(tiles())
def test_the_tms_flip_is_its_own_inverse_and_stays_in_range(tile: TileAddress) -> None:
    row = tms_row(tile.z, tile.y)
    assert 0 <= row < 2**tile.z and tms_row(tile.z, row) == tile.y


@given(tiles())
def test_every_valid_address_parses_back(tile: TileAddress) -> None:
    assert parse_tile_address(str(tile.z), str(tile.x), str(tile.y)) == tile


@pytest.mark.parametrize(
    ("z", "x", "y", "message"),
    [
        ("3", "8", "0", "x 8 is outside 0..7 at zoom 3"),
        ("3", "0", "8", "y 8 is outside 0..7 at zoom 3"),
        ("99", "0", "0", "z 99 is outside 0..24"),
        ("３", "0", "0", "z '３' is not a whole number"),  # a full-width digit
        ("1", "+1", "0", "x '+1' is not a whole number"),
        ("1", "0", " 1", "y ' 1' is not a whole number"),
        ("1", "0", "1" * 10, "is not a whole number of at most 8 digits"),
    ],
)
def test_bad_addresses_name_the_value(z: str, x: str, y: str, message: str) -> None:
    with pytest.raises(TileAddressError, match=message.replace("+", r"\+")):
        parse_tile_address(z, x, y)


def test_templates_fill_every_placeholder_and_keep_a_tile_on_one_subdomain() -> None:
    template = "https://{s}.t.example.org/{z}/{x}/{y}.png?key=k"
    urls = {expand_template(template, TILE) for _ in range(3)}
    assert urls == {"https://a.t.example.org/3/4/2.png?key=k"}
    assert expand_template("https://t.example.org/{z}/{x}/{-y}", TILE).endswith("/3/4/5")
    assert template_host(template) == "{s}.t.example.org"


@pytest.mark.parametrize(
    ("status", "declared", "body", "error", "fragment"),
    [
        (404, "text/plain", b"", TileMissingError, "h.org has no tile 3/4/2 (HTTP 404)"),
        (410, "", b"", TileMissingError, "HTTP 410"),
        (429, "", b"", UpstreamUnavailableError, "slow down"),
        (503, "", b"", UpstreamFailedError, "answered tile 3/4/2 with HTTP 503"),
        (200, "image/png", b"", UpstreamFailedError, "with image/png, not an image"),
        (200, "", b"GIF", UpstreamFailedError, "with no content type, not an image"),
    ],
)
def test_upstream_answers_that_are_not_tiles(
    status: int, declared: str, body: bytes, error: type[Exception], fragment: str
) -> None:
    with pytest.raises(error, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        judge_answer(status, declared, body, TILE, "h.org")


def test_the_bytes_decide_the_media_type() -> None:
    assert judge_answer(200, "application/octet-stream", png((1, 2, 3)), TILE, "h") == "image/png"
    assert judge_answer(200, "image/png", JPEG, TILE, "h") == "image/jpeg"


def test_the_upstream_is_left_alone_for_the_retry_time() -> None:
    assert retry_wait_s(None, 1000.0, 30.0) == 0.0
    assert retry_wait_s(1000.0, 1000.0, 30.0) == 30.0
    assert retry_wait_s(1000.0, 1031.0, 30.0) == 0.0
    assert retry_wait_s(1000.0, 1000.0, 0.0) == 0.0


@given(
    sizes=st.lists(st.integers(1, 500), max_size=30),
    incoming=st.integers(1, 600),
    bound=st.integers(0, 5000),
)
def test_an_eviction_plan_always_makes_room_and_evicts_oldest_first(
    sizes: list[int], incoming: int, bound: int
) -> None:
    # The stored entries themselves fit (the cache never holds more than its bound).
    kept: list[int] = []
    for size in sizes:
        if sum(kept) + size <= bound:
            kept.append(size)
    entries = list(enumerate(kept))
    plan = eviction_plan(iter(entries), sum(kept), incoming, bound)
    if incoming > bound:
        assert plan is None
        return
    assert plan is not None
    assert plan == [key for key, _ in entries[: len(plan)]]  # a prefix: least recent first
    remaining = sum(kept) - sum(kept[key] for key in plan)
    assert remaining + incoming <= bound
    if plan:  # and no more than needed
        assert remaining + kept[plan[-1]] + incoming > bound


def test_an_eviction_plan_reads_the_entries_only_as_far_as_needed() -> None:
    read: list[int] = []

    def oldest_first():  # type: ignore[no-untyped-def]
        for key in range(1000):
            read.append(key)
            yield key, 10

    assert eviction_plan(oldest_first(), 10_000, 25, 10_000) == [0, 1, 2]
    assert read == [0, 1, 2]


def test_mbtiles_metadata_is_read_leniently_but_vector_tiles_are_refused() -> None:
    info = parse_metadata({"name": "  Farm \n 2024 ", "bounds": "nonsense", "maxzoom": "x"})
    assert info.name == "Farm 2024" and info.bounds_deg is None and info.max_zoom is None
    assert parse_metadata({"minzoom": "9", "maxzoom": "3"}).min_zoom is None
    assert parse_metadata({"format": "JPG"}).content_type == "image/jpeg"
    with pytest.raises(MBTilesError, match="'mvt' holds vector tiles"):
        parse_metadata({"format": "mvt"})
    with pytest.raises(MBTilesError, match="'tiff' is not a raster format the map draws"):
        parse_metadata({"format": "tiff"})


def test_attribution_html_becomes_short_plain_text() -> None:
    html = '<a href="https://www.openstreetmap.org/copyright">&copy; OpenStreetMap</a>, <b>x</b>'
    assert plain_attribution(html) == "© OpenStreetMap, x"
    assert len(plain_attribution("© " + "long " * 200)) == 300


@pytest.mark.parametrize(
    ("values", "fragment"),
    [
        ({"tile_source_url": "/tiles/{z}/{x}/{y}.png"}, "absolute http:// or https:// URL"),
        ({"tile_source_url": "ftp://t.example.org/{z}/{x}/{y}"}, "absolute http://"),
        ({"tile_url": "https://t.example.org/{z}/{y}.png"}, "must contain {z}, {x} and {y}"),
        (
            {
                "tile_url": "https://a.org/{z}/{x}/{y}",
                "tile_source_url": "https://b.org/{z}/{x}/{y}",
            },
            "older name of tile_source_url",
        ),
        ({"tile_cache_max_mb": -1}, "tile_cache_max_mb"),
    ],
)
def test_tile_settings_are_checked(values: dict[str, object], fragment: str) -> None:
    with pytest.raises(ValidationError, match=fragment.replace("{", r"\{").replace("}", r"\}")):
        GroundSettings(data_dir=Path("unused"), **values)  # type: ignore[arg-type]


def test_tile_url_is_the_older_name_of_the_source(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FIELD_GROUND_TILE_URL", "https://t.example.org/{z}/{x}/{y}.png")
    assert GroundSettings().tile_upstream == "https://t.example.org/{z}/{x}/{y}.png"
    monkeypatch.setenv("FIELD_GROUND_TILE_URL", "")
    monkeypatch.setenv("FIELD_GROUND_TILE_SOURCE_URL", "https://s.example.org/{z}/{x}/{y}")
    assert GroundSettings().tile_upstream == "https://s.example.org/{z}/{x}/{y}"
