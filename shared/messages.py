"""The wire contract between the ground station and the onboard daemon.

Every websocket text frame is one JSON :class:`Envelope`: a protocol version, a sequence number,
the sender's unix time, an optional ``ack_of`` (the ``seq`` of the envelope this one answers) and a
``body``, a tagged union on ``body.type``:

=========  ==================  ===============================================================
type       direction           meaning
=========  ==================  ===============================================================
hello      vehicle -> ground   first frame after connecting: identity, token, what it flies
welcome    ground -> vehicle   the hello was accepted (otherwise the ground closes with 4401)
mission    ground -> vehicle   turning points, altitude, limits, tracker, start / end behaviour
command    ground -> vehicle   pause, resume, abort (hold), return, land, change_limits
ack        vehicle -> ground   the result for one mission version or one command
telemetry  vehicle -> ground   position, velocity, state and mission progress
event      vehicle -> ground   something a person should know (phase changes, failsafes)
error      both                a frame could not be understood; ``ref_seq`` names it if known
=========  ==================  ===============================================================

Compatibility rules
-------------------
* ``protocol`` is the major version of this contract (:data:`PROTOCOL_VERSION`). A receiver
  refuses any other value: :func:`parse_envelope` raises :class:`MessageError` before looking at
  the body, and the receiver answers with an ``error`` body. Removing or changing the meaning of a
  field, or adding a required one, bumps the protocol.
* Adding an optional field keeps the protocol. Receivers ignore fields they do not know in the
  envelope and in informational bodies (hello, welcome, ack, telemetry, event, error). ``mission``
  and ``command`` refuse unknown fields: they make the vehicle move, and a field the vehicle would
  silently ignore could be one that changes what the operator meant.
* An unknown ``body.type`` is refused with a :class:`MessageError` naming it.

Lifetimes
---------
``mission`` and ``command`` carry ``issued_at_s`` and ``expires_at_s``: the ground station's unix
time when the operator asked for it and after which the vehicle must not act on it. Every copy of
a re-sent body carries the same two values, so all copies are judged alike. The vehicle refuses
an expired body (allowing a bounded clock skew) and one issued too long ago, whatever its expiry
says; see :mod:`onboard_daemon.core.freshness`.

Validation is strict: numbers must be finite JSON numbers (no strings, no booleans, no NaN),
latitudes and longitudes within range, versions >= 1, limits > 0, sizes bounded
(:data:`MAX_TURNING_POINTS`, :data:`MAX_MESSAGE_BYTES`, string lengths).

Examples
--------
>>> env = make_envelope(Command(command_id="c1", kind=CommandKind.PAUSE), seq=7, sent_at_s=1.0e9)
>>> parsed = parse_envelope(env.to_json())
>>> parsed.body.kind is CommandKind.PAUSE and parsed.seq == 7
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from enum import StrEnum
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StringConstraints,
    TypeAdapter,
    ValidationError,
    model_validator,
)

__all__ = [
    "CAMERA_CAPTURED",
    "CAMERA_ERROR",
    "CAMERA_NOT_ANSWERING",
    "MAX_FENCE_POINTS",
    "MAX_MESSAGE_BYTES",
    "MAX_PHOTOS",
    "MAX_TEXT_CHARS",
    "MAX_TURNING_POINTS",
    "MAX_WIND_M_S",
    "MISSION_COMPLETED",
    "PROTOCOL_VERSION",
    "SEGMENT_KINDS",
    "SORTIE_COMPLETED",
    "SORTIE_ENERGY_LOW",
    "SORTIE_RETURNING",
    "STOP_COMMANDS",
    "Ack",
    "AckOf",
    "AckResult",
    "Body",
    "Capture",
    "Command",
    "CommandKind",
    "EndBehaviour",
    "EnergyBudget",
    "Envelope",
    "ErrorMessage",
    "Event",
    "EventLevel",
    "FlightStyle",
    "Hello",
    "LatLon",
    "MessageError",
    "Mission",
    "MissionLimits",
    "Phase",
    "PhotoPoint",
    "SegmentKind",
    "StartBehaviour",
    "Telemetry",
    "TrackerChoice",
    "Welcome",
    "clip_text",
    "describe_errors",
    "envelope_json_schema",
    "make_envelope",
    "parse_envelope",
]

PROTOCOL_VERSION = 1
"""Major version of this contract; a receiver refuses envelopes with any other value."""

MAX_TURNING_POINTS = 20_000
MAX_FENCE_POINTS = 20_000
MAX_PHOTOS = 100_000
"""Most photos one mission version takes (a 500 ha survey at 2 cm/px takes about 60,000)."""
MAX_MESSAGE_BYTES = 4 * 2**20
"""Largest frame accepted; set the websocket ``max_size`` to at least this."""

_MAX_SEQ = 2**53 - 1  # exact in a JavaScript number, so the browser can show it
_MAX_VERSION = 2**31 - 1
MAX_TEXT_CHARS = 1000
"""Longest free text (event texts, ack and error messages) a message carries."""
MAX_WIND_M_S = 50.0
"""Largest wind speed ``Telemetry.wind_ned_m_s`` carries: twice a Beaufort 10 storm (25 m/s),
far above any wind a quadrotor flies in; a larger estimate is a fault, not a wind."""


def clip_text(text: str) -> str:
    """``text`` cut to :data:`MAX_TEXT_CHARS`, so that a long exception message still sends.

    Examples
    --------
    >>> len(clip_text("x" * 5000))
    1000
    """
    return text[:MAX_TEXT_CHARS]


class MessageError(ValueError):
    """A frame is not a valid envelope; the message says what and where, for a person."""


# --- field types -----------------------------------------------------------------------------

# Strict numbers: a JSON string or boolean is not a number; ints are accepted where floats are.
FiniteFloat = Annotated[float, Field(strict=True, allow_inf_nan=False)]
PositiveFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0)]
NonNegativeFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1.0)]
UnixTime = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0)]
Latitude = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-90.0, le=90.0)]
Longitude = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-180.0, le=180.0)]
Seq = Annotated[int, Field(strict=True, ge=0, le=_MAX_SEQ)]
Version = Annotated[int, Field(strict=True, ge=1, le=_MAX_VERSION)]
Count = Annotated[int, Field(strict=True, ge=0, le=10 * MAX_TURNING_POINTS)]
Identifier = Annotated[
    str,
    StringConstraints(strict=True, pattern=r"^[A-Za-z0-9][A-Za-z0-9._:@-]{0,127}$"),
]
"""Vehicle, mission and command ids: 1-128 characters, letters, digits and ``. _ : @ -``."""
ShortText = Annotated[str, StringConstraints(strict=True, max_length=128)]
Text = Annotated[str, StringConstraints(strict=True, max_length=MAX_TEXT_CHARS)]
Token = Annotated[str, StringConstraints(strict=True, min_length=1, max_length=512)]
EventCode = Annotated[str, StringConstraints(strict=True, pattern=r"^[a-z][a-z0-9_.]{0,63}$")]
StrictBool = Annotated[bool, Field(strict=True)]
Vector3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
WindComponent = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_WIND_M_S, le=MAX_WIND_M_S)
]


def _bounded_speed(value: tuple[float, float]) -> tuple[float, float]:
    speed = math.hypot(value[0], value[1])
    if speed > MAX_WIND_M_S:
        raise ValueError(f"wind speed {speed:.3g} m/s exceeds {MAX_WIND_M_S:g} m/s")
    return value


WindNE = Annotated[tuple[WindComponent, WindComponent], AfterValidator(_bounded_speed)]
"""A horizontal wind (north, east) in m/s, finite, at most :data:`MAX_WIND_M_S` in speed."""


class _Informational(BaseModel):
    model_config = ConfigDict(frozen=True, extra="ignore")


class _Actionable(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# --- enums -----------------------------------------------------------------------------------


class SegmentKind(StrEnum):
    """A coverage line (the field is inspected) or a connection between two lines."""

    LINE = "line"
    CONNECTION = "connection"


SEGMENT_KINDS = frozenset(SegmentKind)
"""The segment kinds, for membership tests on plain strings (``"line" in SEGMENT_KINDS``)."""


class FlightStyle(StrEnum):
    """How the vehicle flies the turning points.

    ``rest-to-rest`` is the paper's: it stops at every turning point. ``stop-free`` flies every
    line at cruise speed and turns between lines without stopping, beyond the line ends, in the
    turn area (fence + ``turn_margin_m``).
    """

    REST_TO_REST = "rest-to-rest"
    STOP_FREE = "stop-free"


class TrackerChoice(StrEnum):
    """Which tracking controller the daemon runs: the paper's or the improved one."""

    PAPER = "paper"
    IMPROVED = "improved"


