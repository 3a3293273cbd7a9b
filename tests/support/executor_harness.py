"""A perfect simulated vehicle for executor tests: it flies the reference exactly and obeys requests.

No event loop and no clock: the run loop advances ``t_s`` by ``dt_s`` and feeds the executor.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ground_web.fences import load_fence
from ground_web.planning import PlanRequest, plan_fence
from onboard_daemon.core.executor import (
    ExecutorConfig,
    ExecutorOutput,
    MissionExecutor,
    RequestKind,
    VehicleRequest,
    VehicleSnapshot,
)
from onboard_daemon.core.flight_modes import FlightMode
from onboard_daemon.core.phases import Phase
from shared.geo import GeoPoint, LocalFrame
from shared.messages import (
    Ack,
    Capture,
    Command,
    CommandKind,
    Event,
    LatLon,
    Mission,
    MissionLimits,
    SegmentKind,
)

FIELDS = Path(__file__).resolve().parents[1] / "data" / "fields"
ORIGIN = GeoPoint(52.0, 5.0, 0.0)
Vec3 = tuple[float, float, float]


@functools.lru_cache(maxsize=8)
def _frame(origin: GeoPoint) -> LocalFrame:
    return LocalFrame(origin)  # building the pyproj transformers is the slow part


def mission_from_ned(
    points_ne: list[tuple[float, float]],
    *,
    mission_id: str = "m-1",
    version: int = 1,
    altitude_m: float = 10.0,
    v_max: float = 5.0,
    a_max: float = 3.0,
    origin: GeoPoint = ORIGIN,
    kinds: list[str] | None = None,
    fence_ne: list[tuple[float, float]] | None = None,
    fence_margin_m: float = 2.0,
    **extra: object,
) -> Mission:
    """A mission body whose turning points are given in the origin's (north, east) metres."""
    frame = _frame(origin)

    def geo(points: list[tuple[float, float]]) -> list[LatLon]:
        out = []
        for n, e in points:
            p = frame.point_from_ned(n, e)
            out.append(LatLon(lat=p.lat_deg, lon=p.lon_deg))
        return out

    if kinds is None:
        kinds = ["line" if i % 2 == 0 else "connection" for i in range(len(points_ne) - 1)]
    return Mission.model_validate(
        {
            "mission_id": mission_id,
            "version": version,
            "turning_points": geo(points_ne),
            "segment_kinds": [SegmentKind(k) for k in kinds],
            "altitude_m": altitude_m,
            "limits": MissionLimits(v_max_m_s=v_max, a_max_m_s2=a_max),
            "fence": None if fence_ne is None else geo(fence_ne),
            "fence_margin_m": fence_margin_m,
            **extra,
        }
    )


def real_field_mission(
    feature: str = "fiboa_jecam_36", width_m: float = 12.0, **extra: object
) -> tuple[Mission, GeoPoint]:
    """A mission planned by the ground station's planner on a real field; origin at its corner."""
    data = (FIELDS / "fiboa_cli.geojson").read_bytes()
    fence = load_fence(data, "fiboa_cli.geojson", feature=feature)
    plan = plan_fence(fence, PlanRequest(width_m=width_m, bearing_deg=None, auto=True))
    first = plan.turning_points[0]
    # Take off 30 m south-west of the first turning point, outside the field as pilots do.
    origin = LocalFrame(first).point_from_ned(-30.0, -30.0)
    mission = Mission.model_validate(
        {
            "mission_id": f"field-{feature}",
            "version": 1,
            "turning_points": [LatLon(lat=p.lat_deg, lon=p.lon_deg) for p in plan.turning_points],
            "segment_kinds": [s.kind for s in plan.plan.segments],
            "altitude_m": 8.0,
            "limits": MissionLimits(v_max_m_s=5.0, a_max_m_s2=3.0),
            "fence": [LatLon(lat=p.lat_deg, lon=p.lon_deg) for p in fence.exterior],
            "fence_margin_m": 2.0,
            **extra,
        }
    )
    return mission, GeoPoint(origin.lat_deg, origin.lon_deg, 0.0)


