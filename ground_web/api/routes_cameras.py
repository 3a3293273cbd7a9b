"""``/api/cameras``: the survey camera presets, the operator's own cameras, and survey figures.

The presets (:data:`shared.camera.PRESETS`) cannot be changed or removed; the operator's cameras
are kept in the station's store under their names.
"""

from __future__ import annotations

import json
import math
import time
from typing import Any

from fastapi import APIRouter, HTTPException, Query, Request, Response

from ground_web.api.deps import Operator, not_found, read_limited, store_of
from ground_web.api.schemas import CAMERA_ERRORS
from ground_web.camera_plan import CameraRequest, camera_from_json, camera_spec, survey_json
from shared.camera import PRESETS, Camera

__all__ = ["cameras_of", "router"]

router = APIRouter(
    prefix="/api/cameras", tags=["cameras"], dependencies=[Operator], responses=CAMERA_ERRORS
)
_CAMERA_BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "application/json": {
                "schema": {
                    "type": "object",
                    "required": [
                        "sensor_width_mm",
                        "sensor_height_mm",
                        "image_width_px",
                        "image_height_px",
                        "focal_length_mm",
                    ],
                    "properties": {
                        "name": {"type": "string"},
                        "sensor_width_mm": {"type": "number", "exclusiveMinimum": 0},
                        "sensor_height_mm": {"type": "number", "exclusiveMinimum": 0},
                        "image_width_px": {"type": "integer", "minimum": 1},
                        "image_height_px": {"type": "integer", "minimum": 1},
                        "focal_length_mm": {"type": "number", "exclusiveMinimum": 0},
                        "orientation": {"enum": ["landscape", "portrait"]},
                        "min_trigger_interval_s": {"type": ["number", "null"]},
                        "exposure_s": {"type": ["number", "null"]},
                    },
                }
            }
        },
    }
}

_MAX_BODY_BYTES = 16 * 1024
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyz0123456789-_.")


def cameras_of(request: Request) -> dict[str, Camera]:
    """Every camera a plan may name: the presets, then the operator's own."""
    own = {spec["name"]: camera_from_json(spec) for spec in store_of(request).cameras()}
    return {**PRESETS, **own}


def _one(request: Request, name: str) -> Camera:
    camera = cameras_of(request).get(name)
    if camera is None:
        raise not_found("camera", name)
    return camera


def _check_name(name: str) -> None:
    if not 1 <= len(name) <= 64 or not set(name) <= _NAME_CHARS:
        raise HTTPException(
            422, f"camera name {name!r}: 1-64 lower-case letters, digits, '-', '_' or '.'"
        )
    if name in PRESETS:
        raise HTTPException(409, f"{name!r} is a preset camera; give yours another name")


@router.get("", summary="The preset cameras and the operator's own")
async def list_cameras(request: Request) -> list[dict[str, Any]]:
    return [
        {**camera_spec(camera), "preset": name in PRESETS}
        for name, camera in cameras_of(request).items()
    ]


@router.put(
    "/{name}",
    summary="Store one of the operator's cameras (replaces one of that name)",
    openapi_extra=_CAMERA_BODY,
)
async def put_camera(name: str, request: Request) -> dict[str, Any]:
    _check_name(name)
    body = await read_limited(request, _MAX_BODY_BYTES)
    try:
        obj = json.loads(body)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise HTTPException(400, f"the body is not valid JSON: {exc}") from None
    if isinstance(obj, dict):
        obj.pop("preset", None)  # as the list shows it: a stored camera is never a preset
        if obj.setdefault("name", name) != name:
            raise HTTPException(422, f"the body names camera {obj['name']!r}, the path {name!r}")
    try:
        camera = camera_from_json(obj, where=f"camera {name!r}")
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    spec = camera_spec(camera)
    store_of(request).put_camera(name, spec, time.time())
    return {**spec, "preset": False}


@router.delete("/{name}", status_code=204, summary="Remove one of the operator's cameras")
async def delete_camera(name: str, request: Request) -> Response:
    if name in PRESETS:
        raise HTTPException(409, f"{name!r} is a preset camera and cannot be removed")
    if not store_of(request).delete_camera(name):
        raise not_found("camera", name)
    return Response(status_code=204)


def _finite(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise HTTPException(422, f"{name} must be a finite number, got {value}")


@router.get("/{name}/survey", summary="Spacing, trigger distance and speed cap at a height")
async def camera_survey(
    name: str,
    request: Request,
    *,
    altitude_m: float | None = Query(None, gt=0, le=1000),
    gsd_cm: float | None = Query(None, gt=0, le=1000),
    front_overlap: float = Query(0.75, ge=0, lt=1),
    side_overlap: float = Query(0.65, ge=0, lt=1),
    exposure_s: float | None = Query(None, gt=0, le=10),
) -> dict[str, Any]:
    for key, value in (("altitude_m", altitude_m), ("gsd_cm", gsd_cm)):
        _finite(key, value)
    ask = CameraRequest(
        _one(request, name),
        altitude_m=altitude_m,
        gsd_m=None if gsd_cm is None else gsd_cm / 100.0,
        front_overlap=front_overlap,
        side_overlap=side_overlap,
        exposure_s=exposure_s,
    )
    try:
        s = ask.survey()
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None
    return {"camera": name, **survey_json(s)}
