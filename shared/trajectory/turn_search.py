"""How a turn is found: Ruckig per axis, the budgets split, the speed norm checked exactly.

Ruckig computes per-axis time-optimal, jerk-limited state-to-state profiles and synchronises the
axes to one duration. The limits here are norms in the plane (``|v| <= v_max``,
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

The result comes out as sections of constant jerk in the turn frame (the union of both axes'
phase boundaries); :mod:`shared.trajectory.turn` rotates them into the caller's frame.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

from ruckig import InputParameter, Result, Ruckig, RuckigError, Synchronization, Trajectory

from shared.golden import golden_section
from shared.trajectory.base import TrajectoryError, Vec2

__all__ = [
    "CROSS_TIMINGS",
    "QUANTUM_M",
    "QUANTUM_V",
    "SPEED_TOL",
    "Section",
    "TurnProblem",
    "TurnSolution",
    "cubic_roots",
    "peak_speed_sq",
    "search_turn",
]

CROSS_TIMINGS = ("synchronised", "cross first", "cross last")
"""How a turn times its cross axis, by mode (see the module notes)."""
SPEED_TOL = 1e-9  # relative slack on the speed limit, for round-off at the extrema
QUANTUM_M = 1e-9  # m: the grid of turn-frame positions given to Ruckig
QUANTUM_V = 1e-12  # of v_max: the grid of turn-frame velocities given to Ruckig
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

# One section: the state at its start and the constant jerk over it, in the turn frame (turn.py
# keeps the same layout in the caller's frame): (pu, pw, vu, vw, au, aw, ju, jw).
Section = tuple[float, float, float, float, float, float, float, float]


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
) -> tuple[list[float], list[Section]]:
    """Section start times (the union of both axes' phases) and turn-frame state at each start.

    ``reverse``: the trajectory solves the time-reversed problem; the sections are returned in
    forward time (``t -> T - t``: velocity and jerk change sign, position and acceleration do not).
    """
    axes = [_axis_phases(p, duration_s) for p in trajectory.profiles[0]]
    starts = [[ph.t0_s for ph in axis] for axis in axes]
    times = sorted({t for axis in starts for t in axis if t < duration_s})

    def state_at(t: float, *, before: bool) -> Section:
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


def cubic_roots(c3: float, c2: float, c1: float, c0: float) -> list[float]:
    """Real roots of ``c3 t^3 + c2 t^2 + c1 t + c0`` (``c3 != 0``), plus the real part of a complex
    pair (harmless extra candidates that guard near-double roots), each polished by Newton steps.

    Examples
    --------
    >>> sorted(round(r, 9) for r in cubic_roots(1.0, 0.0, -7.0, 6.0))  # (t - 1)(t - 2)(t + 3)
    [-3.0, 1.0, 2.0]
    """
    b, c, d = c2 / c3, c1 / c3, c0 / c3
    size = max(abs(b), math.sqrt(abs(c)), abs(d) ** (1.0 / 3.0))
    if size == 0.0:
        return [0.0]
    if not _SCALE_LOW < size < _SCALE_HIGH:
        # Coefficients so small (or large) that their squares and cubes under- (over-)flow:
        # solve for u = t / 2^k, with 2^k about the roots' size (a power of two, so exact).
        k = math.frexp(size)[1]
        scaled = _monic_roots(b * 2.0**-k, math.ldexp(c, -2 * k), math.ldexp(d, -3 * k))
        return [math.ldexp(u, k) for u in scaled]
    return _monic_roots(b, c, d)


# Inside this range of the roots' size the cubic's terms stay normal floats.
_SCALE_LOW, _SCALE_HIGH = 2.0**-60, 2.0**60


def _monic_roots(b: float, c: float, d: float) -> list[float]:
    """:func:`cubic_roots` of ``t^3 + b t^2 + c t + d``."""
    p = c - b * b / 3.0
    q = 2.0 * b * b * b / 27.0 - b * c / 3.0 + d
    disc = (q / 2.0) ** 2 + (p / 3.0) ** 3
    if disc > 0.0:
        root = math.sqrt(disc)
        y = math.copysign(abs(-q / 2.0 + root) ** (1 / 3), -q / 2.0 + root) + math.copysign(
            abs(-q / 2.0 - root) ** (1 / 3), -q / 2.0 - root
        )
        ys = [y, -y / 2.0]
    elif p < 0.0 and p * 2.0 * math.sqrt(-p / 3.0) != 0.0:
        r = 2.0 * math.sqrt(-p / 3.0)
        arg = max(-1.0, min(1.0, 3.0 * q / (p * r)))
        theta = math.acos(arg) / 3.0
        ys = [r * math.cos(theta - 2.0 * math.pi * k / 3.0) for k in range(3)]
    else:  # p about 0 (so small that p r underflows): a triple root at y = 0
        ys = [0.0]
    roots = [_polished(y - b / 3.0, b, c, d) for y in ys]
    # Shifting back by b / 3 cancels the small roots of a cubic with a large b: take the
    # largest root (well conditioned), divide it out and solve the quadratic left stably.
    big = roots[0] if disc > 0.0 else max(roots, key=abs)  # (one real root if disc > 0)
    e1 = b + big  # t^2 + e1 t + e0 = (t^3 + b t^2 + c t + d) / (t - big)
    e0 = -d / big if big != 0.0 else c + e1 * big
    disc2 = e1 * e1 - 4.0 * e0
    if disc2 >= 0.0:
        half = -0.5 * (e1 + math.copysign(math.sqrt(disc2), e1))
        for guess in (half, e0 / half) if half != 0.0 else (0.0,):
            x = _polished(guess, b, c, d)
            if all(abs(x - r) > 1e-9 * max(1.0, abs(x)) for r in roots):
                roots.append(x)
    return roots


def _polished(x: float, b: float, c: float, d: float) -> float:
    """``x`` after up to two Newton steps on ``t^3 + b t^2 + c t + d``.

    A step is kept only if it does not raise the residual: from a spare candidate (no root
    near it) a step on an almost flat slope would throw ``x`` far away, even to infinity.
    """
    value = ((x + b) * x + c) * x + d
    for _ in range(2):
        slope = (3.0 * x + 2.0 * b) * x + c
        if slope == 0.0:
            break
        step = x - value / slope
        step_value = ((step + b) * step + c) * step + d
        if not abs(step_value) <= abs(value):  # (also catches an overflow to nan)
            break
        x, value = step, step_value
    return x


def peak_speed_sq(
    times: list[float],
    states: list[Section],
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
            taus += [r for r in cubic_roots(c3, c2, c1, c0) if 0.0 < r < length]
        for tau in taus:
            su = vu + tau * (au + tau * ju / 2.0)
            sw = vw + tau * (aw + tau * jw / 2.0)
            best = max(best, su * su + sw * sw)
        if best > stop_above_sq:
            return best
    return best


@dataclass(frozen=True, slots=True)
class TurnProblem:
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

    def __init__(self, problem: TurnProblem) -> None:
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
        slack = v_max * (SPEED_TOL + QUANTUM_V)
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
        bound_sq = (p.v_max_m_s * (1.0 + SPEED_TOL)) ** 2
        return peak_speed_sq(times, states, duration, bound_sq) <= bound_sq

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

        golden_section(at, lo, hi, _GOLDEN_STEPS, lambda fc, fd: _ticks(fc) <= _ticks(fd))


def _search(problem: TurnProblem) -> tuple[_Choice, Trajectory]:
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


@dataclass(frozen=True, slots=True)
class TurnSolution:
    """The quickest turn found, as sections in the turn frame, with what the search chose."""

    duration_s: float
    section_times_s: list[float]
    sections: list[Section]
    peak_speed_m_s: float
    axis_velocity_max_m_s: Vec2
    axis_acceleration_max_m_s2: Vec2
    cross_timing: str


def search_turn(problem: TurnProblem) -> TurnSolution:
    """The quickest turn the bounded search finds (see the module notes).

    Raises
    ------
    TrajectoryError
        Where no candidate keeps the limits.

    Examples
    --------
    >>> problem = TurnProblem((0.0, 6.0), (8.0, 0.0), (-8.0, 0.0), 8.0, 3.0, 10.0)
    >>> solution = search_turn(problem)
    >>> round(solution.duration_s, 2), solution.cross_timing, round(solution.peak_speed_m_s, 6)
    (5.79, 'synchronised', 8.0)
    """
    choice, trajectory = _search(problem)
    duration = float(trajectory.duration)
    times, states = _sections(trajectory, duration, reverse=choice.mode == _CROSS_LAST)
    limits = _Search(problem).axis_limits(choice)  # cheap: no Ruckig call
    assert limits is not None  # the choice came out of the search
    return TurnSolution(
        duration_s=duration,
        section_times_s=times,
        sections=states,
        peak_speed_m_s=math.sqrt(peak_speed_sq(times, states, duration)),
        axis_velocity_max_m_s=(limits[0], limits[1]),
        axis_acceleration_max_m_s2=(limits[2], limits[3]),
        cross_timing=CROSS_TIMINGS[choice.mode],
    )
