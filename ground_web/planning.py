"""Plan over a fence in WGS84: the fence's local frame in, turning points as GPS points out.

This is the layer the CLI, the REST API and the demo call; the planning itself is the pure
:mod:`ground_web.coverage`. Errors are :class:`~ground_web.coverage.CoverageError`.

The planner's work grows with the number of line pieces, which is at most half the number of
times the lines cross the fence's boundary: for any direction, about the boundary's length
(exterior and holes) over the working width. :func:`plan_fence` refuses a fence whose
estimate exceeds :data:`MAX_BOUNDARY_CROSSINGS` (a jagged boundary, or a large field at a very
small width) before planning anything.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
import shapely
from shapely.geometry import LineString, MultiLineString, Point, mapping
from shapely.geometry.base import BaseGeometry

from ground_web.camera_plan import CameraRequest, camera_json
from ground_web.camera_speed import INTERVAL_MARGIN, photo_speed_m_s
from ground_web.coverage import (
    CoverageError,
    CoverageMode,
    CoverageParams,
    CoveragePlan,
    Direction,
    plan_coverage,
)
from ground_web.coverage.triggers import trigger_points
from ground_web.energy_plan import FlightEnergy
from ground_web.fences import Fence, fence_from_geojson
from ground_web.flight_style import FlightFigures, flight_figures
from ground_web.flown_cover import CoveredRun
from ground_web.sortie_plan import (
    HomeSource,
    mission_sortie_fields,
    sorties_note,
    sorties_result,
)
from shared.geo import GeoPoint, LocalFrame
from shared.messages import (
    EndBehaviour,
    FlightStyle,
    LatLon,
    Mission,
    MissionLimits,
    PhotoPoint,
    SegmentKind,
    StartBehaviour,
    TrackerChoice,
)
from shared.trajectory import Limits

__all__ = [
    "DEFAULT_ALTITUDE_M",
    "DEFAULT_A_MAX_M_S2",
    "DEFAULT_FENCE_MARGIN_M",
    "DEFAULT_FLIGHT_STYLE",
    "DEFAULT_V_MAX_M_S",
    "FAR_START_M",
    "MAX_BOUNDARY_CROSSINGS",
    "GeoPlan",
    "MissionOptions",
    "PlanRequest",
    "boundary_crossings",
    "check_complexity",
    "flight_warnings",
    "mission_from_plan",
    "plan_camera_fence",
    "plan_fence",
    "plan_result_json",
]

DEFAULT_V_MAX_M_S = 8.0
"""Plan speed limit when none is given (the paper's v_max); the CLI, the API and missions."""
DEFAULT_A_MAX_M_S2 = 3.0
"""Plan acceleration limit when none is given (the paper's a_max)."""
DEFAULT_ALTITUDE_M = 20.0
"""Flight altitude of a plan that names none."""
DEFAULT_FENCE_MARGIN_M = 5.0
"""How far outside the fence a mission's geofence guard allows references, when not given."""
DEFAULT_FLIGHT_STYLE = FlightStyle.STOP_FREE
"""How a new plan is flown when it does not say: each line at cruise, turns at speed. (A plan
stored before flight styles existed, and a mission that names none, fly rest to rest.)"""

FAR_START_M = 1000.0
"""A start further than this from the field is named in the plan's warnings: the daemon refuses
missions the vehicle is more than this far from (its ``max_distance_from_field_m`` default)."""

MAX_BOUNDARY_CROSSINGS = 20_000
"""Largest accepted boundary length / working width: up to about 10,000 line pieces.

A 10 km x 10 km field at 2 m is at this bound; a 19,000-vertex saw-tooth fence is far above.
"""


@dataclass(frozen=True)
class PlanRequest:
    """What the operator asks for; give one of ``bearing_deg``, ``direction_xy`` or ``auto``.

    With none of them the direction is ``auto``. ``direction_xy`` is the paper's vector w in
    (east, north). ``start`` is the UAV's position; limits feed the predicted flight time;
    ``headland_passes`` laps along the fence are flown before the lines. With ``energy``,
    :func:`plan_result_json` predicts the plan's consumption at ``altitude_m`` and splits it
    into battery sorties that take off and land at ``home`` (default: ``start``, the vehicle's
    position; without either, the path's first point).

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
    mode: CoverageMode = "default"
    start: GeoPoint | None = None
    v_max_m_s: float = DEFAULT_V_MAX_M_S
    a_max_m_s2: float = DEFAULT_A_MAX_M_S2
    headland_passes: int = 0
    # Ground flown already (a change in flight): only what is left is planned.
    covered: tuple[CoveredRun, ...] = ()
    altitude_m: float = DEFAULT_ALTITUDE_M
    energy: FlightEnergy | None = None
    home: GeoPoint | None = None
    # Photos: the plan lists the camera's trigger points (the caller sets width and altitude).
    camera: CameraRequest | None = None
    # How the points are flown; a stop-free flight turns beyond the line ends, within the fence
    # grown by turn_margin_m (without holes).
    flight_style: FlightStyle = DEFAULT_FLIGHT_STYLE
    turn_margin_m: float = 0.0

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
    # The ground covered before, in the frame's ENU metres (a plan of what is left).
    covered_enu: BaseGeometry | None = None
    # Times and cruise share in the request's flight style (None: no path to fly).
    flight: FlightFigures | None = None

    def to_json_dict(self) -> dict[str, Any]:
        """The ``plan --json`` object: turning points, segments, metrics, direction.

        Besides the agreed keys it carries ``spacing_m`` and ``warnings`` (a list of strings).
        """
        m, flight = self.plan.metrics, self.flight
        durations = [s.duration_s for s in self.plan.segments]
        flight_time_s, rate_ha_h = m.flight_time_s, m.rate_ha_h
        if flight is not None and flight.style is FlightStyle.STOP_FREE:
            durations = list(flight.segment_durations_s)
            flight_time_s = flight.flight_time_s
            rate_ha_h = m.area_ha / (flight_time_s / 3600.0) if flight_time_s > 0.0 else 0.0
        return {
            "turning_points": [{"lat": p.lat_deg, "lon": p.lon_deg} for p in self.turning_points],
            "segments": [
                {"kind": s.kind, "length_m": s.length_m, "duration_s": d, "cruise_fraction": c}
                for s, d, c in zip(self.plan.segments, durations, self._line_cruise(), strict=True)
            ],
            "metrics": {
                "lines": m.lines,
                "segments": m.segments,
                "line_length_m": m.line_length_m,
                "connection_length_m": m.connection_length_m,
                "area_ha": m.area_ha,
                "coverage_fraction": _num(m.coverage_fraction),
                "coverage_fraction_swath": _num(m.coverage_fraction_swath),
                "flight_time_s": flight_time_s,
                "rate_ha_h": rate_ha_h,
                "cruise_fraction": None if flight is None else flight.cruise_fraction,
            },
            "flight_style": (flight.style if flight else FlightStyle.REST_TO_REST).value,
            "turn_margin_m": flight.turn_margin_m if flight else 0.0,
            "turn_overshoot_m": flight.max_overshoot_m if flight else 0.0,
            "point_speeds_m_s": list(flight.point_speeds_m_s) if flight else [],
            "direction_bearing_deg": self.plan.direction_bearing_deg,
            "spacing_m": self.plan.spacing_m,
            "warnings": [*self.plan.warnings, *flight_warnings(flight)],
            "covered": self._covered_geojson(),
            "turn_area": self._geojson(None if flight is None else flight.turn_area_enu, 0.1),
            "turns": self._geojson(
                MultiLineString(flight.turns_enu) if flight and flight.turns_enu else None, 0.02
            ),
        }

    def _line_cruise(self) -> list[float | None]:
        """Per segment, the share of a line flown at cruise in the flight style (None: not a
        line, or no figures)."""
        shares = self.flight.line_cruise_fractions if self.flight else ()
        if len(shares) != len(self.plan.segments):
            return [None] * len(self.plan.segments)
        return list(shares)

    def _covered_geojson(self) -> dict[str, Any] | None:
        """The ground covered before, as GeoJSON in WGS84 (None for a plan of a whole field)."""
        return self._geojson(self.covered_enu, 0.05)

    def _geojson(self, geometry: BaseGeometry | None, simplify_m: float) -> dict[str, Any] | None:
        """An ENU geometry of the plan's frame as GeoJSON in WGS84 (None if there is none)."""
        if geometry is None or geometry.is_empty:
            return None

        def to_lon_lat(xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
            lat, lon = self.frame.to_geo(xy[:, 0], xy[:, 1])
            return np.column_stack((lon, lat))

        return dict(mapping(shapely.transform(geometry.simplify(simplify_m), to_lon_lat)))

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


def flight_warnings(flight: FlightFigures | None) -> list[str]:
    """What the flight style had to give up: turns slowed to fit the turn area, and time where
    stop-free is slower than rest-to-rest (few, widely spaced lines in a tight turn area)."""
    if flight is None:
        return []
    warnings = []
    margin_m = flight.turn_margin_m + flight.full_speed_excess_m
    if flight.slowed_points:
        stops = f", {flight.stops} of them stops" if flight.stops else ""
        warnings.append(
            f"stop-free: {flight.slowed_points} line ends are flown slower than cruise{stops} so"
            f" that the turns stay in the turn area ({100 * flight.cruise_fraction:.0f} % of the"
            f" lines at cruise); a turn margin of about {margin_m:.0f} m would let every turn fly"
            " at cruise"
        )
    rest_s = flight.rest_to_rest_time_s
    if rest_s is not None and rest_s < flight.flight_time_s:
        wider = (
            f", or allow a turn margin of about {margin_m:.0f} m" if flight.slowed_points else ""
        )
        warnings.append(
            f"stop-free: this flight takes {flight.flight_time_s:.0f} s, rest-to-rest would take"
            f" {rest_s:.0f} s; fly rest-to-rest for time, stop-free for an even speed along the"
            f" lines{wider}"
        )
    return warnings


def _line_feature(coords: list[list[float]], kind: str | None) -> dict[str, Any]:
    return {
        "type": "Feature",
        "geometry": {"type": "LineString", "coordinates": coords},
        "properties": {"kind": kind},
    }


def boundary_crossings(fence: Fence, width_m: float) -> int:
    """Upper estimate of how often lines ``width_m`` apart cross the fence's boundary.

    Examples
    --------
    >>> sq = [GeoPoint(52.0, 5.0), GeoPoint(52.0, 5.0008), GeoPoint(52.0005, 5.0008),
    ...       GeoPoint(52.0005, 5.0)]
    >>> boundary_crossings(Fence(exterior=tuple(sq)), 6.0)  # 55 m x 56 m: 222 m of boundary
    37
    """
    if not width_m > 0:
        raise CoverageError(f"width_m must be positive, got {width_m!r}")
    return math.ceil(float(fence.polygon_enu().length) / width_m)


def check_complexity(fence: Fence, width_m: float) -> None:
    """Raise :class:`CoverageError` past :data:`MAX_BOUNDARY_CROSSINGS` (see the module)."""
    crossings = boundary_crossings(fence, width_m)
    if crossings > MAX_BOUNDARY_CROSSINGS:
        length_m = fence.polygon_enu().length
        raise CoverageError(
            f"the fence is too complex to plan at width_m={width_m:g}: its boundary of "
            f"{length_m:.0f} m with {fence.vertex_count()} vertices is crossed about {crossings} "
            f"times by the lines (boundary length / width), more than the limit of "
            f"{MAX_BOUNDARY_CROSSINGS}; simplify the fence (simplify_m when uploading) or use "
            f"a wider width (at least "
            f"{length_m / MAX_BOUNDARY_CROSSINGS:.2f} m)"
        )


def covered_area_enu(frame: LocalFrame, runs: tuple[CoveredRun, ...]) -> BaseGeometry:
    """The ground ``runs`` swept, in ``frame``'s ENU metres: each run's track buffered by half
    its width with square ends (a square footprint centred on the vehicle, as the planner's
    coverage counts).

    Examples
    --------
    >>> frame = LocalFrame(GeoPoint(52.0, 5.0))
    >>> run = CoveredRun(4.0, (GeoPoint(52.0, 5.0), GeoPoint(52.0009, 5.0)))
    >>> round(covered_area_enu(frame, (run,)).area)  # (100.1 + 4) m x 4 m
    417
    """
    swaths = []
    for run in runs:
        east, north = frame.to_enu([p.lat_deg for p in run.points], [p.lon_deg for p in run.points])
        track = LineString(list(zip(east.tolist(), north.tolist(), strict=True)))
        swaths.append(track.buffer(0.5 * run.width_m, cap_style="square", join_style="mitre"))
    return shapely.union_all(swaths)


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
    check_complexity(fence, request.width_m)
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
        stop_free=request.flight_style is FlightStyle.STOP_FREE,
    )
    field_enu = fence.polygon_enu()
    covered_enu = None
    if request.covered:
        covered_enu = covered_area_enu(frame, request.covered).intersection(field_enu)
        params = replace(params, covered_enu=covered_enu)
    plan = plan_coverage(field_enu, params)
    if covered_enu is not None:
        left_ha = (field_enu.area - covered_enu.area) / 1e4
        note = (
            f"planned what is left: {left_ha:.2f} ha of the field's {field_enu.area / 1e4:.2f} ha "
            "were not covered yet (strips thinner than a quarter of the width are not chased)"
        )
        plan = replace(plan, warnings=(*plan.warnings, note))
    if start_enu is not None:
        away_m = field_enu.distance(Point(start_enu))
        if away_m > FAR_START_M:
            plan = replace(plan, warnings=(*plan.warnings, _far_start_warning(away_m)))
    flight = None
    if len(plan.turning_points_enu_m) >= 2:
        flight = flight_figures(
            plan.turning_points_enu_m,
            [s.kind for s in plan.segments],
            Limits(request.v_max_m_s, request.a_max_m_s2),
            request.flight_style,
            field_enu=field_enu,
            turn_margin_m=request.turn_margin_m,
        )
    if plan.turning_points_enu_m:
        east_m = [p[0] for p in plan.turning_points_enu_m]
        north_m = [p[1] for p in plan.turning_points_enu_m]
        lat, lon = frame.to_geo(east_m, north_m)
        points = tuple(GeoPoint(a, o) for a, o in zip(lat.tolist(), lon.tolist(), strict=True))
    else:
        points = ()
    return GeoPlan(points, plan, frame, covered_enu, flight)


def plan_result_json(fence_geojson: dict[str, Any], request: PlanRequest) -> dict[str, Any]:
    """The stored result of ``POST /api/plans``: :meth:`GeoPlan.to_json_dict` plus ``path``.

    Takes and returns plain values so that it can run in a worker process. Raises
    :class:`CoverageError`, :class:`~ground_web.fences.FenceError` or ``ValueError``.
    """
    fence = fence_from_geojson(fence_geojson)
    if request.camera is None:
        geo_plan, camera = plan_fence(fence, request), None
    else:
        geo_plan, request, camera = plan_camera_fence(fence, request)
    result = geo_plan.to_json_dict()
    result["path"] = geo_plan.path_geojson()
    if camera is not None:
        result["camera"] = camera
        result["warnings"].extend(camera.pop("warnings"))
    if request.energy is not None and geo_plan.turning_points:
        result.update(_sorties(geo_plan, request, request.energy))
        note = sorties_note(result)
        if note is not None:
            result["warnings"].append(note)
    # Round-trip through JSON once so that what is returned now equals what is read back later.
    loaded: dict[str, Any] = json.loads(json.dumps(result, allow_nan=False))
    return loaded


#: Re-plans at a lower speed until the camera takes every photo (one is almost always enough).
_CAMERA_REPLANS = 4


def plan_camera_fence(
    fence: Fence, request: PlanRequest
) -> tuple[GeoPlan, PlanRequest, dict[str, Any]]:
    """Plan a camera survey: the path, the request as flown, the plan result's ``camera``.

    ``request`` carries the survey's width. Its ``v_max_m_s`` is capped by the survey, then
    lowered further until the camera's shortest interval (with a margin) fits between every two
    photos as the lines are flown (:func:`ground_web.camera_speed.photo_speed_m_s`); the path
    is planned again at that speed (its times, and an ``auto`` direction, depend on it). The
    returned request has the speed the mission must fly at; ``camera["flight_v_max_m_s"]`` says
    it too, and ``camera["warnings"]`` what capped it.
    """
    camera = request.camera
    if camera is None:
        raise ValueError("plan_camera_fence needs a camera request")
    figures = camera.survey()
    field_enu = fence.polygon_enu()
    asked_m_s = request.v_max_m_s
    request = replace(request, v_max_m_s=min(asked_m_s, figures.v_max_m_s))
    for _ in range(_CAMERA_REPLANS):
        geo_plan = plan_fence(fence, request)
        segments = geo_plan.plan.segments
        triggers = trigger_points(segments, figures.trigger_distance_m)
        fitting_m_s = photo_speed_m_s(
            segments,
            triggers,
            Limits(request.v_max_m_s, request.a_max_m_s2),
            camera.camera.min_trigger_interval_s,
        )
        if fitting_m_s >= request.v_max_m_s:
            break
        request = replace(request, v_max_m_s=fitting_m_s)
    else:
        raise CoverageError("the camera's speed cap did not settle; give a lower v_max_m_s")
    result = camera_json(segments, geo_plan.frame, field_enu, camera, figures, triggers=triggers)
    result["flight_v_max_m_s"] = request.v_max_m_s
    warnings = []
    if asked_m_s >= figures.v_max_m_s:
        warnings.append(
            f"speed capped at {figures.v_max_m_s:.2f} m/s by the camera (motion blur under "
            "half a pixel, and one photo per trigger interval at the most)"
        )
    if request.v_max_m_s < min(asked_m_s, figures.v_max_m_s):
        interval_s = camera.camera.min_trigger_interval_s
        warnings.append(
            f"speed lowered to {request.v_max_m_s:.2f} m/s: the photos of a line come at least"
            f" {(1 + INTERVAL_MARGIN) * (interval_s or 0.0):.2f} s apart (the camera's"
            f" {interval_s or 0.0:.2f} s shortest interval and a margin for the trigger's timing)"
        )
    result["warnings"] = warnings
    return geo_plan, request, result


def _sorties(geo_plan: GeoPlan, request: PlanRequest, energy: FlightEnergy) -> dict[str, Any]:
    """The plan result's ``energy`` and ``sorties`` (:func:`sorties_result`).

    A home farther than :data:`FAR_START_M` from the path is taken for a mistake (the plan warns
    of a far start, and the daemon refuses such a mission): the energy is then predicted from
    the path's first point, as for a plan without a start.
    """
    points = geo_plan.turning_points
    path_enu = geo_plan.plan.turning_points_enu_m
    home = (points[0], HomeSource.FIRST_POINT)
    for given, source in ((request.home, HomeSource.REQUEST), (request.start, HomeSource.START)):
        if given is not None:
            east, north, _ = geo_plan.frame.point_to_enu(given)
            if min(math.dist((east, north), p) for p in path_enu) <= FAR_START_M:
                home = (given, source)
            break
    east, north, _ = geo_plan.frame.point_to_enu(home[0])
    return sorties_result(
        geo_plan.plan.turning_points_enu_m,
        points,
        [s.kind for s in geo_plan.plan.segments],
        home_enu_m=(east, north),
        home=home,
        limits=Limits(request.v_max_m_s, request.a_max_m_s2),
        flight=energy,
        altitude_m=request.altitude_m,
        stop_free=geo_plan.flight.path if geo_plan.flight is not None else None,
    )


@dataclass(frozen=True)
class MissionOptions:
    """How a stored plan is flown: the parts of a mission that are not the plan's path."""

    mission_id: str
    version: int
    tracker: TrackerChoice = TrackerChoice.IMPROVED
    start_behaviour: StartBehaviour = StartBehaviour.WAIT_FOR_PILOT
    end_behaviour: EndBehaviour = EndBehaviour.HOLD
    fence_margin_m: float = DEFAULT_FENCE_MARGIN_M

    @classmethod
    def carried_over(
        cls, previous: Mapping[str, Any], *, mission_id: str, version: int
    ) -> MissionOptions:
        """The options of the stored mission body ``previous``, for a new version of it.

        A key the body lacks (a mission stored before it existed) takes the default.

        Examples
        --------
        >>> MissionOptions.carried_over({"tracker": "paper"}, mission_id="m", version=2)
        ... # doctest: +NORMALIZE_WHITESPACE
        MissionOptions(mission_id='m', version=2, tracker=<TrackerChoice.PAPER: 'paper'>,
            start_behaviour=<StartBehaviour.WAIT_FOR_PILOT: 'wait_for_pilot'>,
            end_behaviour=<EndBehaviour.HOLD: 'hold'>, fence_margin_m=5.0)
        """
        default = cls(mission_id, version)
        return cls(
            mission_id=mission_id,
            version=version,
            tracker=TrackerChoice(previous.get("tracker", default.tracker)),
            start_behaviour=StartBehaviour(
                previous.get("start_behaviour", default.start_behaviour)
            ),
            end_behaviour=EndBehaviour(previous.get("end_behaviour", default.end_behaviour)),
            fence_margin_m=float(previous.get("fence_margin_m", default.fence_margin_m)),
        )


def mission_from_plan(
    result: Mapping[str, Any],
    params: Mapping[str, Any],
    fence_geojson: Mapping[str, Any],
    options: MissionOptions,
) -> Mission:
    """The mission message for a stored plan (its result, parameters and fence as stored).

    A plan of several battery sorties gives the mission its ``home``, ``energy`` and
    ``sortie_starts`` (:func:`~ground_web.sortie_plan.mission_sortie_fields`). A camera plan
    gives it its ``photos``, one per trigger point (:func:`_mission_photos`).

    Raises :class:`ValueError` saying what does not fit: turning points and segments that do
    not match, a path, altitude or limit the message refuses, or a segment that no battery
    sortie can fly.

    Examples
    --------
    >>> result = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.0001, "lon": 5.0}],
    ...           "segments": [{"kind": "line"}]}
    >>> m = mission_from_plan(result, {"altitude_m": 15.0}, {}, MissionOptions("m-1", 1))
    >>> m.altitude_m, m.limits.v_max_m_s, [k.value for k in m.segment_kinds], m.fence
    (15.0, 8.0, ['line'], None)
    """
    points = result["turning_points"]
    kinds = [s["kind"] for s in result.get("segments", [])]
    if len(kinds) != len(points) - 1:
        raise ValueError(f"{len(points)} turning points but {len(kinds)} segments")
    geometry = fence_geojson.get("geometry", fence_geojson)
    exterior = geometry["coordinates"][0] if geometry.get("type") == "Polygon" else None
    return Mission(
        mission_id=options.mission_id,
        version=options.version,
        turning_points=tuple(LatLon(lat=p["lat"], lon=p["lon"]) for p in points),
        segment_kinds=tuple(SegmentKind(k) for k in kinds),
        altitude_m=float(params.get("altitude_m", DEFAULT_ALTITUDE_M)),
        limits=MissionLimits(
            v_max_m_s=float(params.get("v_max_m_s", DEFAULT_V_MAX_M_S)),
            a_max_m_s2=float(params.get("a_max_m_s2", DEFAULT_A_MAX_M_S2)),
        ),
        tracker=options.tracker,
        start_behaviour=options.start_behaviour,
        end_behaviour=options.end_behaviour,
        fence=(tuple(LatLon(lat=c[1], lon=c[0]) for c in exterior[:-1]) if exterior else None),
        fence_margin_m=options.fence_margin_m,
        flight_style=FlightStyle(params.get("flight_style", FlightStyle.REST_TO_REST.value)),
        turn_margin_m=float(params.get("turn_margin_m", 0.0)),
        point_speeds_m_s=tuple(float(v) for v in result.get("point_speeds_m_s", ())),
        photos=_mission_photos(result),
        **mission_sortie_fields(result),
    )


def _mission_photos(result: Mapping[str, Any]) -> tuple[PhotoPoint, ...]:
    """The photos of a camera plan's result, in flight order; none without a camera.

    A trigger point stored before points carried ``along_m`` gets its distance from the
    segment's first turning point.

    Examples
    --------
    >>> result = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.0001, "lon": 5.0}],
    ...           "camera": {"trigger_points": [
    ...               {"lat": 52.0, "lon": 5.0, "segment": 0, "along_m": 0.0},
    ...               {"lat": 52.0001, "lon": 5.0, "segment": 0}]}}
    >>> [(p.segment, round(p.along_m, 2)) for p in _mission_photos(result)]
    [(0, 0.0), (0, 11.13)]
    >>> _mission_photos({"turning_points": []})
    ()
    """
    camera = result.get("camera")
    if not camera:
        return ()
    points = result["turning_points"]
    photos = []
    for point in camera.get("trigger_points", []):
        along_m = point.get("along_m")
        if along_m is None:
            start = points[int(point["segment"])]
            frame = LocalFrame(GeoPoint(float(start["lat"]), float(start["lon"])))
            east, north = frame.to_enu([float(point["lat"])], [float(point["lon"])])
            along_m = math.hypot(float(east[0]), float(north[0]))
        photos.append(PhotoPoint(segment=int(point["segment"]), along_m=float(along_m)))
    return tuple(photos)


def _far_start_warning(away_m: float) -> str:
    """The warning for a start ``away_m`` from the field.

    Examples
    --------
    >>> _far_start_warning(9_876_543.0).split(":")[0]
    'the start is 9877 km from the field'
    >>> _far_start_warning(1_234.0).split(":")[0]
    'the start is 1.2 km from the field'
    """
    far = f"{away_m / 1000:.0f} km" if away_m >= 10_000 else f"{away_m / 1000:.1f} km"
    return (
        f"the start is {far} from the field: is it the right field, or the vehicle's position?"
        f" The vehicle refuses a mission it is more than {FAR_START_M / 1000:g} km from"
    )
