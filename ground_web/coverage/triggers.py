"""Camera trigger points on the inspection lines, and the field's coverage by image footprints.

Photos are taken on lines only, never in the turns: the images of a turn are oblique to the
rows and blurred by the yaw. The photos of a line are exactly one trigger distance apart, so
that every line has the front overlap asked for, no more, and centred on the line, so that each
end lies within half a trigger distance of a photo (whose footprint, at least one trigger
distance long, reaches past the end); a line no longer than the trigger distance gets one photo
at its middle. Evenly spacing the photos from end to end instead puts them closer than the
trigger distance (two photos on a line just longer than it are half a distance apart), which a
camera with a shortest interval answers by losing photos or the vehicle by flying slower.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from shared.messages import SegmentKind

from .model import PathSegment

__all__ = ["TriggerPlan", "footprint_coverage", "footprints", "trigger_points"]


@dataclass(frozen=True)
class TriggerPlan:
    """Where the camera fires: positions (ENU metres), the line each belongs to, its heading."""

    points_enu_m: npt.NDArray[np.float64]
    segment_index: npt.NDArray[np.int64]
    heading_enu: npt.NDArray[np.float64]
    """Unit vector along the line (east, north) at each point."""

    @property
    def count(self) -> int:
        """How many photos."""
        return int(self.points_enu_m.shape[0])


def trigger_points(segments: Sequence[PathSegment], trigger_distance_m: float) -> TriggerPlan:
    """Trigger points one trigger distance ``d`` apart on every line segment, centred on it.

    A line of length ``L`` gets ``n = ceil(L / d)`` points (one for a line of zero length),
    ``(n - 1) d`` from the first to the last, each end at most ``d / 2`` from a point.

    Examples
    --------
    >>> line = PathSegment("line", (0.0, 0.0), (50.0, 0.0), 50.0, None)
    >>> turn = PathSegment("connection", (50.0, 0.0), (50.0, 10.0), 10.0, None)
    >>> back = PathSegment("line", (50.0, 10.0), (35.0, 10.0), 15.0, None)
    >>> t = trigger_points([line, turn, back], trigger_distance_m=20.0)
    >>> t.count, t.points_enu_m[:, 0].round(2).tolist(), t.segment_index.tolist()
    (4, [5.0, 25.0, 45.0, 42.5], [0, 0, 0, 2])
    """
    if not (math.isfinite(trigger_distance_m) and trigger_distance_m > 0.0):
        raise ValueError(f"trigger distance must be a number > 0 m, got {trigger_distance_m!r}")
    points: list[npt.NDArray[np.float64]] = []
    index: list[npt.NDArray[np.int64]] = []
    heading: list[npt.NDArray[np.float64]] = []
    for i, segment in enumerate(segments):
        if segment.kind != SegmentKind.LINE:
            continue
        start = np.asarray(segment.start_enu_m, dtype=np.float64)
        delta = np.asarray(segment.end_enu_m, dtype=np.float64) - start
        length_m = float(np.hypot(*delta))
        count = max(1, math.ceil(length_m / trigger_distance_m - 1e-9))
        unit = delta / length_m if length_m > 0 else np.array([1.0, 0.0])
        first_m = (length_m - (count - 1) * trigger_distance_m) / 2.0
        along_m = first_m + trigger_distance_m * np.arange(count)
        if length_m == 0.0:
            along_m = np.zeros(1)
        points.append(start + along_m[:, None] * unit)
        index.append(np.full(count, i, dtype=np.int64))
        heading.append(np.tile(unit, (count, 1)))
    if not points:
        empty = np.zeros((0, 2))
        return TriggerPlan(empty, np.zeros(0, dtype=np.int64), empty.copy())
    return TriggerPlan(np.vstack(points), np.concatenate(index), np.vstack(heading))


def footprints(
    triggers: TriggerPlan, footprint_across_m: float, footprint_along_m: float
) -> BaseGeometry:
    """The union of every image's ground footprint, each aligned with its line."""
    along = triggers.heading_enu * (0.5 * footprint_along_m)
    across = np.column_stack([-triggers.heading_enu[:, 1], triggers.heading_enu[:, 0]]) * (
        0.5 * footprint_across_m
    )
    c = triggers.points_enu_m
    corners = np.stack(
        [c - along - across, c + along - across, c + along + across, c - along + across], axis=1
    )
    return shapely.union_all(shapely.polygons(corners))


def footprint_coverage(
    field_enu: Polygon,
    triggers: TriggerPlan,
    footprint_across_m: float,
    footprint_along_m: float,
) -> float:
    """Share of the field's area inside at least one image footprint.

    Examples
    --------
    >>> field = Polygon([(0, 0), (50, 0), (50, 20), (0, 20)])
    >>> lines = [PathSegment("line", (0.0, 5.0), (50.0, 5.0), 50.0, None),
    ...          PathSegment("line", (50.0, 15.0), (0.0, 15.0), 50.0, None)]
    >>> round(footprint_coverage(field, trigger_points(lines, 8.0), 10.0, 10.0), 3)
    1.0
    >>> round(footprint_coverage(field, trigger_points(lines[:1], 8.0), 10.0, 10.0), 3)
    0.5
    """
    if field_enu.area <= 0:
        raise ValueError("the field has no area")
    if triggers.count == 0:
        return 0.0
    seen = footprints(triggers, footprint_across_m, footprint_along_m)
    return float(seen.intersection(field_enu).area / field_enu.area)
