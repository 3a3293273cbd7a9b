"""Plan exports: GeoJSON, KML and QGroundControl ``.plan`` files.

Each function takes the plan as the REST API returns it (a mapping with ``turning_points``
``[{lat, lon}]``, ``segments`` ``[{kind, ...}]``, ``fence`` (a GeoJSON Feature) and ``params``
with ``altitude_m`` and ``v_max_m_s``) and returns the file's content. Nothing here does I/O.

The QGroundControl file flies the turning points as plain waypoints at the planned altitude and
speed, with the fence as an inclusion polygon (holes as exclusion polygons). A PX4 mission flies
waypoint to waypoint with its own smoothing, not the trajectories of this system; the export is
for inspection in QGroundControl or as a fallback. A plan made with a camera (``camera`` with its
``trigger_points``) starts distance triggering at the start of every line and stops it at its
end, as QGroundControl's survey flattens into a mission: ``DO_SET_CAM_TRIGG_DIST`` with the
plan's trigger distance and one photo at once, then with distance 0. A line with a single photo
gets one ``DO_DIGICAM_CONTROL`` shot. The autopilot counts the distance from the line's start;
the plan's own photos are centred on the line (at most half a trigger distance further in).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any
from xml.sax.saxutils import escape

from ground_web.planning import DEFAULT_ALTITUDE_M
from shared.messages import SegmentKind

__all__ = ["ExportError", "plan_geojson", "plan_kml", "plan_qgc"]

# MAVLink identifiers used in the QGC plan file
_MAV_AUTOPILOT_PX4 = 12
_MAV_TYPE_QUADROTOR = 2
_MAV_FRAME_MISSION = 2
_MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
_MAV_CMD_NAV_WAYPOINT = 16
_MAV_CMD_NAV_TAKEOFF = 22
_MAV_CMD_DO_CHANGE_SPEED = 178
_MAV_CMD_DO_DIGICAM_CONTROL = 203
_MAV_CMD_DO_SET_CAM_TRIGG_DIST = 206
_ALTITUDE_MODE_RELATIVE = 1


class ExportError(ValueError):
    """The plan lacks what an export needs (turning points, a fence ring)."""


def _points(plan: Mapping[str, Any]) -> list[tuple[float, float]]:
    """(lat, lon) of the turning points."""
    points = [(float(p["lat"]), float(p["lon"])) for p in plan.get("turning_points", ())]
    if len(points) < 2:
        raise ExportError(f"a plan needs at least 2 turning points to export, has {len(points)}")
    return points


def _kinds(plan: Mapping[str, Any], n_points: int) -> list[str]:
    kinds = [str(s.get("kind", SegmentKind.LINE)) for s in plan.get("segments", ())]
    if len(kinds) != n_points - 1:
        # Turning points alternate line / connection when segments are absent.
        kinds = [
            SegmentKind.LINE if i % 2 == 0 else SegmentKind.CONNECTION for i in range(n_points - 1)
        ]
    return kinds


def _rings(plan: Mapping[str, Any]) -> list[list[list[float]]]:
    """The fence rings as GeoJSON [lon, lat] lists, exterior first; empty without a fence."""
    fence = plan.get("fence") or {}
    geometry = fence.get("geometry") if fence.get("type") == "Feature" else fence
    if not geometry or geometry.get("type") != "Polygon":
        return []
    return [[[float(c[0]), float(c[1])] for c in ring] for ring in geometry["coordinates"]]


def _altitude_m(plan: Mapping[str, Any]) -> float:
    return float(plan.get("params", {}).get("altitude_m", DEFAULT_ALTITUDE_M))


def plan_geojson(plan: Mapping[str, Any]) -> dict[str, Any]:
    """A FeatureCollection: the fence, one LineString per segment, and the turning points.

    Examples
    --------
    >>> plan = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.001, "lon": 5.0}],
    ...         "segments": [{"kind": "line"}], "params": {"altitude_m": 30.0}}
    >>> fc = plan_geojson(plan)
    >>> [f["geometry"]["type"] for f in fc["features"]]
    ['LineString', 'Point', 'Point']
    """
    points = _points(plan)
    kinds = _kinds(plan, len(points))
    features: list[dict[str, Any]] = []
    rings = _rings(plan)
    if rings:
        features.append(
            {
                "type": "Feature",
                "properties": {
                    "role": "fence",
                    "name": (plan.get("fence") or {}).get("properties", {}).get("name"),
                },
                "geometry": {"type": "Polygon", "coordinates": rings},
            }
        )
    for index, kind in enumerate(kinds):
        (lat0, lon0), (lat1, lon1) = points[index], points[index + 1]
        features.append(
            {
                "type": "Feature",
                "properties": {"role": "segment", "kind": kind, "index": index},
                "geometry": {"type": "LineString", "coordinates": [[lon0, lat0], [lon1, lat1]]},
            }
        )
    for index, (lat, lon) in enumerate(points):
        features.append(
            {
                "type": "Feature",
                "properties": {"role": "turning_point", "index": index},
                "geometry": {"type": "Point", "coordinates": [lon, lat]},
            }
        )
    return {
        "type": "FeatureCollection",
        "properties": {"altitude_m": _altitude_m(plan), "plan_id": plan.get("id")},
        "features": features,
    }


def _kml_coords(coords: Sequence[Sequence[float]], alt_m: float) -> str:
    return " ".join(f"{c[0]!r},{c[1]!r},{alt_m!r}" for c in coords)


def plan_kml(plan: Mapping[str, Any], name: str = "coverage plan") -> str:
    """A KML 2.2 document: the fence polygon and the path at its altitude above ground.

    Examples
    --------
    >>> plan = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.001, "lon": 5.0}]}
    >>> "<LineString>" in plan_kml(plan)
    True
    """
    points = _points(plan)
    alt_m = _altitude_m(plan)
    path = _kml_coords([(lon, lat) for lat, lon in points], alt_m)
    parts = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2">',
        f"<Document><name>{escape(name)}</name>",
        '<Style id="fence"><LineStyle><color>ff00a5ff</color><width>2</width></LineStyle>'
        "<PolyStyle><color>3300a5ff</color></PolyStyle></Style>",
        '<Style id="path"><LineStyle><color>ffff6600</color><width>2</width></LineStyle></Style>',
    ]
    rings = _rings(plan)
    if rings:
        boundaries = [
            f"<outerBoundaryIs><LinearRing><coordinates>{_kml_coords(rings[0], 0.0)}"
            "</coordinates></LinearRing></outerBoundaryIs>"
        ]
        boundaries += [
            f"<innerBoundaryIs><LinearRing><coordinates>{_kml_coords(ring, 0.0)}"
            "</coordinates></LinearRing></innerBoundaryIs>"
            for ring in rings[1:]
        ]
        parts.append(
            "<Placemark><name>fence</name><styleUrl>#fence</styleUrl><Polygon>"
            + "".join(boundaries)
            + "</Polygon></Placemark>"
        )
    parts.append(
        "<Placemark><name>path</name><styleUrl>#path</styleUrl><LineString>"
        "<altitudeMode>relativeToGround</altitudeMode>"
        f"<coordinates>{path}</coordinates></LineString></Placemark>"
    )
    parts.append("</Document></kml>")
    return "\n".join(parts) + "\n"


def _simple_item(
    jump_id: int, command: int, frame: int, params: list[float | None], alt_m: float | None
) -> dict[str, Any]:
    item: dict[str, Any] = {
        "autoContinue": True,
        "command": command,
        "doJumpId": jump_id,
        "frame": frame,
        "params": params,
        "type": "SimpleItem",
    }
    if alt_m is not None:
        item.update({"AMSLAltAboveTerrain": None, "Altitude": alt_m, "AltitudeMode": 1})
    return item


def _trigger_item(jump_id: int, params: list[float | None]) -> dict[str, Any]:
    return _simple_item(jump_id, _MAV_CMD_DO_SET_CAM_TRIGG_DIST, _MAV_FRAME_MISSION, params, None)


def _photo_steps(plan: Mapping[str, Any], n_points: int) -> dict[int, float | None]:
    """Segment index -> the distance between its photos (0 for a single photo), lines only.

    Examples
    --------
    >>> camera = {"trigger_points": [{"segment": 0}] * 3 + [{"segment": 2}],
    ...           "trigger_distance_m": 14.0}
    >>> segments = [{"kind": "line", "length_m": 30.0}, {"kind": "connection"}, {"kind": "line"}]
    >>> _photo_steps({"camera": camera, "segments": segments}, 4)
    {0: 14.0, 2: 0.0}
    """
    camera = plan.get("camera") or {}
    counts: dict[int, int] = {}
    for point in camera.get("trigger_points", ()):
        counts[int(point["segment"])] = counts.get(int(point["segment"]), 0) + 1
    distance_m = float(camera.get("trigger_distance_m") or 0.0)
    if counts and max(counts.values()) > 1 and not distance_m > 0.0:
        raise ExportError(f"the camera plan's trigger_distance_m must be > 0 m, got {distance_m}")
    steps: dict[int, float | None] = {}
    for index, count in sorted(counts.items()):
        if not 0 <= index < n_points - 1:
            raise ExportError(
                f"a camera trigger point is on segment {index}; the path has {n_points - 1}"
            )
        steps[index] = distance_m if count > 1 else 0.0
    return steps


def plan_qgc(plan: Mapping[str, Any]) -> dict[str, Any]:
    """A QGroundControl ``.plan`` (JSON) for a PX4 quadrotor: take-off, speed, waypoints, fence.

    Examples
    --------
    >>> plan = {"turning_points": [{"lat": 52.0, "lon": 5.0}, {"lat": 52.001, "lon": 5.0}],
    ...         "params": {"altitude_m": 25.0, "v_max_m_s": 6.0}}
    >>> qgc = plan_qgc(plan)
    >>> [item["command"] for item in qgc["mission"]["items"]]
    [22, 178, 16, 16]
    """
    points = _points(plan)
    alt_m = _altitude_m(plan)
    speed_m_s = float(plan.get("params", {}).get("v_max_m_s", 5.0))
    first_lat, first_lon = points[0]
    items = [
        _simple_item(
            1,
            _MAV_CMD_NAV_TAKEOFF,
            _MAV_FRAME_GLOBAL_RELATIVE_ALT,
            [0, 0, 0, None, first_lat, first_lon, alt_m],
            alt_m,
        ),
        # change speed: type 1 = ground speed, throttle -1 = unchanged
        _simple_item(
            2, _MAV_CMD_DO_CHANGE_SPEED, _MAV_FRAME_MISSION, [1, speed_m_s, -1, 0, 0, 0, 0], None
        ),
    ]
    photo_steps = _photo_steps(plan, len(points))
    for index, (lat, lon) in enumerate(points):
        items.append(
            _simple_item(
                len(items) + 1,
                _MAV_CMD_NAV_WAYPOINT,
                _MAV_FRAME_GLOBAL_RELATIVE_ALT,
                [0, 0, 0, None, lat, lon, alt_m],
                alt_m,
            )
        )
        if index > 0 and photo_steps.get(index - 1) is not None:  # the end of a line with photos
            items.append(_trigger_item(len(items) + 1, [0, -1, 0, 0, 0, 0, 0]))
        step = photo_steps.get(index)
        if step is None:
            continue
        if step > 0:
            items.append(_trigger_item(len(items) + 1, [step, -1, 1, 0, 0, 0, 0]))
        else:
            items.append(
                _simple_item(
                    len(items) + 1,
                    _MAV_CMD_DO_DIGICAM_CONTROL,
                    _MAV_FRAME_MISSION,
                    [0, 0, 0, 0, 1, 0, 0],
                    None,
                )
            )
            photo_steps[index] = None  # nothing to stop at its end
    rings = _rings(plan)
    polygons = [
        {
            "inclusion": index == 0,
            # QGC wants open rings of [lat, lon]
            "polygon": [[c[1], c[0]] for c in (ring[:-1] if ring[0] == ring[-1] else ring)],
            "version": 1,
        }
        for index, ring in enumerate(rings)
    ]
    return {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": speed_m_s,
            "firmwareType": _MAV_AUTOPILOT_PX4,
            "globalPlanAltitudeMode": _ALTITUDE_MODE_RELATIVE,
            "hoverSpeed": speed_m_s,
            "items": items,
            "plannedHomePosition": [first_lat, first_lon, 0],
            "vehicleType": _MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
