"""``/api/vehicles``: state, mission start / change, commands. Each waits for the vehicle's ack.

A mission version or command that is not acknowledged within ``ack_timeout_s`` answers 504 and
stays queued until its lifetime ends; ``DELETE`` on its endpoint cancels it.
"""

from __future__ import annotations

import uuid
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from starlette.concurrency import run_in_threadpool

from ground_web.api.deps import Operator, hub_of, settings_of, store_of
from ground_web.api.routes_plans import check_ceiling, make_plan, plan_json
from ground_web.api.schemas import (
    LINK_ERRORS,
    AlertOut,
    CommandRequest,
    CommandResult,
    EndedRequest,
    MissionChange,
    MissionResult,
    MissionStart,
    VehicleCreate,
    VehicleOut,
    VehicleRegistered,
)
from ground_web.hub import Hub
from ground_web.link import (
    AckTimeoutError,
    HubError,
    RefusedError,
    UnknownRequestError,
    UnknownVehicleError,
    VehicleOfflineError,
)
from ground_web.planning import DEFAULT_ALTITUDE_M, MissionOptions, mission_from_plan
from ground_web.remainder_plan import remainder_params
from ground_web.store import PlanRecord
from shared.messages import (
    Command,
    Mission,
    MissionLimits,
)

router = APIRouter(
    prefix="/api/vehicles", tags=["vehicles"], dependencies=[Operator], responses=LINK_ERRORS
)


def hub_http_error(exc: HubError) -> HTTPException:
    """Map hub failures to the documented status codes."""
    if isinstance(exc, UnknownVehicleError | UnknownRequestError):
        return HTTPException(404, str(exc))
    if isinstance(exc, VehicleOfflineError):
        return HTTPException(503, str(exc))
    if isinstance(exc, AckTimeoutError):
        return HTTPException(504, str(exc))
    return HTTPException(409, str(exc))


def _hub_with(request: Request, vehicle_id: str) -> Hub:
    """The hub, once it is known to hold ``vehicle_id`` (404 if no such vehicle is registered)."""
    hub = hub_of(request)
    if vehicle_id not in hub.vehicle_ids():
        raise HTTPException(404, f"no vehicle {vehicle_id!r} is registered")
    return hub


@router.get("", summary="All vehicles with their latest telemetry", response_model=list[VehicleOut])
async def list_vehicles(request: Request) -> list[dict[str, Any]]:
    hub = hub_of(request)
    return [hub.vehicle_view(v) for v in hub.vehicle_ids()]


@router.post(
    "",
    status_code=201,
    summary="Register a vehicle; its link token is shown once",
    response_model=VehicleRegistered,
)
async def register_vehicle(body: VehicleCreate, request: Request) -> dict[str, Any]:
    hub = hub_of(request)
    if body.id in hub.vehicle_ids():
        raise HTTPException(
            409,
            f"vehicle {body.id!r} is already registered; give it a new token with "
            f"POST /api/vehicles/{body.id}/token",
        )
    token = hub.register_vehicle(body.id, body.token)
    return {"id": body.id, "token": token}


@router.post(
    "/{vehicle_id}/token",
    status_code=201,
    summary="Rotate a vehicle's link token: a new one is shown once, the old one stops working "
    "and the open link is closed",
    response_model=VehicleRegistered,
)
async def rotate_token(vehicle_id: str, request: Request) -> dict[str, Any]:
    try:
        token = hub_of(request).rotate_token(vehicle_id)
    except UnknownVehicleError as exc:
        raise HTTPException(404, str(exc)) from None
    return {"id": vehicle_id, "token": token}


@router.delete(
    "/{vehicle_id}/token",
    status_code=204,
    summary="Revoke a vehicle's link token: no token works until a new one is rotated in; "
    "the open link is closed",
)
async def revoke_token(vehicle_id: str, request: Request) -> Response:
    try:
        hub_of(request).revoke_token(vehicle_id)
    except UnknownVehicleError as exc:
        raise HTTPException(404, str(exc)) from None
    return Response(status_code=204)


