"""Planar segments: the paper's rest-to-rest line and the minimum-jerk move from a moving state."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from shared.messages import SEGMENT_KINDS
from shared.trajectory.base import Limits, TrajectoryError, TrajectorySample, Vec2, check_vec2
from shared.trajectory.minjerk import RestToRestProfile, rest_to_rest_profile

__all__ = ["LineSegment"]

_ZERO: Vec2 = (0.0, 0.0)


@dataclass(frozen=True, slots=True)
class LineSegment:
    """A straight segment flown from rest to rest with the paper's profile: ``P_start + u s(t)``.

    Build it with :meth:`rest_to_rest`.

    Examples
    --------
    >>> seg = LineSegment.rest_to_rest((0.0, 0.0), (30.0, 40.0), Limits(10.0, 5.0))
    >>> seg.length_m, round(seg.duration_s, 3)
    (50.0, 7.874)
    >>> seg.sample(seg.duration_s).position_xy_m
    (30.0, 40.0)
    """

    start_xy_m: Vec2
    end_xy_m: Vec2
    profile: RestToRestProfile
    kind: str = "line"
    direction_xy: Vec2 = field(init=False, default=_ZERO)

    def __post_init__(self) -> None:
        if self.kind not in SEGMENT_KINDS:
            raise TrajectoryError(f"segment kind must be 'line' or 'connection', got {self.kind!r}")
        start = check_vec2("start_xy_m", self.start_xy_m)
        end = check_vec2("end_xy_m", self.end_xy_m)
        dx, dy = end[0] - start[0], end[1] - start[1]
        length = math.hypot(dx, dy)
        if abs(length - self.profile.length_m) > 1e-9 * max(length, 1.0):
            raise TrajectoryError(
                f"profile length {self.profile.length_m} m does not match the segment's "
                f"{length} m from {start} to {end}"
            )
        object.__setattr__(self, "start_xy_m", start)
        object.__setattr__(self, "end_xy_m", end)
        direction = (dx / length, dy / length) if length > 0.0 else _ZERO
        object.__setattr__(self, "direction_xy", direction)

    @classmethod
    def rest_to_rest(
        cls, start_xy_m: Vec2, end_xy_m: Vec2, limits: Limits, kind: str = "line"
    ) -> LineSegment:
        """Plan the paper's rest-to-rest profile from ``start_xy_m`` to ``end_xy_m``.

        Examples
        --------
        >>> LineSegment.rest_to_rest((1.0, 1.0), (1.0, 1.0), Limits(5.0, 3.0)).duration_s
        0.0
        """
        start = check_vec2("start_xy_m", start_xy_m)
        end = check_vec2("end_xy_m", end_xy_m)
        length = math.hypot(end[0] - start[0], end[1] - start[1])
        return cls(start, end, rest_to_rest_profile(length, limits), kind)

    @property
    def duration_s(self) -> float:
        return self.profile.duration_s

    @property
    def length_m(self) -> float:
        return self.profile.length_m

    @property
    def limits(self) -> Limits:
        return self.profile.limits

    @property
    def start_velocity_xy_m_s(self) -> Vec2:
        return _ZERO

    @property
    def end_velocity_xy_m_s(self) -> Vec2:
        return _ZERO

    @property
    def peak_velocity_m_s(self) -> float:
        return self.profile.peak_velocity_m_s

    @property
    def peak_acceleration_m_s2(self) -> float:
        return self.profile.peak_acceleration_m_s2

    @property
    def peak_jerk_m_s3(self) -> float:
        return self.profile.peak_jerk_m_s3

    def sample(self, t_s: float) -> TrajectorySample:
        """The reference state at ``t_s`` seconds into the segment (clamped).

        Examples
        --------
        >>> seg = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 50.0), Limits(10.0, 5.0))
        >>> seg.sample(3.079 + 0.5).velocity_xy_m_s
        (0.0, 10.0)
        """
        if t_s >= self.profile.duration_s:
            return TrajectorySample(self.end_xy_m, _ZERO, _ZERO, _ZERO)
        p, v, a, j = self.profile.sample(t_s)
        ux, uy = self.direction_xy
        x0, y0 = self.start_xy_m
        return TrajectorySample(
            (x0 + ux * p, y0 + uy * p), (ux * v, uy * v), (ux * a, uy * a), (ux * j, uy * j)
        )

    def distance_at_m(self, t_s: float) -> float:
        """Distance flown along the segment by ``t_s``.

        Examples
        --------
        >>> seg = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 50.0), Limits(10.0, 5.0))
        >>> seg.distance_at_m(100.0)
        50.0
        """
        return self.profile.sample(t_s)[0]

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        """Distance flown at ``speed_m_s`` or faster (closed form).

        Examples
        --------
        >>> seg = LineSegment.rest_to_rest((0.0, 0.0), (0.0, 50.0), Limits(10.0, 5.0))
        >>> round(seg.distance_above_speed_m(9.5), 3)
        26.791
        """
        return self.profile.distance_above_speed_m(speed_m_s)
