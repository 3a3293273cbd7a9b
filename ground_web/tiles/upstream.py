"""The upstream XYZ tile server, asked over httpx: one tile at a time, politely.

At most two requests are open at once (the OpenStreetMap tile policy's limit), every request
carries the station's User-Agent, only tiles the map asked for are fetched, and after the server
could not be reached (or asked the station to slow down) it is left alone for ``retry_after_s``:
tiles not stored at the station then fail at once instead of each waiting for a timeout.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

import httpx

from ground_web.tiles.cache import source_id
from ground_web.tiles.errors import (
    TileError,
    UpstreamFailedError,
    UpstreamTimeoutError,
    UpstreamUnavailableError,
)
from ground_web.tiles.grid import TileAddress, expand_template, template_host
from ground_web.tiles.policy import MAX_TILE_BYTES, backs_off, judge_answer, retry_wait_s

__all__ = ["MAX_PARALLEL_FETCHES", "Upstream", "upstream_client"]

MAX_PARALLEL_FETCHES = 2


def upstream_client(user_agent: str, timeout_s: float) -> httpx.AsyncClient:
    """The HTTP client for the upstream: identifies the station, two connections at most."""
    return httpx.AsyncClient(
        headers={"User-Agent": user_agent, "Accept": "image/png,image/jpeg,image/webp,image/*"},
        timeout=httpx.Timeout(timeout_s),
        limits=httpx.Limits(
            max_connections=MAX_PARALLEL_FETCHES, max_keepalive_connections=MAX_PARALLEL_FETCHES
        ),
        follow_redirects=True,
    )


class Upstream:
    """One upstream tile source, behind a template with ``{z}/{x}/{y}`` (and maybe ``{s}``)."""

    def __init__(
        self,
        template: str,
        client: httpx.AsyncClient,
        *,
        retry_after_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.template = template
        self.host = template_host(template)
        self.source = source_id(template)
        self._client = client
        self._retry_after_s = retry_after_s
        self._clock = clock
        self._slots = asyncio.Semaphore(MAX_PARALLEL_FETCHES)
        self._failed_at_s: float | None = None
        self.reachable: bool | None = None  # unknown until the first answer

    async def fetch(self, tile: TileAddress) -> tuple[bytes, str]:
        """The bytes and media type of one tile, or the :class:`TileError` that says why not."""
        self._check_retry(tile)
        async with self._slots:
            self._check_retry(tile)  # it may have failed while this tile waited for a slot
            try:
                status_code, declared, body = await self._get(tile)
                content_type = judge_answer(status_code, declared, body, tile, self.host)
            except TileError as exc:
                self._note(exc)
                raise
        self._note(None)
        return body, content_type

    async def aclose(self) -> None:
        await self._client.aclose()

    def _check_retry(self, tile: TileAddress) -> None:
        wait_s = retry_wait_s(self._failed_at_s, self._clock(), self._retry_after_s)
        if wait_s > 0:
            raise UpstreamUnavailableError(
                f"tile {tile.key} is not stored at the station and {self.host} could not be "
                f"used a moment ago; the station asks it again in {wait_s:.0f} s"
            )

    def _note(self, error: TileError | None) -> None:
        # Any answer, even a 404 or a 500, shows the server can be reached.
        if error is not None and backs_off(error):
            self._failed_at_s, self.reachable = self._clock(), False
        else:
            self._failed_at_s, self.reachable = None, True

    async def _get(self, tile: TileAddress) -> tuple[int, str, bytes]:
        url = expand_template(self.template, tile)
        what = f"tile {tile.key} is not stored at the station and {self.host}"
        try:
            async with self._client.stream("GET", url) as response:
                declared = response.headers.get("content-type", "")
                if response.status_code != 200:
                    return response.status_code, declared, b""
                length = response.headers.get("content-length", "")
                if length.isdigit() and int(length) > MAX_TILE_BYTES:
                    raise UpstreamFailedError(f"{what} sent {length} bytes, too large for a tile")
                body = bytearray()
                async for chunk in response.aiter_bytes():
                    body += chunk
                    if len(body) > MAX_TILE_BYTES:
                        raise UpstreamFailedError(
                            f"{what} sent more than {MAX_TILE_BYTES} bytes, too large for a tile"
                        )
                return response.status_code, declared, bytes(body)
        except httpx.TimeoutException as exc:
            raise UpstreamTimeoutError(
                f"{what} did not answer within {self._client.timeout.read} s"
            ) from exc
        except (httpx.NetworkError, httpx.ProxyError) as exc:
            raise UpstreamUnavailableError(f"{what} cannot be reached ({_reason(exc)})") from exc
        except httpx.HTTPError as exc:
            raise UpstreamFailedError(f"{what} answered badly ({_reason(exc)})") from exc


def _reason(exc: Exception) -> str:
    text = " ".join(str(exc).split())[:200]
    return text or type(exc).__name__
