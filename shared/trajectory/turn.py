"""A jerk-limited turn between two moving states, within the speed and acceleration norms.

A stop-free flight style flies each line at one cruise speed
(:class:`~shared.trajectory.cruise.CruiseSegment`) and turns between lines without stopping
(:func:`plan_turn`). How the turn is found is in :mod:`shared.trajectory.turn_search`.

The result is stored as its sections (the union of both axes' phase boundaries), each a cubic in
time, already rotated to the caller's frame; sampling evaluates the cubic. For a boustrophedon
turn (end velocity antiparallel to the start velocity) the duration is bounded below by the
velocity reversal ``2 v / a_max``.

The kind ``"turn"`` is not (yet) a wire segment kind (:class:`shared.messages.SegmentKind`):
nothing sends these segments.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from shared.trajectory.base import (
    Limits,
    TrajectoryError,
    TrajectorySample,
    Vec2,
    check_finite,
    check_vec2,
)
from shared.trajectory.turn_search import (
    CROSS_TIMINGS,
    QUANTUM_M,
    QUANTUM_V,
    SPEED_TOL,
    Section,
    TurnProblem,
    cubic_roots,
    search_turn,
)

__all__ = [
    "CROSS_TIMINGS",
    "TURN_JERK_M_S3",
    "TURN_KIND",
    "TurnSegment",
    "plan_turn",
    "turn_overshoot_m",
]

FloatArray = npt.NDArray[np.float64]

TURN_KIND = "turn"
TURN_JERK_M_S3 = 10.0
"""The jerk limit recommended for turns: a turn onto a line 4-6 m away at 8 m/s with 3 m/s^2 then
takes at most ``2 v / a + 0.5 s`` (jerk 5 m/s^3 needs about 0.25 s more)."""

_ZERO: Vec2 = (0.0, 0.0)
_AT_REST = 1e-9  # m/s: below this a speed has no direction
_ARC_PIECE_S = 0.1  # longest piece of the arc-length table
_GAUSS_X, _GAUSS_W = (a.tolist() for a in np.polynomial.legendre.leggauss(8))


def _rotate(frame_u: Vec2, u: float, w: float) -> Vec2:
    """Turn-frame components ``(u, w)`` in the caller's frame (``w`` is ``u`` turned left)."""
    ux, uy = frame_u
    return (ux * u - uy * w, uy * u + ux * w)


def _quadratic_roots(a: float, b: float, c: float) -> list[float]:
    """Real roots of ``a x^2 + b x + c``, in the form that keeps precision when ``a`` is small."""
    if a == 0.0:
        return [-c / b] if b != 0.0 else []
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    q = -(b + math.copysign(math.sqrt(disc), b)) / 2.0
    return [q / a, c / q] if q != 0.0 else [0.0]


def _projection_max(
    times: tuple[float, ...],
    sections: tuple[Section, ...],
    duration_s: float,
    origin: Vec2,
    e: Vec2,
) -> float:
    """Exact maximum of ``(p(t) - origin) . e``: at a section end or where ``v . e = 0``."""
    best = -math.inf
    ends = [*times[1:], duration_s]
    for t0, t1, s in zip(times, ends, sections, strict=True):
        q0 = (s[0] - origin[0]) * e[0] + (s[1] - origin[1]) * e[1]
        q1, q2, q3 = (s[i] * e[0] + s[i + 1] * e[1] for i in (2, 4, 6))
        length = t1 - t0
        taus = [0.0, length]
        taus += _quadratic_roots(q3 / 2.0, q2, q1)  # where q'(tau) = v . e is zero
        for tau in taus:
            if 0.0 <= tau <= length:
                best = max(best, q0 + tau * (q1 + tau * (q2 / 2.0 + tau * q3 / 6.0)))
    return best


