"""Offline maps over real sockets: a station proxying and caching a real tile server on loopback.

The upstream is a small HTTP server in a thread (``tests/ground_web/tiles/upstream_server.py``)
that counts what it is asked; the station is the real app under uvicorn, as in the other API
tests. Stopping the upstream closes its port, as a field without network does.
"""

from __future__ import annotations

import asyncio
import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.ground_web.api.conftest import Ground, make_settings
from tests.ground_web.tiles.upstream_server import (
    JPEG,
    UpstreamServer,
    png,
    tile_png,
    write_mbtiles,
)

ATTRIBUTION = "© Test Tiles contributors"
TILE_BYTES = len(tile_png(3, 4, 2))
RED, BLUE = png((220, 30, 30)), png((30, 30, 220))
FARM_METADATA = {
    "name": "Farm survey 2024",
    "format": "png",
    "bounds": "5.0,52.0,5.5,52.3",
    "minzoom": "1",
    "maxzoom": "2",
    "attribution": '<a href="https://farm.example">&copy; Farm Survey</a> 2024',
}


@pytest.fixture
def upstream() -> Iterator[UpstreamServer]:
    with UpstreamServer() as server:
        yield server


StartStation = Callable[..., Ground]


@pytest.fixture
def start_station(tmp_path: Path) -> Iterator[StartStation]:
    """Starts a station with the test's own settings; all it started are stopped afterwards."""
    started: list[Ground] = []

    def start(**overrides: Any) -> Ground:
        ground = Ground(tmp_path, make_settings(tmp_path, **overrides))
        ground.start()
        started.append(ground)
        return ground

    yield start
    for ground in started:
        ground.stop()


@pytest.fixture
def station(upstream: UpstreamServer, start_station: StartStation) -> Ground:
    """A station whose tiles come from the loopback upstream, retrying it at once."""
    return start_station(
        tile_source_url=upstream.url_template,
        tile_source_attribution=ATTRIBUTION,
        tile_source_retry_s=0,
    )


def _cached(ground: Ground) -> list[tuple[int, int, int, int]]:
    """(z, x, y, size_bytes) of every tile in the station's cache file, read directly."""
    path = ground.settings.tiles_dir / "cache.sqlite3"
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return [tuple(row) for row in db.execute("SELECT z, x, y, size_bytes FROM tiles")]
    finally:
        db.close()


def test_first_fetch_goes_upstream_then_the_cache_serves_it_also_offline(
    station: Ground, upstream: UpstreamServer
) -> None:
    client = station.client(token=None)  # tiles need no token: an <img> cannot send one
    first = client.get("/tiles/3/4/2")
    assert first.status_code == 200, first.text
    assert first.content == tile_png(3, 4, 2)
    assert first.headers["content-type"] == "image/png"
    assert first.headers["x-tile-source"] == "upstream"
    assert upstream.requests == {"3/4/2": 1}
    assert upstream.user_agents[0].startswith("field-inspection-ground/")

    second = client.get("/tiles/3/4/2")
    assert second.headers["x-tile-source"] == "cache" and second.content == first.content
    assert upstream.requests == {"3/4/2": 1}

    upstream.stop()  # the field: no network
    offline = client.get("/tiles/3/4/2")
    assert offline.status_code == 200 and offline.headers["x-tile-source"] == "cache"
    assert offline.content == first.content

    missing = client.get("/tiles/3/4/3")
    assert missing.status_code == 503
    detail = missing.json()["detail"]
    assert "3/4/3" in detail and upstream.host in detail and "cannot be reached" in detail
    assert missing.headers["cache-control"] == "no-store"


def test_the_content_type_is_kept(station: Ground, upstream: UpstreamServer) -> None:
    upstream.faults["5/1/1"] = "jpeg"
    client = station.client(token=None)
    for source in ("upstream", "cache"):
        response = client.get("/tiles/5/1/1")
        assert response.headers["x-tile-source"] == source
        assert response.headers["content-type"] == "image/jpeg" and response.content == JPEG


async def test_concurrent_requests_for_a_missing_tile_fetch_it_once(
    station: Ground, upstream: UpstreamServer
) -> None:
    upstream.faults["7/10/20"] = "hold"
    tiles = station.server.app.state.tiles  # type: ignore[union-attr]
    async with httpx.AsyncClient(base_url=station.base_url, trust_env=False, timeout=30) as client:
        requests = [asyncio.create_task(client.get("/tiles/7/10/20")) for _ in range(6)]
        for _ in range(500):  # bounded: up to 10 s for all six to wait on the one fetch
            if tiles.in_flight().get("7/10/20") == 6:
                break
            await asyncio.sleep(0.02)
        assert tiles.in_flight() == {"7/10/20": 6}
        upstream.release.set()
        answers = await asyncio.gather(*requests)
    assert [a.status_code for a in answers] == [200] * 6
    assert all(a.content == tile_png(7, 10, 20) for a in answers)
    assert upstream.requests["7/10/20"] == 1
    assert tiles.in_flight() == {}


