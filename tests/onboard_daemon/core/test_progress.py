"""The progress report's ETA against the reference clock's rate."""

from __future__ import annotations

import math

import pytest

from onboard_daemon.core.mission import _example_plan
from onboard_daemon.core.progress import ETA_RATE_FLOOR, ResumePoint, measure_progress


def _eta_s(rate: float) -> float:
    eta = measure_progress(
        _example_plan(), None, ResumePoint(0, 10.0), 0.0, None, (0.0, 0.0, 0.0), reference_rate=rate
    ).eta_s
    assert eta is not None
    return eta


def test_the_eta_is_the_remaining_reference_time_at_the_reference_clocks_pace() -> None:
    at_pace = _eta_s(1.0)
    assert at_pace > 0.0
    # A stop-free path's cruise margin (0.97) and a wind that halves the pace: longer flights.
    assert _eta_s(0.97) == pytest.approx(at_pace / 0.97)
    assert _eta_s(0.5) == pytest.approx(2.0 * at_pace)


@pytest.mark.parametrize("rate", [0.0, 0.1, -1.0])
def test_a_reference_held_for_a_moment_does_not_read_as_a_flight_of_hours(rate: float) -> None:
    assert _eta_s(rate) == pytest.approx(_eta_s(1.0) / ETA_RATE_FLOOR)


@pytest.mark.parametrize("rate", [math.nan, math.inf, 2.0])
def test_a_rate_that_means_nothing_or_runs_ahead_leaves_the_eta_at_pace(rate: float) -> None:
    assert _eta_s(rate) == pytest.approx(_eta_s(1.0))
