"""The websocket link to the ground station, from the vehicle's side.

The daemon connects out (the vehicle is usually behind a mobile network's NAT), says hello, and
keeps reconnecting with capped exponential backoff and jitter for as long as it runs. Every
mission and command gets an ack for its exact id and version, with ``ack_of`` set to the seq of the
envelope it answers; a frame that cannot be parsed gets an ``error`` back, never a crash.

Outgoing frames wait in two queues: acks, errors and events in one that never drops (and survives
reconnects: acks carry their id and version, so a late one is still meaningful), telemetry in a
bounded one that drops its oldest entry when full. The link runs in its own tasks and the handler
it calls is synchronous and quick, so nothing here can delay the control loop's setpoints.

Over ``wss://`` the ground station's certificate is verified (chain and host name) against a
pinned CA file when one is given, else against the system's CAs; a station that fails the check
gets no hello, so the daemon never takes missions or commands from a server it cannot trust.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import random
import ssl
import time
from collections import deque
from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from pathlib import Path

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidURI

from shared.messages import (
    MAX_MESSAGE_BYTES,
    Ack,
    AckResult,
    Command,
    ErrorMessage,
    Event,
    Hello,
    MessageError,
    Mission,
    Telemetry,
    Welcome,
    clip_text,
    make_envelope,
    parse_envelope,
)

__all__ = [
    "AUTH_FAILED_CLOSE_CODE",
    "GroundLink",
    "LinkStats",
    "backoff_delay_s",
    "tls_context",
]

log = logging.getLogger(__name__)

AUTH_FAILED_CLOSE_CODE = 4401
OutBody = Ack | ErrorMessage | Event | Telemetry | Hello


def tls_context(url: str, ca_file: Path | None = None) -> ssl.SSLContext | None:
    """The TLS context of the link to ``url``: None for ``ws://``.

    For ``wss://`` the certificate chain and the host name are always checked; with ``ca_file``
    only that CA (or that self-signed certificate) is trusted, not the system's CAs.

    Examples
    --------
    >>> tls_context("ws://127.0.0.1:8000/ws/vehicle") is None
    True
    >>> context = tls_context("wss://ground.local/ws/vehicle")
    >>> context.check_hostname, context.verify_mode == ssl.CERT_REQUIRED
    (True, True)
    """
    if not url.startswith("wss://"):
        if ca_file is not None:
            raise ValueError(f"a ground CA file is set but {url!r} is not wss://: use wss://")
        return None
    # With a cafile, create_default_context loads only it, so the CA is pinned.
    context = ssl.create_default_context(cafile=None if ca_file is None else str(ca_file))
    context.minimum_version = ssl.TLSVersion.TLSv1_2
    return context


def backoff_delay_s(attempt: int, initial_s: float, max_s: float, jitter: float) -> float:
    """Delay before reconnect ``attempt`` (0-based): doubling from ``initial_s``, capped at
    ``max_s``, scaled into [50 %, 100 %] by ``jitter`` in [0, 1] so a fleet does not reconnect in
    lockstep after the ground station restarts.

    Examples
    --------
    >>> backoff_delay_s(0, 0.5, 10.0, 1.0)
    0.5
    >>> backoff_delay_s(3, 0.5, 10.0, 0.0)
    2.0
    >>> backoff_delay_s(30, 0.5, 10.0, 1.0)
    10.0
    """
    cap = min(max_s, initial_s * 2.0 ** min(attempt, 60))
    return cap * (0.5 + 0.5 * min(max(jitter, 0.0), 1.0))


@dataclass
class LinkStats:
    """Counters for telemetry and tests."""

    connects: int = 0
    welcomes: int = 0
    auth_refusals: int = 0
    tls_refusals: int = 0
    frames_in: int = 0
    frames_out: int = 0
    telemetry_dropped: int = 0
    errors_sent: int = 0


Handler = Callable[[Mission | Command], Ack | Coroutine[None, None, Ack]]


def _guess_seq(text: str | bytes) -> int | None:
    """The seq of a frame that failed validation, if it is readable (for ``ref_seq``)."""
    try:
        raw = json.loads(text)
    except (ValueError, RecursionError):
        return None
    seq = raw.get("seq") if isinstance(raw, dict) else None
    if isinstance(seq, int) and not isinstance(seq, bool) and 0 <= seq < 2**53:
        return seq
    return None


class GroundLink:
    """Connects to ``url`` and keeps the link up until :meth:`run` is cancelled.

    Parameters
    ----------
    url
        ``ws://`` or ``wss://`` URL of the ground station's ``/ws/vehicle`` endpoint.
    hello
        Builds the hello for each new connection (it carries the mission the vehicle holds now).
    handle
        Called with each mission and command; returns the ack to send. Must not block: work
        that takes long (planning a stop-free path) returns a coroutine that gives the ack; the
        link awaits it before it reads the next frame, so requests are still answered in order.
    """

    def __init__(
        self,
        url: str,
        hello: Callable[[], Hello],
        handle: Handler,
        *,
        initial_backoff_s: float = 0.5,
        max_backoff_s: float = 10.0,
        telemetry_queue_size: int = 20,
        open_timeout_s: float = 5.0,
        welcome_timeout_s: float = 5.0,
        ping_interval_s: float = 1.0,
        ping_timeout_s: float = 3.0,
        unix_clock: Callable[[], float] = time.time,
        monotonic_clock: Callable[[], float] = time.monotonic,
        rng: Callable[[], float] = random.random,
        on_state: Callable[[bool], None] | None = None,
        ssl_context: ssl.SSLContext | None = None,
    ) -> None:
        self.url = url
        # Made here unless given, so a wss:// link is never opened without verification.
        self._ssl = ssl_context if ssl_context is not None else tls_context(url)
        self._hello = hello
        self._handle = handle
        self._initial_backoff_s = initial_backoff_s
        self._max_backoff_s = max_backoff_s
        self._open_timeout_s = open_timeout_s
        self._welcome_timeout_s = welcome_timeout_s
        self._ping_interval_s = ping_interval_s
        self._ping_timeout_s = ping_timeout_s
        self._unix = unix_clock
        self._mono = monotonic_clock
        self._rng = rng
        self._on_state = on_state
        self._priority: deque[tuple[OutBody, int | None]] = deque()
        self._telemetry: deque[Telemetry] = deque(maxlen=telemetry_queue_size)
        self._wakeup = asyncio.Event()
        self._seq = 0
        self._ws: ClientConnection | None = None
        self._welcomed = False
        self._refused = False
        self.down_since_s: float | None = monotonic_clock()
        self.stats = LinkStats()
        self.last_close_reason: str | None = None

    # -- public -------------------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        """True between the ground's welcome and the link going down."""
        return self._welcomed and self._ws is not None

    def down_for_s(self, now_s: float | None = None) -> float:
        """How long the link has been down (0 while connected)."""
        if self.down_since_s is None:
            return 0.0
        return (self._mono() if now_s is None else now_s) - self.down_since_s

    @property
    def rtt_ms(self) -> float | None:
        """Round-trip time of the last keepalive ping, in milliseconds."""
        ws = self._ws
        if ws is None or not self._welcomed or ws.latency <= 0.0:
            return None
        return ws.latency * 1000.0

    def send_telemetry(self, body: Telemetry) -> None:
        """Queue telemetry; when the queue is full the oldest sample goes."""
        if len(self._telemetry) == self._telemetry.maxlen:
            self.stats.telemetry_dropped += 1
        self._telemetry.append(body)
        self._wakeup.set()

    def send_event(self, body: Event) -> None:
        """Queue an event; events are never dropped."""
        self._queue_priority(body, None)

    def pending(self) -> tuple[int, int]:
        """(priority frames, telemetry frames) waiting to be sent."""
        return len(self._priority), len(self._telemetry)

    async def run(self) -> None:
        """Connect, serve, reconnect; returns only when cancelled."""
        attempt = 0
        while True:
            welcomed = False
            self._refused = False
            try:
                welcomed = await self._session()
            except ssl.SSLCertVerificationError as exc:
                log.error(
                    "refusing the ground station at %s: its TLS certificate failed verification "
                    "(%s); check FIELD_DAEMON_GROUND_CA_FILE and the certificate's host names",
                    self.url,
                    exc.verify_message or exc,
                )
                self.stats.tls_refusals += 1
                self.last_close_reason = f"TLS verification failed: {exc.verify_message or exc}"
                self._refused = True  # a wrong certificate will not fix itself in a second
            except (OSError, TimeoutError, InvalidHandshake, InvalidURI, ConnectionClosed) as exc:
                log.info("ground link to %s failed: %s", self.url, exc)
                self.last_close_reason = str(exc)
            finally:
                self._link_down()
            if welcomed:
                attempt = 0
            elif self._refused:
                # A refused token will not fix itself in a second: retry at the slowest pace.
                attempt = 60
            else:
                attempt += 1
            delay = backoff_delay_s(
                attempt, self._initial_backoff_s, self._max_backoff_s, self._rng()
            )
            await asyncio.sleep(delay)

    # -- internals ----------------------------------------------------------------------------
    def _queue_priority(self, body: OutBody, ack_of: int | None) -> None:
        self._priority.append((body, ack_of))
        self._wakeup.set()

    def _next_seq(self) -> int:
        self._seq += 1
        return self._seq

    def _link_down(self) -> None:
        was_up = self._welcomed
        self._ws = None
        self._welcomed = False
        if self.down_since_s is None:
            self.down_since_s = self._mono()
        if was_up and self._on_state is not None:
            self._on_state(False)

    async def _session(self) -> bool:
        """One connection; True if the ground welcomed us (resets the backoff)."""
        async with connect(
            self.url,
            open_timeout=self._open_timeout_s,
            ping_interval=self._ping_interval_s,
            ping_timeout=self._ping_timeout_s,
            close_timeout=2.0,
            max_size=MAX_MESSAGE_BYTES,
            proxy=None,
            ssl=self._ssl,  # None only for ws:// (tls_context makes one for every wss://)
        ) as ws:
            self.stats.connects += 1
            self._ws = ws
            await self._send(ws, self._hello(), None)
            try:
                first = await asyncio.wait_for(ws.recv(), timeout=self._welcome_timeout_s)
            except ConnectionClosed as exc:
                self._closed(exc)
                return False
            pending = self._on_frame(first)
            if pending is not None:
                await pending
            if not self._welcomed:
                log.warning("ground station did not welcome us: first frame %.200r", first)
                return False
            reader = asyncio.create_task(self._reader(ws), name="ground-link-reader")
            writer = asyncio.create_task(self._writer(ws), name="ground-link-writer")
            try:
                # Either ending means the connection is gone: the reader sees the close, the
                # writer a failed send.
                await asyncio.wait({reader, writer}, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in (reader, writer):
                    task.cancel()
                await asyncio.gather(reader, writer, return_exceptions=True)
            return True

    async def _reader(self, ws: ClientConnection) -> None:
        try:
            async for frame in ws:
                pending = self._on_frame(frame)
                if pending is not None:
                    await pending
        except ConnectionClosed as exc:
            self._closed(exc)
        else:
            if ws.close_code is not None:
                self.last_close_reason = f"closed: {ws.close_code} {ws.close_reason}"

    def _closed(self, exc: ConnectionClosed) -> None:
        rcvd = exc.rcvd
        if rcvd is not None and rcvd.code == AUTH_FAILED_CLOSE_CODE:
            self.stats.auth_refusals += 1
            self._refused = True
            log.error("ground station refused the vehicle token: %s", rcvd.reason)
        self.last_close_reason = str(exc)

    async def _writer(self, ws: ClientConnection) -> None:
        if self._priority or self._telemetry:
            self._wakeup.set()
        with contextlib.suppress(ConnectionClosed):
            while True:
                await self._wakeup.wait()
                self._wakeup.clear()
                # Acks and events first, and only removed once sent, so a drop loses none.
                while self._priority:
                    body, ack_of = self._priority[0]
                    await self._send(ws, body, ack_of)
                    self._priority.popleft()
                while self._telemetry and not self._priority:
                    await self._send(ws, self._telemetry.popleft(), None)

    async def _send(self, ws: ClientConnection, body: OutBody, ack_of: int | None) -> None:
        envelope = make_envelope(body, seq=self._next_seq(), sent_at_s=self._unix(), ack_of=ack_of)
        await ws.send(envelope.to_json())
        self.stats.frames_out += 1

    def _on_frame(self, frame: str | bytes) -> Coroutine[None, None, None] | None:
        """Handle one frame; a coroutine to await if its ack is not ready yet."""
        self.stats.frames_in += 1
        try:
            envelope = parse_envelope(frame)
        except MessageError as exc:
            log.warning("bad frame from the ground: %s", exc)
            self.stats.errors_sent += 1
            self._queue_priority(
                ErrorMessage(error=clip_text(str(exc)), ref_seq=_guess_seq(frame)), None
            )
            return None
        body = envelope.body
        if isinstance(body, Welcome):
            if not self._welcomed:
                self._welcomed = True
                self.stats.welcomes += 1
                self.down_since_s = None
                log.info("ground link up (%s)", self.url)
                if self._on_state is not None:
                    self._on_state(True)
        elif isinstance(body, Mission | Command):
            answer = self._safe_handle(body)
            if not isinstance(answer, Ack):
                return self._queue_when_done(body, answer, envelope.seq)
            self._queue_priority(answer, envelope.seq)
        elif isinstance(body, ErrorMessage):
            log.warning(
                "ground station reports an error: %s (ref_seq %s)", body.error, body.ref_seq
            )
        else:
            self.stats.errors_sent += 1
            error = f"a {body.type} message is not expected from the ground station"
            self._queue_priority(ErrorMessage(error=error, ref_seq=envelope.seq), None)
        return None

    def _safe_handle(self, body: Mission | Command) -> Ack | Coroutine[None, None, Ack]:
        try:
            return self._handle(body)
        except Exception as exc:
            return self._handler_failed(body, exc)

    async def _queue_when_done(
        self, body: Mission | Command, answer: Coroutine[None, None, Ack], seq: int
    ) -> None:
        try:
            ack = await answer
        except Exception as exc:
            ack = self._handler_failed(body, exc)
        self._queue_priority(ack, seq)

    @staticmethod
    def _handler_failed(body: Mission | Command, exc: Exception) -> Ack:
        # The handler's bug must not take down the link; the operator sees it in the ack.
        log.exception("handling %s failed", body.type)
        return Ack.answering(body, AckResult.ERROR, f"{type(exc).__name__}: {exc}")