@pytest.mark.parametrize(
    ("fault", "status", "fragment"),
    [
        ("404", 404, "has no tile 4/3/3 (HTTP 404)"),
        ("500", 502, "answered tile 4/3/3 with HTTP 500"),
        ("html", 502, "answered tile 4/3/3 with text/html, not an image"),
        ("429", 503, "asks the station to slow down"),
    ],
)
def test_upstream_errors_are_clear_and_never_cached(
    station: Ground, upstream: UpstreamServer, fault: str, status: int, fragment: str
) -> None:
    client = station.client(token=None)
    upstream.faults["4/3/3"] = fault
    refused = client.get("/tiles/4/3/3")
    assert refused.status_code == status
    assert fragment in refused.json()["detail"] and upstream.host in refused.json()["detail"]
    assert refused.headers["cache-control"] == "no-store"
    assert _cached(station) == []

    del upstream.faults["4/3/3"]  # the upstream recovers: the tile is fetched, not an error
    fetched = client.get("/tiles/4/3/3")
    assert fetched.status_code == 200 and fetched.headers["x-tile-source"] == "upstream"
    assert upstream.requests["4/3/3"] == 2


def test_a_timeout_is_504_and_the_station_then_leaves_the_upstream_alone(
    upstream: UpstreamServer, start_station: StartStation
) -> None:
    ground = start_station(
        tile_source_url=upstream.url_template,
        tile_fetch_timeout_s=0.3,
        tile_source_retry_s=600,
    )
    client = ground.client(token=None)
    upstream.faults["6/1/1"] = "hold"
    slow = client.get("/tiles/6/1/1")
    assert slow.status_code == 504
    assert (
        "6/1/1" in slow.json()["detail"] and "did not answer within 0.3 s" in slow.json()["detail"]
    )
    upstream.release.set()

    # Other tiles it lacks fail at once for a while, without asking the upstream.
    backing_off = client.get("/tiles/6/2/2")
    assert backing_off.status_code == 503
    assert "asks it again in" in backing_off.json()["detail"]
    assert upstream.requests["6/2/2"] == 0


def test_the_cache_stays_within_its_bound_and_evicts_the_least_recently_used(
    upstream: UpstreamServer, start_station: StartStation
) -> None:
    bound_bytes = int(2.5 * TILE_BYTES)  # room for two tiles
    ground = start_station(
        tile_source_url=upstream.url_template,
        tile_source_retry_s=0,
        tile_cache_max_mb=bound_bytes / 1e6,
    )
    client = ground.client(token=None)
    for y in (1, 2):
        assert client.get(f"/tiles/8/0/{y}").headers["x-tile-source"] == "upstream"
    assert client.get("/tiles/8/0/1").headers["x-tile-source"] == "cache"  # 8/0/1 used last
    assert client.get("/tiles/8/0/3").status_code == 200  # evicts 8/0/2, the least recent
    assert sorted((z, x, y) for z, x, y, _ in _cached(ground)) == [(8, 0, 1), (8, 0, 3)]

    for y in range(4, 12):  # never past the bound, however many tiles pass through
        assert client.get(f"/tiles/8/0/{y}").status_code == 200
        held = _cached(ground)
        assert len(held) == 2 and sum(size for *_, size in held) <= bound_bytes
    cache = client.get("/api/config").json()["tiles"]["cache"]
    assert cache["tiles"] == 2 and cache["held_mb"] <= cache["max_mb"]

    upstream.stop()
    assert client.get("/tiles/8/0/11").headers["x-tile-source"] == "cache"
    assert client.get("/tiles/8/0/2").status_code == 503  # evicted, and nowhere to fetch it


def _farm_mbtiles(tmp_path: Path) -> Path:
    # Zoom 1, column 0: TMS row 0 is the southern tile, row 1 the northern one.
    return write_mbtiles(
        tmp_path / "farm.mbtiles", {(1, 0, 0): RED, (1, 0, 1): BLUE}, FARM_METADATA
    )