class StartBehaviour(StrEnum):
    """Wait for the pilot's takeoff and offboard switch (the paper), or arm and take off."""

    WAIT_FOR_PILOT = "wait_for_pilot"
    ARM_AND_TAKEOFF = "arm_and_takeoff"


class EndBehaviour(StrEnum):
    """What the vehicle does after the last segment."""

    HOLD = "hold"
    LAND = "land"
    RETURN = "return"


class CommandKind(StrEnum):
    """Operator commands; ``abort`` stops the mission and holds."""

    PAUSE = "pause"
    RESUME = "resume"
    ABORT = "abort"
    RETURN = "return"
    LAND = "land"
    CHANGE_LIMITS = "change_limits"


STOP_COMMANDS = frozenset(
    {CommandKind.PAUSE, CommandKind.ABORT, CommandKind.LAND, CommandKind.RETURN}
)
"""Commands that stop or suspend what the vehicle flies: a queued one supersedes every older
queued mission and non-stop command, and is itself never superseded by a later "fly"."""


class AckOf(StrEnum):
    """What an ack answers."""

    MISSION = "mission"
    COMMAND = "command"


class AckResult(StrEnum):
    """``duplicate`` means the same mission version or command id was already accepted."""

    ACCEPTED = "accepted"
    DUPLICATE = "duplicate"
    REFUSED = "refused"
    ERROR = "error"


