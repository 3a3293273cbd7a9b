"""The executor's inputs and outputs: the vehicle snapshot, the configuration, the output of
every call and the one-shot requests for the vehicle adapter.

Import them from :mod:`onboard_daemon.core.executor`, which re-exports them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

from onboard_daemon.core.arrival import ArrivalPolicy
from onboard_daemon.core.energy_guard import EnergyPolicy
from onboard_daemon.core.flight_modes import FlightMode
from onboard_daemon.core.legs import LegState
from onboard_daemon.core.persist import PersistedMission
from onboard_daemon.core.phases import Phase
from onboard_daemon.core.progress import Progress
from onboard_daemon.core.safety import LinkLossAction, PlausibilityLimits
from onboard_daemon.core.tracker import Reference
from shared.checks import check_fields
from shared.geo import GeoPoint
from shared.messages import Ack, EndBehaviour, Event, TrackerChoice
from shared.trajectory import Limits

__all__ = [
    "ExecutorConfig",
    "ExecutorOutput",
    "RequestKind",
    "VehicleRequest",
    "VehicleSnapshot",
]

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)


class RequestKind(StrEnum):
    """A one-shot action for the vehicle adapter."""

    ARM = "arm"
    TAKEOFF = "takeoff"
    START_OFFBOARD = "start_offboard"
    HOLD = "hold"
    LAND = "land"
    RETURN = "return"


@dataclass(frozen=True, slots=True)
class VehicleRequest:
    """Ask the adapter to do something once; ``altitude_m`` for takeoff (above home)."""

    kind: RequestKind
    altitude_m: float | None = None
    reason: str = ""


@dataclass(frozen=True, slots=True)
class VehicleSnapshot:
    """The vehicle as the executor sees it at ``t_s`` (same clock as ``now_s``).

    ``flight_mode`` is PX4's mode, the core's :class:`FlightMode` (a plain string is refused: a
    mode the adapter did not map must not slip past the pilot-takeover rule). ``origin`` is the
    local NED frame's origin; ``wall_time_s`` (unix time), if given, stamps events, otherwise
    ``now_s`` does.
    """

    t_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    armed: bool
    in_air: bool
    flight_mode: FlightMode
    battery_fraction: float | None
    link_up: bool
    origin: GeoPoint
    wall_time_s: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.flight_mode, FlightMode):
            raise TypeError(
                f"VehicleSnapshot.flight_mode must be a FlightMode, got {self.flight_mode!r}"
            )

    @property
    def offboard(self) -> bool:
        return self.flight_mode is FlightMode.OFFBOARD

    @property
    def pilot_flying(self) -> bool:
        """A manual mode: the pilot has the sticks."""
        return self.flight_mode.pilot_flying

    @property
    def flying(self) -> bool:
        return self.armed and self.in_air

    @property
    def state(self) -> LegState:
        """The measured state as a commanded state (no acceleration known)."""
        return LegState(self.position_ned_m, self.velocity_ned_m_s, ZERO3)


@dataclass(frozen=True)
class ExecutorConfig:
    """Policies and tolerances; the adapter builds it from the daemon settings.

    Attributes
    ----------
    vehicle_id
        Put into every event.
    vertical_limits
        Speed and acceleration of altitude changes (transits, new altitudes).
    link_loss_action, link_loss_timeout_s
        What to do once the ground link has been down that long while flying a mission.
    low_battery_fraction, low_battery_action
        Below this charge (None: never) the mission ends with this action, once.
    arm_timeout_s, takeoff_timeout_s, offboard_timeout_s
        How long arming, takeoff and the switch to offboard may take before giving up.
    takeoff_tolerance_m
        Takeoff counts as done this close below the mission altitude.
    fence_tolerance_m
        How far beyond fence + margin a measured position may stray before the vehicle holds.
    resume_tolerance_m
        The vehicle counts as having flown a place on the path when measured this close to it; a
        resume (after a hold, a takeover, a restart) never starts past the furthest such place,
        even when the reference ran on without the vehicle.
    max_mission_distance_m
        Missions with a turning point farther from the vehicle's origin are refused.
    plausibility
        The plausibility guards' bounds (estimate jumps, distance from the field, speed,
        tracking error, altitude ceiling): beyond them the vehicle holds, or a mission is refused.
    energy
        How the energy guard of a mission with an energy budget judges (landing rate, margin,
        confirmation time): :mod:`onboard_daemon.core.energy_guard`.
    camera_timeout_s
        A photo asked for and not confirmed by a capture within this long: the camera is not
        answering (event ``camera.not_answering``, once per sortie).
    photo_lead_s
        The camera's delay from the trigger to the exposure: a photo is triggered when the
        vehicle's estimate, carried forward by its age and this, reaches the photo point.
    arrival
        When a transit that stops hands over to the line: once the vehicle is near its end
        (:mod:`onboard_daemon.core.arrival`).
    cruise_margin_m_s
        The path is planned this much under the mission's v_max (at most 3 % of it), so
        that the tracker's overshoot stays under v_max
        (:func:`~onboard_daemon.core.mission.cruise_limits`); 0 plans at v_max. A stop-free
        path keeps v_max (its turns are the ground station's) and takes the margin in time
        (:attr:`~onboard_daemon.core.mission.MissionPlan.reference_rate`).

    Examples
    --------
    >>> ExecutorConfig(vehicle_id="uav-1").link_loss_action.value
    'continue'
    >>> ExecutorConfig(vehicle_id="uav-1", arm_timeout_s=0.0)
    Traceback (most recent call last):
    ...
    ValueError: ExecutorConfig.arm_timeout_s must be a finite number > 0, got 0.0
    """

    vehicle_id: str
    vertical_limits: Limits = field(default_factory=lambda: Limits(1.5, 1.0))
    link_loss_action: LinkLossAction = LinkLossAction.CONTINUE
    link_loss_timeout_s: float = 30.0
    low_battery_fraction: float | None = 0.2
    low_battery_action: EndBehaviour = EndBehaviour.RETURN
    arm_timeout_s: float = 10.0
    takeoff_timeout_s: float = 60.0
    offboard_timeout_s: float = 3.0
    takeoff_tolerance_m: float = 0.5
    fence_tolerance_m: float = 1.0
    resume_tolerance_m: float = 2.0
    max_mission_distance_m: float = 20_000.0
    plausibility: PlausibilityLimits = field(default_factory=PlausibilityLimits)
    energy: EnergyPolicy = field(default_factory=EnergyPolicy)
    camera_timeout_s: float = 2.0
    photo_lead_s: float = 0.0
    arrival: ArrivalPolicy = field(default_factory=ArrivalPolicy)
    cruise_margin_m_s: float = 0.0

    def __post_init__(self) -> None:
        check_fields(
            self,
            (
                "camera_timeout_s",
                "link_loss_timeout_s",
                "arm_timeout_s",
                "takeoff_timeout_s",
                "offboard_timeout_s",
                "takeoff_tolerance_m",
                "fence_tolerance_m",
                "resume_tolerance_m",
                "max_mission_distance_m",
            ),
            positive=True,
            where="ExecutorConfig.",
        )
        margin = self.cruise_margin_m_s
        if not (isinstance(margin, int | float) and 0.0 <= margin <= 1.0):
            raise ValueError(
                f"ExecutorConfig.cruise_margin_m_s must be in [0, 1] m/s, got {margin!r}"
            )
        lead = self.photo_lead_s
        if not (isinstance(lead, int | float) and 0.0 <= lead <= 1.0):
            raise ValueError(f"ExecutorConfig.photo_lead_s must be in [0, 1] s, got {lead!r}")
        fraction = self.low_battery_fraction
        if fraction is not None and not 0.0 <= fraction <= 1.0:
            raise ValueError(
                f"ExecutorConfig.low_battery_fraction must be in [0, 1], got {fraction}"
            )


@dataclass(frozen=True)
class ExecutorOutput:
    """Everything one call produces; see :mod:`onboard_daemon.core.executor` for how to apply it.

    ``reference`` is what to track now (None: command nothing); ``requests`` one-shot vehicle
    actions in order; ``acks`` and ``events`` bodies for the ground; ``phase`` and ``progress``
    for hello and telemetry; ``persist`` the state to store atomically if it changed;
    ``reset_tracker`` a full tracker reset before the next setpoint (a hand-over from the
    measured state); ``mission_completed`` set once, when the last segment was flown (its
    ``mission.completed`` event is in ``events``); ``tracker`` the mission's tracker choice;
    ``photo_requests`` the indices into ``Mission.photos`` to trigger now, in order (each once;
    :mod:`onboard_daemon.core.photos`).
    """

    reference: Reference | None
    requests: tuple[VehicleRequest, ...]
    acks: tuple[Ack, ...]
    events: tuple[Event, ...]
    phase: Phase
    progress: Progress
    persist: PersistedMission | None = None
    reset_tracker: bool = False
    mission_completed: bool = False
    tracker: TrackerChoice | None = None
    photo_requests: tuple[int, ...] = ()
