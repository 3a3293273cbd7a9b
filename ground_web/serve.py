"""``python -m ground_web serve [--host H] [--port P] [--data-dir DIR]``: run the ground station."""

from __future__ import annotations

import argparse
import logging
import re
from pathlib import Path

import uvicorn
from pydantic import ValidationError

from ground_web.api.app import create_app
from ground_web.api.ws import uvicorn_ws_options
from ground_web.settings import GroundSettings

__all__ = ["RedactTokens", "main"]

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
    args = parser.parse_args(argv)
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
        # Websocket options (frame limit, no compression) are set in one place, beside /ws/vehicle.
        **uvicorn_ws_options(),
    )
    server = uvicorn.Server(config)
    # uvicorn configures its loggers when the server is set up; filter them after that.
    for name in ("uvicorn.error", "uvicorn.access"):
        logging.getLogger(name).addFilter(RedactTokens())
    server.run()
    return 0
