"""Websocket endpoints: ``/ws/vehicle`` (the daemon's link) and ``/ws/ui`` (browsers)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from ground_web.api.deps import operator_token_ok
from ground_web.api.security import origin_allowed
from ground_web.hub import Hub
from ground_web.link import UiSubscriber, VehicleSession, hello_from
from shared.messages import MAX_MESSAGE_BYTES, ErrorMessage, MessageError, clip_text, make_envelope

__all__ = ["HELLO_MAX_BYTES", "MESSAGE_TOO_BIG", "router", "uvicorn_ws_options"]

router = APIRouter()
log = logging.getLogger(__name__)

AUTH_FAILED = 4401
CLOSE_GRACE_S = 2.0
MESSAGE_TOO_BIG = 1009  # RFC 6455: a frame larger than this endpoint accepts
HELLO_MAX_BYTES = 16 * 1024
"""Largest first frame accepted before authentication; a real hello is under 6 KiB."""


def uvicorn_ws_options() -> dict[str, Any]:
    """The websocket options of every uvicorn that serves this app (``uvicorn.Config(**...)``).

    No permessage-deflate: it is negotiated in the handshake, before the hello can be checked,
    and would let a stranger make the loop inflate 4 MiB frames sent as 4 KB. The frame limit
    stays the contract's :data:`~shared.messages.MAX_MESSAGE_BYTES`; before the hello is
    authenticated only :data:`HELLO_MAX_BYTES` are accepted (checked in :func:`vehicle_link`).
    """
    return {"ws_max_size": MAX_MESSAGE_BYTES, "ws_per_message_deflate": False}


class _HelloTooBigError(Exception):
    def __init__(self, size: int) -> None:
        super().__init__(size)
        self.size = size


async def _first_frame(websocket: WebSocket, timeout_s: float) -> str | None:
    """The hello's text, None if none came in time; too big raises before any parsing."""
    try:
        message = await asyncio.wait_for(websocket.receive(), timeout_s)
    except TimeoutError:
        return None
    if message["type"] != "websocket.receive":
        return None
    text = message.get("text")
    data = message.get("bytes")
    # Measured before any decoding or parsing: a stranger's frame costs no more than its bytes.
    size = len(data) if text is None and data is not None else len(text or "")
    if size > HELLO_MAX_BYTES:
        raise _HelloTooBigError(size)
    if text is None and data is not None:
        text = data.decode("utf-8", errors="replace")
    return str(text) if text is not None else None


async def _refuse(websocket: WebSocket, reason: str, error: str | None = None) -> None:
    if error is not None:
        with contextlib.suppress(Exception):
            frame = make_envelope(ErrorMessage(error=clip_text(error)), seq=0, sent_at_s=0.0)
            await websocket.send_text(frame.to_json())
    # A websocket close reason is limited to 123 bytes.
    await websocket.close(AUTH_FAILED, reason[:120])


@router.websocket("/ws/vehicle")
async def vehicle_link(websocket: WebSocket) -> None:
    hub: Hub = websocket.app.state.hub
    settings = websocket.app.state.settings
    await websocket.accept()
    try:
        text = await _first_frame(websocket, settings.hello_timeout_s)
    except _HelloTooBigError as exc:
        log.warning("refused link: a first frame of %d bytes or more", exc.size)
        await websocket.close(
            MESSAGE_TOO_BIG, f"first frame exceeds {HELLO_MAX_BYTES} bytes before authentication"
        )
        return
    if text is None:
        await _refuse(websocket, "no hello received")
        return
    try:
        hello, envelope = hello_from(text)
    except MessageError as exc:
        await _refuse(websocket, "the first frame must be a valid hello", str(exc))
        return
    if not hub.authenticate(hello.vehicle_id, hello.token):
        log.warning("refused link of vehicle %r: bad token or unknown vehicle", hello.vehicle_id)
        await _refuse(websocket, f"unknown vehicle or wrong token for {hello.vehicle_id!r}")
        return
    session = hub.attach(hello, envelope.seq)
    log.info("vehicle %r connected", hello.vehicle_id)
    reader = asyncio.create_task(_read(websocket, hub, session))
    writer = asyncio.create_task(_drain(websocket, session))
    closing = asyncio.create_task(session.closing.wait())
    try:
        await asyncio.wait({reader, closing}, return_when=asyncio.FIRST_COMPLETED)
        if closing.done():
            # Let the close frame out; a vehicle that does not read never takes it.
            await asyncio.wait({writer}, timeout=CLOSE_GRACE_S)
    finally:
        hub.detach(session)
        for task in (reader, writer, closing):
            task.cancel()
        await asyncio.gather(reader, writer, closing, return_exceptions=True)
        log.info("vehicle %r disconnected", hello.vehicle_id)


async def _read(websocket: WebSocket, hub: Hub, session: VehicleSession) -> None:
    with contextlib.suppress(WebSocketDisconnect):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
            data = message.get("text")
            if data is None:
                data = message.get("bytes")
            if data is not None:
                hub.receive(session, data)


async def _drain(websocket: WebSocket, session: VehicleSession) -> None:
    while True:
        frame = await session.outbox.get()
        if frame is None:
            with contextlib.suppress(Exception):
                await websocket.close(session.close_code, session.close_reason[:120])
            return
        await websocket.send_text(frame)


@router.websocket("/ws/ui")
async def ui_feed(websocket: WebSocket) -> None:
    hub: Hub = websocket.app.state.hub
    token = websocket.query_params.get("token")
    origin = websocket.headers.get("origin")
    allowed = websocket.app.state.settings.ui_allowed_origins
    if not origin_allowed(origin, websocket.headers.get("host"), allowed):
        # Refused before the handshake completes: the browser sees HTTP 403. Another site
        # must not open the feed with the operator's browser (cross-site websocket hijacking).
        log.warning("refused /ws/ui from origin %r (not this station nor allowed)", origin)
        await websocket.close(1008)
        return
    await websocket.accept()
    if not operator_token_ok(websocket.app.state.store, token):
        await websocket.close(AUTH_FAILED, "missing or wrong operator token (?token=...)")
        return
    subscriber = hub.subscribe()
    sender = asyncio.create_task(_feed(websocket, subscriber))
    try:
        # Browsers send nothing we need; reading notices the close.
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                break
    except WebSocketDisconnect:
        pass
    finally:
        hub.unsubscribe(subscriber)
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender


async def _feed(websocket: WebSocket, subscriber: UiSubscriber) -> None:
    while True:
        frame = await subscriber.queue.get()
        await websocket.send_text(json.dumps(frame, separators=(",", ":")))
