"""What a plan costs: energy and time of every segment, the take-off, transits and the way home.

Pure: numbers in, numbers out (no I/O, no clock). A segment's energy is the integral of the
model's power over the speed and acceleration it is flown with, ``E = integral P(v(t), a(t)) dt``,
in the flight style of the plan:

* rest to rest, every segment and every transit is the paper's profile (:mod:`shared.trajectory`):
  an accelerating half of a minimum-jerk move, a cruise at ``v_max`` and the mirrored braking
  half. The cruise is exact, the two halves are one eight-node Gauss-Legendre quadrature (exact
  for the quadratic speed term alone, a polynomial of degree 8 in time; the acceleration's
  smooth thrust factor keeps it within 1e-7);
* stop-free, every segment is the stop-free path's (:class:`~shared.trajectory.StopFreePath`,
  the trajectory the daemon flies): cruises exactly, turns and slowed line ends by composite
  Gauss-Legendre quadrature (:func:`segment_spend`). A sortie that starts part way joins the path
  from rest as the daemon does (:func:`shared.trajectory.stop_free_entry.entry`: the transit ends
  at rest behind the line, a run-up follows, or where the daemon would fly it the transit meets
  the run-up at speed, :func:`shared.trajectory.stop_free_transit.approach`); a sortie that ends
  part way brakes from the speed of its last turning point, then flies home.

Outside the plan's path (:class:`FlightEnergy` says how the vehicle flies it):

* take-off: the climb to the plan's altitude at ``climb_m_s``, at hover power;
* transit: home to the first point of a sortie, rest to rest under the plan's limits;
* home: :meth:`shared.energy.EnergyModel.home_wh` (what the daemon checks in flight), a straight
  flight at ``v_max`` and the descent at ``descent_m_s``.

Wind and the tracker's corrections cost more than the model says (``benchmarks/energy.py``
measures how much on the project simulator).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shared.checks import check_fields
from shared.energy import EnergyModel
from shared.trajectory import (
    ChainedSegment,
    CruiseSegment,
    Limits,
    LineSegment,
    ProfileKind,
    RestToRestProfile,
    Segment,
    StopFreePath,
    TurnSegment,
    plan_turn,
    rest_to_rest_profile,
)
from shared.trajectory.stop_free import run_up_length_m
from shared.trajectory.stop_free_entry import Entry, entry
from shared.trajectory.stop_free_transit import approach

__all__ = [
    "EnergyTable",
    "FlightEnergy",
    "Spend",
    "energy_table",
    "home_spend",
    "move_spend",
    "segment_spend",
    "takeoff_spend",
]

# Eight nodes integrate a polynomial of degree 15 exactly: the speed term of the power over a
# minimum-jerk half is one of degree 8 (speed is of degree 4 in time, power quadratic in speed).
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)
# A turn's speed and acceleration are smooth within each of its constant-jerk sections: six
# nodes per half second of a section keep a turn's energy within 1e-8 of a dense sum (1e-4
# where the power curve is clamped at the cruise speed: a kink inside a section).
_PIECE_S = 0.5
_PIECE_NODES, _PIECE_WEIGHTS = np.polynomial.legendre.leggauss(6)


@dataclass(frozen=True, slots=True)
class Spend:
    """Energy and time of one part of a flight.

    Examples
    --------
    >>> Spend(1.5, 60.0) + Spend(0.5, 30.0)
    Spend(energy_wh=2.0, time_s=90.0)
    """

    energy_wh: float
    time_s: float

    def __add__(self, other: Spend) -> Spend:
        return Spend(self.energy_wh + other.energy_wh, self.time_s + other.time_s)


ZERO_SPEND = Spend(0.0, 0.0)


@dataclass(frozen=True, slots=True)
class FlightEnergy:
    """The energy model and how the vehicle flies what is not on the path.

    Parameters
    ----------
    model
        The vehicle's energy model.
    climb_m_s
        Climb rate of the take-off (PX4's MPC_TKO_SPEED, 1.5 m/s by default).
    descent_m_s
        Descent rate of the landing at home (PX4's MPC_LAND_SPEED, 0.7 m/s by default).
    margin_fraction
        Share of the pack a sortie is planned to leave unused on top of the reserve: room for a
        battery that drains faster than predicted before the daemon ends the sortie early.

    Examples
    --------
    >>> FlightEnergy(EnergyModel(77.0, 286.4, 292.0, 8.0), climb_m_s=0.0)
    Traceback (most recent call last):
    ...
    ValueError: flight energy: climb_m_s must be a finite number > 0, got 0.0
    """

    model: EnergyModel
    climb_m_s: float = 1.5
    descent_m_s: float = 0.7
    margin_fraction: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, ("climb_m_s", "descent_m_s"), positive=True, where="flight energy: ")
        left = 1.0 - self.model.reserve_fraction
        if not (0.0 <= self.margin_fraction < left):
            raise ValueError(
                f"flight energy: margin_fraction must be in [0, {left:g}) (what the reserve"
                f" {self.model.reserve_fraction:g} leaves of the pack), got {self.margin_fraction}"
            )

    @property
    def sortie_budget_wh(self) -> float:
        """Energy a sortie is planned to use: the pack less the reserve and the margin.

        Examples
        --------
        >>> model = EnergyModel(80.0, 300.0, 320.0, 8.0, reserve_fraction=0.25)
        >>> FlightEnergy(model, margin_fraction=0.05).sortie_budget_wh
        56.0
        """
        return self.model.budget_wh - self.margin_fraction * self.model.usable_wh


def move_spend(length_m: float, limits: Limits, model: EnergyModel) -> Spend:
    """Energy and time of a straight flight of ``length_m`` from rest to rest under ``limits``.

    Examples
    --------
    >>> model = EnergyModel(77.0, 286.4, 292.0, 8.0)
    >>> spend = move_spend(200.0, Limits(8.0, 3.0), model)
    >>> round(spend.time_s, 2), round(spend.energy_wh, 3)
    (28.83, 2.355)
    >>> move_spend(0.0, Limits(8.0, 3.0), model)
    Spend(energy_wh=0.0, time_s=0.0)
    """
    profile = rest_to_rest_profile(length_m, limits)
    if profile.duration_s <= 0.0:
        return ZERO_SPEND
    half_s = profile.t_s_s / 2.0
    # The minimum-jerk part is symmetric: twice its accelerating half. Where the power curve
    # is clamped (cruise cheaper than hover), the speed passes the cruise speed at the kink:
    # one quadrature on each side of it, each over a smooth integrand.
    kink_s = half_s
    if model.cruise_w < model.hover_w and profile.peak_velocity_m_s > model.cruise_speed_m_s:
        kink_s = _time_at_speed_s(profile, model.cruise_speed_m_s)
    half_ws = _power_ws(profile, model, 0.0, kink_s) + _power_ws(profile, model, kink_s, half_s)
    ramps_ws = 2.0 * half_ws
    cruise_ws = 0.0
    if profile.kind is ProfileKind.PIECEWISE:
        cruise_ws = model.power_w(limits.v_max_m_s) * profile.cruise_s
    return Spend((ramps_ws + cruise_ws) / 3600.0, profile.duration_s)


def _power_ws(profile: RestToRestProfile, model: EnergyModel, t0_s: float, t1_s: float) -> float:
    """The model's power integrated over ``[t0_s, t1_s]`` of ``profile`` (Gauss-Legendre)."""
    if t1_s <= t0_s:
        return 0.0
    # Over [t0, t1] the nodes map to t0 + (t1 - t0) (x + 1) / 2 and the weights scale by half.
    times_s = t0_s + (t1_s - t0_s) * (_NODES + 1.0) / 2.0
    samples = [profile.sample(float(t)) for t in times_s]
    powers_w = [model.power_w(speed, acceleration) for _, speed, acceleration, _ in samples]
    return (t1_s - t0_s) / 2.0 * float(np.dot(_WEIGHTS, powers_w))


def _time_at_speed_s(profile: RestToRestProfile, speed_m_s: float) -> float:
    """When the accelerating half of ``profile`` reaches ``speed_m_s`` (its speed only grows)."""
    low, high = 0.0, profile.t_s_s / 2.0
    for _ in range(60):
        mid = (low + high) / 2.0
        low, high = (mid, high) if profile.sample(mid)[1] < speed_m_s else (low, mid)
    return (low + high) / 2.0


def segment_spend(segment: Segment, model: EnergyModel) -> Spend:
    """Energy and time of flying ``segment`` as planned: any piece, moving ends included.

    A cruise is exact; a chain is the sum of its pieces; anything else (a turn, a line slowed at
    its ends, a rest-to-rest segment) is integrated over half-second pieces (of each section of
    constant jerk, for a turn) by Gauss-Legendre quadrature, from the segment's own speed and
    acceleration.

    Examples
    --------
    >>> from shared.trajectory import LineSegment
    >>> model = EnergyModel(77.0, 286.4, 292.0, 8.0)
    >>> cruise = CruiseSegment((0.0, 0.0), (80.0, 0.0), 8.0, Limits(8.0, 3.0))
    >>> segment_spend(cruise, model) == Spend(model.energy_wh(10.0, 8.0), 10.0)
    True
    >>> line = LineSegment.rest_to_rest((0.0, 0.0), (200.0, 0.0), Limits(8.0, 3.0))
    >>> abs(segment_spend(line, model).energy_wh - move_spend(200.0, Limits(8.0, 3.0), model)
    ...     .energy_wh) < 1e-6
    True
    """
    if isinstance(segment, ChainedSegment):
        total = ZERO_SPEND
        for piece in segment.pieces:
            total += segment_spend(piece, model)
        return total
    duration_s = segment.duration_s
    if isinstance(segment, CruiseSegment):
        return Spend(model.energy_wh(duration_s, segment.speed_m_s), duration_s)
    if duration_s <= 0.0:
        return ZERO_SPEND
    # A turn's jerk jumps between its sections: integrate each section on its own.
    bounds = [0.0, duration_s]
    if isinstance(segment, TurnSegment):
        bounds = sorted({*(t for t in segment.section_times_s if 0.0 < t < duration_s), *bounds})
    energy_ws = 0.0
    for t0_s, t1_s in itertools.pairwise(bounds):
        pieces = max(math.ceil((t1_s - t0_s) / _PIECE_S), 1)
        width_s = (t1_s - t0_s) / pieces
        for k in range(pieces):
            times_s = t0_s + width_s * (k + (_PIECE_NODES + 1.0) / 2.0)
            powers_w = []
            for t in times_s.tolist():
                sample = segment.sample(t)
                powers_w.append(
                    model.power_w(sample.speed_m_s, math.hypot(*sample.acceleration_xy_m_s2))
                )
            energy_ws += width_s / 2.0 * float(np.dot(_PIECE_WEIGHTS, powers_w))
    return Spend(energy_ws / 3600.0, duration_s)


def takeoff_spend(flight: FlightEnergy, altitude_m: float) -> Spend:
    """The climb from the ground to ``altitude_m``, at hover power.

    Examples
    --------
    >>> flight = FlightEnergy(EnergyModel(77.0, 286.4, 292.0, 8.0))
    >>> takeoff_spend(flight, 15.0)
    Spend(energy_wh=0.7955555555555556, time_s=10.0)
    """
    time_s = max(altitude_m, 0.0) / flight.climb_m_s
    return Spend(flight.model.energy_wh(time_s, 0.0), time_s)


def home_spend(
    flight: FlightEnergy, distance_m: float, altitude_m: float, v_max_m_s: float
) -> Spend:
    """The flight home over ``distance_m`` at ``v_max_m_s`` and the descent from ``altitude_m``.

    Energy from :meth:`~shared.energy.EnergyModel.home_wh`, the daemon's own figure.

    Examples
    --------
    >>> flight = FlightEnergy(EnergyModel(77.0, 286.4, 292.0, 8.0))
    >>> spend = home_spend(flight, 400.0, 14.0, 8.0)
    >>> round(spend.energy_wh, 3), spend.time_s
    (5.647, 70.0)
    """
    distance = max(distance_m, 0.0)
    height = max(altitude_m, 0.0)
    energy_wh = flight.model.home_wh(distance, height, v_max_m_s, flight.descent_m_s)
    return Spend(energy_wh, distance / v_max_m_s + height / flight.descent_m_s)


@dataclass(frozen=True)
class EnergyTable:
    """A plan's costs, the input of the sortie split (:func:`ground_web.sorties.split_sorties`).

    ``segments[i]`` is segment ``i`` (from turning point ``i`` to ``i + 1``); ``outbound[k]``
    the take-off at home and the transit to turning point ``k``; ``inbound[k]`` the flight from
    turning point ``k`` home and the landing. ``kinds[i]`` is segment ``i``'s kind.
    """

    segments: tuple[Spend, ...]
    outbound: tuple[Spend, ...]
    inbound: tuple[Spend, ...]
    kinds: tuple[str, ...]

    def __post_init__(self) -> None:
        n = len(self.segments)
        if len(self.kinds) != n or len(self.outbound) != n + 1 or len(self.inbound) != n + 1:
            raise ValueError(
                f"energy table: {n} segments need {n} kinds and {n + 1} outbound and inbound"
                f" entries, got {len(self.kinds)}, {len(self.outbound)}, {len(self.inbound)}"
            )


def energy_table(
    points_xy_m: Sequence[tuple[float, float]],
    kinds: Sequence[str],
    home_xy_m: tuple[float, float],
    *,
    limits: Limits,
    flight: FlightEnergy,
    altitude_m: float,
    stop_free: StopFreePath | None = None,
) -> EnergyTable:
    """The costs of flying the path through ``points_xy_m`` from and to ``home_xy_m``.

    Rest to rest, or along ``stop_free``, the stop-free path of the same points (see the module).

    Examples
    --------
    >>> flight = FlightEnergy(EnergyModel(77.0, 286.4, 292.0, 8.0))
    >>> table = energy_table([(0, 0), (200, 0), (200, 6)], ["line", "connection"], (0, -10),
    ...                      limits=Limits(8.0, 3.0), flight=flight, altitude_m=14.0)
    >>> [round(s.energy_wh, 3) for s in table.segments]
    [2.355, 0.28]
    >>> round(table.outbound[0].energy_wh, 3), round(table.inbound[2].time_s, 1)
    (1.105, 45.1)
    """
    if len(kinds) != len(points_xy_m) - 1:
        raise ValueError(f"{len(points_xy_m)} turning points but {len(kinds)} segment kinds")
    if stop_free is not None:
        if tuple(kinds) != stop_free.kinds:
            raise ValueError(
                f"the stop-free path has {len(stop_free.kinds)} segments of kinds other than the"
                f" plan's {len(kinds)}"
            )
        return _stop_free_table(
            stop_free, points_xy_m, home_xy_m, flight=flight, altitude_m=altitude_m
        )
    model = flight.model
    segments = tuple(
        move_spend(math.dist(a, b), limits, model) for a, b in itertools.pairwise(points_xy_m)
    )
    takeoff = takeoff_spend(flight, altitude_m)
    away_m = [math.dist(home_xy_m, p) for p in points_xy_m]
    outbound = tuple(takeoff + move_spend(d, limits, model) for d in away_m)
    inbound = tuple(home_spend(flight, d, altitude_m, limits.v_max_m_s) for d in away_m)
    return EnergyTable(segments, outbound, inbound, tuple(kinds))


def _stop_free_table(
    path: StopFreePath,
    points_xy_m: Sequence[tuple[float, float]],
    home_xy_m: tuple[float, float],
    *,
    flight: FlightEnergy,
    altitude_m: float,
) -> EnergyTable:
    """:func:`energy_table` of a stop-free path.

    The outbound part of a sortie that starts at segment ``k`` is what joining the path there
    adds: the take-off, the transit to where the vehicle waits (at rest) and the difference
    between the joining flight and the path's own segment ``k`` (the run-up, or a turn from rest
    in place of one at speed); or, from a home on the line's axis, the transit onto the run-up at
    speed and the rest of the joining flight. Either is what the daemon flies from a hover at
    home. The inbound part from turning point ``k`` is a
    straight brake from its speed there and the flight home from where the brake ends; from the
    last point it is the path's run-out and the flight home.
    """
    model, limits = flight.model, path.limits
    n = len(path.segments)
    segments = tuple(segment_spend(seg, model) for seg in path.segments)
    takeoff = takeoff_spend(flight, altitude_m)
    outbound: list[Spend] = []
    for k in range(n):
        joined = entry(path, k, 0.0)
        at_speed = _approach_from_home(joined, home_xy_m, path)
        if at_speed is None:
            transit = move_spend(math.dist(home_xy_m, joined.rest_xy_m), limits, model)
            extra = segment_spend(joined.segment, model)
        else:
            assert joined.onward is not None
            transit = segment_spend(at_speed, model)
            extra = segment_spend(joined.onward, model)
        own = segments[k] if k < n - 1 else segment_spend(path.flown_segment(k), model)
        outbound.append(
            takeoff + transit + Spend(extra.energy_wh - own.energy_wh, extra.time_s - own.time_s)
        )
    outbound.append(takeoff + move_spend(math.dist(home_xy_m, points_xy_m[n]), limits, model))

    def home_from(point: tuple[float, float]) -> Spend:
        return home_spend(flight, math.dist(home_xy_m, point), altitude_m, limits.v_max_m_s)

    inbound = [home_from(points_xy_m[0])]
    for k in range(1, n):
        brake, stop_xy_m = _brake(path.segments[k - 1], limits, path.jerk_max_m_s3, model)
        inbound.append(brake + home_from(stop_xy_m))
    run_out = segment_spend(path.run_out, model) if path.run_out is not None else ZERO_SPEND
    inbound.append(run_out + home_from(path.end_xy_m))
    return EnergyTable(segments, tuple(outbound), tuple(inbound), path.kinds)


def _approach_from_home(
    joined: Entry, home_xy_m: tuple[float, float], path: StopFreePath
) -> Segment | None:
    """The daemon's transit from a hover at home onto the run-up at speed, if it flies one."""
    if joined.run_up is None or joined.onward is None:
        return None
    stopping = LineSegment.rest_to_rest(home_xy_m, joined.rest_xy_m, path.limits)
    return approach(
        (home_xy_m, (0.0, 0.0)),
        joined.run_up,
        stopping,
        path.limits,
        jerk_max_m_s3=path.jerk_max_m_s3,
    )


def _brake(
    before: Segment, limits: Limits, jerk_max_m_s3: float, model: EnergyModel
) -> tuple[Spend, tuple[float, float]]:
    """A straight brake to rest from the state ``before`` ends in, and where it stops."""
    vx, vy = before.end_velocity_xy_m_s
    speed_m_s = math.hypot(vx, vy)
    end = before.end_xy_m
    if speed_m_s <= 0.0:
        return ZERO_SPEND, end
    length_m = run_up_length_m(speed_m_s, limits, jerk_max_m_s3)
    # A brake costs what the mirrored run-up from rest does (power is even in acceleration).
    run_up = _run_up(round(speed_m_s, 3), limits, jerk_max_m_s3, model)
    ux, uy = vx / speed_m_s, vy / speed_m_s
    return run_up, (end[0] + length_m * ux, end[1] + length_m * uy)


@functools.lru_cache(maxsize=256)
def _run_up(speed_m_s: float, limits: Limits, jerk_max_m_s3: float, model: EnergyModel) -> Spend:
    """A straight run from rest to ``speed_m_s`` (the same for every line: remembered)."""
    length_m = run_up_length_m(speed_m_s, limits, jerk_max_m_s3)
    turn = plan_turn(
        (0.0, 0.0),
        (0.0, 0.0),
        (length_m, 0.0),
        (speed_m_s, 0.0),
        limits,
        jerk_max_m_s3=jerk_max_m_s3,
    )
    return segment_spend(turn, model)