class EventLevel(StrEnum):
    """Severity of an :class:`Event`."""

    INFO = "info"
    WARNING = "warning"
    ERROR = "error"


class Phase(StrEnum):
    """What the vehicle's mission executor is doing; ``Telemetry.phase`` carries the value.

    ``done`` ends the flight on the ground station; so does ``idle`` after an active phase
    when the mission is not resumable (aborted before take-off).
    """

    IDLE = "idle"
    WAITING_FOR_PILOT = "waiting_for_pilot"
    ARMING = "arming"
    TAKING_OFF = "taking_off"
    TRANSIT = "transit"
    COVERAGE = "coverage"
    PAUSED = "paused"
    ENDING = "ending"
    DONE = "done"
    PILOT_CONTROL = "pilot_control"
    FAILSAFE_HOLD = "failsafe_hold"


MISSION_COMPLETED = "mission.completed"
"""``Event.code`` when the last segment was flown: the flight ends (the end action follows)."""
SORTIE_RETURNING = "sortie.returning"
"""``Event.code`` when a battery sortie ends and the vehicle flies home to land; the flight goes
on."""
SORTIE_ENERGY_LOW = "sortie.energy_low"
"""``Event.code`` (a warning) when the sortie ends early: the energy left is what the flight home
needs plus the reserve; ``sortie.returning`` follows."""
CAMERA_CAPTURED = "camera.captured"
"""``Event.code`` of a photo the camera reports taken; ``Event.capture`` says where and how."""
CAMERA_NOT_ANSWERING = "camera.not_answering"
"""``Event.code`` (an error) when the camera does not confirm a photo it was asked for: the
inspection has a gap from there on. Raised once per sortie, not per photo."""
CAMERA_ERROR = "camera.error"
"""``Event.code`` (an error) when a photo step fails on board (triggering, reading the captures,
or the executor's photo logic): reported once, and the mission flies on without it."""
SORTIE_COMPLETED = "sortie.completed"
"""``Event.code`` when the vehicle landed at the end of a battery sortie: change the battery, then
send ``resume``. The flight goes on (its sorties are one mission)."""


