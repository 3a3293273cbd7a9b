"""A real XYZ tile server on 127.0.0.1 for the offline-map tests, and tiny tile files.

It serves a PNG of its own for every ``/{z}/{x}/{y}.png``, counts the requests (with their
User-Agent), and can be told to fail a tile in a given way or to hold it until released. Held
answers wait on an event with a timeout, so nothing here can hang a test.
"""

from __future__ import annotations

import sqlite3
import struct
import threading
import zlib
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

HOLD_LIMIT_S = 10.0
JPEG = b"\xff\xd8\xff\xe0" + bytes(60) + b"\xff\xd9"  # enough of a JPEG for a media type


def png(rgb: tuple[int, int, int], size: int = 16, compressed: bool = False) -> bytes:
    """A one-colour PNG; stored without compression, every tile of a size weighs the same."""
    raw = (b"\x00" + bytes(rgb) * size) * size

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", size, size, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw, 9 if compressed else 0))
        + chunk(b"IEND", b"")
    )


def tile_png(z: int, x: int, y: int) -> bytes:
    """The upstream's tile z/x/y: its colour encodes the address."""
    return png((z * 10 % 256, x % 256, y % 256))


class UpstreamServer:
    """Serves tiles on 127.0.0.1 at a free port; ``faults`` maps 'z/x/y' to a misbehaviour.

    Faults: ``"404"``, ``"500"``, ``"429"``, ``"html"`` (a 200 web page), ``"jpeg"`` (a JPEG
    tile), ``"hold"`` (answer only once :attr:`release` is set, at most 10 s later). With
    ``image`` set, every tile is that image instead of :func:`tile_png`.
    """

    def __init__(self, image: bytes | None = None) -> None:
        self.image = image
        self.faults: dict[str, str] = {}
        self.requests: Counter[str] = Counter()
        self.user_agents: list[str] = []
        self.release = threading.Event()
        lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:
                parts = self.path.removesuffix(".png").strip("/").split("/")
                if len(parts) != 3 or not all(p.isdigit() for p in parts):
                    self.send_error(400)
                    return
                key = "/".join(parts)
                with lock:
                    server.requests[key] += 1
                    server.user_agents.append(self.headers.get("User-Agent", ""))
                    fault = server.faults.get(key)
                if fault == "hold":
                    server.release.wait(HOLD_LIMIT_S)
                if fault in ("404", "500", "429"):
                    self.send_error(int(fault))
                    return
                body, kind = server.image or tile_png(*map(int, parts)), "image/png"
                if fault == "html":
                    body, kind = b"<html><body>Service offline</body></html>", "text/html"
                elif fault == "jpeg":
                    body, kind = JPEG, "image/jpeg"
                self.send_response(200)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.port = int(self.httpd.server_address[1])
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()
        self.running = True

    @property
    def url_template(self) -> str:
        return f"http://127.0.0.1:{self.port}/{{z}}/{{x}}/{{y}}.png"

    @property
    def host(self) -> str:
        return f"127.0.0.1:{self.port}"

    def total(self) -> int:
        return sum(self.requests.values())

    def stop(self) -> None:
        """Stop serving and close the socket: connections to the port are refused from now on."""
        if not self.running:
            return
        self.running = False
        self.release.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=10)

    def __enter__(self) -> UpstreamServer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()


def write_mbtiles(
    path: Path,
    tiles: dict[tuple[int, int, int], bytes],
    metadata: dict[str, str] | None = None,
) -> Path:
    """An MBTiles file: ``tiles`` maps (zoom, column, TMS row) to the image bytes."""
    db = sqlite3.connect(path)
    try:
        db.execute("CREATE TABLE metadata (name TEXT, value TEXT)")
        db.execute(
            "CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, "
            "tile_data BLOB)"
        )
        db.execute("CREATE UNIQUE INDEX tile_index ON tiles (zoom_level, tile_column, tile_row)")
        db.executemany("INSERT INTO metadata VALUES (?, ?)", list((metadata or {}).items()))
        db.executemany(
            "INSERT INTO tiles VALUES (?, ?, ?, ?)",
            [(z, x, row, data) for (z, x, row), data in tiles.items()],
        )
        db.commit()
    finally:
        db.close()
    return path
