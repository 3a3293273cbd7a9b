"""One-axis profiles: Mueller's minimum-jerk primitive and the paper's rest-to-rest segment profile.

Equation numbers refer to Section 4.1 of the paper, with the corrections of the reading notes:
jerk ``j(t) = alpha t^2 / 2 + beta t + gamma`` (Eq. 8), peak acceleration ``(10 / sqrt 3) d / T^2``
at ``t_m = (3 - sqrt 3) T / 6`` (Eq. 12-14), ``T = sqrt((10 / sqrt 3) d / a_max)`` (Eq. 15), peak
velocity ``15 d / (8 T)`` at ``T / 2`` (Eq. 16), ``s_th = (64 / 225)(10 / sqrt 3) v_max^2 / a_max``
(Eq. 18), and the decelerating period as the second half of the same profile shifted by ``T'``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from shared.trajectory.base import Limits, TrajectoryError, check_finite

__all__ = [
    "ACCEL_PEAK_FACTOR",
    "MinJerkAxis",
    "ProfileKind",
    "RestToRestProfile",
    "rest_to_rest_duration_s",
    "rest_to_rest_profile",
    "stopping_distance_m",
    "threshold_length_m",
]

#: Peak acceleration of the rest-to-rest minimum-jerk profile is ``ACCEL_PEAK_FACTOR d / T^2``
#: (the paper's 5.77, Eq. 14).
ACCEL_PEAK_FACTOR = 10.0 / math.sqrt(3.0)

#: Segments shorter than this take zero time (a nanometre: far below any position accuracy).
NEGLIGIBLE_LENGTH_M = 1e-9

State1D = tuple[float, float, float]
Sample1D = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class MinJerkAxis:
    """Minimum-jerk motion on one axis between full states (p, v, a) in a fixed time (Eq. 6-9).

    Examples
    --------
    >>> axis = MinJerkAxis((0.0, 0.0, 0.0), (20.0, 0.0, 0.0), 5.0)
    >>> round(axis.alpha, 6), round(axis.beta, 6), round(axis.gamma, 6)
    (4.608, -11.52, 9.6)
    >>> round(axis.sample(2.5)[1], 12)
    7.5
    """

    start: State1D
    end: State1D
    duration_s: float
    alpha: float = field(init=False)
    beta: float = field(init=False)
    gamma: float = field(init=False)

    def __post_init__(self) -> None:
        T = check_finite("duration_s", self.duration_s)
        if T <= 0.0:
            raise TrajectoryError(f"duration_s must be > 0, got {self.duration_s!r}")
        p0, v0, a0 = (check_finite(f"start[{i}]", x) for i, x in enumerate(self.start))
        pf, vf, af = (check_finite(f"end[{i}]", x) for i, x in enumerate(self.end))
        # Eq. 7, then Eq. 6.
        da = af - a0
        dv = vf - v0 - a0 * T
        dp = pf - p0 - v0 * T - 0.5 * a0 * T * T
        T2, T3, T5 = T * T, T * T * T, T**5
        object.__setattr__(self, "alpha", (60.0 * T2 * da - 360.0 * T * dv + 720.0 * dp) / T5)
        object.__setattr__(self, "beta", (-24.0 * T3 * da + 168.0 * T2 * dv - 360.0 * T * dp) / T5)
        object.__setattr__(
            self, "gamma", (3.0 * T2 * T2 * da - 24.0 * T3 * dv + 60.0 * T2 * dp) / T5
        )

    def sample(self, t_s: float) -> Sample1D:
        """Position, velocity, acceleration and jerk at ``t_s`` (clamped to ``[0, T]``; Eq. 8, 9).

        Examples
        --------
        >>> MinJerkAxis((1.0, 2.0, 0.5), (0.0, 0.0, 0.0), 3.0).sample(0.0)[:3]
        (1.0, 2.0, 0.5)
        """
        t = min(max(t_s, 0.0), self.duration_s)
        p0, v0, a0 = self.start
        al, be, ga = self.alpha, self.beta, self.gamma
        p = p0 + t * (v0 + t * (a0 / 2.0 + t * (ga / 6.0 + t * (be / 24.0 + t * al / 120.0))))
        v = v0 + t * (a0 + t * (ga / 2.0 + t * (be / 6.0 + t * al / 24.0)))
        a = a0 + t * (ga + t * (be / 2.0 + t * al / 6.0))
        j = ga + t * (be + t * al / 2.0)
        return (p, v, a, j)

    def position_coefficients(self) -> tuple[float, ...]:
        """Coefficients of ``p(t)``, constant term first (a quintic).

        Examples
        --------
        >>> axis = MinJerkAxis((0.0, 0.0, 0.0), (20.0, 0.0, 0.0), 5.0)
        >>> [round(c, 4) for c in axis.position_coefficients()]
        [0.0, 0.0, 0.0, 1.6, -0.48, 0.0384]
        """
        p0, v0, a0 = self.start
        return (p0, v0, a0 / 2.0, self.gamma / 6.0, self.beta / 24.0, self.alpha / 120.0)


class ProfileKind(StrEnum):
    """Which of the paper's two rest-to-rest profiles a segment uses."""

    MIN_JERK = "min_jerk"  # shorter than s_th: one minimum-jerk profile, peak acceleration a_max
    PIECEWISE = "piecewise"  # longer: accelerate (Eq. 19), cruise at v_max (Eq. 21), brake (Eq. 23)