# --- bodies ----------------------------------------------------------------------------------


class LatLon(_Actionable):
    """A WGS84 position in degrees."""

    lat: Latitude
    lon: Longitude


class MissionLimits(_Actionable):
    """Horizontal speed and acceleration limits for the trajectories."""

    v_max_m_s: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=30.0)]
    a_max_m_s2: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=20.0)]


class EnergyBudget(_Actionable):
    """The vehicle's energy model (:class:`shared.energy.EnergyModel`) as the mission carries it."""

    usable_wh: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=100_000.0)]
    hover_w: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=1_000_000.0)]
    cruise_w: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=1_000_000.0)]
    cruise_speed_m_s: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=30.0)]
    reserve_fraction: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, lt=1.0)]


class PhotoPoint(_Actionable):
    """Where one photo is taken: ``along_m`` metres into segment ``segment`` (a line)."""

    segment: Count
    along_m: NonNegativeFloat


class Hello(_Informational):
    """Vehicle -> ground, the first frame: who it is and which mission version it holds."""

    type: Literal["hello"] = "hello"
    vehicle_id: Identifier
    token: Token
    software_version: ShortText
    mission_id: Identifier | None = None
    mission_version: Version | None = None
    state: ShortText

    @model_validator(mode="after")
    def _mission_pair(self) -> Hello:
        if (self.mission_id is None) != (self.mission_version is None):
            raise ValueError("mission_id and mission_version must be given together or not at all")
        return self


class Welcome(_Informational):
    """Ground -> vehicle: the hello was accepted."""

    type: Literal["welcome"] = "welcome"
    vehicle_id: Identifier
    server_time_s: UnixTime


class _Lifetime(_Actionable):
    """The lifetime of a request: both times are given together, and it ends after it starts."""

    issued_at_s: UnixTime | None = None
    expires_at_s: UnixTime | None = None

    @model_validator(mode="after")
    def _lifetime_pair(self) -> _Lifetime:
        if (self.issued_at_s is None) != (self.expires_at_s is None):
            raise ValueError("issued_at_s and expires_at_s must be given together or not at all")
        if (
            self.issued_at_s is not None
            and self.expires_at_s is not None
            and self.expires_at_s <= self.issued_at_s
        ):
            raise ValueError(
                f"expires_at_s {self.expires_at_s} is not after issued_at_s {self.issued_at_s}"
            )
        return self


