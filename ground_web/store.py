"""SQLite persistence of the ground station: fences, plans, vehicles, missions, flights.

One database file in the data directory, in WAL mode, with a versioned schema
(``PRAGMA user_version``; :data:`MIGRATIONS` are applied in order, each in one transaction).
Every write commits before it returns, so nothing acknowledged is lost across a restart.
Telemetry arrives at several hertz per vehicle; the hub batches it and calls
:meth:`Store.append_telemetry` with many rows in one transaction.

The store is synchronous and thread-safe (one connection behind a lock). Calls are short; the
async callers run them inline. Reads of whole flight tracks are not short: they use a second,
read-only connection with its own lock (WAL lets it read while the first one writes), so a
thread reading 60,000 samples never makes the event loop wait for the write lock. Time comes in
as an argument (``now_s``, unix seconds).
"""

from __future__ import annotations

import hashlib
import json
import math
import sqlite3
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, TypeVar

__all__ = [
    "MIGRATIONS",
    "FenceRecord",
    "FlightRecord",
    "MissionRecord",
    "PlanRecord",
    "Store",
    "StoreError",
    "TelemetryRow",
    "TrackSample",
    "hash_token",
]


class StoreError(RuntimeError):
    """The database is unusable (newer schema, corrupt file) or a referenced row is missing."""


MIGRATIONS: tuple[str, ...] = (
    # 1: the first schema
    """
    CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
    CREATE TABLE vehicles (
        id TEXT PRIMARY KEY,
        token_hash TEXT NOT NULL,
        created_s REAL NOT NULL
    );
    CREATE TABLE fences (
        id TEXT PRIMARY KEY,
        name TEXT,
        source_format TEXT NOT NULL,
        area_ha REAL NOT NULL,
        vertices INTEGER NOT NULL,
        holes INTEGER NOT NULL,
        warnings TEXT NOT NULL,
        geometry TEXT NOT NULL,
        created_s REAL NOT NULL
    );
    CREATE TABLE plans (
        id TEXT PRIMARY KEY,
        fence_id TEXT NOT NULL,
        params TEXT NOT NULL,
        result TEXT NOT NULL,
        fence TEXT NOT NULL,
        created_s REAL NOT NULL
    );
    CREATE TABLE flights (
        id TEXT PRIMARY KEY,
        vehicle_id TEXT NOT NULL,
        mission_id TEXT NOT NULL UNIQUE,
        started_s REAL NOT NULL,
        ended_s REAL,
        end_reason TEXT
    );
    CREATE INDEX flights_vehicle ON flights (vehicle_id, started_s);
    CREATE TABLE missions (
        mission_id TEXT NOT NULL,
        version INTEGER NOT NULL,
        vehicle_id TEXT NOT NULL,
        plan_id TEXT NOT NULL,
        flight_id TEXT NOT NULL,
        body TEXT NOT NULL,
        created_s REAL NOT NULL,
        ack_result TEXT,
        ack_error TEXT,
        acked_s REAL,
        PRIMARY KEY (mission_id, version)
    );
    CREATE INDEX missions_vehicle ON missions (vehicle_id, created_s);
    CREATE TABLE telemetry (
        flight_id TEXT NOT NULL,
        received_s REAL NOT NULL,
        t_s REAL NOT NULL,
        lat REAL NOT NULL,
        lon REAL NOT NULL,
        alt_m REAL NOT NULL,
        mission_version INTEGER,
        tracking_error_m REAL,
        reference_lat REAL,
        reference_lon REAL,
        body TEXT NOT NULL
    );
    CREATE INDEX telemetry_flight ON telemetry (flight_id, received_s);
    CREATE TABLE events (
        flight_id TEXT,
        vehicle_id TEXT NOT NULL,
        received_s REAL NOT NULL,
        level TEXT NOT NULL,
        code TEXT NOT NULL,
        text TEXT NOT NULL,
        body TEXT NOT NULL
    );
    CREATE INDEX events_flight ON events (flight_id, received_s);
    """,
    # 2: a mission version that was never acknowledged can be withdrawn (its lifetime ended, the
    # operator cancelled it, a newer request superseded it); it is then never sent again.
    """
    ALTER TABLE missions ADD COLUMN withdrawn_s REAL;
    ALTER TABLE missions ADD COLUMN withdrawn_reason TEXT;
    """,
    # 3: alerts the operator had to see, with when they were raised, cleared and acknowledged.
    """
    CREATE TABLE alerts (
        vehicle_id TEXT NOT NULL,
        id TEXT NOT NULL,
        flight_id TEXT,
        raised_s REAL NOT NULL,
        acked_s REAL,
        cleared_s REAL,
        body TEXT NOT NULL,
        PRIMARY KEY (vehicle_id, id)
    );
    CREATE INDEX alerts_flight ON alerts (flight_id, raised_s);
    """,
    # 4: the operator's own survey cameras (the presets live in shared.camera).
    """
    CREATE TABLE cameras (
        name TEXT PRIMARY KEY,
        body TEXT NOT NULL,
        created_s REAL NOT NULL
    );
    """,
)