@dataclass(frozen=True, slots=True)
class TurnSegment:
    """A jerk-limited turn between two moving states, within the speed and acceleration norms.

    Build it with :func:`plan_turn`. It is stored as sections of constant jerk (the union of the
    phase boundaries of Ruckig's two axes), each given by its start state in the caller's frame;
    :meth:`sample` evaluates the cubic of the section. Acceleration is zero at both ends.

    ``overshoot_start_m`` is how far the turn reaches beyond its start point along the start
    direction (the run-out past the end of the line just flown); ``overshoot_end_m`` how far it
    reaches beyond its end point against the end direction (past the start of the next line).
    Both are exact (extrema of a cubic per section) and never negative.

    ``frame_u_xy`` is the unit vector of the turn frame's along axis (the start direction; the
    cross axis is it turned left); ``axis_velocity_max_m_s`` and ``axis_acceleration_max_m_s2`` are
    the (along, cross) limits the search chose, ``cross_timing`` one of :data:`CROSS_TIMINGS`.
    """

    start_xy_m: Vec2
    end_xy_m: Vec2
    start_velocity_xy_m_s: Vec2
    end_velocity_xy_m_s: Vec2
    limits: Limits
    jerk_max_m_s3: float
    duration_s: float
    frame_u_xy: Vec2
    axis_velocity_max_m_s: Vec2
    axis_acceleration_max_m_s2: Vec2
    cross_timing: str
    section_times_s: tuple[float, ...]
    sections: tuple[Section, ...]
    peak_velocity_m_s: float
    peak_acceleration_m_s2: float
    overshoot_start_m: float
    overshoot_end_m: float
    arc_times_s: tuple[float, ...] = ()
    arc_lengths_m: tuple[float, ...] = ()

    @property
    def kind(self) -> str:
        return TURN_KIND

    @property
    def length_m(self) -> float:
        return self.arc_lengths_m[-1]

    def _section_at(self, t_s: float) -> tuple[Section, float]:
        k = max(bisect.bisect_right(self.section_times_s, t_s) - 1, 0)
        return self.sections[k], t_s - self.section_times_s[k]

    def sample(self, t_s: float) -> TrajectorySample:
        """The reference state at ``t_s`` (clamped); exactly the start and end states at the ends.

        Examples
        --------
        >>> limits = Limits(8.0, 3.0)
        >>> turn = plan_turn((0, 0), (8.0, 0.0), (0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
        >>> turn.sample(turn.duration_s).position_xy_m, turn.sample(turn.duration_s).velocity_xy_m_s
        ((0.0, 6.0), (-8.0, 0.0))
        >>> mid = turn.sample(turn.duration_s / 2.0)
        >>> round(mid.position_xy_m[1], 6), abs(round(mid.velocity_xy_m_s[0], 6))
        (3.0, 0.0)
        """
        if t_s >= self.duration_s:
            return TrajectorySample(self.end_xy_m, self.end_velocity_xy_m_s, _ZERO, _ZERO)
        s, dt = self._section_at(max(t_s, 0.0))
        if t_s <= 0.0:
            return TrajectorySample(
                self.start_xy_m, self.start_velocity_xy_m_s, _ZERO, (s[6], s[7])
            )
        px, py, vx, vy, ax, ay, jx, jy = s
        return TrajectorySample(
            (
                px + dt * (vx + dt * (ax / 2.0 + dt * jx / 6.0)),
                py + dt * (vy + dt * (ay / 2.0 + dt * jy / 6.0)),
            ),
            (vx + dt * (ax + dt * jx / 2.0), vy + dt * (ay + dt * jy / 2.0)),
            (ax + dt * jx, ay + dt * jy),
            (jx, jy),
        )

    def _speeds(self, t_s: FloatArray) -> FloatArray:
        """Speed at many times (each within ``[0, duration_s]``), vectorised."""
        times = np.asarray(self.section_times_s)
        k = np.clip(np.searchsorted(times, t_s, side="right") - 1, 0, times.size - 1)
        s = np.asarray(self.sections)[k]
        dt = t_s - times[k]
        vx = s[:, 2] + dt * (s[:, 4] + dt * s[:, 6] / 2.0)
        vy = s[:, 3] + dt * (s[:, 5] + dt * s[:, 7] / 2.0)
        return np.asarray(np.hypot(vx, vy), dtype=np.float64)

    def _arc_m(self, t0: FloatArray, t1: FloatArray) -> FloatArray:
        """Gauss-Legendre path length over each ``[t0[i], t1[i]]`` (each inside one section)."""
        half = (t1 - t0) / 2.0
        mid = (t0 + t1) / 2.0
        nodes = mid[:, None] + half[:, None] * np.asarray(_GAUSS_X)[None, :]
        speeds = self._speeds(nodes.ravel()).reshape(nodes.shape)
        return np.asarray(speeds @ np.asarray(_GAUSS_W) * half, dtype=np.float64)

    def distance_at_m(self, t_s: float) -> float:
        """Path length flown by ``t_s``: a table made at construction plus one quadrature.

        Examples
        --------
        >>> limits = Limits(8.0, 3.0)
        >>> turn = plan_turn((0, 0), (8.0, 0.0), (0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
        >>> turn.distance_at_m(-1.0), turn.distance_at_m(1e9) == turn.length_m
        (0.0, True)
        """
        times, lengths = self.arc_times_s, self.arc_lengths_m
        if t_s <= 0.0:
            return 0.0
        if t_s >= self.duration_s:
            return lengths[-1]
        i = bisect.bisect_right(times, t_s) - 1
        if t_s == times[i]:
            return lengths[i]
        extra = self._arc_m(np.array([times[i]]), np.array([t_s]))
        return lengths[i] + float(extra[0])

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        """Path length flown at ``speed_m_s`` or faster: exact crossings, quadrature between.

        Examples
        --------
        >>> limits = Limits(8.0, 3.0)
        >>> turn = plan_turn((0, 0), (8.0, 0.0), (0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
        >>> turn.distance_above_speed_m(0.0) == turn.length_m, turn.distance_above_speed_m(8.5)
        (True, 0.0)
        """
        if speed_m_s <= 0.0:
            return self.length_m
        bound_sq = speed_m_s * speed_m_s
        ends = [*self.section_times_s[1:], self.duration_s]
        cuts: list[float] = []
        for t0, t1, s in zip(self.section_times_s, ends, self.sections, strict=True):
            # |v|^2 - speed^2 as a quartic in the local time, constant term first.
            vx = np.array([s[2], s[4], s[6] / 2.0])
            vy = np.array([s[3], s[5], s[7] / 2.0])
            quartic = np.convolve(vx, vx) + np.convolve(vy, vy)
            quartic[0] -= bound_sq
            cuts.append(t0)
            nonzero = np.nonzero(np.abs(quartic) > 1e-15 * np.max(np.abs(quartic)))[0]
            if nonzero.size and nonzero[-1] > 0:
                roots = np.roots(quartic[: nonzero[-1] + 1][::-1])
                real = roots.real[np.abs(roots.imag) <= 1e-9]
                cuts.extend(t0 + float(r) for r in real if 0.0 < r < t1 - t0)
        cuts.append(self.duration_s)
        cuts = sorted(cuts)
        total = 0.0
        for a, b in itertools.pairwise(cuts):
            if b > a and self._speeds(np.array([(a + b) / 2.0]))[0] >= speed_m_s:
                pieces = max(math.ceil((b - a) / _ARC_PIECE_S), 1)
                edges = np.linspace(a, b, pieces + 1)
                total += float(np.sum(self._arc_m(edges[:-1], edges[1:])))
        return total


