"""Request bodies of the REST API (validated strictly; unknown fields are refused)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, model_validator
from pydantic_core import to_jsonable_python

from ground_web.coverage import CoverageMode
from ground_web.planning import (
    DEFAULT_A_MAX_M_S2,
    DEFAULT_ALTITUDE_M,
    DEFAULT_FENCE_MARGIN_M,
    DEFAULT_FLIGHT_STYLE,
    DEFAULT_V_MAX_M_S,
)
from shared.messages import (
    CommandKind,
    EndBehaviour,
    FlightStyle,
    StartBehaviour,
    TrackerChoice,
)

__all__ = [
    "CAMERA_ERRORS",
    "ERRORS",
    "LINK_ERRORS",
    "UPLOAD_ERRORS",
    "AckOut",
    "AlertOut",
    "CameraPlanIn",
    "CommandRequest",
    "CommandResult",
    "EndedRequest",
    "ErrorDetail",
    "FenceOut",
    "FenceSummary",
    "FlightOut",
    "FlightSummary",
    "FlightVersion",
    "LatLonIn",
    "MissionChange",
    "MissionRef",
    "MissionResult",
    "MissionStart",
    "PlanCreate",
    "QueuedRequest",
    "VehicleCreate",
    "VehicleOut",
    "VehicleRegistered",
    "plan_defaults",
]

Finite = Field(allow_inf_nan=False)
Identifier = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9][A-Za-z0-9._:@-]{0,127}$")]
WidthM = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1000.0)]
BearingDeg = Annotated[float, Field(allow_inf_nan=False, ge=-360.0, le=360.0)]
MarginM = Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=1000.0)]
SpeedMS = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=30.0)]
AccelMS2 = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=20.0)]
AltitudeM = Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1000.0)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class LatLonIn(_Strict):
    lat: Annotated[float, Field(allow_inf_nan=False, ge=-90.0, le=90.0)]
    lon: Annotated[float, Field(allow_inf_nan=False, ge=-180.0, le=180.0)]


class CameraPlanIn(_Strict):
    """A survey camera to plan with: it sets the working width, the height and a speed cap."""

    name: Identifier = Field(description="a preset or one of GET /api/cameras")
    altitude_m: AltitudeM | None = Field(default=None, description="height to fly at")
    gsd_cm: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=1000.0)] | None = Field(
        default=None, description="or the ground sampling distance to fly at, cm per pixel"
    )
    front_overlap: Annotated[float, Field(allow_inf_nan=False, ge=0.0, lt=1.0)] = 0.75
    side_overlap: Annotated[float, Field(allow_inf_nan=False, ge=0.0, lt=1.0)] = 0.65
    exposure_s: Annotated[float, Field(allow_inf_nan=False, gt=0.0, le=10.0)] | None = None

    @model_validator(mode="after")
    def _one_height(self) -> CameraPlanIn:
        if (self.altitude_m is None) == (self.gsd_cm is None):
            raise ValueError("give the camera's altitude_m or its gsd_cm, one of them")
        return self


class PlanCreate(_Strict):
    """``POST /api/plans``: plan a coverage path over a stored fence.

    Give ``width_m``, or a ``camera`` whose survey sets the width, the altitude and a speed cap.
    """

    fence_id: Identifier
    width_m: WidthM | None = None
    bearing_deg: BearingDeg | Literal["auto"] | None = Field(
        default="auto", description="line direction, degrees clockwise from north, or 'auto'"
    )
    margin_m: MarginM = 0.0
    v_max_m_s: SpeedMS = DEFAULT_V_MAX_M_S
    a_max_m_s2: AccelMS2 = DEFAULT_A_MAX_M_S2
    altitude_m: AltitudeM = DEFAULT_ALTITUDE_M
    mode: CoverageMode = "default"
    headland_passes: Annotated[int, Field(strict=True, ge=0, le=20)] = Field(
        default=0, description="laps along the fence and around holes, flown before the lines"
    )
    start: LatLonIn | None = Field(
        default=None, description="start position; default: the vehicle's position, if known"
    )
    home: LatLonIn | None = Field(
        default=None, description="where battery sorties take off and land; default: the start"
    )
    vehicle_id: Identifier | None = None
    camera: CameraPlanIn | None = None
    flight_style: FlightStyle = Field(
        default=DEFAULT_FLIGHT_STYLE,
        description="'stop-free' (the default) flies each line at cruise speed and turns at speed"
        " beyond the line ends, inside the turn area; 'rest-to-rest' stops at every turning point",
    )
    turn_margin_m: MarginM = Field(
        default=0.0,
        description="stop-free: how far beyond the fence the turns may reach (holes excluded)",
    )

    @model_validator(mode="after")
    def _width_or_camera(self) -> PlanCreate:
        if (self.width_m is None) == (self.camera is None):
            raise ValueError("give width_m or a camera (its survey sets the width), one of them")
        if self.camera is not None and "altitude_m" in self.model_fields_set:
            raise ValueError("with a camera, its altitude_m or gsd_cm sets the height")
        return self


def plan_defaults() -> dict[str, Any]:
    """What a :class:`PlanCreate` takes for each parameter left out that has a value of its own.

    The page fills its plan form with these (``GET /api/config``), so a plan made there with
    the fields untouched is the plan the API makes without them. Parameters whose default is
    none (``width_m``, ``start``, ``camera``, ...) are not listed.

    Examples
    --------
    >>> defaults = plan_defaults()
    >>> defaults["v_max_m_s"], defaults["a_max_m_s2"], defaults["altitude_m"]
    (8.0, 3.0, 20.0)
    >>> "width_m" in defaults
    False
    """
    fields = PlanCreate.model_fields.items()
    defaults = {name: field.default for name, field in fields if not field.is_required()}
    # JSON values (a flight style as its text), as the page receives them.
    return {name: to_jsonable_python(v) for name, v in defaults.items() if v is not None}


class MissionStart(_Strict):
    """``POST /api/vehicles/{id}/mission``: fly a stored plan as a new mission."""

    plan_id: Identifier
    start_behaviour: StartBehaviour = StartBehaviour.WAIT_FOR_PILOT
    end_behaviour: EndBehaviour = EndBehaviour.HOLD
    tracker: TrackerChoice = TrackerChoice.IMPROVED
    fence_margin_m: MarginM = Field(
        default=DEFAULT_FENCE_MARGIN_M,
        description="how far outside the fence the geofence guard allows references",
    )


class MissionChange(_Strict):
    """``PUT /api/vehicles/{id}/mission``: a new plan, or new parameters re-planned in flight."""

    plan_id: Identifier | None = None
    width_m: WidthM | None = None
    bearing_deg: BearingDeg | Literal["auto"] | None = None
    margin_m: MarginM | None = None
    v_max_m_s: SpeedMS | None = None
    a_max_m_s2: AccelMS2 | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> MissionChange:
        params = [
            self.width_m,
            self.bearing_deg,
            self.margin_m,
            self.v_max_m_s,
            self.a_max_m_s2,
        ]
        changed = [p for p in params if p is not None]
        if self.plan_id is not None and changed:
            raise ValueError("give either plan_id or new parameters, not both")
        if self.plan_id is None and not changed:
            raise ValueError(
                "nothing to change: give plan_id, or at least one of width_m, bearing_deg, "
                "margin_m, v_max_m_s, a_max_m_s2"
            )
        return self


class CommandRequest(_Strict):
    """``POST /api/vehicles/{id}/commands``."""

    kind: CommandKind
    v_max_m_s: SpeedMS | None = None
    a_max_m_s2: AccelMS2 | None = None

    @model_validator(mode="after")
    def _limits_only_for_change(self) -> CommandRequest:
        has_limits = self.v_max_m_s is not None or self.a_max_m_s2 is not None
        if self.kind == "change_limits" and (self.v_max_m_s is None or self.a_max_m_s2 is None):
            raise ValueError("change_limits needs both v_max_m_s and a_max_m_s2")
        if self.kind != "change_limits" and has_limits:
            raise ValueError(f"a {self.kind} command takes no limits")
        return self


class VehicleCreate(_Strict):
    """``POST /api/vehicles``: register a vehicle; a link token is generated if none is given."""

    id: Identifier
    token: Annotated[str, StringConstraints(min_length=16, max_length=512)] | None = None


class ErrorDetail(BaseModel):
    """Every 4xx / 5xx answer: a message a person can act on."""

    detail: str


def _errors(*codes: int) -> dict[int | str, dict[str, object]]:
    text = {
        400: "malformed request",
        401: "missing or wrong operator token",
        404: "no such resource",
        409: "refused by the vehicle, or not possible in its current state",
        413: "request body too large",
        415: "unsupported media type",
        422: "invalid input (the message names the field)",
        503: "the vehicle is offline",
        504: "the vehicle did not acknowledge in time",
    }
    return {code: {"model": ErrorDetail, "description": text[code]} for code in codes}


ERRORS = _errors(400, 401, 404, 413, 422)
"""Error answers every authenticated route may give."""
UPLOAD_ERRORS = _errors(400, 401, 404, 413, 415, 422)
"""Error answers of the fence routes."""
LINK_ERRORS = _errors(400, 401, 404, 409, 413, 422, 503, 504)
"""Error answers of the routes that wait for the vehicle."""
CAMERA_ERRORS = ERRORS | {409: {"model": ErrorDetail, "description": "a preset cannot change"}}
"""Error answers of the camera routes."""


# -- answers ----------------------------------------------------------------------------------


class FenceSummary(BaseModel):
    """A stored fence, as listed."""

    id: str
    name: str | None
    area_ha: float
    vertices: int
    holes: int
    warnings: list[str]
    source_format: str
    created_at: str


class FenceOut(FenceSummary):
    """A stored fence with its geometry (a GeoJSON Feature, RFC 7946 winding)."""

    geometry: dict[str, Any]


class MissionRef(BaseModel):
    id: str
    version: int
    plan_id: str
    acked: bool


class QueuedRequest(BaseModel):
    """A mission version or command sent to the vehicle and not acknowledged yet."""

    kind: Literal["mission", "command"]
    id: str = Field(description="mission_id or command_id")
    version: int | None = Field(description="the mission version (None for a command)")
    command: str | None = Field(description="the command kind (None for a mission)")
    state: Literal["pending", "waiting"] = Field(
        description="waiting: the vehicle answered that it is not ready yet (no home position);"
        " it is sent again while its lifetime lasts"
    )
    issued_at_s: float
    expires_at_s: float = Field(description="withdrawn at this unix time unless acknowledged")
    copies_sent: int
    note: str | None = Field(description="the vehicle's answer while waiting")


class EndedRequest(BaseModel):
    """A request that ended without an ack: its lifetime ended, cancelled or superseded."""

    kind: Literal["mission", "command"]
    id: str
    version: int | None
    command: str | None
    state: Literal["withdrawn", "cancelled", "superseded"]
    reason: str
    at_s: float


class AlertOut(BaseModel):
    """An alert that demands the operator's attention (see ``ground_web/alerts.py``)."""

    id: str = Field(description="unique per vehicle")
    vehicle_id: str
    flight_id: str | None
    code: str = Field(description="the check or event code, e.g. low_battery, failsafe.link")
    level: Literal["warning", "critical"]
    source: Literal["station", "vehicle"] = Field(
        description="station: its own checks and warnings; vehicle: the daemon's events"
    )
    text: str
    raised_s: float
    count: int = Field(description="how many times an event alert was raised before its ack")
    cleared_s: float | None = Field(description="when its condition ended (events: at once)")
    acked_s: float | None = Field(description="when the operator acknowledged it")
    state: Literal["active", "acknowledged", "cleared", "closed"] = Field(
        description="shown until both acknowledged and cleared (closed)"
    )


