"""Share of the inspection lines flown at cruise speed, planned and flown (ground_web.cruise_share)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_web.cruise_share import flown_cruise_fraction, planned_cruise_fraction
from shared.trajectory import Limits, LineSegment

KINDS = {1: ["line", "connection", "line"]}
CRUISE = {1: 8.0}


def test_the_papers_lines_are_about_half_at_cruise() -> None:
    # The paper's field at 4 m: six lines of 51 m at v_max 8, a_max 3 (half of each line braking
    # or accelerating); long lines are mostly at cruise.
    assert planned_cruise_fraction([51.0] * 6, Limits(8.0, 3.0)) == pytest.approx(0.515, abs=0.01)
    assert planned_cruise_fraction([400.0], Limits(8.0, 3.0)) > 0.9
    # A line too short to reach cruise speed has none.
    assert planned_cruise_fraction([5.0], Limits(8.0, 3.0)) == 0.0


def _flown(
    line: LineSegment, index: int, rate_hz: float
) -> list[tuple[float, int, int, float, float]]:
    count = int(line.duration_s * rate_hz) + 1
    samples = []
    for k in range(count + 1):
        t_s = min(k / rate_hz, line.duration_s)
        s = line.sample(t_s)
        samples.append((100.0 + t_s, 1, index, line.distance_at_m(t_s), s.speed_m_s))
    return samples


@settings(max_examples=40, deadline=None)
@given(length_m=st.floats(20.0, 300.0))
def test_a_line_flown_as_planned_measures_as_planned(length_m: float) -> None:
    limits = Limits(8.0, 3.0)
    line = LineSegment.rest_to_rest((0.0, 0.0), (length_m, 0.0), limits)
    flown = flown_cruise_fraction(_flown(line, 0, 50.0), KINDS, CRUISE)
    assert flown == pytest.approx(planned_cruise_fraction([length_m], limits), abs=0.03)


def test_connections_gaps_and_other_versions_do_not_count() -> None:
    at_cruise = [(0.0, 1, 0, 0.0, 8.0), (1.0, 1, 0, 8.0, 8.0)]
    slow_connection = [(2.0, 1, 1, 0.0, 1.0), (3.0, 1, 1, 1.0, 1.0)]
    # A lost link: 10 s between two samples of the same line is not counted either way.
    after_a_gap = [(4.0, 1, 2, 0.0, 2.0), (14.0, 1, 2, 20.0, 2.0)]
    unknown_version = [(15.0, 7, 0, 0.0, 1.0), (16.0, 7, 0, 5.0, 1.0)]
    samples = at_cruise + slow_connection + after_a_gap + unknown_version
    assert flown_cruise_fraction(samples, KINDS, CRUISE) == 1.0
    slow_line = [(20.0, 1, 2, 0.0, 4.0), (21.0, 1, 2, 4.0, 4.0)]
    assert flown_cruise_fraction(samples + slow_line, KINDS, CRUISE) == pytest.approx(8 / 12)
    # Within 5 % either way is cruise; 10 % over it is not.
    near = [(30.0, 1, 0, 0.0, 7.7), (31.0, 1, 0, 8.3, 8.3)]
    fast = [(32.0, 1, 2, 0.0, 8.8), (33.0, 1, 2, 8.8, 8.8)]
    assert flown_cruise_fraction(near + fast, KINDS, CRUISE) == pytest.approx(8.3 / 17.1)
    assert flown_cruise_fraction(slow_connection, KINDS, CRUISE) is None
    assert planned_cruise_fraction([], Limits(8.0, 3.0)) is None
