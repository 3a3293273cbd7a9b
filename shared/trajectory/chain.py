"""Segments flown one after the other on one clock: when each starts, and how far along it lies.

The common part of :class:`~shared.trajectory.composite.ChainedSegment` (the pieces of one
segment) and :class:`~shared.trajectory.mission.MissionTrajectory` (the segments of a mission):
the start times and distances, the part flown at a given time, the length and the peaks.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

from shared.trajectory.base import Segment

__all__ = ["SegmentChain"]


class SegmentChain:
    """Parts flown one after the other; the part at a time is found by bisection, O(log n).

    The parts are not checked here: whoever chains them says how they must meet.

    Examples
    --------
    >>> from shared.trajectory.base import Limits
    >>> from shared.trajectory.segments import LineSegment
    >>> limits = Limits(5.0, 3.0)
    >>> a = LineSegment.rest_to_rest((0.0, 0.0), (10.0, 0.0), limits)
    >>> b = LineSegment.rest_to_rest((10.0, 0.0), (10.0, 5.0), limits)
    >>> chain = SegmentChain([a, b])
    >>> chain.length_m, chain.locate(a.duration_s + 0.5) == (1, 0.5, False)
    (15.0, True)
    >>> chain.locate(1e9) == (1, b.duration_s, True), chain.locate(float("nan"))
    (True, (0, 0.0, False))
    """

    __slots__ = ("_distances_m", "_parts", "_starts_s", "duration_s")

    def __init__(self, parts: Sequence[Segment]) -> None:
        starts, distances = [0.0], [0.0]
        for part in parts:
            starts.append(starts[-1] + part.duration_s)
            distances.append(distances[-1] + part.length_m)
        self._parts: tuple[Segment, ...] = tuple(parts)
        self.duration_s: float = starts[-1]
        self._starts_s = tuple(starts[:-1])
        self._distances_m = tuple(distances)

    @property
    def length_m(self) -> float:
        return self._distances_m[-1]

    @property
    def peak_velocity_m_s(self) -> float:
        return max(part.peak_velocity_m_s for part in self._parts)

    @property
    def peak_acceleration_m_s2(self) -> float:
        return max(part.peak_acceleration_m_s2 for part in self._parts)

    def locate(self, t_s: float) -> tuple[int, float, bool]:
        """The part flown at ``t_s`` (clamped to the chain), the time into it, and whether the
        chain is finished; a NaN time is the start."""
        t = t_s if t_s > 0.0 else 0.0  # also maps NaN to 0
        if t >= self.duration_s:  # exactly the end state, whatever the rounding of the sums
            return len(self._parts) - 1, self._parts[-1].duration_s, True
        i = bisect.bisect_right(self._starts_s, t) - 1
        return i, t - self._starts_s[i], False

    def distance_before_m(self, index: int) -> float:
        """The length of the parts before part ``index``."""
        return self._distances_m[index]
