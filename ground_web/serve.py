"""``python -m ground_web serve [--host H] [--port P] [--data-dir DIR] [--tls-cert C --tls-key K]``:
run the ground station.

Limits against connection exhaustion: uvicorn closes idle keep-alive connections after
``timeout_keep_alive`` but has no deadline for reading request headers, so
:mod:`ground_web.http_limits` adds one; ``limit_concurrency`` caps open connections (uvicorn
answers 503 beyond it) and ``backlog`` the kernel's queue of connections not yet accepted.
"""

from __future__ import annotations

import argparse
import logging
import re
from pathlib import Path
from typing import Any

import uvicorn
from pydantic import ValidationError

from ground_web.api.app import create_app
from ground_web.api.ws import uvicorn_ws_options
from ground_web.http_limits import DEFAULT_HEADER_TIMEOUT_S, header_deadline_protocol
from ground_web.settings import GroundSettings

__all__ = ["DEFAULT_MAX_CONNECTIONS", "RedactTokens", "http_options", "main"]

# A field station serves a few vehicles and browsers; each connection costs a file descriptor
# and some memory on a Raspberry Pi.
DEFAULT_MAX_CONNECTIONS = 200
KEEP_ALIVE_S = 5.0
BACKLOG = 128

_TOKEN_IN_QUERY = re.compile(r"(token=)[^&\s\"']+")


class RedactTokens(logging.Filter):
    """Blank ``token=...`` in log lines: browsers pass the operator token in the /ws/ui URL.

    Examples
    --------
    >>> record = logging.LogRecord("x", 20, "", 0, '"WebSocket %s"', ("/ws/ui?token=s3cret",), None)
    >>> RedactTokens().filter(record) and record.getMessage()
    '"WebSocket /ws/ui?token=***"'
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(
                _TOKEN_IN_QUERY.sub(r"\1***", a) if isinstance(a, str) else a for a in record.args
            )
        if isinstance(record.msg, str):
            record.msg = _TOKEN_IN_QUERY.sub(r"\1***", record.msg)
        return True


def http_options(
    *,
    tls_cert: Path | None = None,
    tls_key: Path | None = None,
    header_timeout_s: float = DEFAULT_HEADER_TIMEOUT_S,
    max_connections: int = DEFAULT_MAX_CONNECTIONS,
) -> dict[str, Any]:
    """uvicorn.Config keywords for TLS and the connection limits.

    Examples
    --------
    >>> options = http_options(max_connections=50)
    >>> options["limit_concurrency"], options["ssl_certfile"]
    (50, None)
    """
    if (tls_cert is None) != (tls_key is None):
        raise ValueError("--tls-cert and --tls-key go together: give both or neither")
    if max_connections < 1:
        raise ValueError(f"max_connections must be >= 1, got {max_connections}")
    return {
        "http": header_deadline_protocol(header_timeout_s),
        "limit_concurrency": max_connections,
        "backlog": BACKLOG,
        "timeout_keep_alive": KEEP_ALIVE_S,
        "ssl_certfile": None if tls_cert is None else str(tls_cert),
        "ssl_keyfile": None if tls_key is None else str(tls_key),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ground_web serve",
        description="Run the ground station web service (REST API, vehicle link, browser UI). "
        "Other settings come from FIELD_GROUND_* environment variables.",
    )
    parser.add_argument("--host", help="address to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, help="TCP port (default 8000; 0 = any free port)")
    parser.add_argument("--data-dir", type=Path, help="directory of the database")
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning"])
    parser.add_argument("--tls-cert", type=Path, help="PEM certificate (chain): serve https/wss")
    parser.add_argument("--tls-key", type=Path, help="PEM private key of --tls-cert")
    parser.add_argument(
        "--header-timeout",
        type=float,
        default=DEFAULT_HEADER_TIMEOUT_S,
        help="seconds a client has to send a request's headers "
        f"(default {DEFAULT_HEADER_TIMEOUT_S:g})",
    )
    parser.add_argument(
        "--max-connections",
        type=int,
        default=DEFAULT_MAX_CONNECTIONS,
        help=f"open connections at most; more get 503 (default {DEFAULT_MAX_CONNECTIONS})",
    )
    args = parser.parse_args(argv)
    for path in (args.tls_cert, args.tls_key):
        if path is not None and not path.is_file():
            parser.error(f"{path} is not a file")
    try:
        hardening = http_options(
            tls_cert=args.tls_cert,
            tls_key=args.tls_key,
            header_timeout_s=args.header_timeout,
            max_connections=args.max_connections,
        )
    except ValueError as exc:
        parser.error(str(exc))
    overrides = {
        k: v
        for k, v in {"host": args.host, "port": args.port, "data_dir": args.data_dir}.items()
        if v is not None
    }
    try:
        settings = GroundSettings(**overrides)
    except ValidationError as exc:
        parser.error(str(exc))
    logging.basicConfig(level=args.log_level.upper(), format="%(levelname)s %(name)s: %(message)s")
    app = create_app(settings)
    config = uvicorn.Config(
        app,
        host=settings.host,
        port=settings.port,
        log_level=args.log_level,
        lifespan="on",
        **hardening,
        # Websocket options (frame limit, no compression) are set in one place, beside /ws/vehicle.
        **uvicorn_ws_options(),
    )
    server = uvicorn.Server(config)
    # uvicorn configures its loggers when the server is set up; filter them after that.
    for name in ("uvicorn.error", "uvicorn.access"):
        logging.getLogger(name).addFilter(RedactTokens())
    server.run()
    return 0