def _arc_table(turn: TurnSegment) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Times and cumulative path lengths at piece boundaries.

    No piece spans two sections or a critical point of ``|v|^2``: where the speed touches zero it
    has a kink, which Gauss-Legendre only integrates accurately at the end of a piece.
    """
    ends = [*turn.section_times_s[1:], turn.duration_s]
    edges: list[float] = []
    for t0, t1, (_, _, vx, vy, ax, ay, jx, jy) in zip(
        turn.section_times_s, ends, turn.sections, strict=True
    ):
        cuts = [0.0, t1 - t0]
        c3 = 0.5 * (jx * jx + jy * jy)
        if c3 > 0.0:
            c2 = 1.5 * (ax * jx + ay * jy)
            c1 = vx * jx + ax * ax + vy * jy + ay * ay
            roots = cubic_roots(c3, c2, c1, vx * ax + vy * ay)
            cuts += [r for r in roots if 0.0 < r < t1 - t0]
        elif ax != 0.0 or ay != 0.0:  # |v|^2 is a quadratic with its minimum where v . a = 0
            cuts += [r for r in [-(vx * ax + vy * ay) / (ax * ax + ay * ay)] if 0.0 < r < t1 - t0]
        cuts = sorted(set(cuts))
        for a, b in itertools.pairwise(cuts):
            pieces = max(math.ceil((b - a) / _ARC_PIECE_S), 1)
            edges.extend((t0 + np.linspace(a, b, pieces + 1)[:-1]).tolist())
    edges.append(turn.duration_s)
    grid = np.asarray(edges)
    lengths = np.concatenate(([0.0], np.cumsum(turn._arc_m(grid[:-1], grid[1:]))))
    return tuple(edges), tuple(lengths.tolist())


def _unit(v: Vec2) -> Vec2 | None:
    norm = math.hypot(*v)
    return (v[0] / norm, v[1] / norm) if norm > _AT_REST else None


def plan_turn(
    start_xy_m: Vec2,
    start_velocity_xy_m_s: Vec2,
    end_xy_m: Vec2,
    end_velocity_xy_m_s: Vec2,
    limits: Limits,
    *,
    jerk_max_m_s3: float,
) -> TurnSegment:
    """The quickest jerk-limited move found between two moving states, within the norm limits.

    Acceleration is zero at both ends; ``|v| <= limits.v_max_m_s`` and ``|a| <= limits.a_max_m_s2``
    throughout, and the jerk is at most ``jerk_max_m_s3`` on each axis of the turn's frame (along
    and across the start velocity). See the module notes for the method.

    Raises
    ------
    TrajectoryError
        For a non-finite or out-of-range value (named in the message), or where no candidate keeps
        the limits.

    Examples
    --------
    A boustrophedon turn at 8 m/s onto the next line 6 m away: the velocity reversal alone needs
    ``2 v / a = 5.33 s``.

    >>> limits = Limits(8.0, 3.0)
    >>> turn = plan_turn((0.0, 0.0), (8.0, 0.0), (0.0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
    >>> turn.kind, 5.33 < turn.duration_s < 5.33 + 0.6
    ('turn', True)
    >>> turn.peak_velocity_m_s <= 8.0 * (1 + 1e-9), turn.peak_acceleration_m_s2 <= 3.0 * (1 + 1e-9)
    (True, True)
    >>> round(turn.overshoot_start_m, 1), round(turn.overshoot_end_m, 1)
    (12.2, 12.2)
    >>> plan_turn((0.0, 0.0), (9.0, 0.0), (0.0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
    Traceback (most recent call last):
    ...
    shared.trajectory.base.TrajectoryError: start_velocity_xy_m_s: speed 9.0 m/s > v_max_m_s 8.0
    """
    if not isinstance(limits, Limits):
        raise TrajectoryError(f"limits must be a Limits, got {limits!r}")
    p0 = check_vec2("start_xy_m", start_xy_m)
    v0 = check_vec2("start_velocity_xy_m_s", start_velocity_xy_m_s)
    p1 = check_vec2("end_xy_m", end_xy_m)
    v1 = check_vec2("end_velocity_xy_m_s", end_velocity_xy_m_s)
    jerk = check_finite("jerk_max_m_s3", jerk_max_m_s3)
    if jerk <= 0.0:
        raise TrajectoryError(f"jerk_max_m_s3 must be > 0, got {jerk_max_m_s3!r}")
    v_max = limits.v_max_m_s
    for name, v in (("start_velocity_xy_m_s", v0), ("end_velocity_xy_m_s", v1)):
        if math.hypot(*v) > v_max * (1.0 + SPEED_TOL):
            raise TrajectoryError(f"{name}: speed {math.hypot(*v)!r} m/s > v_max_m_s {v_max!r}")
    if p0 == p1 and v0 == v1:
        raise TrajectoryError(f"a turn needs distinct start and end states, got {p0}, {v0} twice")
    chord = (p1[0] - p0[0], p1[1] - p0[1])
    frame_u = _unit(v0) or _unit(v1) or _unit(chord) or (1.0, 0.0)
    ux, uy = frame_u

    def to_frame(v: Vec2, quantum: float) -> Vec2:
        # Rounded to a fine grid, so that the round-off of rotating a problem does not reach
        # Ruckig: where several profiles of one axis have the same duration (a stretched cross
        # axis), which one it returns can jump on a 1e-15 change of the input. The grid also
        # makes a component meant to be zero (no along shift, the same heading) exactly zero.
        u, w = v[0] * ux + v[1] * uy, -v[0] * uy + v[1] * ux
        return (round(u / quantum) * quantum, round(w / quantum) * quantum)

    quantum_m_s = QUANTUM_V * v_max
    speed0 = min(round(math.hypot(*v0) / quantum_m_s) * quantum_m_s, v_max)
    problem = TurnProblem(
        end_m=to_frame(chord, QUANTUM_M),
        # Exactly along u (no round-off across), and within the limit the axes are given.
        start_velocity_m_s=(speed0, 0.0) if _unit(v0) else (0.0, 0.0),
        end_velocity_m_s=to_frame(v1, quantum_m_s),
        v_max_m_s=v_max,
        a_max_m_s2=limits.a_max_m_s2,
        jerk_max_m_s3=jerk,
    )
    solution = search_turn(problem)
    duration = solution.duration_s
    sections: list[Section] = []
    for pu, pw, vu, vw, au, aw, ju, jw in solution.sections:
        px, py = _rotate(frame_u, pu, pw)
        vx, vy = _rotate(frame_u, vu, vw)
        ax, ay = _rotate(frame_u, au, aw)
        jx, jy = _rotate(frame_u, ju, jw)
        sections.append((p0[0] + px, p0[1] + py, vx, vy, ax, ay, jx, jy))
    peak_accel = max(math.hypot(s[4], s[5]) for s in sections)
    end_direction = _unit(v1) or frame_u
    section_times = tuple(solution.section_times_s)
    turn = TurnSegment(
        start_xy_m=p0,
        end_xy_m=p1,
        start_velocity_xy_m_s=v0,
        end_velocity_xy_m_s=v1,
        limits=limits,
        jerk_max_m_s3=jerk,
        duration_s=duration,
        frame_u_xy=frame_u,
        axis_velocity_max_m_s=solution.axis_velocity_max_m_s,
        axis_acceleration_max_m_s2=solution.axis_acceleration_max_m_s2,
        cross_timing=solution.cross_timing,
        section_times_s=section_times,
        sections=tuple(sections),
        peak_velocity_m_s=solution.peak_speed_m_s,
        peak_acceleration_m_s2=peak_accel,
        overshoot_start_m=max(
            _projection_max(section_times, tuple(sections), duration, p0, frame_u), 0.0
        ),
        overshoot_end_m=max(
            _projection_max(
                section_times, tuple(sections), duration, p1, (-end_direction[0], -end_direction[1])
            ),
            0.0,
        ),
    )
    arc_times, arc_lengths = _arc_table(turn)
    object.__setattr__(turn, "arc_times_s", arc_times)
    object.__setattr__(turn, "arc_lengths_m", arc_lengths)
    return turn


def turn_overshoot_m(turn: TurnSegment) -> float:
    """The run-out a turn needs beyond its lines: the larger of its two overshoots.

    Examples
    --------
    >>> limits = Limits(8.0, 3.0)
    >>> turn = plan_turn((0.0, 0.0), (8.0, 0.0), (0.0, 6.0), (-8.0, 0.0), limits, jerk_max_m_s3=10)
    >>> turn_overshoot_m(turn) == max(turn.overshoot_start_m, turn.overshoot_end_m)
    True
    """
    return max(turn.overshoot_start_m, turn.overshoot_end_m)