def hash_token(token: str) -> str:
    """SHA-256 of a token; tokens are long random strings, so no salt or stretching is needed.

    Examples
    --------
    >>> len(hash_token("secret"))
    64
    """
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class FenceRecord:
    id: str
    name: str | None
    source_format: str
    area_ha: float
    vertices: int
    holes: int
    warnings: tuple[str, ...]
    geometry: dict[str, Any]
    created_s: float


@dataclass(frozen=True)
class PlanRecord:
    id: str
    fence_id: str
    params: dict[str, Any]
    result: dict[str, Any]
    fence: dict[str, Any]
    created_s: float


@dataclass(frozen=True)
class MissionRecord:
    mission_id: str
    version: int
    vehicle_id: str
    plan_id: str
    flight_id: str
    body: dict[str, Any]
    created_s: float
    ack_result: str | None
    ack_error: str | None
    acked_s: float | None
    withdrawn_s: float | None = None
    withdrawn_reason: str | None = None


@dataclass(frozen=True)
class FlightRecord:
    id: str
    vehicle_id: str
    mission_id: str
    started_s: float
    ended_s: float | None
    end_reason: str | None


@dataclass(frozen=True)
class TelemetryRow:
    flight_id: str
    received_s: float
    t_s: float
    lat: float
    lon: float
    alt_m: float
    mission_version: int | None
    tracking_error_m: float | None
    reference_lat: float | None
    reference_lon: float | None
    body: Mapping[str, Any]


TrackSample = tuple[float, float, float, float, float | None, int | None, str | None]
"""(t_s, lat, lon, alt_m, tracking_error_m, mission_version) of one telemetry row."""

TRACK_PAGE_ROWS = 5000

_Record = TypeVar("_Record")


def _record(cls: type[_Record], row: sqlite3.Row, **decoded: Any) -> _Record:
    """A record from a row whose columns carry its field names; ``decoded`` gives the fields
    stored as JSON, already parsed."""
    names = [f.name for f in fields(cls) if f.name not in decoded]  # type: ignore[arg-type]
    return cls(**{name: row[name] for name in names}, **decoded)


def _dumps(value: object) -> str:
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


