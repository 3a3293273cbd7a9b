"""The system tests run longest first.

A flight's wall time is real time, and the suite spreads over a few workers (``./run test``):
a long flight started last keeps the run going alone after the others have finished. The
timeout a test allows itself is the measure of how long it flies, so the tests that allow the
longest start first (pytest-xdist hands out tests in collection order); the rest keep their
order.
"""

from __future__ import annotations

import pytest


def _timeout_s(item: pytest.Item) -> float:
    mark = item.get_closest_marker("timeout")
    if mark is None or not mark.args:
        return 0.0
    return float(mark.args[0])


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: -_timeout_s(item) if item.get_closest_marker("system") else 0.0)