def threshold_length_m(limits: Limits) -> float:
    """Eq. 18: the shortest segment on which the rest-to-rest profile just reaches ``v_max``.

    Examples
    --------
    >>> round(threshold_length_m(Limits(10.0, 5.0)), 2)
    32.84
    """
    return (64.0 / 225.0) * ACCEL_PEAK_FACTOR * limits.v_max_m_s**2 / limits.a_max_m_s2


def stopping_distance_m(speed_m_s: float, a_max_m_s2: float) -> float:
    """How far a minimum-jerk stop from ``speed_m_s`` to rest travels at peak ``a_max_m_s2``.

    The second half of the rest-to-rest profile that peaks at ``speed_m_s``: half of Eq. 18,
    ``(32 / 225)(10 / sqrt 3) v^2 / a_max``.

    Examples
    --------
    >>> round(stopping_distance_m(5.0, 3.0), 3)
    6.843
    >>> math.isclose(stopping_distance_m(10.0, 5.0), threshold_length_m(Limits(10.0, 5.0)) / 2)
    True
    """
    return (32.0 / 225.0) * ACCEL_PEAK_FACTOR * speed_m_s * speed_m_s / a_max_m_s2


def _min_jerk_time_s(length_m: float, a_max_m_s2: float) -> float:
    # Eq. 15: the duration at which the peak acceleration is exactly a_max.
    return math.sqrt(ACCEL_PEAK_FACTOR * length_m / a_max_m_s2)


def _rest_min_jerk(d: float, T: float, t: float) -> Sample1D:
    # Eq. 10/11 in normalised time u = t / T: exact end states at u = 0 and u = 1.
    u = t / T
    p = d * u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    v = d / T * u * u * (30.0 + u * (-60.0 + 30.0 * u))
    a = d / (T * T) * u * (60.0 + u * (-180.0 + 120.0 * u))
    j = d / (T * T * T) * (60.0 + u * (-360.0 + 360.0 * u))
    return (p, v, a, j)


def _rest_min_jerk_time_at_speed(d: float, T: float, speed: float) -> tuple[float, float] | None:
    # v(u) = (30 d / T) u^2 (1 - u)^2 = speed  <=>  u (1 - u) = q: two roots symmetric about 1/2.
    q = math.sqrt(max(speed, 0.0) * T / (30.0 * d))
    if q > 0.25:
        return None
    r = math.sqrt(max(1.0 - 4.0 * q, 0.0))
    return ((1.0 - r) / 2.0 * T, (1.0 + r) / 2.0 * T)


