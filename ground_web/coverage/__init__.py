"""Pure coverage planning: fence polygon in local metres to ordered turning points.

Modules, in the order a plan is made: :mod:`.model` (values), :mod:`.lines` (the paper's
Eq. 1-5), :mod:`.swaths` (frame, margin), :mod:`.headland` (laps along the fence),
:mod:`.pieces` (clipped lines and their ends), :mod:`.placement` (line placement strategies:
the one grid, or the grid with the strips it leaves flown), :mod:`.paper` (the paper's
method), :mod:`.order` (boustrophedon blocks), :mod:`.routing`
(connections inside the field), :mod:`.timing`, :mod:`.metrics`, :mod:`.planner` (one
direction), :mod:`.direction` (auto) and :mod:`.plan` (:func:`plan_coverage`).
"""

from .errors import CoverageError
from .model import (
    CoverageMode,
    CoverageParams,
    CoveragePlan,
    Direction,
    DirectionKind,
    PathSegment,
    PlanMetrics,
)
from .plan import plan_coverage

__all__ = [
    "CoverageError",
    "CoverageMode",
    "CoverageParams",
    "CoveragePlan",
    "Direction",
    "DirectionKind",
    "PathSegment",
    "PlanMetrics",
    "plan_coverage",
]
