"""The SQLite store: schema versioning, round trips, persistence across reopen, batching."""

from __future__ import annotations

import dataclasses
import sqlite3
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_web.store import (
    MIGRATIONS,
    FenceRecord,
    FlightRecord,
    MissionRecord,
    PlanRecord,
    Store,
    StoreError,
    TelemetryRow,
    hash_token,
)


def _fence(fence_id: str = "fence-1") -> FenceRecord:
    return FenceRecord(
        id=fence_id,
        name="north field",
        source_format="geojson",
        area_ha=1.25,
        vertices=4,
        holes=0,
        warnings=("dropped 1 duplicate vertex",),
        geometry={"type": "Feature", "properties": {}, "geometry": {"type": "Polygon"}},
        created_s=1.0e9,
    )


def _row(flight_id: str, i: int) -> TelemetryRow:
    return TelemetryRow(
        flight_id=flight_id,
        received_s=1.0e9 + i,
        t_s=1.0e9 + i,
        lat=52.0 + i * 1e-6,
        lon=5.0,
        alt_m=20.0,
        mission_version=1,
        tracking_error_m=0.1 * i,
        reference_lat=None,
        reference_lon=None,
        body={"i": i},
    )


@pytest.fixture
def store(tmp_path: Path) -> Iterator[Store]:
    """A new store in ``tmp_path``, closed after the test."""
    store = Store.open(tmp_path / "g.sqlite3")
    yield store
    store.close()


def _with_bodies(flight_id: str, bodies: list[dict[str, object]]) -> list[TelemetryRow]:
    """Rows of ``flight_id``, one a body, in order."""
    return [dataclasses.replace(_row(flight_id, i), body=body) for i, body in enumerate(bodies)]


def test_new_database_has_latest_schema_in_wal_mode(tmp_path: Path) -> None:
    store = Store.open(tmp_path / "g.sqlite3")
    try:
        assert store.schema_version() == len(MIGRATIONS)
    finally:
        store.close()
    db = sqlite3.connect(tmp_path / "g.sqlite3")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db.close()


def test_database_from_newer_software_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "g.sqlite3"
    db = sqlite3.connect(path)
    db.execute(f"PRAGMA user_version = {len(MIGRATIONS) + 1}")
    db.close()
    with pytest.raises(StoreError, match="newer than this software"):
        Store.open(path)


def test_everything_survives_reopen(tmp_path: Path) -> None:
    path = tmp_path / "g.sqlite3"
    store = Store.open(path)
    store.add_fence(_fence())
    store.add_plan(PlanRecord("plan-1", "fence-1", {"width_m": 5.0}, {"m": 1}, {"f": 1}, 2.0))
    store.set_vehicle_token("uav1", "a-long-vehicle-token", 3.0)
    store.create_flight(FlightRecord("f-1", "uav1", "m-1", 4.0, None, None))
    store.add_mission(
        MissionRecord("m-1", 1, "uav1", "plan-1", "f-1", {"x": 1}, 5.0, None, None, None)
    )
    store.set_mission_ack("m-1", 1, "accepted", None, 6.0)
    assert store.append_telemetry(_row("f-1", i) for i in range(50)) == 50
    store.add_event("f-1", "uav1", 7.0, {"level": "info", "code": "phase", "text": "coverage"})
    store.close()

    again = Store.open(path)
    try:
        assert again.get_fence("fence-1") == _fence()
        plan = again.get_plan("plan-1")
        assert plan is not None and plan.params == {"width_m": 5.0}
        assert again.vehicle_token_hash("uav1") == hash_token("a-long-vehicle-token")
        mission = again.latest_mission("uav1")
        assert mission is not None and mission.ack_result == "accepted"
        assert again.open_flight("uav1") == FlightRecord("f-1", "uav1", "m-1", 4.0, None, None)
        assert [r.body["i"] for r in again.track("f-1")] == list(range(50))
        assert again.events("f-1")[0]["code"] == "phase"
    finally:
        again.close()


