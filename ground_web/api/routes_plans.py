"""``/api/plans``: coverage plans over stored fences, and their exports."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
import uuid
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Annotated, Any

from fastapi import APIRouter, FastAPI, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from ground_web.api.deps import Operator, hub_of, iso_utc, not_found, settings_of, store_of
from ground_web.api.routes_cameras import cameras_of
from ground_web.api.schemas import ERRORS, PlanCreate
from ground_web.camera_plan import camera_request, camera_spec
from ground_web.coverage import CoverageError
from ground_web.energy_plan import FlightEnergy
from ground_web.exports import ExportError, plan_geojson, plan_kml, plan_qgc
from ground_web.fences import FenceError
from ground_web.flown_cover import CoveredRun
from ground_web.link import UnknownVehicleError
from ground_web.plan_pool import PlanCpuLimitError, PlanPool
from ground_web.planning import DEFAULT_ALTITUDE_M, PlanRequest, plan_result_json
from ground_web.settings import GroundSettings
from ground_web.store import PlanRecord, Store
from shared.geo import GeoError, GeoPoint
from shared.messages import FlightStyle

log = logging.getLogger(__name__)
_PLAN_ERRORS = (CoverageError, FenceError, GeoError, ValueError)


def plan_json(record: PlanRecord) -> dict[str, Any]:
    """The JSON of ``GET /api/plans/{id}``."""
    return {
        "id": record.id,
        "fence_id": record.fence_id,
        # The flown runs a plan of what is left was made from stay in the store; the plan's
        # "covered" area shows them.
        "params": {k: v for k, v in record.params.items() if k != "covered"},
        **record.result,
        "fence": record.fence,
        "created_at": iso_utc(record.created_s),
    }


def check_ceiling(request: Request, altitude_m: float, where: str) -> None:
    """422 if ``altitude_m`` is above the station's ceiling; ``where`` names the value."""
    ceiling_m = settings_of(request).ceiling_m
    if not altitude_m <= ceiling_m:
        raise HTTPException(
            422,
            f"{where}: {altitude_m:g} m is above the station's ceiling of {ceiling_m:g} m above"
            " home (FIELD_GROUND_CEILING_M)",
        )


def _geo_point(value: dict[str, Any] | None) -> GeoPoint | None:
    return GeoPoint(float(value["lat"]), float(value["lon"])) if value else None


def _plan_request(params: dict[str, Any], energy: FlightEnergy | None) -> PlanRequest:
    bearing = params.get("bearing_deg")
    return PlanRequest(
        width_m=float(params["width_m"]),
        bearing_deg=None if bearing in (None, "auto") else float(bearing),
        auto=bearing in (None, "auto"),
        margin_m=float(params.get("margin_m", 0.0)),
        mode=params.get("mode", "default"),
        headland_passes=int(params.get("headland_passes", 0)),
        start=_geo_point(params.get("start")),
        v_max_m_s=float(params.get("v_max_m_s", 8.0)),
        a_max_m_s2=float(params.get("a_max_m_s2", 3.0)),
        covered=tuple(CoveredRun.from_json(run) for run in params.get("covered", ())),
        altitude_m=float(params.get("altitude_m", DEFAULT_ALTITUDE_M)),
        energy=energy,
        home=_geo_point(params.get("home")),
        camera=camera_request(params["camera"]) if params.get("camera") else None,
        flight_style=FlightStyle(params.get("flight_style", FlightStyle.REST_TO_REST.value)),
        turn_margin_m=float(params.get("turn_margin_m", 0.0)),
    )


def _camera_params(request: Request, params: dict[str, Any]) -> dict[str, Any]:
    """Width and altitude from the request's camera, which is stored whole with the plan (so
    that a re-plan in flight still has it if the camera is removed later). The speed the camera
    allows is the plan's (:func:`ground_web.planning.plan_camera_fence`); :func:`_store_plan`
    keeps it in the parameters."""
    asked = dict(params["camera"])
    camera = cameras_of(request).get(asked["name"])
    if camera is None:
        raise HTTPException(422, f"camera.name: no camera named {asked['name']!r}")
    stored = {**asked, "spec": camera_spec(camera)}
    try:
        figures = camera_request(stored).survey()
    except ValueError as exc:
        raise HTTPException(422, f"camera: {exc}") from None
    return {
        "camera": stored,
        "width_m": figures.line_spacing_m,
        "altitude_m": figures.altitude_m,
    }


def _unplannable(fence_id: str, exc: Exception) -> HTTPException:
    return HTTPException(422, f"cannot plan fence {fence_id!r}: {exc}")


def _store_plan(
    store: Store,
    fence_id: str,
    fence_geojson: dict[str, Any],
    params: dict[str, Any],
    result: dict[str, Any],
) -> PlanRecord:
    camera = result.get("camera")
    if camera is not None:
        # The speed the camera can take every photo at is the one the mission flies.
        params = {**params, "v_max_m_s": camera["flight_v_max_m_s"]}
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


def make_plan(
    store: Store,
    fence_id: str,
    fence_geojson: dict[str, Any],
    params: dict[str, Any],
    energy: FlightEnergy | None,
) -> PlanRecord:
    """Plan over a fence (GeoJSON Feature) with API parameters in this thread; store the plan.

    ``params`` holds the :class:`PlanCreate` fields; ``start`` and ``home`` are ``{lat, lon}``
    or None. ``energy`` (the station's, :meth:`GroundSettings.flight_energy`) splits the plan
    into battery sorties. Raises HTTPException(422) when the fence cannot be covered with these
    parameters.
    """
    try:
        result = plan_result_json(fence_geojson, _plan_request(params, energy))
    except _PLAN_ERRORS as exc:
        raise _unplannable(fence_id, exc) from None
    return _store_plan(store, fence_id, fence_geojson, params, result)


