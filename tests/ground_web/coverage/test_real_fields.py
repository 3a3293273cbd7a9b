"""Every real field, with and without a margin: inside the fence, clear of holes, covered."""

from __future__ import annotations

import pytest

from ground_web.coverage import CoverageParams, Direction, plan_coverage

from ._fields import assert_flyable, field_names, real_fence


@pytest.mark.parametrize("margin_m", [0.0, 3.0])
@pytest.mark.parametrize(("file_name", "feature"), field_names(), ids=str)
def test_real_field_plans_stay_inside_and_cover(
    file_name: str, feature: str, margin_m: float
) -> None:
    field = real_fence(file_name, feature).polygon_enu()
    plan = plan_coverage(
        field,
        CoverageParams(
            5.0, Direction.bearing(45.0), margin_m=margin_m, v_max_m_s=8.0, a_max_m_s2=3.0
        ),
    )
    assert_flyable(field, plan, margin_m)
    # Connections bend at few corners (the UAV stops at every bend), not at each of the
    # fence's hundreds of vertices; the worst here goes round a 100 m bay of the 57 ha field.
    runs = "".join("L" if s.kind == "line" else "C" for s in plan.segments).split("L")
    assert max(len(r) for r in runs) <= 20
    assert sum(len(r) for r in runs) <= 3 * plan.metrics.lines
    if margin_m == 0.0:
        assert plan.metrics.coverage_fraction >= 0.98
