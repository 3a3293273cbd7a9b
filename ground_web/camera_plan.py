"""A plan made from a camera: its survey sets width, height and speed cap; photos on the lines.

:class:`CameraRequest` is what the operator asks (a camera, a height or a ground resolution, two
overlaps); :func:`camera_json` is what a plan made with it adds: the survey's figures, the
trigger points in WGS84 and the field's coverage by the images' footprints.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from shapely.geometry import Polygon

from ground_web.coverage.model import PathSegment
from ground_web.coverage.triggers import TriggerPlan, footprint_coverage, trigger_points
from shared.camera import PRESETS, Camera, Orientation, Survey, altitude_for_gsd_m, survey
from shared.geo import LocalFrame

__all__ = [
    "CameraRequest",
    "camera_from_json",
    "camera_json",
    "camera_request",
    "camera_spec",
    "find_camera",
    "survey_json",
]


@dataclass(frozen=True)
class CameraRequest:
    """A camera with the height (or the ground resolution) and overlaps to fly it at.

    Give exactly one of ``altitude_m`` and ``gsd_m``. Overlaps are fractions in [0, 1).

    Examples
    --------
    >>> s = CameraRequest(PRESETS["dji-phantom-4-rtk"], gsd_m=0.02).survey()
    >>> round(s.altitude_m, 1), round(s.line_spacing_m, 2), round(s.trigger_distance_m, 2)
    (73.0, 38.3, 18.24)
    """

    camera: Camera
    altitude_m: float | None = None
    gsd_m: float | None = None
    front_overlap: float = 0.75
    side_overlap: float = 0.65
    exposure_s: float | None = None

    def survey(self) -> Survey:
        """The survey figures; ``ValueError`` naming what is missing or out of range."""
        if self.altitude_m is None and self.gsd_m is None:
            raise ValueError("a camera plan needs the height to fly at or the ground resolution")
        if self.altitude_m is not None and self.gsd_m is not None:
            raise ValueError("give the height or the ground resolution of a camera plan, not both")
        altitude_m = (
            self.altitude_m
            if self.altitude_m is not None
            else altitude_for_gsd_m(self.camera, self.gsd_m or 0.0)
        )
        return survey(
            self.camera, altitude_m, self.front_overlap, self.side_overlap, self.exposure_s
        )


_FIELDS = {
    "name": str,
    "sensor_width_mm": float,
    "sensor_height_mm": float,
    "image_width_px": int,
    "image_height_px": int,
    "focal_length_mm": float,
}
_OPTIONAL = {"min_trigger_interval_s": float, "exposure_s": float}


def camera_from_json(obj: object, where: str = "camera") -> Camera:
    """A custom camera from a JSON object; ``ValueError`` naming the first wrong key.

    Examples
    --------
    >>> spec = {"name": "my-cam", "sensor_width_mm": 13.2, "sensor_height_mm": 8.8,
    ...         "image_width_px": 5472, "image_height_px": 3648, "focal_length_mm": 8.8}
    >>> camera_from_json(spec).focal_length_mm
    8.8
    >>> camera_from_json({**spec, "image_width_px": "wide"})
    Traceback (most recent call last):
    ...
    ValueError: camera: image_width_px must be a whole number, got 'wide'
    """
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    unknown = sorted(set(obj) - set(_FIELDS) - set(_OPTIONAL) - {"orientation"})
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}")
    values: dict[str, Any] = {}
    for key, kind in (*_FIELDS.items(), *_OPTIONAL.items()):
        if key not in obj:
            if key in _FIELDS:
                raise ValueError(f"{where}: {key} is missing")
            continue
        value = obj[key]
        if value is None and key in _OPTIONAL:
            continue
        if kind is str:
            if not isinstance(value, str):
                raise ValueError(f"{where}: {key} must be text, got {value!r}")
        elif kind is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{where}: {key} must be a whole number, got {value!r}")
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: {key} must be a number, got {value!r}")
        values[key] = value
    orientation = obj.get("orientation", Orientation.LANDSCAPE.value)
    if orientation not in {o.value for o in Orientation}:
        raise ValueError(f"{where}: orientation must be landscape or portrait, got {orientation!r}")
    return Camera(**values, orientation=Orientation(orientation))


def camera_request(stored: dict[str, Any]) -> CameraRequest:
    """The request a plan's stored ``camera`` parameters describe (``spec``: the camera itself).

    Examples
    --------
    >>> stored = {"spec": camera_spec(PRESETS["dji-mavic-3e"]), "gsd_cm": 2.0}
    >>> round(camera_request(stored).survey().altitude_m, 1)
    74.8
    """
    gsd_cm = stored.get("gsd_cm")
    return CameraRequest(
        camera_from_json(stored["spec"]),
        altitude_m=stored.get("altitude_m"),
        gsd_m=None if gsd_cm is None else float(gsd_cm) / 100.0,
        front_overlap=float(stored.get("front_overlap", 0.75)),
        side_overlap=float(stored.get("side_overlap", 0.65)),
        exposure_s=stored.get("exposure_s"),
    )


def camera_spec(camera: Camera) -> dict[str, Any]:
    """A camera as the JSON object :func:`camera_from_json` reads back.

    Examples
    --------
    >>> spec = camera_spec(PRESETS["micasense-rededge-mx"])
    >>> spec["orientation"], camera_from_json(spec) == PRESETS["micasense-rededge-mx"]
    ('landscape', True)
    """
    spec: dict[str, Any] = {key: getattr(camera, key) for key in (*_FIELDS, *_OPTIONAL)}
    return {**spec, "orientation": camera.orientation.value}


def find_camera(name_or_json: str, where: str = "camera") -> Camera:
    """A preset by name, or a custom camera given as a JSON object's text."""
    if name_or_json in PRESETS:
        return PRESETS[name_or_json]
    text = name_or_json.strip()
    if not text.startswith("{"):
        known = ", ".join(sorted(PRESETS))
        raise ValueError(f"{where}: no camera named {name_or_json!r}; the presets are {known}")
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not JSON: {exc.msg} at line {exc.lineno}") from None
    return camera_from_json(obj, where)


