"""``/api/plans``: coverage plans over stored fences, and their exports."""

from __future__ import annotations

import json
import time
import uuid
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from ground_web.api.deps import Operator, hub_of, iso_utc, not_found, store_of
from ground_web.api.schemas import ERRORS, PlanCreate
from ground_web.coverage import CoverageError
from ground_web.exports import ExportError, plan_geojson, plan_kml, plan_qgc
from ground_web.fences import FenceError, fence_from_geojson
from ground_web.hub import UnknownVehicleError
from ground_web.planning import PlanRequest, plan_fence
from ground_web.store import PlanRecord, Store
from shared.geo import GeoError, GeoPoint

router = APIRouter(prefix="/api/plans", tags=["plans"], dependencies=[Operator], responses=ERRORS)


def plan_json(record: PlanRecord) -> dict[str, Any]:
    """The JSON of ``GET /api/plans/{id}``."""
    return {
        "id": record.id,
        "fence_id": record.fence_id,
        "params": record.params,
        **record.result,
        "fence": record.fence,
        "created_at": iso_utc(record.created_s),
    }


def make_plan(
    store: Store, fence_id: str, fence_geojson: dict[str, Any], params: dict[str, Any]
) -> PlanRecord:
    """Plan over a fence (GeoJSON Feature) with API parameters; stores and returns the plan.

    ``params`` holds the :class:`PlanCreate` fields; ``start`` is ``{lat, lon}`` or None.
    Raises HTTPException(422) when the fence cannot be covered with these parameters.
    """
    bearing = params.get("bearing_deg")
    start = params.get("start")
    try:
        fence = fence_from_geojson(fence_geojson)
        request = PlanRequest(
            width_m=float(params["width_m"]),
            bearing_deg=None if bearing in (None, "auto") else float(bearing),
            auto=bearing in (None, "auto"),
            margin_m=float(params.get("margin_m", 0.0)),
            mode=params.get("mode", "default"),
            start=GeoPoint(float(start["lat"]), float(start["lon"])) if start else None,
            v_max_m_s=float(params.get("v_max_m_s", 8.0)),
            a_max_m_s2=float(params.get("a_max_m_s2", 3.0)),
        )
        geo_plan = plan_fence(fence, request)
    except (CoverageError, FenceError, GeoError, ValueError) as exc:
        raise HTTPException(422, f"cannot plan fence {fence_id!r}: {exc}") from None
    result = geo_plan.to_json_dict()
    result["path"] = geo_plan.path_geojson()
    # Round-trip through JSON once so that what is returned now equals what is read back later.
    result = json.loads(json.dumps(result, allow_nan=False))
    record = PlanRecord(
        id="plan-" + uuid.uuid4().hex[:12],
        fence_id=fence_id,
        params=params,
        result=result,
        fence=fence_geojson,
        created_s=time.time(),
    )
    store.add_plan(record)
    return record


@router.post("", status_code=201, summary="Plan a coverage path over a fence")
async def create_plan(body: PlanCreate, request: Request) -> dict[str, Any]:
    store = store_of(request)
    fence = store.get_fence(body.fence_id)
    if fence is None:
        raise HTTPException(422, f"fence_id: no fence with id {body.fence_id!r}")
    params = body.model_dump(mode="json")
    if body.start is None and body.vehicle_id is not None:
        try:
            telemetry = hub_of(request).latest_telemetry(body.vehicle_id)
        except UnknownVehicleError as exc:
            raise HTTPException(422, f"vehicle_id: {exc}") from None
        if telemetry is not None:
            params["start"] = {"lat": telemetry["lat"], "lon": telemetry["lon"]}
    # Planning a large field takes a while: keep the event loop (and the vehicle link) free.
    record = await run_in_threadpool(make_plan, store, fence.id, fence.geometry, params)
    return plan_json(record)


def _plan(request: Request, plan_id: str) -> PlanRecord:
    record = store_of(request).get_plan(plan_id)
    if record is None:
        raise not_found("plan", plan_id)
    return record


@router.get("", summary="The newest plans first, without their paths")
async def list_plans(
    request: Request, limit: Annotated[int, Query(ge=1, le=100)] = 20
) -> list[dict[str, Any]]:
    # The UI opens on the newest plan (the one ``demo`` preloads, or the operator's last one).
    unknown = sorted(set(request.query_params) - {"limit"})
    if unknown:
        raise HTTPException(422, f"unknown query parameter(s) {unknown}; only 'limit' is taken")
    return [
        {
            "id": r.id,
            "fence_id": r.fence_id,
            "params": r.params,
            "metrics": r.result.get("metrics", {}),
            "created_at": iso_utc(r.created_s),
        }
        for r in store_of(request).latest_plans(limit)
    ]


@router.get("/{plan_id}", summary="One plan")
async def get_plan(plan_id: str, request: Request) -> dict[str, Any]:
    return plan_json(_plan(request, plan_id))


def _attachment(content: str, media_type: str, filename: str) -> Response:
    return Response(
        content,
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )


@router.get("/{plan_id}/export.geojson", summary="The plan as GeoJSON")
async def export_geojson(plan_id: str, request: Request) -> Response:
    plan = plan_json(_plan(request, plan_id))
    try:
        text = json.dumps(plan_geojson(plan))
    except ExportError as exc:
        raise HTTPException(409, str(exc)) from None
    return _attachment(text, "application/geo+json", f"{plan_id}.geojson")


@router.get("/{plan_id}/export.kml", summary="The plan as KML")
async def export_kml(plan_id: str, request: Request) -> Response:
    plan = plan_json(_plan(request, plan_id))
    try:
        text = plan_kml(plan, name=f"coverage plan {plan_id}")
    except ExportError as exc:
        raise HTTPException(409, str(exc)) from None
    return _attachment(text, "application/vnd.google-earth.kml+xml", f"{plan_id}.kml")


@router.get("/{plan_id}/export.plan", summary="The plan as a QGroundControl .plan file")
async def export_qgc(plan_id: str, request: Request) -> Response:
    plan = plan_json(_plan(request, plan_id))
    try:
        text = json.dumps(plan_qgc(plan), indent=2)
    except ExportError as exc:
        raise HTTPException(409, str(exc)) from None
    return _attachment(text, "application/json", f"{plan_id}.plan")