@dataclass
class Record:
    t_s: float
    out: ExecutorOutput


@dataclass
class PerfectVehicle:
    """Flies the reference exactly in offboard; takeoff, land and return move at fixed rates.

    ``battery_drain_per_s`` empties the pack by that fraction per second in the air (the default
    0 keeps the battery as set); :meth:`swap_battery` puts a full one in on the ground.

    Its camera takes each photo asked for at once, where the vehicle is (``photos_taken``: index
    and NED position), and reports it on the next tick unless ``camera_answers`` is False.
    """

    origin: GeoPoint = ORIGIN
    position_ned_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_ned_m_s: Vec3 = (0.0, 0.0, 0.0)
    armed: bool = False
    in_air: bool = False
    flight_mode: str = "hold"
    battery_fraction: float | None = 0.9
    link_up: bool = True
    obey_offboard: bool = True
    takeoff_target_m: float | None = None
    battery_drain_per_s: float = 0.0
    requests: list[VehicleRequest] = field(default_factory=list)
    camera_answers: bool = True
    photos_taken: list[tuple[int, Vec3]] = field(default_factory=list)
    captures: list[Capture] = field(default_factory=list)

    def take_captures(self) -> list[Capture]:
        out, self.captures = self.captures, []
        return out

    def take_photos(self, indices: tuple[int, ...], t_s: float) -> None:
        n, e, d = self.position_ned_m
        for index in indices:
            self.photos_taken.append((index, self.position_ned_m))
            if not self.camera_answers:
                continue
            here = _frame(self.origin).point_from_ned(n, e)
            self.captures.append(
                Capture(
                    index=index,
                    taken_at_s=1.7e9 + t_s,
                    lat=here.lat_deg,
                    lon=here.lon_deg,
                    alt_m=-d,
                    roll_deg=0.0,
                    pitch_deg=0.0,
                    yaw_deg=0.0,
                    success=True,
                )
            )

    def snapshot(self, t_s: float) -> VehicleSnapshot:
        return VehicleSnapshot(
            t_s=t_s,
            position_ned_m=self.position_ned_m,
            velocity_ned_m_s=self.velocity_ned_m_s,
            armed=self.armed,
            in_air=self.in_air,
            flight_mode=FlightMode(self.flight_mode),
            battery_fraction=self.battery_fraction,
            link_up=self.link_up,
            origin=self.origin,
            wall_time_s=1.7e9 + t_s,
        )

    def apply(self, out: ExecutorOutput, dt_s: float) -> None:
        if out.reference is not None and self.flight_mode == "offboard":
            self.position_ned_m = out.reference.position_ned_m
            self.velocity_ned_m_s = out.reference.velocity_ned_m_s
        for request in out.requests:
            self.requests.append(request)
            kind = request.kind
            if kind is RequestKind.ARM:
                self.armed = True
            elif kind is RequestKind.TAKEOFF:
                assert out.reference is None, "takeoff is PX4's, not offboard"
                self.flight_mode, self.in_air = "takeoff", True
                self.takeoff_target_m = request.altitude_m
            elif kind is RequestKind.START_OFFBOARD:
                assert out.reference is not None, "offboard needs a setpoint first"
                if self.obey_offboard:
                    self.flight_mode = "offboard"
            elif kind is RequestKind.HOLD:
                self.flight_mode = "hold"
            elif kind is RequestKind.LAND:
                self.flight_mode = "land"
            elif kind is RequestKind.RETURN:
                self.flight_mode = "return"
        self._px4_modes(dt_s)
        if self.in_air and self.battery_fraction is not None:
            self.battery_fraction = max(
                self.battery_fraction - self.battery_drain_per_s * dt_s, 0.0
            )

    def swap_battery(self) -> None:
        """A full pack, as the operator changes it: only on the ground, disarmed."""
        assert not (self.armed or self.in_air), "a battery is changed on the ground, disarmed"
        self.battery_fraction = 1.0

    def _px4_modes(self, dt_s: float) -> None:
        n, e, d = self.position_ned_m
        if self.flight_mode in ("hold", "takeoff", "land", "return"):
            self.velocity_ned_m_s = (0.0, 0.0, 0.0)
        if self.flight_mode == "takeoff" and self.takeoff_target_m is not None:
            d = max(d - 2.0 * dt_s, -self.takeoff_target_m)
            if d <= -self.takeoff_target_m:
                self.flight_mode = "hold"
        elif self.flight_mode == "return":
            dist = math.hypot(n, e)
            step = min(dist, 5.0 * dt_s)
            if dist > 0:
                n, e = n - n / dist * step, e - e / dist * step
            else:
                self.flight_mode = "land"
        elif self.flight_mode == "land":
            d = min(d + 1.0 * dt_s, 0.0)
            if d >= 0.0:  # touched down: PX4 disarms and leaves the land mode
                self.in_air, self.armed, self.flight_mode = False, False, "hold"
        self.position_ned_m = (n, e, d)

    def pilot_takes_off(self, altitude_m: float = 5.0) -> None:
        self.armed, self.in_air, self.flight_mode = True, True, "posctl"
        n, e, _ = self.position_ned_m
        self.position_ned_m = (n, e, -altitude_m)


