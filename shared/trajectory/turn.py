"""Stop-free flight pieces: a cruise at one speed and a jerk-limited turn between moving states.

A stop-free flight style flies each line at one cruise speed (:class:`CruiseSegment`) and turns
between lines without stopping (:func:`plan_turn`).

The turn. Ruckig computes per-axis time-optimal, jerk-limited state-to-state profiles and
synchronises the axes to one duration. The limits here are norms in the plane (``|v| <= v_max``,
``|a| <= a_max``), so the turn is planned in its own frame (``u`` along the start velocity, ``w``
across) with the budgets split between the axes:

- acceleration ``a_u = a_max cos(phi)``, ``a_w = a_max sin(phi)``: the norm can never exceed
  ``a_max``;
- velocity: a box ``v_u <= vu_max``, ``v_w <= vw_max`` does not bound the norm, so each candidate's
  peak speed is computed exactly (roots of the derivative of ``|v|^2``, a cubic in each section)
  and candidates above ``v_max`` are rejected;
- jerk: ``jerk_max`` per axis of the turn frame.

How the cross axis is timed matters as much: synchronised, Ruckig stretches it over the whole
turn, so it moves sideways while the along axis still cruises at ``v_max`` (say before the
reversal of a turn onto a line shifted backwards), which breaks the speed norm. So there are
three timings (:data:`CROSS_TIMINGS`): synchronised; cross axis unsynchronised (time-optimal from
the start, then holding); and cross axis unsynchronised in the time-reversed problem (from the end
state backwards to the start, so time-optimal up to the end), sampled in forward time. An
unsynchronised axis that reaches a moving target early drifts on at the target velocity, so the
cross-first timing is used only where the end has no cross velocity, and every candidate must end
at the end state.

``phi``, ``vw_max`` (with ``vu_max`` either ``v_max`` or the rest of the speed circle,
``sqrt(v_max^2 - vw_max^2)``) and the timing are searched for the shortest duration: a fixed
grid (Ruckig only), the speed check in order of duration until a few feasible candidates are
found, then golden-section refinements of ``phi`` and ``vw_max`` around them (a probe is checked
only if it would be quicker than the best so far). The search is deterministic and bounded (a fixed
number of Ruckig calls) and near, not exactly, time-optimal: a denser search finds turns about 1 %
quicker on average over random problems, up to some 10 % for slow turns onto far lines. Where the
grid has no feasible candidate (slow turns onto a line shifted far along), ever lower cross speed
limits are tried: feasible, but slow.

The result is stored as its sections (the union of both axes' phase boundaries), each a cubic in
time, already rotated to the caller's frame; sampling evaluates the cubic. For a boustrophedon
turn (end velocity antiparallel to the start velocity) the duration is bounded below by the
velocity reversal ``2 v / a_max``.

The kinds ``"cruise"`` and ``"turn"`` are not (yet) wire segment kinds
(:class:`shared.messages.SegmentKind`): nothing sends these segments.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from shared.trajectory.base import (
    Limits,
    TrajectoryError,
    TrajectorySample,
    Vec2,
    check_finite,
    check_vec2,
)

__all__ = [
    "CROSS_TIMINGS",
    "CRUISE_KIND",
    "TURN_JERK_M_S3",
    "TURN_KIND",
    "CruiseSegment",
    "TurnSegment",
    "plan_turn",
    "turn_overshoot_m",
]

FloatArray = npt.NDArray[np.float64]

CRUISE_KIND = "cruise"
TURN_KIND = "turn"
TURN_JERK_M_S3 = 10.0
"""The jerk limit recommended for turns: a turn onto a line 4-6 m away at 8 m/s with 3 m/s^2 then
takes at most ``2 v / a + 0.5 s`` (jerk 5 m/s^3 needs about 0.25 s more)."""
CROSS_TIMINGS = ("synchronised", "cross first", "cross last")
"""How a turn times its cross axis, by mode (see the module notes)."""

_ZERO: Vec2 = (0.0, 0.0)
_SPEED_TOL = 1e-9  # relative slack on the speed limit, for round-off at the extrema
_AT_REST = 1e-9  # m/s: below this a speed has no direction
_QUANTUM_M = 1e-9  # m: the grid of turn-frame positions given to Ruckig
_QUANTUM_V = 1e-12  # of v_max: the grid of turn-frame velocities given to Ruckig
_PHI_GRID = 12
_VW_FRACTIONS = (0.1, 0.3, 0.6, 0.8, 0.9, 1.0)
_GOLDEN_STEPS = 10
_SEEDS = 2  # grid candidates refined (each from a different family)
# How the cross axis is timed: synchronised with the along axis (stretched over the whole turn),
# unsynchronised (time-optimal from the start, then holding), or unsynchronised in the
# time-reversed problem (time-optimal up to the end). A cross move while the along axis still
# cruises at v_max would break the speed norm; the last two keep it inside the reversal.
_SYNCED, _CROSS_FIRST, _CROSS_LAST = 0, 1, 2
_MODES = (_SYNCED, _CROSS_FIRST, _CROSS_LAST)
# Durations are compared in whole ticks: many candidates tie (the along axis alone sets the
# duration), and round-off (say from rotating the problem) must not decide between them.
_TICK_S = 1e-9
_ARC_PIECE_S = 0.1  # longest piece of the arc-length table
_GAUSS_X, _GAUSS_W = (a.tolist() for a in np.polynomial.legendre.leggauss(8))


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


# --- the turn's sections -------------------------------------------------------------------------

# One section: the state at its start, in the caller's frame, and the constant jerk over it:
# (px, py, vx, vy, ax, ay, jx, jy).
_Section = tuple[float, float, float, float, float, float, float, float]


@dataclass(frozen=True, slots=True)
class _Phase:
    """One constant-jerk phase of one axis: its start time and start state."""

    t0_s: float
    p_m: float
    v_m_s: float
    a_m_s2: float
    j_m_s3: float


def _axis_phases(profile: object, duration_s: float) -> list[_Phase]:
    """The constant-jerk phases of one Ruckig axis profile, brake pre-trajectory included."""
    phases: list[_Phase] = []
    t = 0.0
    brake = getattr(profile, "brake")  # noqa: B009 - ruckig has no stubs; keep the access explicit
    for k in range(2):
        dt = float(brake.t[k])
        if float(brake.duration) > 0.0 and dt > 0.0:
            phases.append(
                _Phase(
                    t, float(brake.p[k]), float(brake.v[k]), float(brake.a[k]), float(brake.j[k])
                )
            )
            t += dt
    ts, ps, vs, accs, js = (getattr(profile, name) for name in ("t", "p", "v", "a", "j"))
    for k in range(7):
        dt = float(ts[k])
        if dt > 0.0:
            phases.append(_Phase(t, float(ps[k]), float(vs[k]), float(accs[k]), float(js[k])))
            t += dt
    if t < duration_s:  # an axis done early holds its end velocity (zero acceleration)
        phases.append(_Phase(t, float(ps[7]), float(vs[7]), 0.0, 0.0))
    if not phases:
        phases.append(_Phase(0.0, float(ps[7]), float(vs[7]), 0.0, 0.0))
    return phases


def _phase_state(phase: _Phase, t_s: float) -> tuple[float, float, float, float]:
    dt = t_s - phase.t0_s
    j, a, v, p = phase.j_m_s3, phase.a_m_s2, phase.v_m_s, phase.p_m
    return (
        p + dt * (v + dt * (a / 2.0 + dt * j / 6.0)),
        v + dt * (a + dt * j / 2.0),
        a + dt * j,
        j,
    )


def _sections(
    trajectory: Trajectory, duration_s: float, *, reverse: bool
) -> tuple[list[float], list[_Section]]:
    """Section start times (the union of both axes' phases) and turn-frame state at each start.

    ``reverse``: the trajectory solves the time-reversed problem; the sections are returned in
    forward time (``t -> T - t``: velocity and jerk change sign, position and acceleration do not).
    """
    axes = [_axis_phases(p, duration_s) for p in trajectory.profiles[0]]
    starts = [[ph.t0_s for ph in axis] for axis in axes]
    times = sorted({t for axis in starts for t in axis if t < duration_s})

    def state_at(t: float, *, before: bool) -> _Section:
        per_axis = []
        for axis, axis_starts in zip(axes, starts, strict=True):
            k = (bisect.bisect_left if before else bisect.bisect_right)(axis_starts, t) - 1
            per_axis.append(_phase_state(axis[max(k, 0)], t))
        (pu, vu, au, ju), (pw, vw, aw, jw) = per_axis
        return (pu, pw, vu, vw, au, aw, ju, jw)

    if not reverse:
        return times, [state_at(t, before=False) for t in times]
    ends = [*times[1:], duration_s]
    forward_times = [duration_s - t for t in reversed(ends)]
    forward_states = []
    for t in reversed(ends):
        pu, pw, vu, vw, au, aw, ju, jw = state_at(t, before=True)  # the end of the section
        forward_states.append((pu, pw, -vu, -vw, au, aw, -ju, -jw))
    forward_times[0] = 0.0
    return forward_times, forward_states


def _cubic_roots(c3: float, c2: float, c1: float, c0: float) -> list[float]:
    """Real roots of ``c3 t^3 + c2 t^2 + c1 t + c0`` (``c3 != 0``), plus the real part of a complex
    pair (harmless extra candidates that guard near-double roots), each polished by Newton steps."""
    b, c, d = c2 / c3, c1 / c3, c0 / c3
    p = c - b * b / 3.0
    q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d
    disc = (q / 2.0) ** 2 + (p / 3.0) ** 3
    if disc > 0.0:
        root = math.sqrt(disc)
        y = math.copysign(abs(-q / 2.0 + root) ** (1 / 3), -q / 2.0 + root) + math.copysign(
            abs(-q / 2.0 - root) ** (1 / 3), -q / 2.0 - root
        )
        ys = [y, -y / 2.0]
    elif p < 0.0:
        r = 2.0 * math.sqrt(-p / 3.0)
        arg = max(-1.0, min(1.0, 3.0 * q / (p * r)))
        theta = math.acos(arg) / 3.0
        ys = [r * math.cos(theta - 2.0 * math.pi * k / 3.0) for k in range(3)]
    else:
        ys = [0.0]
    roots = []
    for y in ys:
        x = y - b / 3.0
        for _ in range(2):
            slope = (3.0 * x + 2.0 * b) * x + c
            if slope == 0.0:
                break
            x -= (((x + b) * x + c) * x + d) / slope
        roots.append(x)
    return roots


def _peak_speed_sq(
    times: list[float],
    states: list[_Section],
    duration_s: float,
    stop_above_sq: float = math.inf,
) -> float:
    """Exact maximum of ``|v|^2`` over the sections.

    In a section ``|v|^2`` is a quartic in the local time; its maximum is at an end of the section
    or at a real root of its derivative, a cubic whose leading coefficient is the squared jerk
    norm. Without jerk the quartic is a convex quadratic: its maximum is at an end. Returns as
    soon as a value above ``stop_above_sq`` is found (a screening of candidates).
    """
    best = 0.0
    for _, _, vu, vw, *_ in states:  # the section starts first: cheap, and often decisive
        best = max(best, vu * vu + vw * vw)
    if best > stop_above_sq:
        return best
    ends = [*times[1:], duration_s]
    for t0, t1, (_, _, vu, vw, au, aw, ju, jw) in zip(times, ends, states, strict=True):
        length = t1 - t0
        taus = [0.0, length]
        c3 = 0.5 * (ju * ju + jw * jw)
        if c3 > 0.0:
            c2 = 1.5 * (au * ju + aw * jw)
            c1 = vu * ju + au * au + vw * jw + aw * aw
            c0 = vu * au + vw * aw
            taus += [r for r in _cubic_roots(c3, c2, c1, c0) if 0.0 < r < length]
        for tau in taus:
            su = vu + tau * (au + tau * ju / 2.0)
            sw = vw + tau * (aw + tau * jw / 2.0)
            best = max(best, su * su + sw * sw)
        if best > stop_above_sq:
            return best
    return best


@dataclass(frozen=True, slots=True)
class _Problem:
    """The turn in its own frame (``u`` along the start velocity, ``w`` across)."""

    end_m: Vec2
    start_velocity_m_s: Vec2
    end_velocity_m_s: Vec2
    v_max_m_s: float
    a_max_m_s2: float
    jerk_max_m_s3: float


@dataclass(frozen=True, slots=True)
class _Choice:
    """The axis limits of a candidate: acceleration split angle, cross and along speed limits."""

    phi_rad: float
    vw_max_m_s: float
    circle: bool  # vu_max is sqrt(v_max^2 - vw_max^2) (True) or v_max (False)
    mode: int  # one of _MODES


def _ticks(duration_s: float) -> float:
    """A duration in whole ticks, for comparisons (infinite stays infinite)."""
    return float(round(duration_s / _TICK_S)) if math.isfinite(duration_s) else math.inf


class _Search:
    """Ruckig calls for one turn: candidates in, the quickest feasible one kept."""

    def __init__(self, problem: _Problem) -> None:
        self.problem = problem
        self.otg = Ruckig(2)
        (v0u, v0w), (v1u, v1w) = problem.start_velocity_m_s, problem.end_velocity_m_s
        forward = ((0.0, 0.0), (v0u, v0w), problem.end_m, (v1u, v1w))
        backward = (problem.end_m, (-v1u, -v1w), (0.0, 0.0), (-v0u, -v0w))
        self.inputs = []
        for mode in _MODES:
            p_from, v_from, p_to, v_to = backward if mode == _CROSS_LAST else forward
            inp = InputParameter(2)
            inp.current_position, inp.current_velocity = list(p_from), list(v_from)
            inp.target_position, inp.target_velocity = list(p_to), list(v_to)
            inp.current_acceleration = inp.target_acceleration = [0.0, 0.0]
            inp.max_jerk = [problem.jerk_max_m_s3, problem.jerk_max_m_s3]
            if mode != _SYNCED:
                inp.per_dof_synchronization = [Synchronization.Time, Synchronization.No]
            self.inputs.append(inp)
        self.best_duration_s = math.inf
        self.best: tuple[_Choice, Trajectory] | None = None

    def axis_limits(self, choice: _Choice) -> tuple[float, float, float, float] | None:
        """``(vu_max, vw_max, au_max, aw_max)``, or None where the end velocity is outside."""
        p = self.problem
        v_max, (end_u, end_w) = p.v_max_m_s, p.end_velocity_m_s
        vu = math.sqrt(max(v_max**2 - choice.vw_max_m_s**2, 0.0)) if choice.circle else v_max
        vw = choice.vw_max_m_s
        # An end speed at v_max may come out a few ulps above it once rotated into the frame.
        slack = v_max * (_SPEED_TOL + _QUANTUM_V)
        if abs(end_u) > vu + slack or abs(end_w) > vw + slack:
            return None
        vu, vw = max(vu, abs(end_u)), max(vw, abs(end_w))
        au = p.a_max_m_s2 * math.cos(choice.phi_rad)
        aw = p.a_max_m_s2 * math.sin(choice.phi_rad)
        if vu <= 0.0 or au <= 0.0 or aw <= 0.0:
            return None
        return vu, vw, au, aw

    def calculate(self, choice: _Choice) -> Trajectory | None:
        """Ruckig's synchronised profile for the candidate's axis limits (None if it fails)."""
        limits = self.axis_limits(choice)
        if limits is None:
            return None
        if choice.mode == _CROSS_FIRST and self.problem.end_velocity_m_s[1] != 0.0:
            return None  # it would reach its target early and drift on (see keeps_speed)
        vu, vw, au, aw = limits
        inp = self.inputs[choice.mode]
        inp.max_velocity = [vu, vw]
        inp.max_acceleration = [au, aw]
        trajectory = Trajectory(2)
        try:
            result = self.otg.calculate(inp, trajectory)
        except (RuckigError, ValueError):  # ValueError: a result code the bindings do not know
            return None
        return trajectory if result in (Result.Working, Result.Finished) else None

    def keeps_speed(self, trajectory: Trajectory, mode: int) -> bool:
        """Whether the candidate keeps the speed norm and really ends at the end state.

        An unsynchronised axis that reaches a moving target early keeps moving at the target
        velocity (Ruckig extrapolates), so it would end beyond its target: such a candidate is
        rejected here.
        """
        duration = float(trajectory.duration)
        times, states = _sections(trajectory, duration, reverse=mode == _CROSS_LAST)
        pu, pw, vu, vw, au, aw, ju, jw = states[-1]
        last = _phase_state(_Phase(times[-1], pu, vu, au, ju), duration)
        cross = _phase_state(_Phase(times[-1], pw, vw, aw, jw), duration)
        p = self.problem
        scale_m = 1.0 + math.hypot(*p.end_m)
        if (
            abs(last[0] - p.end_m[0]) > 1e-6 * scale_m
            or abs(cross[0] - p.end_m[1]) > 1e-6 * scale_m
            or abs(last[1] - p.end_velocity_m_s[0]) > 1e-6 * p.v_max_m_s
            or abs(cross[1] - p.end_velocity_m_s[1]) > 1e-6 * p.v_max_m_s
        ):
            return False
        bound_sq = (p.v_max_m_s * (1.0 + _SPEED_TOL)) ** 2
        return _peak_speed_sq(times, states, duration, bound_sq) <= bound_sq

    def duration_s(self, choice: _Choice) -> float:
        """The candidate's duration if it keeps the speed norm (it becomes the best if quicker)."""
        trajectory = self.calculate(choice)
        if trajectory is None:
            return math.inf
        duration = float(trajectory.duration)
        if not _ticks(duration) < _ticks(self.best_duration_s):
            return duration  # no quicker: its speed need not be checked
        if not self.keeps_speed(trajectory, choice.mode):
            return math.inf
        self.best_duration_s, self.best = duration, (choice, trajectory)
        return duration

    def grid(self, choices: list[_Choice]) -> list[_Choice]:
        """Seeds for the refinement: the quickest feasible grid candidate of a few families.

        Durations first (Ruckig only), then the speed check in order of duration, so that few
        candidates are checked; a family is one timing mode, along limit and cross limit, and the
        first ``_SEEDS`` families to yield a feasible candidate give one seed each. Among
        candidates of the same duration (in whole ticks, as when the along axis alone sets it) the
        first in grid order wins, so that round-off (say from rotating the problem) does not change
        the choice.
        """
        timed = []
        for index, choice in enumerate(choices):
            trajectory = self.calculate(choice)
            if trajectory is not None:
                timed.append((float(trajectory.duration), index, choice, trajectory))
        timed.sort(key=lambda item: (_ticks(item[0]), item[1]))
        seeds: list[_Choice] = []
        families: set[tuple[int, bool, float]] = set()
        for duration, _, choice, trajectory in timed:
            family = (choice.mode, choice.circle, choice.vw_max_m_s)
            if family in families or not self.keeps_speed(trajectory, choice.mode):
                continue
            seed = choice
            if self.best is None:
                ties = [c for c in timed if _ticks(c[0]) == _ticks(duration)]
                for _, _, tie, tie_trajectory in sorted(ties, key=lambda item: item[1]):
                    if tie_trajectory is trajectory or self.keeps_speed(tie_trajectory, tie.mode):
                        self.best_duration_s = float(tie_trajectory.duration)
                        self.best = (tie, tie_trajectory)
                        seed = tie
                        break
            families.add((seed.mode, seed.circle, seed.vw_max_m_s))
            seeds.append(seed)
            if len(seeds) == _SEEDS:
                break
        return seeds

    def golden(self, base: _Choice, lo: float, hi: float, vary: str) -> None:
        """Golden-section refinement of one parameter of ``base`` over ``[lo, hi]``.

        Infeasible probes count as infinitely slow; the best feasible probe is kept either way,
        so a refinement never makes the result worse than the grid.
        """

        def at(x: float) -> float:
            choice = (
                _Choice(x, base.vw_max_m_s, base.circle, base.mode)
                if vary == "phi"
                else _Choice(base.phi_rad, x, base.circle, base.mode)
            )
            return self.duration_s(choice)

        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = lo, hi
        c, d = b - ratio * (b - a), a + ratio * (b - a)
        fc, fd = at(c), at(d)
        for _ in range(_GOLDEN_STEPS):
            if _ticks(fc) <= _ticks(fd):
                b, d, fd = d, c, fc
                c = b - ratio * (b - a)
                fc = at(c)
            else:
                a, c, fc = c, d, fd
                d = a + ratio * (b - a)
                fd = at(d)


def _search(problem: _Problem) -> tuple[_Choice, Trajectory]:
    search = _Search(problem)
    v_max = problem.v_max_m_s
    vw_lo = abs(problem.end_velocity_m_s[1])
    phis = [(k + 0.5) / _PHI_GRID * math.pi / 2.0 for k in range(_PHI_GRID)]
    # With an end velocity across, its own cross speed is a candidate limit too: with the rest of
    # the speed circle along, it is the one box that contains the end velocity at v_max.
    fractions = (0.0, *_VW_FRACTIONS) if vw_lo > 0.0 else _VW_FRACTIONS
    vws = sorted({vw_lo + (v_max - vw_lo) * f for f in fractions})
    seeds = search.grid(
        [
            _Choice(phi, vw, circle, mode)
            for mode in _MODES
            for circle in (False, True)
            for vw in vws
            for phi in phis
        ]
    )
    # Slow turns onto a line shifted far along (v^2 / a small against the shift) leave no room to
    # move across at the grid's speeds while the along axis cruises at v_max; much lower cross
    # limits stretch the along axis too, which then slows down. Feasible, though far from
    # time-optimal: such a pair of lines is better joined by a turn plus a cruise.
    fallback = [vw_lo + (v_max - vw_lo) * _VW_FRACTIONS[0] * 0.5**k for k in range(1, 9)]
    for vw in fallback if search.best is None else ():
        seeds = search.grid(
            [
                _Choice(phi, vw, circle, mode)
                for mode in _MODES
                for circle in (False, True)
                for phi in phis
            ]
        )
        if search.best is not None:
            vws = sorted({*vws, *fallback})
            break
    if search.best is None:
        raise TrajectoryError(
            f"no turn keeps |v| <= {v_max} m/s and |a| <= {problem.a_max_m_s2} m/s^2 from "
            f"velocity {problem.start_velocity_m_s} to {problem.end_velocity_m_s} (turn frame) "
            f"over {problem.end_m} m"
        )
    step = math.pi / 2.0 / _PHI_GRID

    def refine_phi(base: _Choice) -> None:
        lo, hi = max(base.phi_rad - step, 1e-6), min(base.phi_rad + step, math.pi / 2.0 - 1e-6)
        search.golden(base, lo, hi, "phi")

    for seed in seeds:
        refine_phi(seed)
    best = search.best[0]
    i = bisect.bisect_left(vws, best.vw_max_m_s)
    lo = vws[i - 1] if i > 0 else vw_lo
    hi = vws[i + 1] if i + 1 < len(vws) else v_max
    if hi > lo:
        search.golden(best, lo, hi, "vw")
    refine_phi(search.best[0])
    return search.best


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
    sections: tuple[_Section, ...],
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
    sections: tuple[_Section, ...]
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

    def _section_at(self, t_s: float) -> tuple[_Section, float]:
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
            roots = _cubic_roots(c3, c2, c1, vx * ax + vy * ay)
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
        if math.hypot(*v) > v_max * (1.0 + _SPEED_TOL):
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

    quantum_m_s = _QUANTUM_V * v_max
    speed0 = min(round(math.hypot(*v0) / quantum_m_s) * quantum_m_s, v_max)
    problem = _Problem(
        end_m=to_frame(chord, _QUANTUM_M),
        # Exactly along u (no round-off across), and within the limit the axes are given.
        start_velocity_m_s=(speed0, 0.0) if _unit(v0) else (0.0, 0.0),
        end_velocity_m_s=to_frame(v1, quantum_m_s),
        v_max_m_s=v_max,
        a_max_m_s2=limits.a_max_m_s2,
        jerk_max_m_s3=jerk,
    )
    choice, trajectory = _search(problem)
    duration = float(trajectory.duration)
    times, states = _sections(trajectory, duration, reverse=choice.mode == _CROSS_LAST)
    peak_speed = math.sqrt(_peak_speed_sq(times, states, duration))
    sections: list[_Section] = []
    for pu, pw, vu, vw, au, aw, ju, jw in states:
        px, py = _rotate(frame_u, pu, pw)
        vx, vy = _rotate(frame_u, vu, vw)
        ax, ay = _rotate(frame_u, au, aw)
        jx, jy = _rotate(frame_u, ju, jw)
        sections.append((p0[0] + px, p0[1] + py, vx, vy, ax, ay, jx, jy))
    peak_accel = max(math.hypot(s[4], s[5]) for s in sections)
    limits_uw = _Search(problem).axis_limits(choice)  # cheap: no Ruckig call
    assert limits_uw is not None  # the choice came out of the search
    end_direction = _unit(v1) or frame_u
    section_times = tuple(times)
    turn = TurnSegment(
        start_xy_m=p0,
        end_xy_m=p1,
        start_velocity_xy_m_s=v0,
        end_velocity_xy_m_s=v1,
        limits=limits,
        jerk_max_m_s3=jerk,
        duration_s=duration,
        frame_u_xy=frame_u,
        axis_velocity_max_m_s=(limits_uw[0], limits_uw[1]),
        axis_acceleration_max_m_s2=(limits_uw[2], limits_uw[3]),
        cross_timing=CROSS_TIMINGS[choice.mode],
        section_times_s=section_times,
        sections=tuple(sections),
        peak_velocity_m_s=peak_speed,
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