def test_mbtiles_come_first_with_rows_flipped_then_the_upstream(
    tmp_path: Path, upstream: UpstreamServer, start_station: StartStation
) -> None:
    ground = start_station(
        tile_source_url=upstream.url_template,
        tile_source_attribution=ATTRIBUTION,
        tile_mbtiles_path=_farm_mbtiles(tmp_path),
    )
    client = ground.client(token=None)
    north = client.get("/tiles/1/0/0")  # XYZ row 0 is the north: TMS row 1
    assert north.headers["x-tile-source"] == "mbtiles" and north.content == BLUE
    south = client.get("/tiles/1/0/1")
    assert south.headers["x-tile-source"] == "mbtiles" and south.content == RED
    assert upstream.total() == 0
    elsewhere = client.get("/tiles/1/1/0")  # not in the file: the upstream has it
    assert elsewhere.headers["x-tile-source"] == "upstream"
    assert elsewhere.content == tile_png(1, 1, 0)

    config = client.get("/api/config").json()
    assert config["tile_url"] == "/tiles/{z}/{x}/{y}"
    tiles = config["tiles"]
    assert tiles["attribution"] == f"© Farm Survey 2024 | {ATTRIBUTION}"
    assert tiles["mbtiles"] == {
        "name": "Farm survey 2024",
        "attribution": "© Farm Survey 2024",
        "format": "png",
        "bounds_deg": [5.0, 52.0, 5.5, 52.3],
        "min_zoom": 1,
        "max_zoom": 2,
        "file": "farm.mbtiles",
        "uploaded": False,
    }
    assert tiles["upstream"]["host"] == upstream.host and tiles["max_zoom"] == 19
    assert upstream.url_template not in str(config)  # a template may hold an API key


def test_mbtiles_alone_serve_the_field_with_no_upstream(
    tmp_path: Path, start_station: StartStation
) -> None:
    ground = start_station(tile_mbtiles_path=_farm_mbtiles(tmp_path))
    client = ground.client(token=None)
    assert client.get("/tiles/1/0/0").content == BLUE
    missing = client.get("/tiles/1/1/0")
    assert missing.status_code == 404
    assert "1/1/0 is not in the MBTiles file farm.mbtiles" in missing.json()["detail"]
    too_deep = client.get("/tiles/3/0/0")
    assert too_deep.status_code == 404 and "z 3" in too_deep.json()["detail"]
    tiles = client.get("/api/config").json()["tiles"]
    assert tiles["max_zoom"] == 2 and tiles["upstream"] is None and tiles["cache"] is None
    assert tiles["attribution"] == "© Farm Survey 2024"


def test_a_drone_survey_deeper_than_the_upstream_never_sends_it_deep_requests(
    tmp_path: Path, upstream: UpstreamServer, start_station: StartStation
) -> None:
    z, x, row = 21, 1_000_000, 700_000
    survey = write_mbtiles(
        tmp_path / "survey.mbtiles",
        {(z, x, row): RED},
        {"format": "png", "minzoom": "21", "maxzoom": "21"},
    )
    ground = start_station(tile_source_url=upstream.url_template, tile_mbtiles_path=survey)
    client = ground.client(token=None)
    y = 2**z - 1 - row
    assert client.get(f"/tiles/{z}/{x}/{y}").content == RED
    beside = client.get(f"/tiles/{z}/{x + 1}/{y}")
    assert beside.status_code == 404 and "is not in the MBTiles file survey.mbtiles" in beside.text
    assert client.get("/api/config").json()["tiles"]["max_zoom"] == 21
    assert upstream.total() == 0  # the upstream goes to zoom 19 only


def test_an_mbtiles_file_is_uploaded_kept_over_a_restart_and_removed(
    tmp_path: Path, start_station: StartStation
) -> None:
    ground = start_station()
    operator, anonymous = ground.client(), ground.client(token=None)
    farm = _farm_mbtiles(tmp_path).read_bytes()
    assert anonymous.put("/api/tiles/mbtiles", content=farm).status_code == 401
    assert anonymous.get("/tiles/1/0/0").status_code == 404

    loaded = operator.put("/api/tiles/mbtiles", content=farm)
    assert loaded.status_code == 200, loaded.text
    assert loaded.json()["mbtiles"]["name"] == "Farm survey 2024"
    assert loaded.json()["tiles"]["mbtiles"]["uploaded"] is True
    assert anonymous.get("/tiles/1/0/0").content == BLUE

    ground.restart()
    operator, anonymous = ground.client(), ground.client(token=None)
    assert anonymous.get("/tiles/1/0/1").content == RED
    assert operator.delete("/api/tiles/mbtiles").status_code == 204
    assert anonymous.get("/tiles/1/0/1").status_code == 404
    assert operator.delete("/api/tiles/mbtiles").status_code == 404


