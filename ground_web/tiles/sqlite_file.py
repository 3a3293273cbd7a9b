"""One SQLite file the tile service reads in worker threads: one connection behind a lock."""

from __future__ import annotations

import sqlite3
import threading
from pathlib import Path

__all__ = ["SqliteFile"]


class SqliteFile:
    """An open SQLite file at ``path``; use ``self._db`` only while holding ``self._lock``."""

    def __init__(self, db: sqlite3.Connection, path: Path) -> None:
        self._db = db
        self._lock = threading.Lock()
        self._closed = False
        self.path = path

    def close(self) -> None:
        """Close the connection, once: later calls do nothing."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._db.close()
