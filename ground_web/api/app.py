"""The FastAPI application factory: a lifespan owning the store and the vehicle hub."""

from __future__ import annotations

import json
import logging
import os
import secrets
import sys
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, TextIO

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.requests import ClientDisconnect
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ground_web.api import (
    routes_cameras,
    routes_fences,
    routes_flights,
    routes_plans,
    routes_tiles,
    routes_vehicles,
    ws,
)
from ground_web.api.deps import OPERATOR_TOKEN_KEY
from ground_web.api.docs import install_offline_docs
from ground_web.api.schemas import plan_defaults
from ground_web.api.security import SecurityHeaders
from ground_web.hub import Hub
from ground_web.settings import GroundSettings
from ground_web.store import Store, hash_token
from ground_web.tiles.lru import mb_to_bytes
from ground_web.tiles.service import TileService
from shared.messages import describe_errors

__all__ = [
    "BodyLimit",
    "announce_operator_token",
    "apply_environment_tokens",
    "create_app",
    "describe_validation_error",
    "ensure_operator_token",
]

log = logging.getLogger(__name__)
STATIC_DIR = Path(__file__).resolve().parents[1] / "static"


def _version() -> str:
    try:
        return version("field-inspection")
    except PackageNotFoundError:
        return "0+unknown"


def _user_agent() -> str:
    """How the station names itself to an upstream tile server (its policy may ask for it)."""
    return f"field-inspection-ground/{_version()} (offline map cache of a ground station)"


def ensure_operator_token(store: Store, configured: str | None) -> str | None:
    """Store the hash of the configured token, or generate one on the first start.

    Returns the token if it was generated now (to be shown once), else None.
    """
    if configured is not None:
        store.set_meta(OPERATOR_TOKEN_KEY, hash_token(configured))
        return None
    if store.get_meta(OPERATOR_TOKEN_KEY) is not None:
        return None
    token = secrets.token_urlsafe(24)
    store.set_meta(OPERATOR_TOKEN_KEY, hash_token(token))
    return token


ENV_TOKENS_KEY = "environment_vehicle_tokens_sha256"


def apply_environment_tokens(store: Store, tokens: dict[str, str], now_s: float) -> list[str]:
    """Reconcile the vehicle tokens of ``FIELD_GROUND_VEHICLE_TOKENS`` with the store.

    A token from the environment is accepted while it stays there and has not been rotated or
    revoked over the API since it was applied. So: a new or changed token in the environment
    is applied; a token that left the environment is revoked (if the vehicle still has it);
    an unchanged one that the API has since replaced stays replaced. Returns warnings.
    """
    previous: dict[str, str] = json.loads(store.get_meta(ENV_TOKENS_KEY) or "{}")
    warnings = []
    for vehicle_id, token in tokens.items():
        digest = hash_token(token)
        if previous.get(vehicle_id) == digest and store.vehicle_token_hash(vehicle_id) != digest:
            warnings.append(
                f"FIELD_GROUND_VEHICLE_TOKENS still holds the token of {vehicle_id!r} that was "
                "rotated or revoked over the API; it stays refused (remove it from the "
                "environment)"
            )
            continue
        store.set_vehicle_token(vehicle_id, token, now_s)
    for vehicle_id, digest in previous.items():
        if vehicle_id not in tokens and store.vehicle_token_hash(vehicle_id) == digest:
            store.revoke_vehicle_token(vehicle_id)
            warnings.append(
                f"the token of {vehicle_id!r} came from FIELD_GROUND_VEHICLE_TOKENS, which no "
                "longer holds it: revoked (rotate a new one over the API to let it connect)"
            )
    applied = {vehicle_id: hash_token(token) for vehicle_id, token in tokens.items()}
    store.set_meta(ENV_TOKENS_KEY, json.dumps(applied, sort_keys=True))
    return warnings


def describe_validation_error(exc: RequestValidationError) -> str:
    """'body.width_m: Input should be greater than 0 (got -1)'-style text for people.

    Examples
    --------
    >>> error = {"loc": ("body", "width_m"), "msg": "Input should be greater than 0",
    ...          "type": "greater_than", "input": -1}
    >>> describe_validation_error(RequestValidationError([error]))
    'body.width_m: Input should be greater than 0 (got -1)'
    """
    parts = describe_errors(list(exc.errors()), lambda loc: ".".join(loc) or "request")
    return "; ".join(parts) or "invalid request"


