"""Segments made of pieces: the cruise-and-brake tail of the paper's profile, and chains of pieces.

A moving start that is far from its target ramps onto the cruise speed and then flies the tail of
the paper's profile (Period 2 and 3: cruise at ``v_max``, brake with the second half of the
minimum-jerk profile over ``s_th``); these types carry such a composite through the
:class:`~shared.trajectory.base.Segment` protocol, so the mission does not care how a segment is
made.
"""

from __future__ import annotations

from collections.abc import Sequence

from shared.trajectory.base import Limits, Segment, TrajectoryError, TrajectorySample, Vec2
from shared.trajectory.chain import SegmentChain
from shared.trajectory.minjerk import ProfileKind
from shared.trajectory.segments import LineSegment

__all__ = ["ChainedSegment", "LaterPart", "TailSegment", "time_at_distance_s"]


class ChainedSegment(SegmentChain):
    """Pieces flown one after the other as one segment (each must start where the last ended).

    Examples
    --------
    >>> limits = Limits(5.0, 3.0)
    >>> a = LineSegment.rest_to_rest((0.0, 0.0), (10.0, 0.0), limits)
    >>> b = LineSegment.rest_to_rest((10.0, 0.0), (10.0, 10.0), limits)
    >>> chain = ChainedSegment([a, b], kind="connection")
    >>> chain.length_m, chain.sample(chain.duration_s).position_xy_m
    (20.0, (10.0, 10.0))
    """

    __slots__ = ("kind", "within_limits")

    def __init__(self, pieces: Sequence[Segment], *, kind: str, within_limits: bool = True) -> None:
        if not pieces:
            raise TrajectoryError("a chained segment needs at least one piece, got none")
        for i in range(1, len(pieces)):
            a, b = pieces[i - 1].end_xy_m, pieces[i].start_xy_m
            if abs(a[0] - b[0]) + abs(a[1] - b[1]) > 1e-6:
                raise TrajectoryError(
                    f"piece {i} starts at {b}, not where piece {i - 1} ends ({a})"
                )
        super().__init__(pieces)
        self.kind = kind
        self.within_limits = within_limits

    @property
    def pieces(self) -> tuple[Segment, ...]:
        return self._parts

    @property
    def limits(self) -> Limits:
        return self._parts[-1].limits

    @property
    def start_xy_m(self) -> Vec2:
        return self._parts[0].start_xy_m

    @property
    def end_xy_m(self) -> Vec2:
        return self._parts[-1].end_xy_m

    @property
    def start_velocity_xy_m_s(self) -> Vec2:
        return self._parts[0].start_velocity_xy_m_s

    @property
    def end_velocity_xy_m_s(self) -> Vec2:
        return self._parts[-1].end_velocity_xy_m_s

    def sample(self, t_s: float) -> TrajectorySample:
        i, local, _ = self.locate(t_s)
        return self._parts[i].sample(local)

    def distance_at_m(self, t_s: float) -> float:
        i, local, _ = self.locate(t_s)
        return self.distance_before_m(i) + self._parts[i].distance_at_m(local)

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        return sum(p.distance_above_speed_m(speed_m_s) for p in self._parts)