@dataclass
class Flight:
    """Runs an executor against a :class:`PerfectVehicle` and keeps every output."""

    executor: MissionExecutor
    vehicle: PerfectVehicle
    dt_s: float = 0.05
    t_s: float = 0.0
    records: list[Record] = field(default_factory=list)

    def _keep(self, out: ExecutorOutput) -> ExecutorOutput:
        self.records.append(Record(self.t_s, out))
        self.vehicle.take_photos(out.photo_requests, self.t_s)
        self.vehicle.apply(out, self.dt_s)
        return out

    def mission(self, mission: Mission) -> ExecutorOutput:
        return self._keep(
            self.executor.handle_mission(mission, self.t_s, self.vehicle.snapshot(self.t_s))
        )

    def command(
        self, kind: CommandKind, command_id: str, limits: MissionLimits | None = None
    ) -> ExecutorOutput:
        cmd = Command(command_id=command_id, kind=kind, limits=limits)
        return self._keep(
            self.executor.handle_command(cmd, self.t_s, self.vehicle.snapshot(self.t_s))
        )

    def step(self) -> ExecutorOutput:
        self.t_s = round(self.t_s + self.dt_s, 9)
        snapshot = self.vehicle.snapshot(self.t_s)
        return self._keep(self.executor.tick(self.t_s, snapshot, self.vehicle.take_captures()))

    def run(self, until: Callable[[ExecutorOutput], bool], max_s: float = 3600.0) -> ExecutorOutput:
        """Tick until ``until(output)`` holds; fails the test after ``max_s`` simulated seconds."""
        end = self.t_s + max_s
        while self.t_s < end:
            out = self.step()
            if until(out):
                return out
        raise AssertionError(f"condition not met within {max_s} s; phase {self.executor.phase}")

    def run_for(self, seconds: float) -> ExecutorOutput:
        end = self.t_s + seconds
        out = self.step()
        while self.t_s < end - 1e-9:
            out = self.step()
        return out

    def until_phase(self, phase: Phase, max_s: float = 3600.0) -> ExecutorOutput:
        return self.run(lambda out: out.phase is phase, max_s)

    # --- views on the records ----------------------------------------------------------

    def events(self) -> list[Event]:
        return [e for r in self.records for e in r.out.events]

    def event_codes(self) -> list[str]:
        return [e.code for e in self.events()]

    def acks(self) -> list[Ack]:
        return [a for r in self.records for a in r.out.acks]

    def photo_requests(self) -> list[int]:
        """Every photo index the executor asked for, in order."""
        return [i for r in self.records for i in r.out.photo_requests]

    def phases(self) -> list[Phase]:
        """The distinct phases in order of appearance (consecutive repeats collapsed)."""
        seen: list[Phase] = []
        for r in self.records:
            for e in r.out.events:
                if e.code.startswith("phase."):
                    phase = Phase(e.code.removeprefix("phase."))
                    if not seen or seen[-1] is not phase:
                        seen.append(phase)
        return seen

    def references(self, since: int = 0) -> list[tuple[float, ExecutorOutput]]:
        return [(r.t_s, r.out) for r in self.records[since:] if r.out.reference is not None]

    def positions(self, since: int = 0) -> list[Vec3]:
        """Reference positions (NED) from record ``since`` on."""
        return [
            r.out.reference.position_ned_m
            for r in self.records[since:]
            if r.out.reference is not None
        ]


