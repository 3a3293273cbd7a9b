"""Pure decisions about the upstream tile source: what an answer means, when to ask again.

A tile server's usage policy (OpenStreetMap's, for one) asks clients to cache, to identify
themselves and not to hammer it. So only a real image is kept, and after the upstream could not
be reached the station stops asking for a while instead of trying again for every tile.
"""

from __future__ import annotations

from ground_web.tiles.errors import (
    TileError,
    TileMissingError,
    UpstreamFailedError,
    UpstreamTimeoutError,
    UpstreamUnavailableError,
)
from ground_web.tiles.grid import TileAddress, sniff_image_type

__all__ = ["MAX_TILE_BYTES", "backs_off", "judge_answer", "retry_wait_s"]

MAX_TILE_BYTES = 4 * 2**20
"""A larger answer is not a map tile (256 px tiles weigh 5-100 kB)."""


def judge_answer(
    status_code: int, declared_type: str, body: bytes, tile: TileAddress, host: str
) -> str:
    """The media type of an upstream answer that is a tile, else the error it means.

    Parameters
    ----------
    status_code, declared_type, body
        The upstream's status, ``Content-Type`` header and body.
    tile, host
        For the message.

    Returns
    -------
    str
        The media type of the image, as its bytes show it (``image/png``, ``image/jpeg``...).

    Raises
    ------
    TileMissingError
        404, 410 or 204: the upstream has no such tile.
    UpstreamUnavailableError
        429: it asks the station to slow down.
    UpstreamFailedError
        Any other status, or a 200 whose body is not a raster image.

    Examples
    --------
    >>> png, tile = b"\\x89PNG\\r\\n\\x1a\\n" + bytes(8), TileAddress(3, 4, 2)
    >>> judge_answer(200, "image/png", png, tile, "tiles.org")
    'image/png'
    >>> judge_answer(200, "text/html", b"<html>", tile, "tiles.org")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ground_web.tiles.errors.UpstreamFailedError: tiles.org answered tile 3/4/2 with text/html, ...
    """
    if status_code in (204, 404, 410):
        raise TileMissingError(f"{host} has no tile {tile.key} (HTTP {status_code})")
    if status_code == 429:
        raise UpstreamUnavailableError(
            f"{host} asks the station to slow down (HTTP 429) for tile {tile.key}; try again later"
        )
    if status_code != 200:
        raise UpstreamFailedError(f"{host} answered tile {tile.key} with HTTP {status_code}")
    sniffed = sniff_image_type(body)
    if sniffed is None:
        what = declared_type.partition(";")[0].strip() or "no content type"
        raise UpstreamFailedError(f"{host} answered tile {tile.key} with {what}, not an image")
    return sniffed


def retry_wait_s(failed_at_s: float | None, now_s: float, retry_after_s: float) -> float:
    """Seconds to wait before asking the upstream again after it last could not be used.

    Parameters
    ----------
    failed_at_s
        When the upstream last failed to answer (unreachable, timed out, 429), or None.
    now_s
        The time now, on the same clock.
    retry_after_s
        How long the station leaves it alone after such a failure.

    Examples
    --------
    >>> retry_wait_s(None, 100.0, 30.0)
    0.0
    >>> retry_wait_s(90.0, 100.0, 30.0)
    20.0
    >>> retry_wait_s(60.0, 100.0, 30.0)
    0.0
    """
    if failed_at_s is None:
        return 0.0
    return max(0.0, failed_at_s + retry_after_s - now_s)


def backs_off(error: TileError) -> bool:
    """Whether an error means the upstream should be left alone for a while.

    Examples
    --------
    >>> backs_off(UpstreamUnavailableError("down")), backs_off(TileMissingError("no tile"))
    (True, False)
    """
    return isinstance(error, UpstreamUnavailableError | UpstreamTimeoutError)