class Mission(_Lifetime):
    """Ground -> vehicle: one version of a mission.

    ``altitude_m`` is the flight height above the vehicle's local origin (its home), in metres.
    ``fence`` is the field's outer boundary (an open or closed ring) for the geofence guard: the
    vehicle is held if it strays more than ``fence_margin_m`` (plus the daemon's tolerance)
    outside it during coverage. Holes are not guarded; the path already avoids them.

    ``flight_style`` says how the points are flown (:class:`FlightStyle`). A stop-free flight
    turns beyond the line ends; ``turn_margin_m`` is how far beyond the fence it may, and the
    geofence guard then allows the larger of the two margins. ``point_speeds_m_s`` (empty, or
    one per turning point) is the speed a stop-free flight passes each point at, where the
    ground station slowed turns to fit them in (cruise where it is higher; 0: it stops there).

    Battery sorties: ``sortie_starts`` are the segment indices where the second, third...
    sortie begins. The vehicle flies up to the next one, returns to ``home`` (its take-off point
    when ``home`` is None), lands and waits for ``resume`` after a battery change. With
    ``energy`` it also ends a sortie early when the battery's remaining energy falls to what the
    flight home needs plus the reserve. Without either, the mission is one sortie, as before.
    """

    type: Literal["mission"] = "mission"
    mission_id: Identifier
    version: Version
    turning_points: Annotated[
        tuple[LatLon, ...], Field(min_length=2, max_length=MAX_TURNING_POINTS)
    ]
    segment_kinds: Annotated[tuple[SegmentKind, ...], Field(max_length=MAX_TURNING_POINTS - 1)]
    altitude_m: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0.0, le=1000.0)]
    limits: MissionLimits
    tracker: TrackerChoice = TrackerChoice.IMPROVED
    start_behaviour: StartBehaviour = StartBehaviour.WAIT_FOR_PILOT
    end_behaviour: EndBehaviour = EndBehaviour.HOLD
    fence: (
        Annotated[tuple[LatLon, ...], Field(min_length=3, max_length=MAX_FENCE_POINTS)] | None
    ) = None
    fence_margin_m: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1000.0)] = (
        0.0
    )
    flight_style: FlightStyle = FlightStyle.REST_TO_REST
    turn_margin_m: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.0, le=1000.0)] = (
        0.0
    )
    point_speeds_m_s: Annotated[
        tuple[Annotated[float, Field(allow_inf_nan=False, ge=0.0, le=100.0)], ...],
        Field(max_length=MAX_TURNING_POINTS),
    ] = ()
    home: LatLon | None = None
    energy: EnergyBudget | None = None
    sortie_starts: Annotated[tuple[Count, ...], Field(max_length=MAX_TURNING_POINTS)] = ()
    photos: Annotated[tuple[PhotoPoint, ...], Field(max_length=MAX_PHOTOS)] = ()

    @model_validator(mode="after")
    def _kinds_match_points(self) -> Mission:
        expected = len(self.turning_points) - 1
        if len(self.segment_kinds) != expected:
            raise ValueError(
                f"segment_kinds has {len(self.segment_kinds)} entries but"
                f" {len(self.turning_points)} turning points need {expected}"
            )
        return self

    @model_validator(mode="after")
    def _one_speed_per_point(self) -> Mission:
        speeds, points = len(self.point_speeds_m_s), len(self.turning_points)
        if speeds not in (0, points):
            raise ValueError(
                f"point_speeds_m_s has {speeds} entries but there are {points} turning points"
                " (give one per point, or none)"
            )
        return self

    @model_validator(mode="after")
    def _sorties_inside(self) -> Mission:
        previous = 0
        for index in self.sortie_starts:
            if not previous < index < len(self.segment_kinds):
                raise ValueError(
                    f"sortie_starts {list(self.sortie_starts)}: each must be a segment index"
                    f" above the one before and below the segment count {len(self.segment_kinds)}"
                )
            previous = index
        return self

    @model_validator(mode="after")
    def _photos_on_lines_in_order(self) -> Mission:
        last = (-1, -1.0)
        for n, photo in enumerate(self.photos):
            where = f"photos[{n}] (segment {photo.segment}, {photo.along_m} m along)"
            if photo.segment >= len(self.segment_kinds):
                raise ValueError(f"{where}: the mission has {len(self.segment_kinds)} segments")
            if self.segment_kinds[photo.segment] is not SegmentKind.LINE:
                raise ValueError(f"{where}: photos are taken on lines only, not on connections")
            if (photo.segment, photo.along_m) < last:
                raise ValueError(f"{where}: photos must come in flight order")
            last = (photo.segment, photo.along_m)
        return self


class Command(_Lifetime):
    """Ground -> vehicle: an operator command; ``limits`` only (and always) for change_limits."""

    type: Literal["command"] = "command"
    command_id: Identifier
    kind: CommandKind
    limits: MissionLimits | None = None

    @model_validator(mode="after")
    def _limits_iff_change(self) -> Command:
        if self.kind is CommandKind.CHANGE_LIMITS and self.limits is None:
            raise ValueError("a change_limits command needs limits")
        if self.kind is not CommandKind.CHANGE_LIMITS and self.limits is not None:
            raise ValueError(f"a {self.kind.value} command takes no limits")
        return self