class BodyLimit:
    """ASGI middleware: refuse request bodies above ``max_bytes`` with 413, however sent.

    The content length is checked first; chunked bodies are counted as they arrive.
    """

    def __init__(self, app: ASGIApp, max_bytes: int, larger: dict[str, int] | None = None) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.larger = larger or {}  # path -> its own limit (an MBTiles upload)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        max_bytes = self.larger.get(scope.get("path", ""), self.max_bytes)
        for name, value in scope.get("headers", ()):
            if name == b"content-length" and value.isdigit() and int(value) > max_bytes:
                await self._too_large(send, int(value), max_bytes)
                return
        seen = 0
        started = refused = False

        async def limited_receive() -> Message:
            nonlocal seen, refused
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > max_bytes and not refused:
                    # Answer now and tell the app the client is gone: frameworks turn
                    # exceptions raised here into their own 400.
                    refused = True
                    if not started:
                        await self._too_large(send, seen, max_bytes)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            nonlocal started
            if refused:
                return  # the 413 is already out
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, guarded_send)
        except ClientDisconnect:
            if not refused:
                raise

    async def _too_large(self, send: Send, size: int, max_bytes: int) -> None:
        response = JSONResponse(
            {
                "detail": f"request body of {size} bytes or more exceeds the limit of "
                f"{max_bytes} bytes"
            },
            status_code=413,
        )
        await response({"type": "http"}, _no_receive, send)


async def _no_receive() -> Message:
    return {"type": "http.disconnect"}


def create_app(
    settings: GroundSettings,
    *,
    announce_token: Callable[[str], None] | None = None,
) -> FastAPI:
    """The ground station app. The lifespan opens the store and runs the hub.

    ``announce_token`` receives a freshly generated operator token (default:
    :func:`announce_operator_token`). Set ``settings.operator_token`` to use a fixed one.
    """

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store.open(settings.database_path)
        try:
            generated = ensure_operator_token(store, settings.operator_token)
            if generated is not None:
                if announce_token is not None:
                    announce_token(generated)
                else:
                    announce_operator_token(generated, settings.data_dir)
            for warning in apply_environment_tokens(store, settings.vehicle_tokens, time.time()):
                log.warning("%s", warning)
            tiles = TileService.open(settings, user_agent=_user_agent())
            hub = Hub(store, settings)
            try:
                await hub.start()
                app.state.store, app.state.hub, app.state.settings = store, hub, settings
                app.state.tiles = tiles
                try:
                    yield
                finally:
                    await hub.stop()
            finally:
                await tiles.aclose()
        finally:
            store.close()

    app = FastAPI(
        title="Field inspection ground station",
        version=_version(),
        lifespan=lifespan,
        description="Fences, coverage plans, vehicles, missions and flights.",
        docs_url=None,
        redoc_url=None,
    )
    install_offline_docs(app)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": describe_validation_error(exc)}, status_code=422)

    @app.get("/api/config", tags=["meta"], summary="UI configuration (no auth)")
    async def config(request: Request) -> dict[str, Any]:
        tiles = await routes_tiles.tiles_of(request).describe()
        return {
            "tile_url": tiles["url"],  # always the station's own /tiles/{z}/{x}/{y}, or None
            "tiles": tiles,
            "version": _version(),
            "default_start_behaviour": settings.default_start_behaviour.value,
            "plan_defaults": plan_defaults(),
        }

    @app.get("/healthz", tags=["meta"], summary="Liveness and schema version (no auth)")
    async def healthz(request: Request) -> dict[str, Any]:
        store: Store = request.app.state.store
        return {"status": "ok", "schema_version": store.schema_version()}

    # Room for the multipart framing around the largest accepted file.
    app.add_middleware(
        BodyLimit,
        max_bytes=settings.max_upload_bytes + 64 * 1024,
        larger={"/api/tiles/mbtiles": mb_to_bytes(settings.tile_mbtiles_max_upload_mb)},
    )
    # Added last, so it runs outermost: the 413 of BodyLimit gets the headers too. Tiles come
    # from the station itself, so the policy names no other host.
    app.add_middleware(SecurityHeaders)
    routes = (routes_fences, routes_plans, routes_vehicles, routes_flights, routes_tiles)
    for module in (*routes, routes_cameras, ws):
        app.include_router(module.router)
    if STATIC_DIR.is_dir():
        app.mount("/", StaticFiles(directory=STATIC_DIR, html=True), name="static")
    return app


OPERATOR_TOKEN_FILE = "operator-token"


def announce_operator_token(token: str, data_dir: Path, stream: TextIO | None = None) -> None:
    """Show a freshly generated operator token to the person who started the station, only.

    On an interactive terminal it is printed there. Otherwise stderr is a log (journald, docker
    logs) that keeps it for ever and that others may read, so the token goes to a file that only
    this user can read, and the log says where.
    """
    stream = sys.stderr if stream is None else stream
    if stream.isatty():
        print(
            f"\nOperator token (shown only now; keep it, the UI asks for it once):\n    {token}\n",
            file=stream,
            flush=True,
        )
        return
    path = data_dir / OPERATOR_TOKEN_FILE
    path.unlink(missing_ok=True)  # a file left by someone else must not keep its mode or owner
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(token + "\n")
    log.warning(
        "generated an operator token and wrote it to %s (readable by this user only); "
        "note it, then delete the file",
        path,
    )
