"""Camera trigger points on lines, and the real fields' coverage by the images' footprints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ground_web.coverage import CoverageParams, Direction, plan_coverage
from ground_web.coverage.model import PathSegment
from ground_web.coverage.triggers import footprint_coverage, trigger_points
from shared.camera import PRESETS, survey

from ._fields import field_names, real_fence

coords = st.floats(-500.0, 500.0)


@st.composite
def paths(draw: st.DrawFn) -> list[PathSegment]:
    """A chain of lines and connections (zero-length lines included)."""
    points = draw(st.lists(st.tuples(coords, coords), min_size=2, max_size=12))
    kinds = draw(
        st.lists(
            st.sampled_from(["line", "connection"]),
            min_size=len(points) - 1,
            max_size=len(points) - 1,
        )
    )
    return [
        PathSegment(kind, a, b, math.dist(a, b), None)  # type: ignore[arg-type]
        for kind, a, b in zip(kinds, points, points[1:], strict=False)
    ]


@given(path=paths(), trigger_m=st.floats(0.5, 200.0))
def test_points_on_lines_only_one_distance_apart_centred_ends_within_half_of_it(
    path: list[PathSegment], trigger_m: float
) -> None:
    t = trigger_points(path, trigger_m)
    lines = [i for i, s in enumerate(path) if s.kind == "line"]
    assert set(t.segment_index.tolist()) == set(lines)
    for i in lines:
        mine = t.points_enu_m[t.segment_index == i]
        seg = path[i]
        start, end = np.asarray(seg.start_enu_m), np.asarray(seg.end_enu_m)
        # On the line, in flight order; as few as the distance allows.
        along = np.hypot(*(mine - start).T)
        assert np.all(np.diff(along) > 0)
        assert np.allclose(np.hypot(*(mine - end).T), seg.length_m - along, atol=1e-6)
        assert len(mine) == max(1, math.ceil(seg.length_m / trigger_m - 1e-9))
        gaps = np.diff(along)
        assert np.allclose(gaps, trigger_m, rtol=1e-9, atol=1e-9)
        # Centred, each end within half a trigger distance of a photo.
        assert along[0] == pytest.approx(seg.length_m - along[-1], abs=1e-6)
        assert along[0] <= trigger_m / 2 * (1 + 1e-9) + 1e-9


def test_bad_trigger_distance_is_refused() -> None:
    line = PathSegment("line", (0.0, 0.0), (10.0, 0.0), 10.0, None)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="trigger distance must be a number > 0 m"):
            trigger_points([line], bad)


@pytest.mark.parametrize(("file_name", "feature"), field_names(), ids=str)
@pytest.mark.parametrize("camera", ["dji-mavic-3e", "micasense-rededge-mx"])
def test_real_fields_are_covered_by_the_images(file_name: str, feature: str, camera: str) -> None:
    """Lines at the camera's spacing, photos at its trigger distance: the images see the field."""
    s = survey(PRESETS[camera], altitude_m=40.0, front_overlap=0.75, side_overlap=0.65)
    field = real_fence(file_name, feature).polygon_enu()
    plan = plan_coverage(field, CoverageParams(s.line_spacing_m, Direction.bearing(30.0)))
    triggers = trigger_points(plan.segments, s.trigger_distance_m)
    assert triggers.count > 0
    share = footprint_coverage(field, triggers, s.footprint_across_m, s.footprint_along_m)
    assert share >= 0.995, (file_name, feature, camera, share)