def test_unusable_uploads_are_refused_and_change_nothing(
    tmp_path: Path, start_station: StartStation
) -> None:
    ground = start_station(tile_mbtiles_max_upload_mb=0.1)
    operator = ground.client()
    farm = _farm_mbtiles(tmp_path).read_bytes()
    assert operator.put("/api/tiles/mbtiles", content=farm)
    no_tiles = tmp_path / "empty.sqlite"
    db = sqlite3.connect(no_tiles)
    db.execute("CREATE TABLE metadata (name TEXT, value TEXT)")
    db.close()
    vector = write_mbtiles(
        tmp_path / "vector.mbtiles", {(0, 0, 0): b"\x1f\x8b..."}, {"format": "pbf"}
    )
    cases = [
        (b"", 422, "the upload is empty"),
        (b"<html>not a map</html>", 422, "not an SQLite file"),
        (no_tiles.read_bytes(), 422, "no tiles table"),
        (vector.read_bytes(), 422, "vector tiles"),
        # damaged after its header: named as the upload, not by the station's temporary file
        (farm[:1024], 422, "the upload is not a readable MBTiles file: database disk image"),
        (b"SQLite format 3\x00" + bytes(200_000), 413, "exceeds the limit"),
    ]
    for body, status, fragment in cases:
        refused = operator.put("/api/tiles/mbtiles", content=body)
        assert refused.status_code == status, (fragment, refused.text)
        assert fragment in refused.json()["detail"]
        assert ".part" not in refused.json()["detail"]
    # the file loaded first still serves, and no part-files are left behind
    assert operator.get("/tiles/1/0/0").content == BLUE
    assert sorted(p.name for p in ground.settings.tiles_dir.iterdir()) == ["uploaded.mbtiles"]


def test_a_configured_mbtiles_file_cannot_be_replaced_over_the_api(
    tmp_path: Path, start_station: StartStation
) -> None:
    path = _farm_mbtiles(tmp_path)
    ground = start_station(tile_mbtiles_path=path)
    operator = ground.client()
    for response in (
        operator.put("/api/tiles/mbtiles", content=path.read_bytes()),
        operator.delete("/api/tiles/mbtiles"),
    ):
        assert response.status_code == 409
        assert "FIELD_GROUND_TILE_MBTILES_PATH" in response.json()["detail"]


def test_a_broken_configured_file_is_a_warning_not_a_dead_station(
    tmp_path: Path, start_station: StartStation
) -> None:
    broken = tmp_path / "broken.mbtiles"
    broken.write_bytes(b"PK\x03\x04 a zip, not SQLite")
    ground = start_station(tile_mbtiles_path=broken)
    tiles = ground.client(token=None).get("/api/config").json()["tiles"]
    assert tiles["url"] is None
    assert tiles["warnings"] == [
        "the MBTiles file is not used: broken.mbtiles is not an SQLite file, so not an MBTiles file"
    ]


@pytest.mark.parametrize(
    ("path", "status", "fragment"),
    [
        ("/tiles/25/0/0", 400, "z 25 is outside 0..24"),
        ("/tiles/2/4/0", 400, "x 4 is outside 0..3 at zoom 2"),
        ("/tiles/2/0/9", 400, "y 9 is outside 0..3 at zoom 2"),
        ("/tiles/a/0/0", 400, "z 'a' is not a whole number"),
        ("/tiles/2/-1/0", 400, "x '-1' is not a whole number"),
        ("/tiles/2/0/1.5", 400, "y '1.5' is not a whole number"),
        ("/tiles/20/0/0", 404, "z 20 is deeper than the tile sources go (19)"),
    ],
)
def test_bad_tile_addresses_name_the_value(
    station: Ground, upstream: UpstreamServer, path: str, status: int, fragment: str
) -> None:
    response = station.client(token=None).get(path)
    assert response.status_code == status
    assert fragment in response.json()["detail"]
    assert upstream.total() == 0


def test_without_any_tile_source_the_map_is_the_grid(start_station: StartStation) -> None:
    ground = start_station()
    client = ground.client(token=None)
    config = client.get("/api/config").json()
    assert config["tile_url"] is None and config["tiles"]["attribution"] is None
    missing = client.get("/tiles/1/0/0")
    assert missing.status_code == 404 and "no map tiles" in missing.json()["detail"]


def test_the_old_tile_url_setting_now_goes_through_the_station(
    upstream: UpstreamServer, start_station: StartStation
) -> None:
    ground = start_station(tile_url=upstream.url_template)
    client = ground.client(token=None)
    config = client.get("/api/config").json()
    assert config["tile_url"] == "/tiles/{z}/{x}/{y}"
    assert config["tiles"]["attribution"] == f"Map tiles: {upstream.host}"
    assert config["tiles"]["warnings"] == [
        f"tiles from {upstream.host} have no attribution: set "
        "FIELD_GROUND_TILE_SOURCE_ATTRIBUTION to what its licence asks for"
    ]
    assert client.get("/tiles/2/1/1").headers["x-tile-source"] == "upstream"


def test_the_operator_clears_the_cache(station: Ground, upstream: UpstreamServer) -> None:
    client = station.client()
    client.get("/tiles/2/1/1")
    assert station.client(token=None).delete("/api/tiles/cache").status_code == 401
    assert client.delete("/api/tiles/cache").json() == {"tiles_removed": 1}
    assert client.get("/tiles/2/1/1").headers["x-tile-source"] == "upstream"
    assert upstream.requests["2/1/1"] == 2