class LaterPart:
    """A segment flown from ``t0_s`` on: its own clock starts where the segment's reads ``t0_s``.

    What a vehicle that joins a line part way flies of it (the rest of the line's profile, slow
    ends included).

    Examples
    --------
    >>> line = LineSegment.rest_to_rest((0.0, 0.0), (50.0, 0.0), Limits(10.0, 5.0))
    >>> rest = LaterPart(line, 2.0)
    >>> rest.start_xy_m == line.sample(2.0).position_xy_m, rest.end_xy_m
    (True, (50.0, 0.0))
    >>> round(rest.duration_s + 2.0 - line.duration_s, 12), round(rest.length_m, 3)
    (0.0, 43.518)
    """

    __slots__ = ("_before_m", "duration_s", "segment", "t0_s")

    def __init__(self, segment: Segment, t0_s: float) -> None:
        if not 0.0 <= t0_s <= segment.duration_s:
            raise TrajectoryError(f"t0_s must lie in [0, {segment.duration_s}], got {t0_s!r}")
        self.segment = segment
        self.t0_s = float(t0_s)
        self.duration_s: float = segment.duration_s - self.t0_s
        self._before_m = segment.distance_at_m(self.t0_s)

    @property
    def kind(self) -> str:
        return self.segment.kind

    @property
    def limits(self) -> Limits:
        return self.segment.limits

    @property
    def length_m(self) -> float:
        return self.segment.length_m - self._before_m

    @property
    def start_xy_m(self) -> Vec2:
        return self.segment.sample(self.t0_s).position_xy_m

    @property
    def end_xy_m(self) -> Vec2:
        return self.segment.end_xy_m

    @property
    def start_velocity_xy_m_s(self) -> Vec2:
        return self.segment.sample(self.t0_s).velocity_xy_m_s

    @property
    def end_velocity_xy_m_s(self) -> Vec2:
        return self.segment.end_velocity_xy_m_s

    @property
    def peak_velocity_m_s(self) -> float:
        return self.segment.peak_velocity_m_s  # of the whole segment: an upper bound

    @property
    def peak_acceleration_m_s2(self) -> float:
        return self.segment.peak_acceleration_m_s2

    def sample(self, t_s: float) -> TrajectorySample:
        if t_s >= self.duration_s:  # exactly the end, whatever the rounding of the offset
            return self.segment.sample(self.segment.duration_s)
        return self.segment.sample(self.t0_s + max(t_s, 0.0))

    def distance_at_m(self, t_s: float) -> float:
        t = self.t0_s + min(max(t_s, 0.0), self.duration_s)
        return self.segment.distance_at_m(t) - self._before_m

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        # Sampled: the part is only ever flown, never measured for the plan's figures.
        n = 200
        total = 0.0
        for k in range(n):
            a, b = self.duration_s * k / n, self.duration_s * (k + 1) / n
            if self.sample((a + b) / 2.0).speed_m_s >= speed_m_s:
                total += self.distance_at_m(b) - self.distance_at_m(a)
        return total


class TailSegment(LaterPart):
    """A piecewise :class:`LineSegment` flown from the start of its cruise (``T_s / 2``) onwards.

    Starts at ``v_max`` along the line, ``s_th / 2`` after the line's nominal start, and ends at
    rest at the line's end: the :class:`LaterPart` of the line from ``T_s / 2``.

    Examples
    --------
    >>> line = LineSegment.rest_to_rest((0.0, 0.0), (50.0, 0.0), Limits(10.0, 5.0))
    >>> tail = TailSegment(line)
    >>> tail.start_velocity_xy_m_s, round(tail.length_m, 3), round(tail.duration_s, 3)
    ((10.0, 0.0), 33.578, 4.795)
    """

    __slots__ = ("line",)

    def __init__(self, line: LineSegment) -> None:
        if line.profile.kind is not ProfileKind.PIECEWISE:
            raise TrajectoryError(
                f"a tail needs a piecewise profile, got {line.profile.kind.value} "
                f"over {line.length_m} m"
            )
        super().__init__(line, line.profile.t_s_s / 2.0)
        self.line = line

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        # The accelerating and braking halves are mirror images: the tail holds one of them.
        full = self.line.distance_above_speed_m(speed_m_s)
        if speed_m_s <= 0.0:
            return self.length_m
        cruise_m = self.line.limits.v_max_m_s * self.line.profile.cruise_s
        if speed_m_s > self.line.limits.v_max_m_s:
            return 0.0
        return cruise_m + (full - cruise_m) / 2.0


def time_at_distance_s(segment: Segment, distance_m: float) -> float:
    """When ``segment`` has flown ``distance_m`` of its length (clamped; bisection).

    Examples
    --------
    >>> line = LineSegment.rest_to_rest((0.0, 0.0), (50.0, 0.0), Limits(10.0, 5.0))
    >>> t = time_at_distance_s(line, 25.0)
    >>> round(line.distance_at_m(t), 6), round(t, 3) == round(line.duration_s / 2, 3)
    (25.0, True)
    """
    if distance_m <= 0.0:
        return 0.0
    if distance_m >= segment.length_m:
        return segment.duration_s
    lo, hi = 0.0, segment.duration_s
    for _ in range(60):
        mid = (lo + hi) / 2.0
        if segment.distance_at_m(mid) < distance_m:
            lo = mid
        else:
            hi = mid
    return hi
