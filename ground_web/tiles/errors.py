"""The one error type of the tile layer, with a subclass for each answer the API gives.

Every message names the tile (``z/x/y``) or the value at fault and, for the upstream, its host
(never the whole URL template, which may hold an API key).
"""

from __future__ import annotations

__all__ = [
    "MBTilesError",
    "TileAddressError",
    "TileError",
    "TileMissingError",
    "UpstreamFailedError",
    "UpstreamTimeoutError",
    "UpstreamUnavailableError",
]


class TileError(Exception):
    """A tile cannot be served, or a tile source cannot be used."""


class TileAddressError(TileError):
    """``z``, ``x`` or ``y`` is not a whole number in range (the API answers 400)."""


class TileMissingError(TileError):
    """No source holds the tile: not in the MBTiles file, not cached, not upstream (404)."""


class UpstreamFailedError(TileError):
    """The upstream answered, but not with a tile: 5xx, not an image, too large (502)."""


class UpstreamUnavailableError(TileError):
    """The upstream cannot be used now: unreachable, or it asked the station to back off (503)."""


class UpstreamTimeoutError(TileError):
    """The upstream did not answer in time (504)."""


class MBTilesError(TileError):
    """A file is not a usable MBTiles file: not SQLite, no tiles table, vector tiles (422)."""
