"""A small ground-station end of the vehicle link for tests, speaking shared.messages for real.

It listens on 127.0.0.1 (an ephemeral port), checks the hello's token (4401 on a bad one),
welcomes, records every envelope it receives and lets a test send missions and commands, drop
the connection abruptly, or send raw frames.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from typing import Any

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from shared.messages import (
    MAX_MESSAGE_BYTES,
    Ack,
    Command,
    Envelope,
    Hello,
    Mission,
    Welcome,
    make_envelope,
    parse_envelope,
)


class TestGround:
    __test__ = False  # not a test class

    def __init__(self, token: str = "secret") -> None:
        self.token = token
        self.received: list[Envelope] = []
        self.hellos: list[Hello] = []
        self.bad_frames: list[str] = []
        self._seq = 0
        self._server: Server | None = None
        self._conn: ServerConnection | None = None
        self.connections = 0
        self.refusals = 0
        self.auto_welcome = True
        self.accepting = True  # False: every new connection is closed at once (an outage)

    @property
    def url(self) -> str:
        assert self._server is not None
        port = next(iter(self._server.sockets)).getsockname()[1]
        return f"ws://127.0.0.1:{port}/ws/vehicle"

    async def __aenter__(self) -> TestGround:
        self._server = await serve(self._serve, "127.0.0.1", 0, max_size=MAX_MESSAGE_BYTES)
        return self

    async def __aexit__(self, *exc: object) -> None:
        assert self._server is not None
        self._server.close()
        with contextlib.suppress(Exception):
            await asyncio.wait_for(self._server.wait_closed(), 5.0)

    async def _serve(self, conn: ServerConnection) -> None:
        self.connections += 1
        if not self.accepting:
            await conn.close(1013, "ground station unavailable")
            return
        try:
            first = parse_envelope(await conn.recv())
            hello = first.body
            if not isinstance(hello, Hello) or hello.token != self.token:
                self.refusals += 1
                await conn.close(4401, "unknown vehicle or bad token")
                return
            self.hellos.append(hello)
            self._conn = conn
            if self.auto_welcome:
                await self._send_on(
                    conn, Welcome(vehicle_id=hello.vehicle_id, server_time_s=time.time())
                )
            async for frame in conn:
                try:
                    self.received.append(parse_envelope(frame))
                except ValueError:
                    self.bad_frames.append(str(frame))
        except ConnectionClosed:
            pass
        finally:
            if self._conn is conn:
                self._conn = None

    async def _send_on(self, conn: ServerConnection, body: Any, **kw: Any) -> int:
        self._seq += 1
        await conn.send(make_envelope(body, seq=self._seq, sent_at_s=time.time(), **kw).to_json())
        return self._seq

    @property
    def connected(self) -> bool:
        return self._conn is not None

    async def send(
        self, body: Mission | Command | Welcome | Any, lifetime_s: float | None = 30.0
    ) -> int:
        """Send a body in an envelope; returns its seq.

        A mission or command without a lifetime is stamped with one of ``lifetime_s`` from now,
        as the ground station does (``None``: send it unstamped).
        """
        assert self._conn is not None, "no vehicle connected"
        if (
            isinstance(body, Mission | Command)
            and body.expires_at_s is None
            and lifetime_s is not None
        ):
            now_s = time.time()
            body = body.model_copy(
                update={"issued_at_s": now_s, "expires_at_s": now_s + lifetime_s}
            )
        return await self._send_on(self._conn, body)

    async def send_raw(self, text: str) -> None:
        assert self._conn is not None
        await self._conn.send(text)

    async def wait_for(self, predicate: Callable[[], Any], timeout_s: float = 10.0) -> Any:
        """Wait until predicate() is truthy (polled every 20 ms); returns its value.

        A plain polling loop on purpose: on Python 3.11 an ``asyncio.wait_for`` nested in another
        can turn the outer timeout's cancellation into the inner TimeoutError, which a retry loop
        then swallows, and the wait never ends.
        """
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while not (value := predicate()):
            if loop.time() >= deadline:
                raise TimeoutError(f"condition not met within {timeout_s} s")
            await asyncio.sleep(0.02)
        return value

    async def wait_ack(self, seq: int, timeout_s: float = 10.0) -> Ack:
        def find() -> Ack | None:
            for env in self.received:
                if env.ack_of == seq and isinstance(env.body, Ack):
                    return env.body
            return None

        result: Ack = await self.wait_for(find, timeout_s)
        return result

    def bodies(self, kind: type) -> list[Any]:
        return [env.body for env in self.received if isinstance(env.body, kind)]

    async def drop(self) -> None:
        """Cut the TCP connection without a closing handshake (a lost radio link)."""
        conn = self._conn
        if conn is not None:
            conn.transport.abort()
            self._conn = None
