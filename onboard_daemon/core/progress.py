"""Mission progress: which segment, how far along it, the fraction of the path flown, the ETA."""

from __future__ import annotations

import math
from dataclasses import dataclass

from onboard_daemon.core.legs import Leg, LegKind
from onboard_daemon.core.mission import MissionPlan
from shared.trajectory import rest_to_rest_duration_s

__all__ = [
    "ETA_RATE_FLOOR",
    "Progress",
    "ResumePoint",
    "advance_flown",
    "earlier",
    "measure_progress",
]

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ResumePoint:
    """The next unflown place on the path: ``distance_along_m`` along segment ``segment_index``.

    ``segment_index == segment_count`` means the path is flown.
    """

    segment_index: int = 0
    distance_along_m: float = 0.0


def earlier(a: ResumePoint, b: ResumePoint) -> ResumePoint:
    """The one of ``a`` and ``b`` that comes first along the path.

    Examples
    --------
    >>> earlier(ResumePoint(3, 10.0), ResumePoint(2, 40.0))
    ResumePoint(segment_index=2, distance_along_m=40.0)
    """
    if (a.segment_index, a.distance_along_m) <= (b.segment_index, b.distance_along_m):
        return a
    return b


def advance_flown(
    plan: MissionPlan,
    flown: ResumePoint,
    reference: ResumePoint,
    measured_xy_m: Vec2,
    tolerance_m: float,
) -> ResumePoint:
    """The furthest place on the path the vehicle has been measured at, never past the reference.

    ``flown`` is the answer of the last call: it only moves forward. The segments from it to the
    reference's are searched for the measured position within ``tolerance_m`` of the path; the
    furthest such place wins. A resume starts from ``earlier(reference, flown)``, so a reference
    that ran ahead of a vehicle that stopped (a frozen process, a hold) never lets the rest of a
    line go unflown.

    Examples
    --------
    >>> from onboard_daemon.core.mission import _example_plan
    >>> plan = _example_plan()  # one 55.6 m line along +x
    >>> advance_flown(plan, ResumePoint(0, 0.0), ResumePoint(0, 30.0), (12.0, 0.5), 2.0)
    ResumePoint(segment_index=0, distance_along_m=12.0)
    >>> advance_flown(plan, ResumePoint(0, 12.0), ResumePoint(0, 30.0), (20.0, 5.0), 2.0)
    ResumePoint(segment_index=0, distance_along_m=12.0)
    """
    best = flown
    last = min(reference.segment_index, plan.segment_count - 1)
    for i in range(flown.segment_index, last + 1):
        along = plan.offset_of(i, measured_xy_m)
        px, py = plan.point_at(i, along)
        if math.hypot(measured_xy_m[0] - px, measured_xy_m[1] - py) > tolerance_m:
            continue
        if i == reference.segment_index:
            along = min(along, reference.distance_along_m)
        candidate = ResumePoint(i, along)
        if earlier(best, candidate) is best:
            best = candidate
    # The end of a segment is the start of the next: say it the way the reference will (a
    # centimetre short of the end is the end; a measurement lags the reference by a tick).
    i = best.segment_index
    if i < plan.segment_count and best.distance_along_m >= plan.segments[i].length_m - 0.01:
        return ResumePoint(i + 1, 0.0)
    return best


@dataclass(frozen=True, slots=True)
class Progress:
    """What telemetry reports about the mission (all zero / None without one).

    ``segment_index`` is the segment being flown or flown to next; ``distance_along_m`` how far
    along it the reference is; ``progress_fraction`` the share of the path length flown;
    ``eta_s`` the remaining flight time if nothing interrupts it (None when unknown);
    ``tracking_error_m`` the horizontal distance between the measured position and the reference.
    """

    mission_id: str | None = None
    mission_version: int | None = None
    segment_index: int = 0
    segment_count: int = 0
    distance_along_m: float = 0.0
    progress_fraction: float = 0.0
    eta_s: float | None = None
    tracking_error_m: float | None = None
    reference_ned_m: Vec3 | None = None