class Ack(_Informational):
    """Vehicle -> ground: the result for one mission version or one command.

    ``ref_id`` is the mission_id or command_id; ``version`` the mission version (None for commands).
    A refused or failed request carries an ``error`` a person can read. ``retry_later`` marks a
    refusal that the same body may overcome within its lifetime (the vehicle's home is not known
    yet): the ground station keeps it queued and sends it again.
    """

    type: Literal["ack"] = "ack"
    of_type: AckOf
    ref_id: Identifier
    version: Version | None = None
    result: AckResult
    error: Text | None = None
    retry_later: StrictBool = False

    @model_validator(mode="after")
    def _error_when_not_ok(self) -> Ack:
        if self.result in (AckResult.REFUSED, AckResult.ERROR) and not self.error:
            raise ValueError(f"a {self.result.value} ack needs an error text")
        if self.of_type is AckOf.MISSION and self.version is None:
            raise ValueError("a mission ack needs the mission version")
        if self.retry_later and self.result is not AckResult.REFUSED:
            raise ValueError("only a refused ack can ask to retry later")
        return self

    @classmethod
    def answering(
        cls,
        body: Mission | Command,
        result: AckResult,
        error: str | None = None,
        *,
        retry_later: bool = False,
    ) -> Ack:
        """The ack of ``body``: its id, and its version for a mission; ``error`` is clipped.

        Examples
        --------
        >>> abort = Command(command_id="c-7", kind=CommandKind.ABORT)
        >>> ack = Ack.answering(abort, AckResult.REFUSED, "nothing to abort")
        >>> ack.of_type.value, ack.ref_id, ack.version, ack.error
        ('command', 'c-7', None, 'nothing to abort')
        """
        text = None if error is None else clip_text(error)
        if isinstance(body, Mission):
            return cls(
                of_type=AckOf.MISSION,
                ref_id=body.mission_id,
                version=body.version,
                result=result,
                error=text,
                retry_later=retry_later,
            )
        return cls(
            of_type=AckOf.COMMAND,
            ref_id=body.command_id,
            result=result,
            error=text,
            retry_later=retry_later,
        )


class Telemetry(_Informational):
    """Vehicle -> ground: state and progress, sent at the telemetry rate.

    ``t_s`` is the vehicle's unix time of the sample; ``alt_m`` is height above home;
    ``phase`` is the executor phase; ``tracking_error_m`` the horizontal distance from the
    reference (None when nothing is commanded); ``resumable`` that the mission is unfinished and
    waits for ``resume`` (a restarted daemon, a landing with the mission unfinished), so an
    ``idle`` phase does not end it.

    ``wind_ned_m_s`` is the vehicle's *estimate* of the horizontal wind, (north, east) in m/s:
    the velocity of the air, so ``(0, 5)`` blows towards the east, *from* the west. The daemon
    derives it from its tracker's disturbance observer and the configured drag
    (:mod:`onboard_daemon.core.wind_estimate`), smoothed over seconds; it also absorbs any
    steady model error. None when there is no estimate (paper tracker, drag not configured, not
    flying its own setpoints, estimate not settled yet) and from vehicles older than the field.

    ``sortie_index`` of ``sortie_count``: the battery sortie flown (on the ground between
    sorties, the next one); the count grows by one when the energy guard ends a sortie early.
    None for a mission without sorties and from vehicles older than the fields.
    """

    type: Literal["telemetry"] = "telemetry"
    vehicle_id: Identifier
    t_s: UnixTime
    lat: Latitude
    lon: Longitude
    alt_m: FiniteFloat
    velocity_ned_m_s: Vector3
    heading_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360.0, le=360.0)]
    mode: ShortText
    armed: StrictBool
    in_air: StrictBool
    battery_fraction: Fraction | None = None
    mission_id: Identifier | None = None
    mission_version: Version | None = None
    phase: ShortText
    segment_index: Count = 0
    segment_count: Count = 0
    distance_along_m: NonNegativeFloat = 0.0
    progress_fraction: Fraction = 0.0
    eta_s: NonNegativeFloat | None = None
    tracking_error_m: NonNegativeFloat | None = None
    link_rtt_ms: NonNegativeFloat | None = None
    reference_lat: Latitude | None = None
    reference_lon: Longitude | None = None
    resumable: StrictBool = False
    wind_ned_m_s: WindNE | None = None
    sortie_index: Annotated[int, Field(strict=True, ge=1, le=MAX_TURNING_POINTS)] | None = None
    sortie_count: Annotated[int, Field(strict=True, ge=1, le=MAX_TURNING_POINTS)] | None = None