async def _client_gone(request: Request) -> None:
    # The body has been read: the next message is the disconnect (or nothing, until we answer).
    while (await request.receive())["type"] != "http.disconnect":
        pass


async def make_plan_in_pool(
    request: Request, fence_id: str, fence_geojson: dict[str, Any], params: dict[str, Any]
) -> PlanRecord | None:
    """:func:`make_plan` in the planning pool; None (nothing stored) if the client went away.

    Raises HTTPException(422) for a fence that cannot be planned or that exceeds the
    CPU-time limit.
    """
    pool: PlanPool = request.app.state.plan_pool
    try:
        plan_request = _plan_request(params, settings_of(request).flight_energy())
    except _PLAN_ERRORS as exc:
        raise _unplannable(fence_id, exc) from None
    planning = asyncio.ensure_future(pool.run(plan_result_json, fence_geojson, plan_request))
    watching = asyncio.ensure_future(_client_gone(request))
    try:
        await asyncio.wait({planning, watching}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in (planning, watching):
            if not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
    if not planning.done() or planning.cancelled():
        log.info("plan over fence %r abandoned by the client; its worker was stopped", fence_id)
        return None
    try:
        result = planning.result()
    except PlanCpuLimitError as exc:
        raise _unplannable(
            fence_id,
            ValueError(
                f"{exc} (FIELD_GROUND_PLAN_CPU_LIMIT_S); simplify the fence or use a wider width"
            ),
        ) from None
    except _PLAN_ERRORS as exc:
        raise _unplannable(fence_id, exc) from None
    # A large plan is megabytes of JSON to write.
    return await run_in_threadpool(
        _store_plan, store_of(request), fence_id, fence_geojson, params, result
    )


@asynccontextmanager
async def plan_pool_lifespan(app: FastAPI) -> AsyncIterator[None]:
    """Run the planning workers for the app's lifetime; none is left behind."""
    settings: GroundSettings = app.state.settings
    # Workers start at the first plan: a server that never plans spends nothing on them.
    pool = PlanPool(settings.plan_workers, settings.plan_cpu_limit_s, ("ground_web.planning",))
    app.state.plan_pool = pool
    try:
        yield
    finally:
        await asyncio.to_thread(pool.close)


router = APIRouter(
    prefix="/api/plans",
    tags=["plans"],
    dependencies=[Operator],
    responses=ERRORS,
    lifespan=plan_pool_lifespan,
)


@router.post("", status_code=201, summary="Plan a coverage path over a fence")
async def create_plan(body: PlanCreate, request: Request) -> Any:
    store = store_of(request)
    fence = store.get_fence(body.fence_id)
    if fence is None:
        raise HTTPException(422, f"fence_id: no fence with id {body.fence_id!r}")
    params = body.model_dump(mode="json")
    if body.camera is not None:
        params.update(_camera_params(request, params))
    check_ceiling(request, float(params["altitude_m"]), "altitude_m")
    if body.start is None and body.vehicle_id is not None:
        try:
            telemetry = hub_of(request).latest_telemetry(body.vehicle_id)
        except UnknownVehicleError as exc:
            raise HTTPException(422, f"vehicle_id: {exc}") from None
        if telemetry is not None:
            params["start"] = {"lat": telemetry["lat"], "lon": telemetry["lon"]}
    record = await make_plan_in_pool(request, fence.id, fence.geometry, params)
    if record is None:
        # Nobody is listening; 499 (client closed request) shows in the access log.
        return Response(status_code=499)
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


def _export(
    request: Request,
    plan_id: str,
    render: Callable[[dict[str, Any]], str],
    media_type: str,
    suffix: str,
) -> Response:
    """The plan rendered as a download; 409 with the exporter's reason if it cannot be."""
    plan = plan_json(_plan(request, plan_id))
    try:
        text = render(plan)
    except ExportError as exc:
        raise HTTPException(409, str(exc)) from None
    return Response(
        text,
        media_type=media_type,
        headers={"Content-Disposition": f'attachment; filename="{plan_id}{suffix}"'},
    )


@router.get("/{plan_id}/export.geojson", summary="The plan as GeoJSON")
async def export_geojson(plan_id: str, request: Request) -> Response:
    def render(plan: dict[str, Any]) -> str:
        return json.dumps(plan_geojson(plan))

    return _export(request, plan_id, render, "application/geo+json", ".geojson")


@router.get("/{plan_id}/export.kml", summary="The plan as KML")
async def export_kml(plan_id: str, request: Request) -> Response:
    def render(plan: dict[str, Any]) -> str:
        return plan_kml(plan, name=f"coverage plan {plan_id}")

    return _export(request, plan_id, render, "application/vnd.google-earth.kml+xml", ".kml")


@router.get("/{plan_id}/export.plan", summary="The plan as a QGroundControl .plan file")
async def export_qgc(plan_id: str, request: Request) -> Response:
    def render(plan: dict[str, Any]) -> str:
        return json.dumps(plan_qgc(plan), indent=2)

    return _export(request, plan_id, render, "application/json", ".plan")
