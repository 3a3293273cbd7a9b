"""A mission trajectory: segments chained into one time-indexed reference."""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

from shared.trajectory.base import Limits, Segment, TrajectoryError, Vec2, check_vec2
from shared.trajectory.chain import SegmentChain
from shared.trajectory.segments import LineSegment

__all__ = ["MissionSample", "MissionTrajectory"]

#: Consecutive segments must meet within this distance and velocity difference.
JOIN_TOLERANCE_M = 1e-6
JOIN_TOLERANCE_M_S = 1e-6


@dataclass(frozen=True, slots=True)
class MissionSample:
    """The reference at one mission time, and where in the mission it lies."""

    position_xy_m: Vec2
    velocity_xy_m_s: Vec2
    acceleration_xy_m_s2: Vec2
    jerk_xy_m_s3: Vec2
    segment_index: int
    segment_t_s: float
    distance_along_m: float
    finished: bool


class MissionTrajectory(SegmentChain):
    """Segments flown one after the other; ``sample`` finds the segment by bisection, O(log n).

    Segments are any objects following :class:`~shared.trajectory.base.Segment`; each must start
    where, and with the velocity with which, the previous one ended (segments that end moving can
    be chained as they come). Zero-duration segments are kept (their index stays valid for the
    caller) but never returned by ``sample`` except as the very last one.

    Examples
    --------
    >>> points = [(0, 0), (50, 0), (50, 4), (0, 4)]
    >>> mission = MissionTrajectory.from_waypoints(points, Limits(10, 5))
    >>> [s.kind for s in mission.segments]
    ['line', 'connection', 'line']
    >>> round(mission.duration_s, 3)
    17.897
    >>> s = mission.sample(mission.segment_start_times_s[1] + 0.1)
    >>> s.segment_index, round(s.distance_along_m, 3)
    (1, 50.004)
    >>> mission.sample(1e9).finished, mission.sample(1e9).position_xy_m
    (True, (0.0, 4.0))
    """

    __slots__ = ()

    def __init__(self, segments: Sequence[Segment]) -> None:
        segs = tuple(segments)
        if not segs:
            raise TrajectoryError("a mission trajectory needs at least one segment, got none")
        for i, seg in enumerate(segs):
            if i > 0:
                prev = segs[i - 1].end_xy_m
                gap = math.hypot(seg.start_xy_m[0] - prev[0], seg.start_xy_m[1] - prev[1])
                if gap > JOIN_TOLERANCE_M:
                    raise TrajectoryError(
                        f"segment {i} starts at {seg.start_xy_m}, {gap:.3g} m from where "
                        f"segment {i - 1} ends ({prev})"
                    )
                v_prev, v_next = segs[i - 1].end_velocity_xy_m_s, seg.start_velocity_xy_m_s
                jump = math.hypot(v_next[0] - v_prev[0], v_next[1] - v_prev[1])
                if jump > JOIN_TOLERANCE_M_S:
                    raise TrajectoryError(
                        f"segment {i} starts at {v_next} m/s but segment {i - 1} ends at "
                        f"{v_prev} m/s: the velocity would jump by {jump:.3g} m/s"
                    )
        super().__init__(segs)

    @classmethod
    def from_waypoints(
        cls,
        points_xy_m: Sequence[Vec2],
        limits: Limits,
        kinds: Sequence[str] | None = None,
    ) -> MissionTrajectory:
        """Rest-to-rest segments between consecutive turning points.

        ``kinds`` defaults to the coverage pattern: line, connection, line, ...

        Examples
        --------
        >>> MissionTrajectory.from_waypoints([(0, 0)], Limits(5, 3))
        Traceback (most recent call last):
        ...
        shared.trajectory.base.TrajectoryError: a mission needs at least 2 turning points, got 1
        """
        points = [check_vec2(f"points_xy_m[{i}]", p) for i, p in enumerate(points_xy_m)]
        if len(points) < 2:
            raise TrajectoryError(f"a mission needs at least 2 turning points, got {len(points)}")
        n = len(points) - 1
        if kinds is None:
            kinds = ["line" if i % 2 == 0 else "connection" for i in range(n)]
        elif len(kinds) != n:
            raise TrajectoryError(f"kinds must have one entry per segment ({n}), got {len(kinds)}")
        return cls(
            [LineSegment.rest_to_rest(points[i], points[i + 1], limits, kinds[i]) for i in range(n)]
        )

    @property
    def segments(self) -> tuple[Segment, ...]:
        return self._parts

    @property
    def segment_start_times_s(self) -> tuple[float, ...]:
        """Mission time at which each segment starts."""
        return self._starts_s

    @property
    def segment_durations_s(self) -> tuple[float, ...]:
        return tuple(seg.duration_s for seg in self.segments)

    def segment_at(self, t_s: float) -> int:
        """Index of the segment flown at mission time ``t_s`` (clamped to the mission)."""
        t = min(max(t_s, 0.0), self.duration_s)
        return max(bisect.bisect_right(self._starts_s, t) - 1, 0)

    def sample(self, t_s: float) -> MissionSample:
        """The reference at mission time ``t_s``, clamped to ``[0, duration_s]``.

        A NaN time is treated as the start.
        """
        i, local, finished = self.locate(t_s)
        seg = self._parts[i]
        s = seg.sample(local)
        return MissionSample(
            s.position_xy_m,
            s.velocity_xy_m_s,
            s.acceleration_xy_m_s2,
            s.jerk_xy_m_s3,
            i,
            local,
            self.distance_before_m(i) + seg.distance_at_m(local),
            finished,
        )

    def cruise_fraction(self, tolerance: float = 0.05) -> float:
        """Fraction of inspection-line length flown within ``tolerance`` of the cruise speed.

        The cruise speed of a segment is its ``v_max``. Returns 0.0 for a mission with no line
        length.

        Examples
        --------
        >>> mission = MissionTrajectory.from_waypoints([(0, 0), (51.6, 0)], Limits(8, 3))
        >>> round(mission.cruise_fraction(), 3)
        0.52
        """
        if not 0.0 <= tolerance < 1.0:
            raise TrajectoryError(f"tolerance must be in [0, 1), got {tolerance!r}")
        total = cruise = 0.0
        for seg in self.segments:
            if seg.kind == "line":
                total += seg.length_m
                cruise += seg.distance_above_speed_m((1.0 - tolerance) * seg.limits.v_max_m_s)
        return cruise / total if total > 0.0 else 0.0