class VehicleOut(BaseModel):
    """A vehicle: link state, its last telemetry body and the mission it should fly."""

    id: str
    connected: bool
    stale: bool = Field(description="connected, but silent for longer than link_stale_s")
    last_seen_s: float | None
    telemetry: dict[str, Any] | None
    mission: MissionRef | None
    flight_id: str | None
    queue: list[QueuedRequest] = Field(description="what is still being offered, in order")
    withdrawn: list[EndedRequest] = Field(description="recent requests that ended unacknowledged")
    alerts: list[AlertOut] = Field(
        default_factory=list, description="alerts to show: critical first, then newest first"
    )


class VehicleRegistered(BaseModel):
    id: str
    token: str = Field(description="the vehicle's link token; shown only in this answer")


class AckOut(BaseModel):
    of_type: Literal["mission", "command"]
    ref_id: str
    version: int | None
    result: Literal["accepted", "duplicate", "refused", "error"]
    error: str | None


class MissionResult(BaseModel):
    """The vehicle acknowledged this mission version."""

    mission_id: str
    version: int
    flight_id: str
    plan_id: str
    ack: AckOut


class CommandResult(BaseModel):
    """The vehicle acknowledged this command."""

    command_id: str
    kind: CommandKind
    ack: AckOut


class FlightVersion(BaseModel):
    version: int
    plan_id: str
    sent_at: str | None
    ack_result: str | None
    ack_error: str | None


class FlightSummary(BaseModel):
    id: str
    vehicle_id: str
    mission_id: str
    versions: list[FlightVersion]
    started_at: str | None
    ended_at: str | None
    end_reason: str | None


class FlightOut(FlightSummary):
    """Planned vs flown, statistics and the vehicle's events."""

    planned_path: dict[str, Any]
    flown_track: dict[str, Any]
    fence: dict[str, Any] | None = Field(
        default=None, description="the field flown (GeoJSON Polygon of the last version's plan)"
    )
    stats: dict[str, float | int | None]
    events: list[dict[str, Any]]
    alerts: list[AlertOut] = Field(
        default_factory=list, description="every alert raised during the flight, oldest first"
    )
    captures: dict[str, Any] | None = Field(
        default=None,
        description=(
            "the photos of a flight flown from a camera plan (null otherwise): planned and taken"
            " counts, the planned indices missing, the minimum front and side overlap achieved"
            " (fractions) against the requested, the shortfalls (more than 2 percentage points"
            " below the requested, with where), the largest distance of a capture from its"
            " planned point, and the captures' footprints (GeoJSON FeatureCollection)"
        ),
    )