#: The ETA divides the remaining reference time by the reference clock's rate, at least this.
ETA_RATE_FLOOR = 0.25


def _remaining_s(plan: MissionPlan, point: ResumePoint) -> float:
    """Flight time from ``point`` to the end of the path, with the rest-to-rest profiles."""
    i = point.segment_index
    if i >= plan.segment_count:
        return 0.0
    left_m = max(plan.segments[i].length_m - point.distance_along_m, 0.0)
    return rest_to_rest_duration_s(left_m, plan.limits) + plan.remaining_duration_s[i + 1]


def measure_progress(  # noqa: PLR0917 (all are needed, in their natural order)
    plan: MissionPlan | None,
    leg: Leg | None,
    resume: ResumePoint,
    now_s: float,
    reference_ned_m: Vec3 | None,
    measured_ned_m: Vec3,
    *,
    reference_at_measurement_ned_m: Vec3 | None = None,
    reference_rate: float = 1.0,
) -> Progress:
    """Progress of ``plan`` given the leg being flown (or the stored resume point).

    ``now_s`` is reference time, and so are the plan's durations; ``reference_rate`` is how fast
    the reference clock runs against the vehicle's (below 1 for a stop-free path's cruise margin,
    or when the wind slows the reference), so the ETA is the remaining reference time divided by
    it: the time the flight will take at that pace. The rate is floored at
    :data:`ETA_RATE_FLOOR`: a reference held for a moment must not read as a flight of hours.

    The tracking error compares the measurement with ``reference_at_measurement_ned_m``, the
    reference at the time the position was measured, when given: the estimate arrives some tens
    of milliseconds after it was taken, which at 8 m/s would add decimetres of error that is
    only delay.

    Examples
    --------
    >>> from onboard_daemon.core.mission import _example_plan
    >>> plan = _example_plan()
    >>> p = measure_progress(plan, None, ResumePoint(0, 27.8), 0.0, None, (0.0, 0.0, 0.0))
    >>> round(p.progress_fraction, 2), p.segment_count, p.eta_s is not None
    (0.5, 1, True)
    """
    error = None
    if reference_ned_m is not None:
        ref = reference_at_measurement_ned_m or reference_ned_m
        error = math.hypot(measured_ned_m[0] - ref[0], measured_ned_m[1] - ref[1])
    if plan is None:
        return Progress(tracking_error_m=error, reference_ned_m=reference_ned_m)
    n = plan.segment_count
    index, along, eta = resume.segment_index, resume.distance_along_m, None
    if leg is not None:
        index = leg.segment_index
        if leg.kind is LegKind.SEGMENT and reference_ned_m is not None:
            along = plan.offset_of(index, (reference_ned_m[0], reference_ned_m[1]))
            eta = max(leg.end_s - now_s, 0.0) + plan.remaining_duration_s[index + 1]
        elif leg.kind in (LegKind.TRANSIT, LegKind.HOME):  # to the path, or home from it
            along = leg.offset_m
            eta = max(leg.end_s - now_s, 0.0) + _remaining_s(plan, ResumePoint(index, along))
        elif reference_ned_m is not None:  # braking: where the reference is, on the segment
            along = plan.offset_of(index, (reference_ned_m[0], reference_ned_m[1]))
    if eta is None:
        eta = _remaining_s(plan, ResumePoint(index, along))
    rate = min(reference_rate, 1.0) if math.isfinite(reference_rate) else 1.0
    eta /= max(rate, ETA_RATE_FLOOR)
    total = plan.total_length_m
    if index >= n:
        fraction, index, along = 1.0, n, 0.0
    elif total > 0.0:
        fraction = min(max((plan.cumulative_length_m[index] + along) / total, 0.0), 1.0)
    else:
        fraction = 0.0
    return Progress(
        mission_id=plan.mission.mission_id,
        mission_version=plan.mission.version,
        segment_index=index,
        segment_count=n,
        distance_along_m=along,
        progress_fraction=fraction,
        eta_s=eta,
        tracking_error_m=error,
        reference_ned_m=reference_ned_m,
    )
