"""Read-only access to an operator's MBTiles file (SQLite, rows in TMS order).

Thread-safe (one connection behind a lock: :class:`~ground_web.tiles.sqlite_file.SqliteFile`), so
the async service can read in worker threads.
Opening checks that the file is SQLite with a ``metadata`` table and a ``tiles`` table or view
holding at least one raster tile; anything else is refused with :class:`MBTilesError`.
"""

from __future__ import annotations

import sqlite3
from dataclasses import replace
from pathlib import Path

from ground_web.tiles.errors import MBTilesError
from ground_web.tiles.grid import TileAddress, sniff_image_type, tms_row
from ground_web.tiles.metadata import MBTilesInfo, parse_metadata
from ground_web.tiles.sqlite_file import SqliteFile

__all__ = ["SQLITE_HEADER", "MBTilesReader"]

SQLITE_HEADER = b"SQLite format 3\x00"
_GZIP = b"\x1f\x8b"


class MBTilesReader(SqliteFile):
    """One open MBTiles file."""

    def __init__(self, db: sqlite3.Connection, path: Path, info: MBTilesInfo) -> None:
        super().__init__(db, path)
        self.info = info

    @classmethod
    def open(cls, path: Path) -> MBTilesReader:
        """Open ``path`` read-only and read its metadata; :class:`MBTilesError` if unusable."""
        try:
            with path.open("rb") as f:
                header = f.read(len(SQLITE_HEADER))
        except OSError as exc:
            raise MBTilesError(f"cannot read MBTiles file {path}: {exc.strerror or exc}") from exc
        if header != SQLITE_HEADER:
            raise MBTilesError(f"{path.name} is not an SQLite file, so not an MBTiles file")
        try:
            db = sqlite3.connect(
                path.resolve().as_uri() + "?mode=ro", uri=True, check_same_thread=False
            )
        except sqlite3.Error as exc:
            raise MBTilesError(f"cannot open MBTiles file {path.name}: {exc}") from exc
        try:
            # A view in a file someone brought must not call functions with side effects.
            db.execute("PRAGMA trusted_schema = OFF")
            info = _read_info(db, path.name)
        except MBTilesError:
            db.close()
            raise
        except sqlite3.Error as exc:
            db.close()
            raise MBTilesError(f"{path.name} is not a readable MBTiles file: {exc}") from exc
        return cls(db, path, info)

    def read(self, tile: TileAddress) -> tuple[bytes, str] | None:
        """The image bytes and media type of an XYZ tile, or None if the file lacks it."""
        with self._lock:
            if self._closed:
                return None  # replaced by another file meanwhile
            row = self._db.execute(
                "SELECT tile_data FROM tiles WHERE zoom_level = ? AND tile_column = ? "
                "AND tile_row = ?",
                (tile.z, tile.x, tms_row(tile.z, tile.y)),
            ).fetchone()
        if row is None or not isinstance(row[0], bytes):
            return None
        data: bytes = row[0]
        content_type = sniff_image_type(data) or self.info.content_type
        return None if content_type is None else (data, content_type)


def _read_info(db: sqlite3.Connection, name: str) -> MBTilesInfo:
    try:
        rows = db.execute("SELECT name, value FROM metadata").fetchall()
    except sqlite3.OperationalError as exc:
        raise MBTilesError(f"{name} has no readable metadata table ({exc})") from exc
    values: dict[str, str] = {}
    for key, value in rows:
        if isinstance(key, str) and value is not None:
            values.setdefault(key.strip().lower(), str(value))
    try:
        sample = db.execute(
            "SELECT zoom_level, tile_column, tile_row, tile_data FROM tiles LIMIT 1"
        ).fetchone()
    except sqlite3.OperationalError as exc:
        raise MBTilesError(
            f"{name} has no tiles table with zoom_level, tile_column, tile_row, tile_data ({exc})"
        ) from exc
    if sample is None:
        raise MBTilesError(f"{name} holds no tiles")
    data = sample[3]
    if isinstance(data, bytes) and data.startswith(_GZIP) and "format" not in values:
        values["format"] = "pbf"  # gzip-compressed vector tiles without a declared format
    info = parse_metadata(values)
    if info.format is None and not (isinstance(data, bytes) and sniff_image_type(data)):
        raise MBTilesError(f"{name} declares no format and its tiles are not raster images")
    if info.min_zoom is None or info.max_zoom is None:
        low, high = db.execute("SELECT MIN(zoom_level), MAX(zoom_level) FROM tiles").fetchone()
        # Zooms the metadata leaves out come from the tiles themselves, checked the same way.
        found = parse_metadata({**values, "minzoom": str(low), "maxzoom": str(high)})
        info = replace(
            info,
            min_zoom=found.min_zoom if info.min_zoom is None else info.min_zoom,
            max_zoom=found.max_zoom if info.max_zoom is None else info.max_zoom,
        )
    return info
