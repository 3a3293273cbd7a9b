"""State store: atomic replace, round trip, corrupt files moved aside and reported."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_daemon.state_store import STATE_FILE, StateStore, StateStoreError, StoredState

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**40), 2**40)
    | st.text(max_size=8)
    | st.floats(allow_nan=False, allow_infinity=False),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=10,
)


def test_missing_state_is_none(tmp_path: Path) -> None:
    assert StateStore(tmp_path / "new").load() is None


@settings(deadline=None, max_examples=40)
@given(
    mission=st.dictionaries(st.text(max_size=6), json_values, max_size=4),
    progress=st.dictionaries(st.text(max_size=6), json_values, max_size=4),
)
def test_round_trip(
    tmp_path_factory: pytest.TempPathFactory, mission: dict, progress: dict
) -> None:
    store = StateStore(tmp_path_factory.mktemp("state"))
    state = StoredState(mission=mission, progress=progress, saved_at_s=12.5)
    store.save(state)
    assert store.load() == state


def test_save_replaces_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    for i in range(5):
        store.save(
            StoredState({"mission_id": "m", "version": i + 1}, {"segment_index": i}, float(i))
        )
    loaded = store.load()
    assert loaded is not None and loaded.progress == {"segment_index": 4}
    assert sorted(p.name for p in tmp_path.iterdir()) == [STATE_FILE]


def test_corrupt_file_is_moved_aside_and_reported(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    store.path.write_text('{"format": 1, "mission": ')
    with pytest.raises(StateStoreError, match="unreadable"):
        store.load()
    assert not store.path.exists()
    assert store.path.with_suffix(".corrupt").exists()
    assert store.load() is None


def test_wrong_format_version_is_refused(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    store.path.write_text(
        json.dumps({"format": 99, "mission": {}, "progress": {}, "saved_at_s": 1})
    )
    with pytest.raises(StateStoreError, match="format 99"):
        store.load()


def test_unwritable_directory_names_the_path(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    store = StateStore(blocker / "sub")
    with pytest.raises(StateStoreError, match="sub"):
        store.save(StoredState({}, {}, 0.0))


def test_non_finite_values_are_refused_before_touching_disk(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    with pytest.raises(StateStoreError, match="JSON-safe"):
        store.save(StoredState({"x": float("nan")}, {}, 0.0))
    assert not store.path.exists()


def test_clear(tmp_path: Path) -> None:
    store = StateStore(tmp_path)
    store.save(StoredState({"a": 1}, {}, 0.0))
    store.clear()
    assert store.load() is None
    store.clear()  # idempotent


def test_seen_requests_are_stored_atomically_and_a_corrupt_file_is_set_aside(
    tmp_path: Path,
) -> None:
    store = StateStore(tmp_path)
    assert store.load_seen() is None
    store.save_seen({"format": 1, "missions": [["m1", 2]], "commands": ["c1"]})
    assert store.load_seen() == {"format": 1, "missions": [["m1", 2]], "commands": ["c1"]}
    assert [p.name for p in tmp_path.iterdir()] == ["seen-requests.json"]  # no temp file left
    store.seen_path.write_text("[1, 2")
    with pytest.raises(StateStoreError, match="unreadable"):
        store.load_seen()
    assert store.load_seen() is None and store.seen_path.with_suffix(".corrupt").exists()