class Capture(_Informational):
    """A photo the camera took: which of ``Mission.photos``, when, where the camera was.

    ``alt_m`` is above the vehicle's home; the attitude is the camera's, in degrees.
    """

    index: Count
    taken_at_s: UnixTime
    lat: Latitude
    lon: Longitude
    alt_m: FiniteFloat
    roll_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-180.0, le=180.0)]
    pitch_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-180.0, le=180.0)]
    yaw_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360.0, le=360.0)]
    success: StrictBool


class Event(_Informational):
    """Vehicle -> ground: a phase change, a refusal, a failsafe; ``code`` is machine-readable."""

    type: Literal["event"] = "event"
    vehicle_id: Identifier
    t_s: UnixTime
    level: EventLevel
    code: EventCode
    text: Text
    mission_id: Identifier | None = None
    mission_version: Version | None = None
    # With code camera.captured: the photo. Events are never dropped, so neither is a capture.
    capture: Capture | None = None


class ErrorMessage(_Informational):
    """Either side: a frame could not be understood (``ref_seq`` is its seq, if it had one)."""

    type: Literal["error"] = "error"
    error: Text
    ref_seq: Seq | None = None


Body = Annotated[
    Hello | Welcome | Mission | Command | Ack | Telemetry | Event | ErrorMessage,
    Field(discriminator="type"),
]
_BODY_TYPES = ("hello", "welcome", "mission", "command", "ack", "telemetry", "event", "error")


class Envelope(_Informational):
    """One frame on the link; ``ack_of`` is the seq of the envelope this one answers."""

    protocol: Annotated[int, Field(strict=True, ge=1)] = PROTOCOL_VERSION
    seq: Seq
    sent_at_s: UnixTime
    ack_of: Seq | None = None
    body: Body

    def to_json(self) -> str:
        """The frame's JSON text.

        Examples
        --------
        >>> make_envelope(ErrorMessage(error="x"), seq=1, sent_at_s=0.0).to_json()[:28]
        '{"protocol":1,"seq":1,"sent_'
        """
        return self.model_dump_json()


# --- functions -------------------------------------------------------------------------------


def make_envelope(
    body: Hello | Welcome | Mission | Command | Ack | Telemetry | Event | ErrorMessage,
    *,
    seq: int,
    sent_at_s: float,
    ack_of: int | None = None,
) -> Envelope:
    """Wrap a body for sending; the caller owns the clock and the sequence counter.

    Raises :class:`MessageError` if ``seq``, ``sent_at_s`` or ``ack_of`` is invalid.

    Examples
    --------
    >>> make_envelope(Welcome(vehicle_id="uav1", server_time_s=5.0), seq=0, sent_at_s=5.0).ack_of
    """
    try:
        return Envelope(seq=seq, sent_at_s=sent_at_s, ack_of=ack_of, body=body)
    except ValidationError as exc:
        raise MessageError(_describe(exc)) from None


def _reject_constant(name: str) -> float:
    raise MessageError(f"{name} is not a valid JSON number")