def test_refused_versions_are_not_the_latest_mission(store: Store) -> None:
    for version in (1, 2):
        store.add_mission(
            MissionRecord("m-1", version, "uav1", "p", "f", {}, float(version), None, None, None)
        )
    store.set_mission_ack("m-1", 1, "accepted", None, 3.0)
    store.set_mission_ack("m-1", 2, "refused", "busy", 4.0)
    latest = store.latest_mission("uav1")
    assert latest is not None and latest.version == 1


def test_failed_batch_writes_nothing(store: Store) -> None:
    rows = [_row("f-1", 0), _row("f-1", 1)]
    bad = TelemetryRow(**{**rows[1].__dict__, "body": {"nan": float("nan")}})
    with pytest.raises(ValueError, match="JSON"):
        store.append_telemetry([rows[0], bad])
    assert store.count("telemetry") == 0


def test_duplicate_fence_id_changes_nothing(store: Store) -> None:
    store.add_fence(_fence())
    with pytest.raises(sqlite3.IntegrityError):
        store.add_fence(_fence())
    assert store.count("fences") == 1
    assert store.delete_fence("fence-1") is True
    assert store.delete_fence("fence-1") is False


@settings(deadline=None, max_examples=25)
@given(
    st.lists(
        st.tuples(st.floats(-90, 90), st.floats(-180, 180), st.floats(0, 1e4) | st.none()),
        max_size=30,
    )
)
def test_telemetry_round_trips_in_order(
    tmp_path_factory: pytest.TempPathFactory, samples: list[tuple[float, float, float | None]]
) -> None:
    store = Store.open(tmp_path_factory.mktemp("db") / "g.sqlite3")
    try:
        rows = [
            TelemetryRow("f", float(i), float(i), lat, lon, 1.0, None, err, None, None, {"i": i})
            for i, (lat, lon, err) in enumerate(samples)
        ]
        store.append_telemetry(rows)
        assert store.track("f") == rows
    finally:
        store.close()


def test_track_samples_carry_the_phase_from_the_stored_body(store: Store) -> None:
    store.append_telemetry(
        _with_bodies("f", [{"phase": "transit"}, {"phase": "coverage"}, {}, {"phase": 7}])
    )
    phases = [sample[6] for sample in store.track_samples("f")]
    # A phase that is not text (a vehicle's bug) is no phase.
    assert phases == ["transit", "coverage", None, None]


def test_track_winds_read_the_estimate_out_of_the_stored_body(store: Store) -> None:
    bodies: list[dict[str, object]] = [
        {"wind_ned_m_s": [2.5, -1.0, 0.0]},
        {},  # no estimate yet
        {"wind_ned_m_s": None},
        {"wind_ned_m_s": ["a", 1.0]},  # a vehicle's bug is no estimate
        {"wind_ned_m_s": [0, 3]},
    ]
    store.append_telemetry(_with_bodies("f", bodies))
    store.append_telemetry([_row("other", 0)])
    assert store.track_winds("f") == [(2.5, -1.0), None, None, None, (0.0, 3.0)]


def test_cruise_samples_read_progress_and_speed_of_the_coverage_rows(store: Store) -> None:
    bodies: list[dict[str, object]] = [
        {"phase": "coverage", "segment_index": 2, "distance_along_m": 4.5,
         "velocity_ned_m_s": [3.0, 4.0, 0.5]},
        {"phase": "transit", "segment_index": 0, "distance_along_m": 1.0,
         "velocity_ned_m_s": [1.0, 0.0, 0.0]},  # not on the coverage path
        {"phase": "coverage", "segment_index": 2, "distance_along_m": "far",
         "velocity_ned_m_s": [1.0, 0.0, 0.0]},  # a vehicle's bug says nothing
        {"phase": "coverage", "segment_index": 3, "distance_along_m": 0,
         "velocity_ned_m_s": [0, -2]},
    ]  # fmt: skip
    store.append_telemetry(_with_bodies("f", bodies))
    samples = store.cruise_samples("f")
    assert [(version, index, along, speed) for _, version, index, along, speed in samples] == [
        (1, 2, 4.5, 5.0),
        (1, 3, 0.0, 2.0),
    ]