class Store:
    """The ground station's database. Open with :meth:`open`, close with :meth:`close`."""

    def __init__(self, connection: sqlite3.Connection, path: Path) -> None:
        self._db = connection
        self._lock = threading.RLock()
        self._reader: sqlite3.Connection | None = None
        self._read_lock = threading.Lock()
        self.path = path

    # -- lifecycle ---------------------------------------------------------------------------

    @classmethod
    def open(cls, path: Path) -> Store:
        """Open (creating if needed) the database at ``path`` and bring its schema up to date."""
        path.parent.mkdir(parents=True, exist_ok=True)
        db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        db.row_factory = sqlite3.Row
        try:
            db.execute("PRAGMA journal_mode=WAL")
            # FULL: a field laptop loses power; WAL + FULL keeps every committed write.
            db.execute("PRAGMA synchronous=FULL")
            db.execute("PRAGMA foreign_keys=ON")
            db.execute("PRAGMA busy_timeout=5000")
            store = cls(db, path)
            store._migrate()
        except sqlite3.DatabaseError as exc:
            db.close()
            raise StoreError(f"cannot open database {path}: {exc}") from exc
        return store

    def close(self) -> None:
        with self._read_lock:
            if self._reader is not None:
                self._reader.close()
                self._reader = None
        with self._lock:
            self._db.close()

    def _read(self, sql: str, args: Sequence[object] = ()) -> list[sqlite3.Row]:
        """A query on the read-only connection (for long reads, from a worker thread)."""
        with self._read_lock:
            return list(self._reader_db().execute(sql, args).fetchall())

    def _reader_db(self) -> sqlite3.Connection:
        # Called with _read_lock held.
        if self._reader is None:
            uri = f"{self.path.resolve().as_uri()}?mode=ro"
            self._reader = sqlite3.connect(uri, uri=True, check_same_thread=False)
            self._reader.row_factory = sqlite3.Row
            self._reader.execute("PRAGMA busy_timeout=5000")
        return self._reader

    def schema_version(self) -> int:
        with self._lock:
            row = self._db.execute("PRAGMA user_version").fetchone()
        return int(row[0])

    def _migrate(self) -> None:
        current = self.schema_version()
        if current > len(MIGRATIONS):
            raise StoreError(
                f"database {self.path} has schema version {current}, newer than this software "
                f"({len(MIGRATIONS)})"
            )
        for version in range(current + 1, len(MIGRATIONS) + 1):
            with self._tx() as db:
                for statement in MIGRATIONS[version - 1].split(";"):
                    if statement.strip():
                        db.execute(statement)
                db.execute(f"PRAGMA user_version = {version}")

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    def _query(self, sql: str, args: Sequence[object] = ()) -> list[sqlite3.Row]:
        with self._lock:
            return list(self._db.execute(sql, args).fetchall())

    # -- meta and auth -----------------------------------------------------------------------

    def get_meta(self, key: str) -> str | None:
        rows = self._query("SELECT value FROM meta WHERE key = ?", (key,))
        return str(rows[0]["value"]) if rows else None

    def set_meta(self, key: str, value: str) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO meta (key, value) VALUES (?, ?) "
                "ON CONFLICT (key) DO UPDATE SET value = excluded.value",
                (key, value),
            )

    def set_vehicle_token(self, vehicle_id: str, token: str, now_s: float) -> None:
        """Register a vehicle or replace its link token (only the hash is stored)."""
        with self._tx() as db:
            db.execute(
                "INSERT INTO vehicles (id, token_hash, created_s) VALUES (?, ?, ?) "
                "ON CONFLICT (id) DO UPDATE SET token_hash = excluded.token_hash",
                (vehicle_id, hash_token(token), now_s),
            )

    def revoke_vehicle_token(self, vehicle_id: str) -> bool:
        """Make the vehicle's link token invalid (the vehicle and its flights stay).

        The empty hash never equals a SHA-256 digest; a new token can be set later.
        """
        with self._tx() as db:
            cursor = db.execute("UPDATE vehicles SET token_hash = '' WHERE id = ?", (vehicle_id,))
            return cursor.rowcount > 0

    def vehicle_token_hash(self, vehicle_id: str) -> str | None:
        rows = self._query("SELECT token_hash FROM vehicles WHERE id = ?", (vehicle_id,))
        return str(rows[0]["token_hash"]) if rows else None

    def vehicle_ids(self) -> list[str]:
        return [str(r["id"]) for r in self._query("SELECT id FROM vehicles ORDER BY id")]

    # -- fences ------------------------------------------------------------------------------

    def add_fence(self, fence: FenceRecord) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO fences VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    fence.id,
                    fence.name,
                    fence.source_format,
                    fence.area_ha,
                    fence.vertices,
                    fence.holes,
                    _dumps(list(fence.warnings)),
                    _dumps(fence.geometry),
                    fence.created_s,
                ),
            )

    @staticmethod
    def _fence(row: sqlite3.Row) -> FenceRecord:
        return _record(
            FenceRecord,
            row,
            warnings=tuple(json.loads(row["warnings"])),
            geometry=json.loads(row["geometry"]),
        )

    def get_fence(self, fence_id: str) -> FenceRecord | None:
        rows = self._query("SELECT * FROM fences WHERE id = ?", (fence_id,))
        return self._fence(rows[0]) if rows else None

    def list_fences(self) -> list[FenceRecord]:
        return [self._fence(r) for r in self._query("SELECT * FROM fences ORDER BY created_s")]

    def delete_fence(self, fence_id: str) -> bool:
        """Delete a fence; plans keep their own copy of its geometry. True if it existed."""
        with self._tx() as db:
            cursor = db.execute("DELETE FROM fences WHERE id = ?", (fence_id,))
        return cursor.rowcount > 0

    # -- plans -------------------------------------------------------------------------------

    def add_plan(self, plan: PlanRecord) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO plans VALUES (?, ?, ?, ?, ?, ?)",
                (
                    plan.id,
                    plan.fence_id,
                    _dumps(plan.params),
                    _dumps(plan.result),
                    _dumps(plan.fence),
                    plan.created_s,
                ),
            )

    def get_plan(self, plan_id: str) -> PlanRecord | None:
        rows = self._query("SELECT * FROM plans WHERE id = ?", (plan_id,))
        if not rows:
            return None
        row = rows[0]
        return _record(
            PlanRecord,
            row,
            **{name: json.loads(row[name]) for name in ("params", "result", "fence")},
        )

    def latest_plans(self, limit: int) -> list[PlanRecord]:
        """The ``limit`` newest plans, newest first."""
        rows = self._query("SELECT id FROM plans ORDER BY created_s DESC LIMIT ?", (limit,))
        return [p for p in (self.get_plan(row["id"]) for row in rows) if p is not None]

    def count(self, table: str) -> int:
        """Rows in a table (for health checks and tests)."""
        tables = {"fences", "plans", "missions", "flights", "telemetry", "events", "alerts"}
        if table not in tables | {"cameras"}:
            raise StoreError(f"unknown table {table!r}")
        return int(self._query(f"SELECT COUNT(*) AS n FROM {table}")[0]["n"])

    # -- missions and flights ----------------------------------------------------------------

    def create_flight(self, flight: FlightRecord) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO flights VALUES (?, ?, ?, ?, ?, ?)",
                (
                    flight.id,
                    flight.vehicle_id,
                    flight.mission_id,
                    flight.started_s,
                    flight.ended_s,
                    flight.end_reason,
                ),
            )

    def end_flight(self, flight_id: str, ended_s: float, reason: str) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE flights SET ended_s = ?, end_reason = ? WHERE id = ? AND ended_s IS NULL",
                (ended_s, reason, flight_id),
            )

    def end_open_flights(self, vehicle_id: str, ended_s: float, reason: str, keep: str) -> int:
        """End every open flight of a vehicle except ``keep``; returns how many."""
        with self._tx() as db:
            cursor = db.execute(
                "UPDATE flights SET ended_s = ?, end_reason = ? "
                "WHERE vehicle_id = ? AND ended_s IS NULL AND id != ?",
                (ended_s, reason, vehicle_id, keep),
            )
        return cursor.rowcount

    @staticmethod
    def _flight(row: sqlite3.Row) -> FlightRecord:
        return _record(FlightRecord, row)

    def get_flight(self, flight_id: str) -> FlightRecord | None:
        rows = self._query("SELECT * FROM flights WHERE id = ?", (flight_id,))
        return self._flight(rows[0]) if rows else None

    def list_flights(self) -> list[FlightRecord]:
        rows = self._query("SELECT * FROM flights ORDER BY started_s DESC")
        return [self._flight(r) for r in rows]

    def add_mission(self, mission: MissionRecord) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO missions VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    mission.mission_id,
                    mission.version,
                    mission.vehicle_id,
                    mission.plan_id,
                    mission.flight_id,
                    _dumps(mission.body),
                    mission.created_s,
                    mission.ack_result,
                    mission.ack_error,
                    mission.acked_s,
                    mission.withdrawn_s,
                    mission.withdrawn_reason,
                ),
            )

    def set_mission_withdrawn(
        self, mission_id: str, version: int, reason: str, now_s: float
    ) -> None:
        """Mark a version that was never acknowledged as withdrawn (it is not sent again)."""
        with self._tx() as db:
            db.execute(
                "UPDATE missions SET withdrawn_s = ?, withdrawn_reason = ? "
                "WHERE mission_id = ? AND version = ? AND withdrawn_s IS NULL",
                (now_s, reason, mission_id, version),
            )

    def set_mission_ack(
        self, mission_id: str, version: int, result: str, error: str | None, now_s: float
    ) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE missions SET ack_result = ?, ack_error = ?, acked_s = ? "
                "WHERE mission_id = ? AND version = ?",
                (result, error, now_s, mission_id, version),
            )

    @staticmethod
    def _mission(row: sqlite3.Row) -> MissionRecord:
        return _record(MissionRecord, row, body=json.loads(row["body"]))

    def missions_of_flight(self, flight_id: str) -> list[MissionRecord]:
        rows = self._query(
            "SELECT * FROM missions WHERE flight_id = ? ORDER BY version", (flight_id,)
        )
        return [self._mission(r) for r in rows]

    def flight_of_mission(self, vehicle_id: str, mission_id: str) -> str | None:
        """The flight a vehicle's mission was sent in, open or ended (None: not this vehicle's)."""
        rows = self._query(
            "SELECT flight_id FROM missions WHERE mission_id = ? AND vehicle_id = ? LIMIT 1",
            (mission_id, vehicle_id),
        )
        return str(rows[0]["flight_id"]) if rows else None

    def latest_mission(self, vehicle_id: str) -> MissionRecord | None:
        """The newest mission version sent to a vehicle that it accepted, or that still waits for
        its ack (neither refused nor withdrawn)."""
        rows = self._query(
            "SELECT * FROM missions WHERE vehicle_id = ? "
            "AND (ack_result IN ('accepted', 'duplicate') "
            "OR (ack_result IS NULL AND withdrawn_s IS NULL)) "
            "ORDER BY created_s DESC, version DESC LIMIT 1",
            (vehicle_id,),
        )
        return self._mission(rows[0]) if rows else None

    def open_flight(self, vehicle_id: str) -> FlightRecord | None:
        rows = self._query(
            "SELECT * FROM flights WHERE vehicle_id = ? AND ended_s IS NULL "
            "ORDER BY started_s DESC LIMIT 1",
            (vehicle_id,),
        )
        return self._flight(rows[0]) if rows else None

    # -- telemetry and events ----------------------------------------------------------------

    def append_telemetry(self, rows: Iterable[TelemetryRow]) -> int:
        """Insert many telemetry rows in one transaction; returns how many."""
        values = [
            (
                r.flight_id,
                r.received_s,
                r.t_s,
                r.lat,
                r.lon,
                r.alt_m,
                r.mission_version,
                r.tracking_error_m,
                r.reference_lat,
                r.reference_lon,
                _dumps(dict(r.body)),
            )
            for r in rows
        ]
        if values:
            with self._tx() as db:
                db.executemany(
                    "INSERT INTO telemetry VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", values
                )
        return len(values)

    @staticmethod
    def _telemetry(r: sqlite3.Row) -> TelemetryRow:
        return _record(TelemetryRow, r, body=json.loads(r["body"]))

    def track(self, flight_id: str) -> list[TelemetryRow]:
        """Every telemetry row of a flight, in order (a long read: call it from a thread)."""
        return [row for page in self.track_pages(flight_id) for row in page]

    def track_pages(
        self, flight_id: str, page_rows: int = TRACK_PAGE_ROWS
    ) -> Iterator[list[TelemetryRow]]:
        """The telemetry rows of a flight in order, ``page_rows`` at a time.

        Each page is one short query (keyed on the last row seen), so a slow consumer, such as
        a download, holds no lock or transaction between pages.
        """
        after: tuple[float, int] = (-math.inf, -1)
        while True:
            rows = self._read(
                "SELECT rowid AS row_id, * FROM telemetry WHERE flight_id = ? "
                "AND (received_s > ? OR (received_s = ? AND rowid > ?)) "
                "ORDER BY received_s, rowid LIMIT ?",
                (flight_id, after[0], after[0], after[1], page_rows),
            )
            if not rows:
                return
            yield [self._telemetry(r) for r in rows]
            after = (rows[-1]["received_s"], rows[-1]["row_id"])
            if len(rows) < page_rows:
                return

    def track_samples(self, flight_id: str) -> list[TrackSample]:
        """Position, error, version and phase of every row (SQLite reads the phase out of the
        stored body; Python decodes none of them)."""
        samples: list[TrackSample] = []
        with self._read_lock:
            cursor = self._reader_db().execute(
                "SELECT t_s, lat, lon, alt_m, tracking_error_m, mission_version,"
                " json_extract(body, '$.phase') FROM telemetry"
                " WHERE flight_id = ? ORDER BY received_s, rowid",
                (flight_id,),
            )
            # In slices: one fetchall of an hour of telemetry holds the GIL for a long while.
            while rows := cursor.fetchmany(TRACK_PAGE_ROWS):
                samples.extend(
                    (r[0], r[1], r[2], r[3], r[4], r[5], r[6] if isinstance(r[6], str) else None)
                    for r in rows
                )
        return samples

    def track_winds(self, flight_id: str) -> list[tuple[float, float] | None]:
        """The vehicle's wind estimate (north, east, m/s) of every row, None where it had none
        (SQLite reads the two numbers out of the stored body; Python decodes no body)."""
        rows = self._read(
            "SELECT json_extract(body, '$.wind_ned_m_s[0]'),"
            " json_extract(body, '$.wind_ned_m_s[1]') FROM telemetry WHERE flight_id = ?"
            " ORDER BY received_s, rowid",
            (flight_id,),
        )
        return [
            (float(r[0]), float(r[1]))
            if isinstance(r[0], int | float) and isinstance(r[1], int | float)
            else None
            for r in rows
        ]

    def coverage_samples(self, flight_id: str) -> list[tuple[float, float, float, int, int]]:
        """(t_s, lat, lon, mission_version, segment_index) of the rows flown in phase coverage,
        in order: the ground the vehicle covered (SQLite filters on the stored body)."""
        rows = self._read(
            "SELECT t_s, lat, lon, mission_version, json_extract(body, '$.segment_index')"
            " FROM telemetry WHERE flight_id = ? AND json_extract(body, '$.phase') = 'coverage'"
            " AND mission_version IS NOT NULL ORDER BY received_s, rowid",
            (flight_id,),
        )
        return [(r[0], r[1], r[2], int(r[3]), int(r[4] or 0)) for r in rows]

    def cruise_samples(self, flight_id: str) -> list[tuple[float, int, int, float, float]]:
        """(t_s, mission_version, segment_index, distance_along_m, horizontal speed) of the rows
        flown in phase coverage, in order: how fast each line was flown."""
        rows = self._read(
            "SELECT t_s, mission_version, json_extract(body, '$.segment_index'),"
            " json_extract(body, '$.distance_along_m'),"
            " json_extract(body, '$.velocity_ned_m_s[0]'),"
            " json_extract(body, '$.velocity_ned_m_s[1]')"
            " FROM telemetry WHERE flight_id = ? AND json_extract(body, '$.phase') = 'coverage'"
            " AND mission_version IS NOT NULL ORDER BY received_s, rowid",
            (flight_id,),
        )
        # A row whose values are not numbers (a vehicle's bug) says nothing of its speed.
        return [
            (r[0], int(r[1]), r[2], float(r[3]), math.hypot(r[4], r[5]))
            for r in rows
            if isinstance(r[2], int)
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in r[3:6])
        ]

    def track_count(self, flight_id: str) -> int:
        """How many telemetry rows a flight has (from the index, without reading them)."""
        rows = self._read("SELECT COUNT(*) FROM telemetry WHERE flight_id = ?", (flight_id,))
        return int(rows[0][0])

    def add_event(
        self, flight_id: str | None, vehicle_id: str, received_s: float, body: Mapping[str, Any]
    ) -> None:
        with self._tx() as db:
            db.execute(
                "INSERT INTO events VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    flight_id,
                    vehicle_id,
                    received_s,
                    str(body.get("level", "info")),
                    str(body.get("code", "")),
                    str(body.get("text", "")),
                    _dumps(dict(body)),
                ),
            )

    def put_alert(self, alert: Mapping[str, Any]) -> None:
        """Store an alert's view (``ground_web.alerts.Alert.view``), replacing its older state."""
        with self._tx() as db:
            db.execute(
                "INSERT OR REPLACE INTO alerts VALUES (?, ?, ?, ?, ?, ?, ?)",
                (
                    alert["vehicle_id"],
                    alert["id"],
                    alert.get("flight_id"),
                    alert["raised_s"],
                    alert.get("acked_s"),
                    alert.get("cleared_s"),
                    _dumps(dict(alert)),
                ),
            )

    # -- cameras -----------------------------------------------------------------------------

    def put_camera(self, name: str, spec: Mapping[str, Any], now_s: float) -> None:
        """Store (or replace) an operator's camera under its name."""
        with self._tx() as db:
            db.execute(
                "INSERT INTO cameras VALUES (?, ?, ?) ON CONFLICT (name) "
                "DO UPDATE SET body = excluded.body",
                (name, _dumps(dict(spec)), now_s),
            )

    def cameras(self) -> list[dict[str, Any]]:
        """The operator's cameras, by name."""
        rows = self._query("SELECT body FROM cameras ORDER BY name")
        return [json.loads(r["body"]) for r in rows]

    def delete_camera(self, name: str) -> bool:
        """Remove a camera; False if there was none of that name."""
        with self._tx() as db:
            return db.execute("DELETE FROM cameras WHERE name = ?", (name,)).rowcount > 0

    def alerts(self, flight_id: str) -> list[dict[str, Any]]:
        """Every alert of a flight, oldest first."""
        rows = self._query(
            "SELECT body FROM alerts WHERE flight_id = ? ORDER BY raised_s, rowid", (flight_id,)
        )
        return [json.loads(r["body"]) for r in rows]

    def shown_alerts(self, vehicle_id: str) -> list[dict[str, Any]]:
        """A vehicle's alerts not yet both acknowledged and cleared, oldest first."""
        rows = self._query(
            "SELECT body FROM alerts WHERE vehicle_id = ?"
            " AND (acked_s IS NULL OR cleared_s IS NULL) ORDER BY raised_s, rowid",
            (vehicle_id,),
        )
        return [json.loads(r["body"]) for r in rows]

    def events(self, flight_id: str) -> list[dict[str, Any]]:
        rows = self._query(
            "SELECT received_s, body FROM events WHERE flight_id = ? ORDER BY received_s, rowid",
            (flight_id,),
        )
        return [{"received_s": r["received_s"], **json.loads(r["body"])} for r in rows]
