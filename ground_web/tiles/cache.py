"""The station's tile cache: one SQLite file in the data folder, bounded, least recently used out.

Each tile is kept with its media type under the upstream it came from (a digest of the
template, so changing the source never serves another source's tiles). Storing a tile first
evicts the least recently used ones until the tiles held plus the new one fit in the bound
(:func:`~ground_web.tiles.lru.eviction_plan` decides); a tile larger than the bound is served but
not kept. Reading a tile marks it used. The bound counts the tiles' bytes; SQLite adds its page
overhead on disk, and pages freed by eviction are reused. The cache can always be thrown away: a
file that cannot be read is replaced by an empty one.

Thread-safe: one connection behind a lock (:class:`~ground_web.tiles.sqlite_file.SqliteFile`),
so the async service calls it from worker threads.
"""

from __future__ import annotations

import hashlib
import logging
import sqlite3
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ground_web.tiles.grid import TileAddress
from ground_web.tiles.lru import eviction_plan
from ground_web.tiles.sqlite_file import SqliteFile

__all__ = ["CacheStats", "TileCache", "source_id"]

log = logging.getLogger(__name__)
SCHEMA_VERSION = 1
_SCHEMA = """
CREATE TABLE IF NOT EXISTS tiles (
    source TEXT NOT NULL,
    z INTEGER NOT NULL,
    x INTEGER NOT NULL,
    y INTEGER NOT NULL,
    size_bytes INTEGER NOT NULL,
    last_used INTEGER NOT NULL,
    fetched_s REAL NOT NULL,
    content_type TEXT NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (source, z, x, y)
);
CREATE INDEX IF NOT EXISTS tiles_lru ON tiles (last_used, size_bytes);
"""
_KEY = "source = ? AND z = ? AND x = ? AND y = ?"
Key = tuple[str, int, int, int]


def source_id(template: str) -> str:
    """A short stable name of an upstream template for the cache's keys.

    Examples
    --------
    >>> source_id("https://tile.example.org/{z}/{x}/{y}.png")
    '687e4e41b748d57f'
    """
    return hashlib.sha256(template.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class CacheStats:
    tiles: int
    held_bytes: int
    bound_bytes: int


class TileCache(SqliteFile):
    """A bounded tile cache in one SQLite file."""

    def __init__(self, db: sqlite3.Connection, path: Path, bound_bytes: int) -> None:
        super().__init__(db, path)
        self.bound_bytes = bound_bytes
        # LRU order is a use counter, not a clock: a clock set back cannot reorder the cache.
        (self._uses,) = db.execute("SELECT COALESCE(MAX(last_used), 0) FROM tiles").fetchone()

    @classmethod
    def open(cls, path: Path, bound_bytes: int) -> TileCache:
        """Open (creating or, if unreadable, replacing) the cache and trim it to the bound."""
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            cache = cls(_connect(path), path, bound_bytes)
        except sqlite3.DatabaseError as exc:
            log.warning("tile cache %s is unreadable (%s): starting an empty one", path, exc)
            for stale in (
                path,
                path.with_name(path.name + "-wal"),
                path.with_name(path.name + "-shm"),
            ):
                stale.unlink(missing_ok=True)
            cache = cls(_connect(path), path, bound_bytes)
        cache.trim()
        return cache

    def get(self, source: str, tile: TileAddress) -> tuple[bytes, str] | None:
        """A cached tile's bytes and media type (marking it used), or None."""
        key = (source, tile.z, tile.x, tile.y)
        with self._lock:
            row = self._db.execute(
                f"SELECT data, content_type FROM tiles WHERE {_KEY}", key
            ).fetchone()
            if row is None:
                return None
            self._uses += 1
            self._db.execute(f"UPDATE tiles SET last_used = ? WHERE {_KEY}", (self._uses, *key))
        return bytes(row[0]), str(row[1])

    def put(
        self, source: str, tile: TileAddress, data: bytes, content_type: str, now_s: float
    ) -> bool:
        """Store a tile, evicting the least recently used first; False if it can never fit."""
        key = (source, tile.z, tile.x, tile.y)
        if len(data) > self.bound_bytes:
            return False
        with self._lock, self._transaction():
            self._db.execute(f"DELETE FROM tiles WHERE {_KEY}", key)
            victims = self._plan(len(data))
            assert victims is not None  # it fits: checked above
            self._db.executemany(f"DELETE FROM tiles WHERE {_KEY}", victims)
            self._uses += 1
            self._db.execute(
                "INSERT INTO tiles (source, z, x, y, size_bytes, last_used, fetched_s, "
                "content_type, data) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (*key, len(data), self._uses, now_s, content_type, data),
            )
        return True

    def trim(self) -> int:
        """Evict down to the bound (after it was lowered); returns how many tiles went."""
        with self._lock:
            with self._transaction():
                victims = self._plan(0) or []
                self._db.executemany(f"DELETE FROM tiles WHERE {_KEY}", victims)
            if victims:
                self._db.execute("PRAGMA incremental_vacuum")
        return len(victims)

    def clear(self) -> int:
        """Drop every tile; returns how many there were."""
        with self._lock:
            count = self._db.execute("DELETE FROM tiles").rowcount
            self._db.execute("PRAGMA incremental_vacuum")
        return int(count)

    def stats(self) -> CacheStats:
        with self._lock:
            tiles, held = self._db.execute(
                "SELECT COUNT(*), COALESCE(SUM(size_bytes), 0) FROM tiles"
            ).fetchone()
        return CacheStats(tiles=int(tiles), held_bytes=int(held), bound_bytes=self.bound_bytes)

    # -- inside the lock ------------------------------------------------------------------------

    def _plan(self, incoming_bytes: int) -> list[Key] | None:
        (held,) = self._db.execute("SELECT COALESCE(SUM(size_bytes), 0) FROM tiles").fetchone()
        cursor = self._db.execute(
            "SELECT source, z, x, y, size_bytes FROM tiles ORDER BY last_used"
        )
        try:
            entries = (((s, z, x, y), size) for s, z, x, y, size in cursor)
            return eviction_plan(entries, int(held), incoming_bytes, self.bound_bytes)
        finally:
            cursor.close()

    @contextmanager
    def _transaction(self) -> Iterator[None]:
        self._db.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._db.execute("ROLLBACK")
            raise
        self._db.execute("COMMIT")


def _connect(path: Path) -> sqlite3.Connection:
    db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
    try:
        # Before the first table: lets clear() and trim() give freed pages back to the disk.
        db.execute("PRAGMA auto_vacuum = INCREMENTAL")
        db.execute("PRAGMA journal_mode = WAL")
        db.execute("PRAGMA synchronous = NORMAL")  # a cache: losing the last writes is fine
        db.execute("PRAGMA busy_timeout = 5000")
        (version,) = db.execute("PRAGMA user_version").fetchone()
        if version not in (0, SCHEMA_VERSION):
            raise sqlite3.DatabaseError(f"schema version {version}, expected {SCHEMA_VERSION}")
        db.executescript(_SCHEMA)
        db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
    except BaseException:
        db.close()
        raise
    return db
