"""Plan over a fence in WGS84: the fence's local frame in, turning points as GPS points out.

This is the layer the CLI, the REST API and the demo call; the planning itself is the pure
:mod:`ground_web.coverage`. Errors are :class:`~ground_web.coverage.CoverageError`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from ground_web.coverage import (
    CoverageError,
    CoverageParams,
    CoveragePlan,
    Direction,
    plan_coverage,
)
from ground_web.fences import Fence
from shared.geo import GeoPoint, LocalFrame

__all__ = ["GeoPlan", "PlanRequest", "plan_fence"]


@dataclass(frozen=True)
class PlanRequest:
    """What the operator asks for; give one of ``bearing_deg``, ``direction_xy`` or ``auto``.

    With none of them the direction is ``auto``. ``direction_xy`` is the paper's vector w in
    (east, north). ``start`` is the UAV's position; limits feed the predicted flight time;
    ``headland_passes`` laps along the fence are flown before the lines.

    Examples
    --------
    >>> PlanRequest(width_m=4.0, bearing_deg=30.0).direction().bearing_deg()
    30.0
    >>> PlanRequest(width_m=4.0).direction().kind.value
    'auto'
    """

    width_m: float
    bearing_deg: float | None = None
    direction_xy: tuple[float, float] | None = None
    auto: bool = False
    margin_m: float = 0.0
    mode: Literal["default", "paper"] = "default"
    start: GeoPoint | None = None
    v_max_m_s: float = 8.0
    a_max_m_s2: float = 3.0
    headland_passes: int = 0

    def direction(self) -> Direction:
        """The direction asked for; :class:`CoverageError` if more than one was given."""
        given = [
            name
            for name, value in (
                ("bearing_deg", self.bearing_deg),
                ("direction_xy", self.direction_xy),
                ("auto", self.auto or None),
            )
            if value is not None
        ]
        if len(given) > 1:
            raise CoverageError(f"give only one of bearing_deg, direction_xy, auto; got {given}")
        if self.bearing_deg is not None:
            return Direction.bearing(self.bearing_deg)
        if self.direction_xy is not None:
            if len(self.direction_xy) != 2:
                raise CoverageError(f"direction_xy must be (x, y), got {self.direction_xy!r}")
            return Direction.vector(*self.direction_xy)
        return Direction.auto()


def _num(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class GeoPlan:
    """A coverage plan with its turning points in WGS84 (same order as the ENU ones)."""

    turning_points: tuple[GeoPoint, ...]
    plan: CoveragePlan
    frame: LocalFrame

    def to_json_dict(self) -> dict[str, Any]:
        """The ``plan --json`` object: turning points, segments, metrics, direction.

        Besides the agreed keys it carries ``spacing_m`` and ``warnings`` (a list of strings).
        """
        m = self.plan.metrics
        return {
            "turning_points": [{"lat": p.lat_deg, "lon": p.lon_deg} for p in self.turning_points],
            "segments": [
                {"kind": s.kind, "length_m": s.length_m, "duration_s": s.duration_s}
                for s in self.plan.segments
            ],
            "metrics": {
                "lines": m.lines,
                "segments": m.segments,
                "line_length_m": m.line_length_m,
                "connection_length_m": m.connection_length_m,
                "area_ha": m.area_ha,
                "coverage_fraction": _num(m.coverage_fraction),
                "coverage_fraction_swath": _num(m.coverage_fraction_swath),
                "flight_time_s": m.flight_time_s,
                "rate_ha_h": m.rate_ha_h,
            },
            "direction_bearing_deg": self.plan.direction_bearing_deg,
            "spacing_m": self.plan.spacing_m,
            "warnings": list(self.plan.warnings),
        }

    def path_geojson(self) -> dict[str, Any]:
        """The path as a FeatureCollection of LineStrings, one per run of segments of one kind."""
        features: list[dict[str, Any]] = []
        pts = self.turning_points
        run: list[list[float]] = []
        kind: str | None = None
        for i, seg in enumerate(self.plan.segments):
            if seg.kind != kind:
                if run:
                    features.append(_line_feature(run, kind))
                kind = seg.kind
                run = [[pts[i].lon_deg, pts[i].lat_deg]]
            run.append([pts[i + 1].lon_deg, pts[i + 1].lat_deg])
        if run:
            features.append(_line_feature(run, kind))
        return {"type": "FeatureCollection", "features": features}


def _line_feature(coords: list[list[float]], kind: str | None) -> dict[str, Any]:
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {"kind": kind},
    }


def plan_fence(fence: Fence, request: PlanRequest) -> GeoPlan:
    """Plan a coverage path over ``fence`` in its own local frame.

    Examples
    --------
    >>> sq = [GeoPoint(52.0, 5.0), GeoPoint(52.0, 5.0008), GeoPoint(52.0005, 5.0008),
    ...       GeoPoint(52.0005, 5.0)]
    >>> plan = plan_fence(Fence(exterior=tuple(sq)), PlanRequest(width_m=6.0, bearing_deg=0.0))
    >>> plan.plan.metrics.lines, plan.to_json_dict()["direction_bearing_deg"]
    (10, 0.0)
    """
    frame = fence.frame()
    start_enu = None
    if request.start is not None:
        east, north, _ = frame.point_to_enu(request.start)
        start_enu = (east, north)
    params = CoverageParams(
        width_m=request.width_m,
        direction=request.direction(),
        margin_m=request.margin_m,
        mode=request.mode,
        start_enu_m=start_enu,
        v_max_m_s=request.v_max_m_s,
        a_max_m_s2=request.a_max_m_s2,
        headland_passes=request.headland_passes,
    )
    plan = plan_coverage(fence.polygon_enu(), params)
    if plan.turning_points_enu_m:
        east_m = [p[0] for p in plan.turning_points_enu_m]
        north_m = [p[1] for p in plan.turning_points_enu_m]
        lat, lon = frame.to_geo(east_m, north_m)
        points = tuple(GeoPoint(a, o) for a, o in zip(lat.tolist(), lon.tolist(), strict=True))
    else:
        points = ()
    return GeoPlan(points, plan, frame)