def fly_to_coverage(flight: Flight, mission: Mission) -> None:
    """Accept ``mission`` (arm and take off) and run until coverage has begun."""
    out = flight.mission(mission)
    assert out.acks and out.acks[0].result.value == "accepted", out.acks
    flight.until_phase(Phase.COVERAGE, max_s=300.0)


#: Three 50 m lines 6 m apart, north, south, north again (NED metres from the origin).
ZIGZAG = [(10.0, 0.0), (60.0, 0.0), (60.0, 6.0), (10.0, 6.0), (10.0, 12.0), (60.0, 12.0)]


def zigzag_flight(dt_s: float = 0.02, **config: Any) -> Flight:
    """A fresh executor (``config`` on top of the defaults) and a perfect vehicle."""
    executor = MissionExecutor(ExecutorConfig(vehicle_id="uav-1", **config))
    return Flight(executor, PerfectVehicle(), dt_s=dt_s)


def flight_in_coverage(mission: Mission, dt_s: float = 0.02, **config: Any) -> Flight:
    """:func:`zigzag_flight` with ``mission`` accepted and coverage begun (:func:`fly_to_coverage`)."""
    flight = zigzag_flight(dt_s, **config)
    fly_to_coverage(flight, mission)
    return flight


def zigzag_mission(**kw: Any) -> Mission:
    """:data:`ZIGZAG` as a mission that arms and takes off by itself (``kw`` overrides)."""
    kw.setdefault("start_behaviour", "arm_and_takeoff")
    return mission_from_ned(ZIGZAG, **kw)


#: The energy model of the simulator's default pack and airframe (4S 5 Ah, 286 W at hover).
SIM_ENERGY = {
    "usable_wh": 77.0,
    "hover_w": 286.0,
    "cruise_w": 300.0,
    "cruise_speed_m_s": 8.0,
    "reserve_fraction": 0.2,
}


def sortie_mission(starts: tuple[int, ...] = (2, 4), **kw: Any) -> Mission:
    """:data:`ZIGZAG` in three battery sorties (segments 0-1, 2-3, 4) unless ``starts`` says
    otherwise; ``energy=SIM_ENERGY`` adds the energy budget, ``home=`` a landing point."""
    home = kw.pop("home_ne", None)
    if home is not None:
        point = _frame(kw.get("origin", ORIGIN)).point_from_ned(*home)
        kw["home"] = LatLon(lat=point.lat_deg, lon=point.lon_deg)
    return zigzag_mission(sortie_starts=starts, **kw)


def swap_and_resume(flight: Flight, command_id: str) -> ExecutorOutput:
    """On the ground after a sortie: wait for the disarm, change the battery, send resume."""
    flight.run(lambda o: not flight.vehicle.armed, max_s=30.0)
    flight.vehicle.swap_battery()
    out = flight.command(CommandKind.RESUME, command_id)
    assert out.acks[0].result.value == "accepted", out.acks
    return out
