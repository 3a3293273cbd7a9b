"""The two SQLite adapters on real files: the bounded cache and the MBTiles reader."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from ground_web.tiles.cache import TileCache
from ground_web.tiles.errors import MBTilesError
from ground_web.tiles.grid import TileAddress
from ground_web.tiles.mbtiles import MBTilesReader
from tests.ground_web.tiles.upstream_server import png, write_mbtiles

TILE_BYTES = len(png((0, 0, 0)))


def _held(cache: TileCache) -> tuple[int, int]:
    stats = cache.stats()
    return stats.tiles, stats.held_bytes


def test_the_cache_keeps_what_fits_and_replaces_a_tile_in_place(tmp_path: Path) -> None:
    cache = TileCache.open(tmp_path / "cache.sqlite3", bound_bytes=3 * TILE_BYTES)
    try:
        for y in range(10):
            assert cache.put("src", TileAddress(5, 0, y), png((y, 0, 0)), "image/png", 0.0)
            tiles, held = _held(cache)
            assert held <= 3 * TILE_BYTES and tiles == min(y + 1, 3)
        assert cache.put("src", TileAddress(5, 0, 9), png((1, 1, 1)), "image/png", 0.0)
        assert _held(cache) == (3, 3 * TILE_BYTES)
        assert cache.get("src", TileAddress(5, 0, 9)) == (png((1, 1, 1)), "image/png")
        assert cache.get("other-source", TileAddress(5, 0, 9)) is None
        # larger than the whole bound: served by the caller, never stored, nothing evicted
        assert not cache.put("src", TileAddress(5, 1, 1), bytes(4 * TILE_BYTES), "image/png", 0.0)
        assert _held(cache) == (3, 3 * TILE_BYTES)
    finally:
        cache.close()


def test_a_lowered_bound_trims_the_cache_at_the_next_start_oldest_first(tmp_path: Path) -> None:
    path = tmp_path / "cache.sqlite3"
    cache = TileCache.open(path, bound_bytes=10 * TILE_BYTES)
    for y in range(6):
        cache.put("src", TileAddress(5, 0, y), png((y, 0, 0)), "image/png", 0.0)
    cache.get("src", TileAddress(5, 0, 0))  # used last
    cache.close()

    cache = TileCache.open(path, bound_bytes=2 * TILE_BYTES)
    try:
        assert _held(cache) == (2, 2 * TILE_BYTES)
        assert cache.get("src", TileAddress(5, 0, 0)) is not None
        assert cache.get("src", TileAddress(5, 0, 5)) is not None
    finally:
        cache.close()


def test_an_unreadable_cache_file_is_replaced_by_an_empty_one(tmp_path: Path) -> None:
    path = tmp_path / "cache.sqlite3"
    path.write_bytes(b"this is not a database, it was cut short by a power loss" * 100)
    cache = TileCache.open(path, bound_bytes=TILE_BYTES * 4)
    try:
        assert _held(cache) == (0, 0)
        assert cache.put("src", TileAddress(1, 0, 0), png((9, 9, 9)), "image/png", 0.0)
    finally:
        cache.close()


def test_an_mbtiles_file_with_a_tiles_view_and_no_zooms_in_its_metadata(tmp_path: Path) -> None:
    """The layout of mbutil and many tools: deduplicated images behind a ``tiles`` view."""
    path = tmp_path / "dedup.mbtiles"
    db = sqlite3.connect(path)
    db.executescript(
        """
        CREATE TABLE metadata (name TEXT, value TEXT);
        CREATE TABLE map (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER,
                          tile_id TEXT);
        CREATE TABLE images (tile_id TEXT, tile_data BLOB);
        CREATE VIEW tiles AS SELECT map.zoom_level AS zoom_level,
            map.tile_column AS tile_column, map.tile_row AS tile_row,
            images.tile_data AS tile_data
            FROM map JOIN images ON images.tile_id = map.tile_id;
        INSERT INTO metadata VALUES ('name', 'Dedup'), ('format', 'png');
        INSERT INTO map VALUES (3, 2, 5, 'sea'), (4, 4, 10, 'sea'), (4, 5, 10, 'land');
        """
    )
    db.executemany(
        "INSERT INTO images VALUES (?, ?)", [("sea", png((0, 0, 200))), ("land", png((0, 200, 0)))]
    )
    db.commit()
    db.close()
    reader = MBTilesReader.open(path)
    try:
        assert (reader.info.min_zoom, reader.info.max_zoom) == (3, 4)
        # XYZ row 2 at zoom 3 is TMS row 5; at zoom 4 XYZ row 5 is TMS row 10
        assert reader.read(TileAddress(3, 2, 2)) == (png((0, 0, 200)), "image/png")
        assert reader.read(TileAddress(4, 5, 5)) == (png((0, 200, 0)), "image/png")
        assert reader.read(TileAddress(3, 2, 5)) is None
    finally:
        reader.close()
    assert reader.read(TileAddress(3, 2, 2)) is None  # closed (replaced): a miss, not a crash


@pytest.mark.parametrize(
    ("tiles", "metadata", "fragment"),
    [
        ({}, {"format": "png"}, "holds no tiles"),
        ({(0, 0, 0): b"\x1f\x8b\x08gzip"}, {}, "'pbf' holds vector tiles"),
        ({(0, 0, 0): b"<svg/>"}, {}, "declares no format and its tiles are not raster images"),
    ],
)
def test_unusable_mbtiles_files_say_why(
    tmp_path: Path,
    tiles: dict[tuple[int, int, int], bytes],
    metadata: dict[str, str],
    fragment: str,
) -> None:
    path = write_mbtiles(tmp_path / "bad.mbtiles", tiles, metadata)
    with pytest.raises(MBTilesError, match=fragment):
        MBTilesReader.open(path)


def test_a_missing_mbtiles_file_says_where_it_was_looked_for(tmp_path: Path) -> None:
    with pytest.raises(MBTilesError, match=r"cannot read MBTiles file .*nowhere\.mbtiles"):
        MBTilesReader.open(tmp_path / "nowhere.mbtiles")