@dataclass(frozen=True, slots=True)
class RestToRestProfile:
    """The paper's rest-to-rest profile along one segment of length ``length_m`` (Section 4.1).

    ``t_s_s`` is the duration of the minimum-jerk part: ``T`` of Eq. 15 at ``length_m`` for
    ``min_jerk``, ``T_s`` at ``s_th`` for ``piecewise``. ``cruise_s`` is ``T'`` (Eq. 22), zero for
    ``min_jerk``. Built by :func:`rest_to_rest_profile`.
    """

    length_m: float
    limits: Limits
    kind: ProfileKind
    s_th_m: float
    t_s_s: float
    cruise_s: float
    duration_s: float

    @property
    def peak_velocity_m_s(self) -> float:
        """Eq. 16 for ``min_jerk``; exactly ``v_max`` for ``piecewise``."""
        if self.kind is ProfileKind.PIECEWISE:
            return self.limits.v_max_m_s
        return 15.0 * self.length_m / (8.0 * self.t_s_s) if self.t_s_s > 0.0 else 0.0

    @property
    def peak_acceleration_m_s2(self) -> float:
        """Eq. 14: ``(10 / sqrt 3) d / T^2``, which equals ``a_max`` by construction (Eq. 15)."""
        d = self.s_th_m if self.kind is ProfileKind.PIECEWISE else self.length_m
        return ACCEL_PEAK_FACTOR * d / self.t_s_s**2 if self.t_s_s > 0.0 else 0.0

    @property
    def peak_jerk_m_s3(self) -> float:
        """``60 d / T^3``, reached at the start and the end of the minimum-jerk part (Eq. 10)."""
        d = self.s_th_m if self.kind is ProfileKind.PIECEWISE else self.length_m
        return 60.0 * d / self.t_s_s**3 if self.t_s_s > 0.0 else 0.0

    def sample(self, t_s: float) -> Sample1D:
        """Position, velocity, acceleration and jerk at ``t_s``, clamped to ``[0, duration_s]``.

        Examples
        --------
        >>> profile = rest_to_rest_profile(50.0, Limits(10.0, 5.0))
        >>> profile.sample(profile.duration_s)
        (50.0, 0.0, 0.0, 0.0)
        >>> [round(x, 6) for x in profile.sample(profile.t_s_s / 2 + 1.0)]
        [26.422408, 10.0, 0.0, 0.0]
        """
        if t_s >= self.duration_s:
            return (self.length_m, 0.0, 0.0, 0.0)
        if t_s <= 0.0:
            return (0.0, 0.0, 0.0, 0.0)
        T = self.t_s_s
        if self.kind is ProfileKind.MIN_JERK:
            return _rest_min_jerk(self.length_m, T, t_s)
        half = T / 2.0
        v_max = self.limits.v_max_m_s
        if t_s < half:  # Period 1, Eq. 19/20.
            return _rest_min_jerk(self.s_th_m, T, t_s)
        if t_s <= half + self.cruise_s:  # Period 2, Eq. 21 (with the lost plus).
            return (self.s_th_m / 2.0 + v_max * (t_s - half), v_max, 0.0, 0.0)
        # Period 3, Eq. 23: the second half of the same profile, shifted by T'.
        p, v, a, j = _rest_min_jerk(self.s_th_m, T, t_s - self.cruise_s)
        return (p + v_max * self.cruise_s, v, a, j)

    def distance_above_speed_m(self, speed_m_s: float) -> float:
        """Distance flown at a speed of at least ``speed_m_s`` (closed form).

        Examples
        --------
        >>> profile = rest_to_rest_profile(50.0, Limits(10.0, 5.0))
        >>> profile.distance_above_speed_m(0.0)
        50.0
        >>> round(profile.distance_above_speed_m(9.5), 3)
        26.791
        """
        if self.length_m == 0.0:
            return 0.0
        if speed_m_s <= 0.0:
            return self.length_m
        if speed_m_s > self.peak_velocity_m_s:
            return 0.0
        T = self.t_s_s
        d = self.s_th_m if self.kind is ProfileKind.PIECEWISE else self.length_m
        times = _rest_min_jerk_time_at_speed(d, T, speed_m_s)
        if times is None:  # only the cruise, at exactly v_max
            return self.limits.v_max_m_s * self.cruise_s
        t1, t2 = times
        inside = _rest_min_jerk(d, T, t2)[0] - _rest_min_jerk(d, T, t1)[0]
        return inside + self.limits.v_max_m_s * self.cruise_s if self.cruise_s > 0 else inside


def rest_to_rest_profile(length_m: float, limits: Limits) -> RestToRestProfile:
    """Plan the paper's profile from rest to rest over ``length_m`` metres under ``limits``.

    Below ``s_th`` (Eq. 18) one minimum-jerk profile with ``T`` from Eq. 15; above it the three
    periods of Eq. 19-23 with ``T_s`` computed at ``s_th``. A zero (or negligible, below
    ``NEGLIGIBLE_LENGTH_M``) length takes zero time.

    Examples
    --------
    >>> p = rest_to_rest_profile(50.0, Limits(10.0, 5.0))
    >>> p.kind.value, round(p.s_th_m, 2), round(p.t_s_s, 3), round(p.cruise_s, 3)
    ('piecewise', 32.84, 6.158, 1.716)
    >>> round(p.duration_s, 3)
    7.874
    >>> rest_to_rest_profile(20.0, Limits(10.0, 5.0)).kind.value
    'min_jerk'
    """
    if not isinstance(limits, Limits):
        raise TrajectoryError(f"limits must be a Limits, got {limits!r}")
    s = check_finite("length_m", length_m)
    if s < 0.0:
        raise TrajectoryError(f"length_m must be >= 0, got {length_m!r}")
    s_th = threshold_length_m(limits)
    if s < NEGLIGIBLE_LENGTH_M:  # nothing to fly (and T^3 would underflow)
        return RestToRestProfile(s, limits, ProfileKind.MIN_JERK, s_th, 0.0, 0.0, 0.0)
    if s <= s_th:
        T = _min_jerk_time_s(s, limits.a_max_m_s2)
        return RestToRestProfile(s, limits, ProfileKind.MIN_JERK, s_th, T, 0.0, T)
    T_s = _min_jerk_time_s(s_th, limits.a_max_m_s2)
    cruise = (s - s_th) / limits.v_max_m_s  # Eq. 22
    return RestToRestProfile(s, limits, ProfileKind.PIECEWISE, s_th, T_s, cruise, T_s + cruise)


def rest_to_rest_duration_s(length_m: float, limits: Limits) -> float:
    """Duration of the paper's rest-to-rest profile over ``length_m`` metres.

    Examples
    --------
    >>> round(rest_to_rest_duration_s(50.0, Limits(10.0, 5.0)), 3)
    7.874
    >>> rest_to_rest_duration_s(0.0, Limits(10.0, 5.0))
    0.0
    """
    return rest_to_rest_profile(length_m, limits).duration_s
