"""Half-sent requests against the ground station: how many it holds, and whether it still answers.

Run: ``.venv/bin/python benchmarks/slowloris.py [--connections 800] [--header-timeout 2]``.
Starts the station twice on 127.0.0.1 (uvicorn in a thread, a temporary data directory): once
with uvicorn's own HTTP protocol (the baseline: no header-read deadline), once with
``ground_web.serve.http_options`` (deadline and connection cap). Each time it opens
``--connections`` sockets that send a request line and part of a header, then nothing, and
reports how many of them the server still holds after the deadline plus 2 s, and the status of
a normal ``GET /healthz`` sent meanwhile and afterwards. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import httpx
import uvicorn

from ground_web.api.app import create_app
from ground_web.serve import http_options
from ground_web.settings import GroundSettings


def _start(options: dict[str, Any], data_dir: Path) -> tuple[uvicorn.Server, threading.Thread, int]:
    settings = GroundSettings(data_dir=data_dir, operator_token="o" * 32)
    app = create_app(settings, announce_token=lambda _token: None)
    config = uvicorn.Config(app, host="127.0.0.1", port=0, log_level="error", **options)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    for _ in range(500):  # up to 10 s
        if server.started:
            break
        time.sleep(0.02)
    port: int = server.servers[0].sockets[0].getsockname()[1]
    return server, thread, port


def _status(port: int) -> str:
    try:
        return str(
            httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=5, trust_env=False).status_code
        )
    except httpx.HTTPError as exc:
        return type(exc).__name__


def _still_open(sock: socket.socket) -> bool:
    sock.setblocking(False)
    try:
        return sock.recv(1) != b""
    except BlockingIOError:
        return True  # nothing to read and not closed
    except OSError:
        return False


def run(label: str, options: dict[str, Any], connections: int, wait_s: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        server, thread, port = _start(options, Path(tmp))
        held: list[socket.socket] = []
        try:
            for _ in range(connections):
                sock = socket.create_connection(("127.0.0.1", port), timeout=5)
                sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: ")
                held.append(sock)
            during = _status(port)
            time.sleep(wait_s)
            open_after = sum(_still_open(s) for s in held)
            after = _status(port)
            print(
                f"{label:<34} {connections:>6} {open_after:>14} {during:>16} {after:>14}",
                flush=True,
            )
        finally:
            for sock in held:
                sock.close()
            server.should_exit = True
            thread.join(timeout=15)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connections", type=int, default=800)
    parser.add_argument("--header-timeout", type=float, default=2.0)
    parser.add_argument("--max-connections", type=int, default=200)
    args = parser.parse_args()
    wait_s = args.header_timeout + 2.0
    print(f"half-sent requests, checked {wait_s:g} s after they were opened")
    print(
        f"{'server':<34} {'opened':>6} {'still held':>14} {'GET meanwhile':>16} {'GET after':>14}"
    )
    baseline = {k: v for k, v in http_options().items() if k != "http"}
    baseline.update(limit_concurrency=None, backlog=2048)  # uvicorn's defaults
    run("uvicorn defaults (baseline)", baseline, args.connections, wait_s)
    hardened = http_options(
        header_timeout_s=args.header_timeout, max_connections=args.max_connections
    )
    run(
        f"deadline {args.header_timeout:g} s, cap {args.max_connections}",
        hardened,
        args.connections,
        wait_s,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