def survey_json(figures: Survey) -> dict[str, Any]:
    """The survey's figures as JSON: ``GET /api/cameras/{name}/survey`` and a plan's ``camera``.

    Examples
    --------
    >>> figures = CameraRequest(PRESETS["sony-a6000-16mm"], altitude_m=25.0).survey()
    >>> j = survey_json(figures)
    >>> round(j["gsd_cm"], 2), round(j["trigger_distance_m"], 2), j["v_max_m_s"]
    (0.61, 6.09, None)
    """
    return {
        "altitude_m": figures.altitude_m,
        "gsd_cm": 100.0 * figures.gsd_m,
        "footprint_across_m": figures.footprint_across_m,
        "footprint_along_m": figures.footprint_along_m,
        "line_spacing_m": figures.line_spacing_m,
        "trigger_distance_m": figures.trigger_distance_m,
        "v_max_m_s": figures.v_max_m_s if math.isfinite(figures.v_max_m_s) else None,
    }


def camera_json(
    segments: Sequence[PathSegment],
    frame: LocalFrame,
    field_enu: Polygon,
    request: CameraRequest,
    figures: Survey,
    *,
    triggers: TriggerPlan | None = None,
) -> dict[str, Any]:
    """What a plan made with a camera carries: the survey, trigger points and image coverage.

    ``segments`` are the plan's, in ``frame``'s ENU metres, as is ``field_enu``. Each trigger
    point names its ``segment`` and ``along_m``, its distance from that segment's start.
    ``triggers`` are the segments' trigger points if the caller has them already.
    """
    if triggers is None:
        triggers = trigger_points(segments, figures.trigger_distance_m)
    xy = triggers.points_enu_m
    starts = [segments[int(i)].start_enu_m for i in triggers.segment_index]
    # Distance from the line's start: where the vehicle fires (Mission.photos).
    along_m = [math.dist(p, s) for p, s in zip(xy.tolist(), starts, strict=True)]
    lat, lon = frame.to_geo(xy[:, 0].tolist(), xy[:, 1].tolist())
    coverage = footprint_coverage(
        field_enu, triggers, figures.footprint_across_m, figures.footprint_along_m
    )
    camera = request.camera
    return {
        "camera": camera_spec(camera),
        "front_overlap": request.front_overlap,
        "side_overlap": request.side_overlap,
        "exposure_s": request.exposure_s or camera.exposure_s,
        **survey_json(figures),
        "trigger_count": triggers.count,
        "footprint_coverage": coverage,
        "trigger_points": [
            {"lat": a, "lon": o, "segment": int(s), "along_m": round(d, 3)}
            for a, o, s, d in zip(
                lat.tolist(), lon.tolist(), triggers.segment_index, along_m, strict=True
            )
        ],
    }
