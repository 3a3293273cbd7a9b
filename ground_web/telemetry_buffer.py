"""Telemetry kept in memory and written to the store in batches.

One transaction per batch instead of one per frame: a vehicle sends telemetry at 5-10 Hz and the
station may fly several. While the database cannot be written (disk full, locked) the rows stay
here, up to :data:`MAX_BUFFERED_ROWS`, so that a short outage loses nothing.
"""

from __future__ import annotations

import sqlite3
from typing import Any

from ground_web.store import Store, TelemetryRow
from shared.messages import Telemetry

__all__ = ["MAX_BUFFERED_ROWS", "TelemetryBuffer"]

MAX_BUFFERED_ROWS = 100_000
"""Telemetry rows kept in memory while the database cannot be written."""


class TelemetryBuffer:
    """Rows of flown telemetry waiting to be written to ``store``.

    ``flush_rows`` rows in the buffer write it at once; otherwise the owner calls
    :meth:`flush` on its own schedule.
    """

    def __init__(self, store: Store, flush_rows: int, max_rows: int = MAX_BUFFERED_ROWS) -> None:
        self._store = store
        self._flush_rows = flush_rows
        self._max_rows = max_rows
        self._rows: list[TelemetryRow] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(
        self, flight_id: str, received_s: float, telemetry: Telemetry, body: dict[str, Any]
    ) -> None:
        """Buffer one frame of ``flight_id``; writes the batch when it is full.

        Raises :class:`sqlite3.Error` when that write fails (the rows stay buffered).
        """
        self._rows.append(
            TelemetryRow(
                flight_id=flight_id,
                received_s=received_s,
                t_s=telemetry.t_s,
                lat=telemetry.lat,
                lon=telemetry.lon,
                alt_m=telemetry.alt_m,
                mission_version=telemetry.mission_version,
                tracking_error_m=telemetry.tracking_error_m,
                reference_lat=telemetry.reference_lat,
                reference_lon=telemetry.reference_lon,
                body=body,
            )
        )
        if len(self._rows) >= self._flush_rows:
            self.flush()

    def flush(self) -> int:
        """Write the buffered rows in one transaction; returns the number of rows.

        On a database error the rows stay buffered (the oldest dropped beyond ``max_rows``)
        and the error propagates.
        """
        rows, self._rows = self._rows, []
        try:
            return self._store.append_telemetry(rows)
        except sqlite3.Error:
            self._rows = (rows + self._rows)[-self._max_rows :]
            raise
