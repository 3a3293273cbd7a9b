"""``plan_coverage``: field polygon (ENU metres) and parameters in, ordered turning points out."""

from __future__ import annotations

from shapely.geometry import Polygon

from .direction import plan_auto
from .model import CoverageParams, CoveragePlan, DirectionKind
from .placement import Placement, block_placement
from .planner import check_field, plan_in_direction

__all__ = ["plan_coverage"]


def plan_coverage(
    field_enu: Polygon, params: CoverageParams, placement: Placement = block_placement
) -> CoveragePlan:
    """Plan a complete-coverage path over a field.

    Parameters
    ----------
    field_enu
        The fence in local east/north metres, holes allowed.
    params
        Width, direction (bearing, vector or auto), margin, mode, UAV position, limits.
    placement
        Where the lines lie in the default mode (:mod:`.placement`); the paper's mode ignores it.

    Examples
    --------
    >>> from .model import Direction
    >>> rect = Polygon([(0, 0), (55, 0), (55, 24), (0, 24)])
    >>> plan = plan_coverage(rect, CoverageParams(4.0, Direction.bearing(90.0), mode="paper"))
    >>> plan.metrics.lines, round(plan.spacing_m, 2), round(plan.segments[0].length_m, 2)
    (7, 3.43, 51.57)
    >>> [(round(e, 2), round(n, 2)) for e, n in plan.turning_points_enu_m[:3]]
    [(1.71, 22.29), (53.29, 22.29), (53.29, 18.86)]
    """
    field = check_field(field_enu)
    if params.direction.kind is DirectionKind.AUTO:
        return plan_auto(field, params, placement)
    ux, uy = params.direction.unit_enu()
    return plan_in_direction(field, params, ux, uy, placement)