@router.get("/{vehicle_id}", summary="One vehicle", response_model=VehicleOut)
async def get_vehicle(vehicle_id: str, request: Request) -> dict[str, Any]:
    try:
        return hub_of(request).vehicle_view(vehicle_id)
    except UnknownVehicleError as exc:
        raise HTTPException(404, str(exc)) from None


def _mission_body(plan: PlanRecord, options: MissionOptions) -> Mission:
    try:
        return mission_from_plan(plan.result, plan.params, plan.fence, options)
    except ValueError as exc:
        raise HTTPException(409, f"plan {plan.id!r} cannot be sent as a mission: {exc}") from None


def _base_home(plan: PlanRecord) -> dict[str, float] | None:
    """The home a plan's sorties take off from and land at: as its energy prediction had it,
    else its start (a plan stored before sorties existed), else None."""
    energy = plan.result.get("energy")
    if isinstance(energy, dict) and isinstance(energy.get("home"), dict):
        return dict(energy["home"])
    start = plan.params.get("start")
    return dict(start) if isinstance(start, dict) else None


def _check_plan_ceiling(request: Request, plan: PlanRecord) -> None:
    altitude_m = float(plan.params.get("altitude_m", DEFAULT_ALTITUDE_M))
    check_ceiling(request, altitude_m, f"plan {plan.id!r} altitude_m")


def _plan_to_fly(request: Request, plan_id: str) -> PlanRecord:
    """The stored plan ``plan_id`` of a request (422 if there is none), within the ceiling."""
    plan = store_of(request).get_plan(plan_id)
    if plan is None:
        raise HTTPException(422, f"plan_id: no plan with id {plan_id!r}")
    _check_plan_ceiling(request, plan)
    return plan


def _require_online(hub: Hub, vehicle_id: str) -> None:
    try:
        hub.require_online(vehicle_id)
    except HubError as exc:
        raise hub_http_error(exc) from None


async def _deliver(hub: Hub, vehicle_id: str, mission: Mission, plan: PlanRecord) -> dict[str, Any]:
    try:
        ack, flight_id = await hub.deliver_mission(vehicle_id, mission, plan.id, plan_json(plan))
    except RefusedError as exc:
        raise HTTPException(409, str(exc)) from None
    except HubError as exc:
        raise hub_http_error(exc) from None
    return {
        "mission_id": mission.mission_id,
        "version": mission.version,
        "flight_id": flight_id,
        "plan_id": plan.id,
        "ack": ack.model_dump(mode="json"),
    }


@router.post(
    "/{vehicle_id}/mission",
    summary="Start a mission: returns after the vehicle's ack",
    response_model=MissionResult,
)
async def start_mission(vehicle_id: str, body: MissionStart, request: Request) -> dict[str, Any]:
    hub = _hub_with(request, vehicle_id)
    plan = _plan_to_fly(request, body.plan_id)
    _require_online(hub, vehicle_id)
    options = MissionOptions(
        mission_id="m-" + uuid.uuid4().hex[:16],
        version=1,
        tracker=body.tracker,
        start_behaviour=body.start_behaviour,
        end_behaviour=body.end_behaviour,
        fence_margin_m=body.fence_margin_m,
    )
    mission = _mission_body(plan, options)
    return await _deliver(hub, vehicle_id, mission, plan)


