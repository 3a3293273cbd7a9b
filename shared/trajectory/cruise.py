"""A straight line flown at one constant speed: the lines of a stop-free flight.

The kind ``"cruise"`` is not (yet) a wire segment kind (:class:`shared.messages.SegmentKind`):
nothing sends these segments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shared.trajectory.base import (
    Limits,
    TrajectoryError,
    TrajectorySample,
    Vec2,
    check_finite,
    check_vec2,
)

__all__ = ["CRUISE_KIND", "CruiseSegment"]

CRUISE_KIND = "cruise"

_ZERO: Vec2 = (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class CruiseSegment:
    """A straight line flown at one constant speed, from ``start_xy_m`` to ``end_xy_m``.

    Acceleration and jerk are zero throughout; it starts and ends at ``speed_m_s``.

    Examples
    --------
    >>> seg = CruiseSegment((0.0, 0.0), (30.0, 40.0), 5.0, Limits(8.0, 3.0))
    >>> seg.kind, seg.length_m, seg.duration_s
    ('cruise', 50.0, 10.0)
    >>> seg.sample(5.0).position_xy_m, seg.sample(5.0).velocity_xy_m_s
    ((15.0, 20.0), (3.0, 4.0))
    >>> CruiseSegment((0.0, 0.0), (1.0, 0.0), 9.0, Limits(8.0, 3.0))
    Traceback (most recent call last):
    ...
    shared.trajectory.base.TrajectoryError: speed_m_s must be > 0 and <= v_max_m_s 8.0, got 9.0
    """

    start_xy_m: Vec2
    end_xy_m: Vec2
    speed_m_s: float
    limits: Limits
    direction_xy: Vec2 = field(init=False, default=_ZERO)
    length_m: float = field(init=False, default=0.0)
    duration_s: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.limits, Limits):
            raise TrajectoryError(f"limits must be a Limits, got {self.limits!r}")
        start = check_vec2("start_xy_m", self.start_xy_m)
        end = check_vec2("end_xy_m", self.end_xy_m)
        speed = check_finite("speed_m_s", self.speed_m_s)
        if not 0.0 < speed <= self.limits.v_max_m_s:
            raise TrajectoryError(
                f"speed_m_s must be > 0 and <= v_max_m_s {self.limits.v_max_m_s}, got {speed!r}"
            )
        dx, dy = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dy)
        if length == 0.0:
            raise TrajectoryError(f"a cruise needs two distinct points, got {start} twice")
        object.__setattr__(self, "start_xy_m", start)
        object.__setattr__(self, "end_xy_m", end)
        object.__setattr__(self, "speed_m_s", speed)
        object.__setattr__(self, "direction_xy", (dx / length, dy / length))
        object.__setattr__(self, "length_m", length)
        object.__setattr__(self, "duration_s", length / speed)

    @property
    def kind(self) -> str:
        return CRUISE_KIND

    @property
    def start_velocity_xy_m_s(self) -> Vec2:
        return (self.direction_xy[0] * self.speed_m_s, self.direction_xy[1] * self.speed_m_s)

    @property
    def end_velocity_xy_m_s(self) -> Vec2:
        return self.start_velocity_xy_m_s

    @property
    def peak_velocity_m_s(self) -> float:
        return self.speed_m_s

    @property
    def peak_acceleration_m_s2(self) -> float:
        return 0.0

    def sample(self, t_s: float) -> TrajectorySample:
        """The reference state at ``t_s`` seconds into the cruise (clamped); the end exactly.

        Examples
        --------
        >>> seg = CruiseSegment((0.0, 0.0), (0.0, 10.0), 4.0, Limits(8.0, 3.0))
        >>> seg.sample(99.0).position_xy_m, seg.sample(-1.0).position_xy_m
        ((0.0, 10.0), (0.0, 0.0))
        """
        velocity = self.start_velocity_xy_m_s
        if t_s >= self.duration_s:
            return TrajectorySample(self.end_xy_m, velocity, _ZERO, _ZERO)
        s = self.speed_m_s * max(t_s, 0.0)
        (x0, y0), (ux, uy) = self.start_xy_m, self.direction_xy
        return TrajectorySample((x0 + ux * s, y0 + uy * s), velocity, _ZERO, _ZERO)

    def distance_at_m(self, t_s: float) -> float:
        """Distance flown by ``t_s`` (clamped to the segment).

        Examples
        --------
        >>> CruiseSegment((0.0, 0.0), (0.0, 10.0), 4.0, Limits(8.0, 3.0)).distance_at_m(2.0)
        8.0
        """
        if t_s >= self.duration_s:
            return self.length_m
        return self.speed_m_s * max(t_s, 0.0)

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        """The whole length at or below the cruise speed, nothing above it.

        Examples
        --------
        >>> seg = CruiseSegment((0.0, 0.0), (0.0, 10.0), 4.0, Limits(8.0, 3.0))
        >>> seg.distance_above_speed_m(4.0), seg.distance_above_speed_m(4.5)
        (10.0, 0.0)
        """
        return self.length_m if speed_m_s <= self.speed_m_s else 0.0
