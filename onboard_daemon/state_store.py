"""The current mission and its progress on disk, so a restarted daemon knows what it was flying,
and the requests it has accepted, so a restarted daemon does not act on one of them again.

Each save writes a temporary file in the same directory, fsyncs it, renames it over the old file
and fsyncs the directory: after a power cut the file is either the old state or the new one,
never a torn mix. A file that cannot be parsed is moved aside (``*.corrupt``) and reported, never
silently used.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

_T = TypeVar("_T")

__all__ = ["SEEN_FILE", "STATE_FILE", "StateStore", "StateStoreError", "StoredState"]

STATE_FILE = "mission-state.json"
SEEN_FILE = "seen-requests.json"
FORMAT_VERSION = 1


class StateStoreError(RuntimeError):
    """The state directory cannot be written or the stored state cannot be read."""


@dataclass(frozen=True)
class StoredState:
    """A mission (its wire body as a dict) and how far it got.

    ``progress`` holds what the executor needs to resume, e.g. ``segment_index`` and
    ``distance_along_m``; the store treats both mappings as opaque JSON.
    """

    mission: Mapping[str, Any]
    progress: Mapping[str, Any]
    saved_at_s: float
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(
            {
                "format": FORMAT_VERSION,
                "saved_at_s": self.saved_at_s,
                "mission": dict(self.mission),
                "progress": dict(self.progress),
                "extra": dict(self.extra),
            },
            allow_nan=False,
            sort_keys=True,
        )

    @classmethod
    def from_json(cls, text: str) -> StoredState:
        raw = json.loads(text)
        if not isinstance(raw, dict):
            raise ValueError(f"top level is {type(raw).__name__}, expected an object")
        if raw.get("format") != FORMAT_VERSION:
            raise ValueError(f"format {raw.get('format')!r}, expected {FORMAT_VERSION}")
        mission, progress = raw.get("mission"), raw.get("progress")
        if not isinstance(mission, dict) or not isinstance(progress, dict):
            raise ValueError("mission and progress must be objects")
        saved = raw.get("saved_at_s")
        if not isinstance(saved, int | float) or not math.isfinite(saved):
            raise ValueError(f"saved_at_s is {saved!r}, expected a number")
        extra = raw.get("extra", {})
        if not isinstance(extra, dict):
            raise ValueError("extra must be an object")
        return cls(mission=mission, progress=progress, saved_at_s=float(saved), extra=extra)


class StateStore:
    """One JSON file in ``state_dir``; blocking I/O (call it from a worker thread in asyncio)."""

    def __init__(self, state_dir: Path) -> None:
        self.state_dir = Path(state_dir)
        self.path = self.state_dir / STATE_FILE
        self.seen_path = self.state_dir / SEEN_FILE

    def save(self, state: StoredState) -> None:
        """Atomically replace the stored state.

        Raises
        ------
        StateStoreError
            The directory cannot be created or written (the message names the path).
        """
        try:
            text = state.to_json()
        except ValueError as exc:
            raise StateStoreError(f"state for {self.path} is not JSON-safe: {exc}") from exc
        self._write_atomic(self.path, text)

    def save_seen(self, seen: Mapping[str, Any]) -> None:
        """Atomically replace the record of accepted requests (opaque JSON for the store)."""
        try:
            text = json.dumps(dict(seen), allow_nan=False, sort_keys=True)
        except (TypeError, ValueError) as exc:
            raise StateStoreError(
                f"seen requests for {self.seen_path} are not JSON: {exc}"
            ) from exc
        self._write_atomic(self.seen_path, text)

    def load_seen(self) -> dict[str, Any] | None:
        """The record of accepted requests, or None; a corrupt file is moved aside and reported."""
        return self._read(self.seen_path, "stored requests", _json_object)

    def _write_atomic(self, path: Path, text: str) -> None:
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            self.state_dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
            try:
                os.write(fd, text.encode("utf-8"))
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
            self._fsync_dir()
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink(missing_ok=True)
            raise StateStoreError(f"cannot write {path}: {exc.strerror or exc}") from exc

    def load(self) -> StoredState | None:
        """The stored state, or None if there is none.

        A corrupt file is renamed to ``*.corrupt`` and reported with StateStoreError, so the next
        start begins clean but the evidence stays.
        """
        return self._read(self.path, "stored state", StoredState.from_json)

    def _read(self, path: Path, what: str, parse: Callable[[str], _T]) -> _T | None:
        """``parse`` of the file's text; None if there is no file; a file that does not parse is
        moved to ``*.corrupt`` and reported."""
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise StateStoreError(f"cannot read {path}: {exc.strerror or exc}") from exc
        try:
            return parse(text)
        except (ValueError, UnicodeDecodeError) as exc:
            aside = path.with_suffix(".corrupt")
            with contextlib.suppress(OSError):
                os.replace(path, aside)
            raise StateStoreError(f"{what} {path} is unreadable ({exc}); moved to {aside}") from exc

    def clear(self) -> None:
        """Forget the stored mission (after it finished or the operator aborted it)."""
        try:
            self.path.unlink(missing_ok=True)
            self._fsync_dir()
        except OSError as exc:
            raise StateStoreError(f"cannot remove {self.path}: {exc.strerror or exc}") from exc

    def _fsync_dir(self) -> None:
        # The rename is only durable once the directory entry is on disk too.
        fd = os.open(self.state_dir, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _json_object(text: str) -> dict[str, Any]:
    raw = json.loads(text)
    if not isinstance(raw, dict):
        raise ValueError(f"top level is {type(raw).__name__}, expected an object")
    return raw
