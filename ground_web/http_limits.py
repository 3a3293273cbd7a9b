"""A header-read deadline for uvicorn's HTTP protocols (uvicorn has none of its own).

uvicorn's ``timeout_keep_alive`` only runs between requests: a client that opens a connection
and sends a request line and a few headers, then nothing ("slowloris"), holds the connection for
ever. Here each connection gets ``header_timeout_s`` from its first byte of a request (or from
opening the connection) to the end of that request's headers; past it the connection is closed.
A websocket upgrade, or a request whose headers are complete, stops the clock.
"""

from __future__ import annotations

import asyncio
import importlib
import importlib.util
import logging
from typing import Any, cast

from uvicorn.protocols.http.h11_impl import H11Protocol

__all__ = ["DEFAULT_HEADER_TIMEOUT_S", "header_deadline_protocol"]

DEFAULT_HEADER_TIMEOUT_S = 10.0
log = logging.getLogger(__name__)


class _HeaderDeadline:
    """Mixin over a uvicorn HTTP protocol class; relies on its ``cycle`` and ``transport``."""

    header_timeout_s: float = DEFAULT_HEADER_TIMEOUT_S
    cycle: Any
    transport: asyncio.Transport
    _header_timer: asyncio.TimerHandle | None = None
    _timed_cycle: Any = None

    def connection_made(self, transport: asyncio.Transport) -> None:
        super().connection_made(transport)  # type: ignore[misc]
        self._arm()

    def data_received(self, data: bytes) -> None:
        if self.cycle is None or self.cycle.response_complete:
            self._arm()  # a new request starts with these bytes
        super().data_received(data)  # type: ignore[misc]
        upgraded = self.transport.get_protocol() is not cast(object, self)
        if upgraded or self.cycle is not self._timed_cycle:
            self._disarm()  # the headers are complete (a new request cycle runs)

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)  # type: ignore[misc]

    def _arm(self) -> None:
        if self._header_timer is None:
            self._timed_cycle = self.cycle
            loop = asyncio.get_running_loop()
            self._header_timer = loop.call_later(self.header_timeout_s, self._expired)

    def _disarm(self) -> None:
        if self._header_timer is not None:
            self._header_timer.cancel()
            self._header_timer = None

    def _expired(self) -> None:
        self._header_timer = None
        if not self.transport.is_closing():
            peer = self.transport.get_extra_info("peername")
            log.info("closing %s: no complete request headers in %g s", peer, self.header_timeout_s)
            self.transport.close()


def _base_protocol() -> type[asyncio.Protocol]:
    """uvicorn's fastest HTTP protocol that is installed (what ``http="auto"`` picks)."""
    if importlib.util.find_spec("httptools") is None:  # optional in uvicorn
        return H11Protocol
    module = importlib.import_module("uvicorn.protocols.http.httptools_impl")
    protocol: type[asyncio.Protocol] = module.HttpToolsProtocol
    return protocol


def header_deadline_protocol(header_timeout_s: float) -> type[asyncio.Protocol]:
    """A uvicorn HTTP protocol class (for ``uvicorn.Config(http=...)``) with the deadline.

    Examples
    --------
    >>> protocol = header_deadline_protocol(5.0)
    >>> protocol.header_timeout_s, issubclass(protocol, asyncio.Protocol)
    (5.0, True)
    """
    if not header_timeout_s > 0:
        raise ValueError(f"header_timeout_s must be > 0, got {header_timeout_s!r}")
    base = _base_protocol()
    name = f"HeaderDeadline{base.__name__}"
    protocol: type[asyncio.Protocol] = type(
        name, (_HeaderDeadline, base), {"header_timeout_s": header_timeout_s}
    )
    return protocol