@router.put(
    "/{vehicle_id}/mission",
    summary="Change the mission in flight: a new plan, or new parameters re-planned from the "
    "vehicle's position",
    response_model=MissionResult,
)
async def change_mission(vehicle_id: str, body: MissionChange, request: Request) -> dict[str, Any]:
    hub = _hub_with(request, vehicle_id)
    store = store_of(request)
    _require_online(hub, vehicle_id)
    current = hub.current_mission(vehicle_id)
    following = hub.next_version(vehicle_id)
    if current is None or following is None:
        raise HTTPException(
            409, f"vehicle {vehicle_id!r} flies no mission; start one with POST first"
        )
    mission_id, version, flight_id = following
    if body.plan_id is not None:
        plan = _plan_to_fly(request, body.plan_id)
    else:
        base = store.get_plan(current.plan_id)
        if base is None:
            raise HTTPException(409, f"the current plan {current.plan_id!r} is gone")
        _check_plan_ceiling(request, base)  # before a re-planned copy is stored
        telemetry = hub.latest_telemetry(vehicle_id)
        if telemetry is None:
            raise HTTPException(
                409, f"vehicle {vehicle_id!r} has sent no position yet; cannot re-plan from it"
            )
        changes = body.model_dump(exclude_none=True, exclude={"plan_id"}, mode="json")
        hub.flush_telemetry()  # what was flown up to now is in the store
        params = await run_in_threadpool(
            remainder_params, store, base, changes, flight_id, telemetry
        )
        # The sorties of what is left land where those of the mission's plan did.
        home = _base_home(base)
        if home is not None:
            params["home"] = home
        energy = settings_of(request).flight_energy()
        plan = await run_in_threadpool(make_plan, store, base.fence_id, base.fence, params, energy)
    previous = current.body
    options = MissionOptions.carried_over(previous, mission_id=mission_id, version=version)
    mission = _mission_body(plan, options)
    return await _deliver(hub, vehicle_id, mission, plan)


@router.post(
    "/{vehicle_id}/commands",
    summary="Send a command: returns after the vehicle's ack",
    response_model=CommandResult,
)
async def send_command(vehicle_id: str, body: CommandRequest, request: Request) -> dict[str, Any]:
    hub = _hub_with(request, vehicle_id)
    limits = None
    if body.v_max_m_s is not None and body.a_max_m_s2 is not None:
        limits = MissionLimits(v_max_m_s=body.v_max_m_s, a_max_m_s2=body.a_max_m_s2)
    command = Command(command_id="c-" + uuid.uuid4().hex[:16], kind=body.kind, limits=limits)
    try:
        ack = await hub.send_command(vehicle_id, command)
    except HubError as exc:
        raise hub_http_error(exc) from None
    return {"command_id": command.command_id, "kind": body.kind, "ack": ack.model_dump(mode="json")}


@router.delete(
    "/{vehicle_id}/mission",
    summary="Cancel the mission version still waiting for the vehicle's ack",
    response_model=EndedRequest,
)
async def cancel_mission(vehicle_id: str, request: Request) -> dict[str, Any]:
    """No further copy is sent. 409 if no version is waiting (an acknowledged mission is stopped
    with an abort command, not cancelled)."""
    try:
        return hub_of(request).cancel_mission(vehicle_id)
    except HubError as exc:
        raise hub_http_error(exc) from None


@router.delete(
    "/{vehicle_id}/commands/{command_id}",
    summary="Cancel a command still waiting for the vehicle's ack",
    response_model=EndedRequest,
)
async def cancel_command(vehicle_id: str, command_id: str, request: Request) -> dict[str, Any]:
    """No further copy is sent. 404 for an id never queued, 409 for one that already ended."""
    try:
        return hub_of(request).cancel_command(vehicle_id, command_id)
    except HubError as exc:
        raise hub_http_error(exc) from None


@router.post(
    "/{vehicle_id}/alerts/{alert_id}/ack",
    summary="Acknowledge an alert (alert_id 'all': every one not yet acknowledged)",
    response_model=list[AlertOut],
)
async def acknowledge_alert(
    vehicle_id: str, alert_id: str, request: Request
) -> list[dict[str, Any]]:
    """Returns the alerts acknowledged now (empty if they were already). An active condition
    stays listed, as acknowledged, until it clears. 404 for an alert id the vehicle never had."""
    try:
        return hub_of(request).acknowledge_alert(vehicle_id, alert_id)
    except HubError as exc:
        raise hub_http_error(exc) from None