def parse_envelope(text: str | bytes) -> Envelope:
    """Parse and validate one frame; raises only :class:`MessageError`, with a readable reason.

    Examples
    --------
    >>> parse_envelope('{"protocol": 1, "seq": 3, "sent_at_s": 0, "body": {"type": "x"}}')
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    shared.messages.MessageError: unknown message type 'x' (known: hello, welcome, ...)
    >>> parse_envelope('{"protocol": 2, "seq": 3, "sent_at_s": 0, "body": {}}')
    Traceback (most recent call last):
    ...
    shared.messages.MessageError: unsupported protocol version 2 (this side speaks 1)
    """
    if not isinstance(text, str | bytes | bytearray):
        raise MessageError(f"frame must be text or bytes, got {type(text).__name__}")
    size = len(text)
    if isinstance(text, str) and 4 * size > MAX_MESSAGE_BYTES:  # up to 4 UTF-8 bytes a character
        size = len(text.encode("utf-8", errors="surrogatepass"))
    if size > MAX_MESSAGE_BYTES:
        raise MessageError(f"frame of {size} bytes exceeds the limit of {MAX_MESSAGE_BYTES}")
    if isinstance(text, bytes | bytearray):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise MessageError(
                f"frame is not UTF-8 text: {exc.reason} at byte {exc.start}"
            ) from None
    try:
        raw = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise MessageError(
            f"frame is not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except RecursionError:
        raise MessageError("frame is nested too deeply") from None
    if not isinstance(raw, dict):
        raise MessageError(f"frame must be a JSON object, got {type(raw).__name__}")
    protocol = raw.get("protocol")
    if isinstance(protocol, bool) or not isinstance(protocol, int):
        raise MessageError(f"field 'protocol' must be an integer, got {_short(protocol)}")
    if protocol != PROTOCOL_VERSION:
        raise MessageError(
            f"unsupported protocol version {protocol} (this side speaks {PROTOCOL_VERSION})"
        )
    body = raw.get("body")
    if not isinstance(body, dict):
        raise MessageError(f"field 'body' must be a JSON object, got {_short(body)}")
    body_type = body.get("type")
    if body_type not in _BODY_TYPES:
        if not isinstance(body_type, str):
            raise MessageError(f"field 'body.type' must be a string, got {_short(body_type)}")
        raise MessageError(
            f"unknown message type {_short(body_type)} (known: {', '.join(_BODY_TYPES)})"
        )
    try:
        return Envelope.model_validate(raw)
    except ValidationError as exc:
        raise MessageError(_describe(exc)) from None


def envelope_json_schema() -> dict[str, Any]:
    """The JSON Schema of :class:`Envelope` (the compatibility snapshot is taken of this).

    Examples
    --------
    >>> sorted(envelope_json_schema()["properties"])
    ['ack_of', 'body', 'protocol', 'sent_at_s', 'seq']
    """
    schema: dict[str, Any] = TypeAdapter(Envelope).json_schema()
    return schema


def _short(value: object, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe_errors(
    errors: Sequence[Mapping[str, Any]],
    where: Callable[[list[str]], str],
    *,
    plain_types: Collection[str] = ("missing", "value_error"),
    limit: int = 3,
) -> list[str]:
    """pydantic's errors as ``'<where>: <reason> (got <input>)'`` sentences for people.

    ``where`` names the place from the error's location; errors of ``plain_types`` do not
    show the input (it is absent, or the reason already says it). The first ``limit`` errors
    are described, the rest counted.

    Examples
    --------
    >>> error = {"loc": ("body", "width_m"), "msg": "Input should be greater than 0",
    ...          "type": "greater_than", "input": -1}
    >>> describe_errors([error, error], ".".join, limit=1)
    ['body.width_m: Input should be greater than 0 (got -1)', 'and 1 more']
    """
    parts = []
    for error in errors[:limit]:
        place = where([str(p) for p in error.get("loc", ())])
        msg = str(error.get("msg", "invalid")).removeprefix("Value error, ")
        if error.get("type") in plain_types:
            parts.append(f"{place}: {msg}")
        else:
            parts.append(f"{place}: {msg} (got {_short(error.get('input'))})")
    if len(errors) > limit:
        parts.append(f"and {len(errors) - limit} more")
    return parts


def _frame_field(loc: list[str]) -> str:
    # Drop the union tag pydantic inserts (body.mission.version -> body.version).
    if len(loc) >= 2 and loc[0] == "body" and loc[1] in _BODY_TYPES:
        loc = [loc[0], *loc[2:]]
    return f"field {'.'.join(loc) or 'frame'!r}"


def _describe(exc: ValidationError) -> str:
    """Turn pydantic's errors into 'field a.b.3.c: reason (got X)' sentences."""
    errors = exc.errors(include_url=False)
    plain = ("missing", "value_error", "model_type")
    return "invalid message: " + "; ".join(describe_errors(errors, _frame_field, plain_types=plain))
