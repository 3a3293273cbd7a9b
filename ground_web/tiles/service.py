"""Where a tile comes from: the operator's MBTiles file, then the cache, then the upstream.

The lifespan of the app owns one :class:`TileService`. Requests for a tile that is being fetched
wait for that fetch instead of starting another one, so the upstream sees each missing tile once
however many browsers ask for it; the fetched tile goes into the cache before anyone is answered.
The SQLite files are read in worker threads, so a slow SD card never stalls the event loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import sqlite3
import tempfile
import time
from collections.abc import AsyncIterable
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any

from ground_web.settings import GroundSettings
from ground_web.tiles.cache import TileCache
from ground_web.tiles.errors import MBTilesError, TileMissingError
from ground_web.tiles.grid import MAX_ZOOM, TileAddress, plain_attribution
from ground_web.tiles.lru import BYTES_PER_MB, mb_to_bytes
from ground_web.tiles.mbtiles import SQLITE_HEADER, MBTilesReader
from ground_web.tiles.metadata import MBTilesInfo
from ground_web.tiles.upstream import Upstream, upstream_client

__all__ = ["BROWSER_TEMPLATE", "Tile", "TileOrigin", "TileService", "UploadTooLargeError"]

log = logging.getLogger(__name__)
BROWSER_TEMPLATE = "/tiles/{z}/{x}/{y}"
CACHE_FILE = "cache.sqlite3"
UPLOADED_FILE = "uploaded.mbtiles"
_PART_SUFFIX = ".mbtiles.part"


class TileOrigin(StrEnum):
    MBTILES = "mbtiles"
    CACHE = "cache"
    UPSTREAM = "upstream"


@dataclass(frozen=True)
class Tile:
    data: bytes
    content_type: str
    origin: TileOrigin


class UploadTooLargeError(Exception):
    """An uploaded MBTiles file exceeds ``tile_mbtiles_max_upload_mb``."""


@dataclass
class _Flight:
    task: asyncio.Task[Tile]
    waiters: int = 0


@dataclass(kw_only=True, eq=False)
class TileService:
    """The station's tile sources, in the order they are asked.

    ``warnings`` are the sources' lasting problems; ``mbtiles_warning`` is the MBTiles file's,
    cleared once another file replaces it.
    """

    upstream: Upstream | None
    cache: TileCache | None
    mbtiles: MBTilesReader | None
    mbtiles_configured: bool
    tiles_dir: Path
    upstream_attribution: str | None
    upstream_max_zoom: int
    warnings: list[str]
    mbtiles_warning: str | None = None
    _flights: dict[TileAddress, _Flight] = field(default_factory=dict, init=False, repr=False)
    _upload_lock: asyncio.Lock = field(default_factory=asyncio.Lock, init=False, repr=False)

    @classmethod
    def open(cls, settings: GroundSettings, user_agent: str) -> TileService:
        """Open the cache and the MBTiles file; a file that cannot be used becomes a warning."""
        tiles_dir = settings.tiles_dir
        tiles_dir.mkdir(parents=True, exist_ok=True)
        for stale in tiles_dir.glob("*" + _PART_SUFFIX):
            stale.unlink(missing_ok=True)  # an upload cut short by a restart
        warnings: list[str] = []
        template = settings.tile_upstream
        upstream = cache = None
        attribution = None
        if template is not None:
            client = upstream_client(
                settings.tile_user_agent or user_agent, settings.tile_fetch_timeout_s
            )
            upstream = Upstream(template, client, retry_after_s=settings.tile_source_retry_s)
            attribution = plain_attribution(settings.tile_source_attribution or "") or None
            if attribution is None:
                warnings.append(
                    f"tiles from {upstream.host} have no attribution: set "
                    "FIELD_GROUND_TILE_SOURCE_ATTRIBUTION to what its licence asks for"
                )
            bound_bytes = mb_to_bytes(settings.tile_cache_max_mb)
            if bound_bytes > 0:
                try:
                    cache = TileCache.open(tiles_dir / CACHE_FILE, bound_bytes)
                except (sqlite3.Error, OSError) as exc:  # the map works without it, online
                    warnings.append(f"the tile cache is not used: {exc}")
        configured = settings.tile_mbtiles_path
        path = configured if configured is not None else tiles_dir / UPLOADED_FILE
        mbtiles = mbtiles_warning = None
        if configured is not None or path.exists():
            try:
                mbtiles = MBTilesReader.open(path)
            except MBTilesError as exc:
                mbtiles_warning = f"the MBTiles file is not used: {exc}"
        for warning in [*warnings, mbtiles_warning]:
            if warning is not None:
                log.warning("%s", warning)
        return cls(
            upstream=upstream,
            cache=cache,
            mbtiles=mbtiles,
            mbtiles_configured=configured is not None,
            tiles_dir=tiles_dir,
            upstream_attribution=attribution,
            upstream_max_zoom=settings.tile_source_max_zoom,
            warnings=warnings,
            mbtiles_warning=mbtiles_warning,
        )

    # -- serving ----------------------------------------------------------------------------------

    @property
    def max_zoom(self) -> int | None:
        """The deepest zoom any source has, or None without any source."""
        zooms = []
        if self.mbtiles is not None:
            mb_max = self.mbtiles.info.max_zoom
            zooms.append(MAX_ZOOM if mb_max is None else mb_max)
        if self.upstream is not None:
            zooms.append(self.upstream_max_zoom)
        return max(zooms) if zooms else None

    async def get(self, tile: TileAddress) -> Tile:
        """One tile, from the first source that has it; a :class:`TileError` if none has."""
        deepest = self.max_zoom
        if deepest is None:
            raise TileMissingError(
                "the station has no map tiles: set FIELD_GROUND_TILE_SOURCE_URL or load an "
                "MBTiles file"
            )
        if tile.z > deepest:
            raise TileMissingError(f"z {tile.z} is deeper than the tile sources go ({deepest})")
        reader = self.mbtiles
        if reader is not None:
            found = await _quietly(reader.read, tile)
            if found is not None:
                return Tile(found[0], found[1], TileOrigin.MBTILES)
        if self.upstream is None or tile.z > self.upstream_max_zoom:
            name = "(none loaded)" if reader is None else reader.path.name
            raise TileMissingError(f"tile {tile.key} is not in the MBTiles file {name}")
        flight = self._flights.get(tile)
        if flight is None:
            flight = _Flight(asyncio.create_task(self._resolve(tile, self.upstream)))
            self._flights[tile] = flight
            flight.task.add_done_callback(lambda task: self._land(tile, task))
        flight.waiters += 1
        try:
            return await asyncio.shield(flight.task)
        finally:
            flight.waiters -= 1

    def in_flight(self) -> dict[str, int]:
        """Tiles being fetched now and how many requests wait for each (``'z/x/y'`` keys)."""
        return {tile.key: flight.waiters for tile, flight in list(self._flights.items())}

    async def _resolve(self, tile: TileAddress, upstream: Upstream) -> Tile:
        cache = self.cache
        if cache is not None:
            cached = await _quietly(cache.get, upstream.source, tile)
            if cached is not None:
                return Tile(cached[0], cached[1], TileOrigin.CACHE)
        data, content_type = await upstream.fetch(tile)
        if cache is not None:
            await _quietly(cache.put, upstream.source, tile, data, content_type, time.time())
        return Tile(data, content_type, TileOrigin.UPSTREAM)

    def _land(self, tile: TileAddress, task: asyncio.Task[Tile]) -> None:
        flight = self._flights.get(tile)
        if flight is not None and flight.task is task:
            del self._flights[tile]
        if not task.cancelled():
            task.exception()  # every waiter may have gone: the error is theirs, not the loop's

    # -- what the UI is told ----------------------------------------------------------------------

    async def describe(self) -> dict[str, Any]:
        """Where tiles come from, for ``/api/config``: URL, sources, attribution, cache."""
        mbtiles = self.mbtiles
        cache_json = None
        if self.cache is not None:
            stats = await asyncio.to_thread(self.cache.stats)
            cache_json = {
                "max_mb": stats.bound_bytes / BYTES_PER_MB,
                "held_mb": round(stats.held_bytes / BYTES_PER_MB, 3),
                "tiles": stats.tiles,
            }
        attributions = [
            a
            for a in (mbtiles.info.attribution if mbtiles else None, self.upstream_attribution)
            if a
        ]
        if self.upstream is not None and self.upstream_attribution is None:
            attributions.append(f"Map tiles: {self.upstream.host}")
        return {
            "url": None if self.max_zoom is None else BROWSER_TEMPLATE,
            "max_zoom": self.max_zoom,
            "attribution": " | ".join(dict.fromkeys(attributions)) or None,
            "mbtiles": None
            if mbtiles is None
            else {
                **mbtiles.info.as_json(),
                "file": mbtiles.path.name,
                "uploaded": not self.mbtiles_configured,
            },
            "cache": cache_json,
            "upstream": None
            if self.upstream is None
            else {
                "host": self.upstream.host,
                "attribution": self.upstream_attribution,
                "max_zoom": self.upstream_max_zoom,
                "reachable": self.upstream.reachable,
            },
            "warnings": [w for w in (*self.warnings, self.mbtiles_warning) if w is not None],
        }

    # -- operator actions -------------------------------------------------------------------------

    async def install_mbtiles(self, chunks: AsyncIterable[bytes], max_bytes: int) -> MBTilesInfo:
        """Take an uploaded MBTiles file (streamed to disk, checked, then swapped in)."""
        async with self._upload_lock:
            fd, name = tempfile.mkstemp(dir=self.tiles_dir, suffix=_PART_SUFFIX)
            part = Path(name)
            try:
                with os.fdopen(fd, "wb") as f:
                    await _spool(chunks, f, max_bytes)
                await asyncio.to_thread(_check_mbtiles, part)
                target = self.tiles_dir / UPLOADED_FILE
                old, self.mbtiles = self.mbtiles, None
                if old is not None:
                    await asyncio.to_thread(old.close)
                await asyncio.to_thread(os.replace, part, target)
                self.mbtiles = await asyncio.to_thread(MBTilesReader.open, target)
            finally:
                await asyncio.to_thread(part.unlink, missing_ok=True)
            self.mbtiles_warning = None
            return self.mbtiles.info

    async def remove_mbtiles(self) -> bool:
        """Stop serving the uploaded MBTiles file and delete it; False if there was none."""
        async with self._upload_lock:
            target = self.tiles_dir / UPLOADED_FILE
            old, self.mbtiles = self.mbtiles, None
            if old is not None:
                await asyncio.to_thread(old.close)
            existed = target.exists()
            target.unlink(missing_ok=True)
            self.mbtiles_warning = None
            return existed

    async def clear_cache(self) -> int:
        """Drop every cached tile; returns how many there were."""
        return 0 if self.cache is None else await asyncio.to_thread(self.cache.clear)

    async def aclose(self) -> None:
        for flight in list(self._flights.values()):
            flight.task.cancel()
        for flight in list(self._flights.values()):
            with contextlib.suppress(BaseException):
                await flight.task
        if self.upstream is not None:
            await self.upstream.aclose()
        for closable in (self.cache, self.mbtiles):
            if closable is not None:
                await asyncio.to_thread(closable.close)


async def _quietly(fn: Any, *args: Any) -> Any:
    """Run a file read or write in a thread; a broken file is logged and counts as a miss."""
    try:
        return await asyncio.to_thread(fn, *args)
    except sqlite3.Error as exc:
        log.warning("tile store: %s failed: %s", getattr(fn, "__qualname__", fn), exc)
        return None


async def _spool(chunks: AsyncIterable[bytes], f: Any, max_bytes: int) -> None:
    size = 0
    head = b""
    async for chunk in chunks:
        size += len(chunk)
        if size > max_bytes:
            raise UploadTooLargeError(
                f"the MBTiles file exceeds the limit of {max_bytes} bytes "
                "(FIELD_GROUND_TILE_MBTILES_MAX_UPLOAD_MB)"
            )
        if len(head) < len(SQLITE_HEADER):
            head = (head + chunk)[: len(SQLITE_HEADER)]
            if len(head) == len(SQLITE_HEADER) and head != SQLITE_HEADER:
                raise MBTilesError("the upload is not an SQLite file, so not an MBTiles file")
        await asyncio.to_thread(f.write, chunk)
    if size == 0:
        raise MBTilesError("the upload is empty: send the MBTiles file as the request body")


def _check_mbtiles(path: Path) -> None:
    MBTilesReader.open(path).close()
