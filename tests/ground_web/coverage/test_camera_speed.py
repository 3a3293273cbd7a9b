"""The speed a camera plan is flown at: every two photos of a line at least the camera's shortest
interval (plus the margin) apart, as the line is really flown, and no slower than that needs.

The times are checked against the rest-to-rest profile sampled densely, not against the
module's own inversion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from ground_web.camera_plan import CameraRequest
from ground_web.camera_speed import INTERVAL_MARGIN, photo_gaps_s, photo_speed_m_s
from ground_web.coverage.model import PathSegment
from ground_web.coverage.triggers import TriggerPlan, trigger_points
from ground_web.planning import PlanRequest, plan_camera_fence
from shared.camera import PRESETS
from shared.trajectory import Limits, rest_to_rest_profile

from ._fields import real_fence


def _sampled_gaps_s(
    segments: list[PathSegment], triggers: TriggerPlan, limits: Limits
) -> list[float]:
    gaps: list[float] = []
    for i in np.unique(triggers.segment_index).tolist():
        segment = segments[i]
        profile = rest_to_rest_profile(segment.length_m, limits)
        # Densely where the vehicle accelerates and brakes (the first and last T / 2).
        half_s, end_s = profile.t_s_s / 2.0, profile.duration_s
        t_s = np.unique(
            np.concatenate(
                [np.linspace(0.0, half_s, 2001), np.linspace(half_s, end_s - half_s, 2001),
                 np.linspace(end_s - half_s, end_s, 2001)]
            )
        )  # fmt: skip
        along_m = np.array([profile.sample(t)[0] for t in t_s])
        mine = triggers.points_enu_m[triggers.segment_index == i]
        photo_m = np.hypot(*(mine - np.asarray(segment.start_enu_m)).T)
        gaps += np.diff(np.interp(photo_m, along_m, t_s)).tolist()
    return gaps


def _lines(lengths_m: list[float]) -> list[PathSegment]:
    return [
        PathSegment("line", (0.0, 10.0 * k), (length, 10.0 * k), length, None)
        for k, length in enumerate(lengths_m)
    ]


@settings(max_examples=60, deadline=None)
# A long slow line whose first photo is 3 cm from its start: the check samples the ends densely.
@example(lengths_m=[188.0625], trigger_m=4.0, v_m_s=1.0, a_m_s2=4.0, interval_s=3.0)
@given(
    lengths_m=st.lists(st.floats(1.0, 300.0), min_size=1, max_size=5),
    trigger_m=st.floats(3.0, 60.0),
    v_m_s=st.floats(1.0, 15.0),
    a_m_s2=st.floats(1.0, 6.0),
    interval_s=st.floats(0.3, 3.0),
)
def test_the_speed_fits_the_interval_between_every_two_photos_and_is_the_largest_that_does(
    lengths_m: list[float], trigger_m: float, v_m_s: float, a_m_s2: float, interval_s: float
) -> None:
    lines = _lines(lengths_m)
    triggers = trigger_points(lines, trigger_m)
    limits = Limits(v_m_s, a_m_s2)
    speed = photo_speed_m_s(lines, triggers, limits, interval_s)
    assert 0.0 < speed <= v_m_s
    needed_s = (1.0 + INTERVAL_MARGIN) * interval_s
    gaps = _sampled_gaps_s(lines, triggers, Limits(speed, a_m_s2))
    if not gaps:  # every line shorter than the trigger distance: one photo each
        assert speed == v_m_s
        return
    assert min(gaps) >= needed_s - 2e-3
    assert np.allclose(gaps, photo_gaps_s(lines, triggers, Limits(speed, a_m_s2)), atol=2e-3)
    if speed < v_m_s:  # lowered: 1 % faster would bring two photos too close
        faster = _sampled_gaps_s(lines, triggers, Limits(speed * 1.01, a_m_s2))
        assert min(faster) < needed_s


def test_a_camera_without_a_shortest_interval_keeps_the_speed() -> None:
    lines = _lines([30.0, 5.0])
    assert photo_speed_m_s(lines, trigger_points(lines, 4.0), Limits(9.0, 3.0), None) == 9.0
    with pytest.raises(ValueError, match=r"shortest interval must be > 0 s, got 0\.0"):
        photo_speed_m_s(lines, trigger_points(lines, 4.0), Limits(9.0, 3.0), 0.0)


@pytest.mark.parametrize(
    ("file_name", "feature"),
    [("isoxml_py.geojson", "isoxml_blt"), ("fiboa_cli.geojson", "fiboa_nl_24")],
)
def test_a_rate_limited_camera_takes_every_photo_of_a_real_field(
    file_name: str, feature: str
) -> None:
    """The MicaSense RedEdge-MX (one photo a second) at 20 m: the survey's cap alone would put
    the evenly spaced photos of most lines closer than a second apart."""
    camera = CameraRequest(PRESETS["micasense-rededge-mx"], altitude_m=20.0)
    figures = camera.survey()
    request = PlanRequest(
        width_m=figures.line_spacing_m,
        bearing_deg=30.0,
        v_max_m_s=12.0,
        a_max_m_s2=3.0,
        camera=camera,
    )
    plan, flown, result = plan_camera_fence(real_fence(file_name, feature), request)
    segments = list(plan.plan.segments)
    triggers = trigger_points(segments, figures.trigger_distance_m)
    assert flown.v_max_m_s == result["flight_v_max_m_s"] < figures.v_max_m_s
    assert any("speed lowered" in w for w in result["warnings"])
    gaps = _sampled_gaps_s(segments, triggers, Limits(flown.v_max_m_s, 3.0))
    assert min(gaps) >= 1.0 * (1 + INTERVAL_MARGIN) - 2e-3
    # At the survey's cap the photos would have come too fast.
    capped = _sampled_gaps_s(segments, triggers, Limits(figures.v_max_m_s, 3.0))
    assert min(capped) < 1.0
    assert math.isclose(plan.plan.metrics.flight_time_s, sum(s.duration_s or 0 for s in segments))
