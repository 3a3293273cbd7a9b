"""Wind: steady wind + Dryden turbulence (MIL-F-8785C, low altitude) + discrete gusts.

Low-altitude Dryden model (h < 1000 ft), with h in feet and W20 the wind speed at 20 ft::

    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h) ** 0.4
    L_w = h,             L_u = L_v = h / (0.177 + 0.000823 h) ** 1.2

The longitudinal component (along the mean wind) is a first-order Gauss-Markov process,
``H_u(s) = sigma_u sqrt(2 T_u) / (1 + T_u s)``; the lateral and vertical ones are second order,
``H(s) = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2``, with ``T = L / V`` and ``V`` the speed
at which the frozen turbulence field passes the vehicle (its airspeed, at least the mean wind).

The filters are discretised exactly (the state transition and the noise covariance of the
continuous system over the step, whatever ``dt / T``), and their states are *normalised*: the
second-order filter is the cascade ``p = sqrt(T)/(1 + T s) eta``, ``q = p / (1 + T s)``, output
``sigma (sqrt(3) p + (1 - sqrt(3)) q)``, whose stationary state covariance does not depend on
``T``. So when the airspeed or the altitude (hence ``T`` and ``sigma``) changes from one step to
the next, the wind stays continuous; a state kept in the units of one ``T`` would be rescaled by
``T^-1.5`` instead, which the vehicle's own airspeed could feed back into a blow-up.

Discrete gusts are "1 - cos" pulses along the mean wind, arriving as a Poisson process.
Pure: state, inputs, dt and a numpy Generator in, new state out.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from onboard_daemon.sim.physics import Vec3

__all__ = [
    "BEAUFORT_M_S",
    "OUT_P",
    "OUT_Q",
    "SECOND_ORDER_COVARIANCE",
    "Turbulence",
    "WindError",
    "WindParams",
    "WindState",
    "dryden_scales",
    "second_order_transition",
    "step",
    "wind_from_beaufort",
]

FT_PER_M = 1.0 / 0.3048
KNOT_M_S = 0.514444

# Beaufort scale: (low, high) mean wind at 10 m, m/s.
BEAUFORT_M_S: dict[int, tuple[float, float]] = {
    0: (0.0, 0.5),
    1: (0.5, 1.5),
    2: (1.6, 3.3),
    3: (3.4, 5.4),
    4: (5.5, 7.9),
    5: (8.0, 10.7),
    6: (10.8, 13.8),
    7: (13.9, 17.1),
    8: (17.2, 20.7),
}


class WindError(ValueError):
    """A wind parameter is out of range."""


class Turbulence(enum.Enum):
    """MIL-F-8785C turbulence intensities, valued by W20 in knots (0 = off)."""

    NONE = 0.0
    LIGHT = 15.0
    MODERATE = 30.0
    SEVERE = 45.0


@dataclass(frozen=True, slots=True)
class WindParams:
    """Steady wind (meteorological: the bearing it blows *from*), turbulence and gusts.

    ``speed_m_s`` is the mean wind at 10 m; below and above it follows the power-law profile
    ``(h / 10 m) ** shear_exponent`` (1/7 over open farmland). ``w20_m_s`` is the turbulence
    intensity (wind speed at 20 ft); 0 turns turbulence off.
    """

    speed_m_s: float = 0.0
    from_deg: float = 270.0
    w20_m_s: float = 0.0
    gust_rate_per_s: float = 0.0
    gust_amplitude_m_s: float = 0.0
    gust_duration_s: tuple[float, float] = (1.5, 4.0)
    shear_exponent: float = 1.0 / 7.0

    def __post_init__(self) -> None:
        for name in (
            "speed_m_s",
            "w20_m_s",
            "gust_rate_per_s",
            "gust_amplitude_m_s",
            "shear_exponent",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise WindError(f"wind parameter {name}={value!r} must be a finite number >= 0")
        if not math.isfinite(self.from_deg):
            raise WindError(f"wind direction from_deg={self.from_deg!r} must be finite")
        lo, hi = self.gust_duration_s
        if not 0.0 < lo <= hi:
            raise WindError(f"gust duration range {self.gust_duration_s!r} must be 0 < lo <= hi")

    def steady_ned_m_s(self, altitude_m: float = 10.0) -> Vec3:
        """The steady wind vector at an altitude: it blows *towards* ``from_deg + 180``.

        The profile is clamped to [0.5 m, 300 m] (no zero wind at the ground plane).

        Examples
        --------
        >>> [round(c, 9) for c in WindParams(speed_m_s=5.0, from_deg=270.0).steady_ned_m_s()]
        [0.0, 5.0, 0.0]
        >>> round(WindParams(speed_m_s=5.0).steady_ned_m_s(40.0)[1], 3)
        6.095
        """
        h = min(max(altitude_m, 0.5), 300.0)
        speed = self.speed_m_s * (h / 10.0) ** self.shear_exponent
        rad = math.radians(self.from_deg)
        return (-speed * math.cos(rad), -speed * math.sin(rad), 0.0)


def wind_from_beaufort(number: int, from_deg: float = 270.0) -> WindParams:
    """Preset: mean of the Beaufort band, turbulence with W20 = that speed, gusts of 1.5 sigma_u.

    Examples
    --------
    >>> round(wind_from_beaufort(3).speed_m_s, 2)
    4.4
    """
    if number not in BEAUFORT_M_S:
        raise WindError(f"Beaufort number {number!r} is not one of {sorted(BEAUFORT_M_S)}")
    lo, hi = BEAUFORT_M_S[number]
    speed = (lo + hi) / 2.0
    sigma_u, _, _, _, _, _ = dryden_scales(10.0, speed)
    return WindParams(
        speed_m_s=speed,
        from_deg=from_deg,
        w20_m_s=speed,
        gust_rate_per_s=0.05 if speed > 0.0 else 0.0,
        gust_amplitude_m_s=1.5 * sigma_u,
    )


def dryden_scales(
    altitude_m: float, w20_m_s: float
) -> tuple[float, float, float, float, float, float]:
    """``(sigma_u, sigma_v, sigma_w, L_u_m, L_v_m, L_w_m)`` of the low-altitude model.

    The altitude is clamped to [10 ft, 1000 ft] where the model is defined.

    Examples
    --------
    >>> su, sv, sw, lu, lv, lw = dryden_scales(50.0 * 0.3048, 10.0)
    >>> round(sw, 3), round(su / sw, 3), round(lw, 2)
    (1.0, 1.839, 15.24)
    """
    h_ft = min(max(altitude_m * FT_PER_M, 10.0), 1000.0)
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * w20_m_s
    sigma_u = sigma_w / base**0.4
    l_w = h_ft / FT_PER_M
    l_u = h_ft / base**1.2 / FT_PER_M
    return sigma_u, sigma_u, sigma_w, l_u, l_u, l_w


@dataclass(frozen=True, slots=True)
class WindState:
    """Normalised turbulence filter states (u: 1, v: 2, w: 2) and the active gust.

    ``u`` has unit variance; ``v`` and ``w`` are ``(p, q)`` of the second-order cascade (see the
    module docstring), stationary covariance :data:`SECOND_ORDER_COVARIANCE`.
    """

    u: float = 0.0
    v: tuple[float, float] = (0.0, 0.0)
    w: tuple[float, float] = (0.0, 0.0)
    t_s: float = 0.0
    gust_start_s: float | None = None
    gust_duration_s: float = 0.0
    gust_amplitude_m_s: float = 0.0
    wind_ned_m_s: Vec3 = (0.0, 0.0, 0.0)


#: Stationary covariance of the second-order filter's normalised state ``(p, q)``.
SECOND_ORDER_COVARIANCE = ((0.5, 0.25), (0.25, 0.25))
#: Output weights: ``sigma * (OUT_P * p + OUT_Q * q)`` has variance ``sigma^2``.
OUT_P, OUT_Q = math.sqrt(3.0), 1.0 - math.sqrt(3.0)


def second_order_transition(
    r: float,
) -> tuple[tuple[tuple[float, float], tuple[float, float]], tuple[float, float, float]]:
    """Exact discretisation of the normalised second-order filter over ``r = dt / T``.

    Returns the transition matrix ``Phi`` and the lower Cholesky factor ``(l11, l21, l22)`` of
    the noise covariance ``Q``, so that ``x' = Phi x + L eta`` with ``eta`` unit normal.
    Continuous system: ``T p' = -p + sqrt(T) eta``, ``T q' = p - q``.

    Examples
    --------
    >>> phi, (l11, l21, l22) = second_order_transition(50.0)
    >>> round(l11 ** 2, 6), round(l11 * l21, 6), round(l21 ** 2 + l22 ** 2, 6)
    (0.5, 0.25, 0.25)
    """
    e = math.exp(-r)
    e2 = e * e
    phi = ((e, 0.0), (r * e, e))
    # Q = integral over u in [0, r] of exp(-2u) [[1, u], [u, u^2]] du, in closed form.
    q11 = 0.5 * (1.0 - e2)
    q12 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * r))
    q22 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * r + 2.0 * r * r))
    if q11 < 1e-300:
        return phi, (0.0, 0.0, 0.0)
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    # Rounding can make the Schur complement a hair negative for tiny r (it is O(r^4)).
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return phi, (l11, l21, l22)


def _second_order(
    x: tuple[float, float], r: float, eta_p: float, eta_q: float
) -> tuple[float, float]:
    """One exact step of the normalised second-order filter (two unit normal draws)."""
    ((a11, _), (a21, a22)), (l11, l21, l22) = second_order_transition(r)
    p, q = x
    return (a11 * p + l11 * eta_p, a21 * p + a22 * q + l21 * eta_p + l22 * eta_q)


def step(
    state: WindState,
    params: WindParams,
    altitude_m: float,
    airspeed_m_s: float,
    *,
    dt_s: float,
    rng: np.random.Generator,
) -> WindState:
    """Advance the wind by ``dt_s``; the new ``wind_ned_m_s`` is the wind at the vehicle.

    Examples
    --------
    >>> s = step(WindState(), WindParams(speed_m_s=3.0, from_deg=0.0), 10.0, 0.0,
    ...          dt_s=0.01, rng=np.random.default_rng(1))
    >>> [round(c, 9) for c in s.wind_ned_m_s]
    [-3.0, -0.0, 0.0]
    """
    mean = params.steady_ned_m_s(altitude_m)
    t = state.t_s + dt_s
    u, v, w = state.u, state.v, state.w
    tu = tv = tw = 0.0
    if params.w20_m_s > 0.0:
        su, sv, sw, lu, lv, lw = dryden_scales(altitude_m, params.w20_m_s)
        speed = max(airspeed_m_s, params.speed_m_s, 1.0)
        t_u, t_v, t_w = lu / speed, lv / speed, lw / speed
        eta = rng.standard_normal(5)
        phi = math.exp(-dt_s / t_u)
        u = phi * u + math.sqrt(1.0 - phi * phi) * float(eta[0])
        v = _second_order(v, dt_s / t_v, float(eta[1]), float(eta[2]))
        w = _second_order(w, dt_s / t_w, float(eta[3]), float(eta[4]))
        tu = su * u
        tv = sv * (OUT_P * v[0] + OUT_Q * v[1])
        tw = sw * (OUT_P * w[0] + OUT_Q * w[1])

    gust_start, gust_dur, gust_amp = (
        state.gust_start_s,
        state.gust_duration_s,
        state.gust_amplitude_m_s,
    )
    if params.gust_rate_per_s > 0.0:
        if gust_start is not None and t - gust_start > gust_dur:
            gust_start = None
        if gust_start is None and rng.random() < params.gust_rate_per_s * dt_s:
            lo, hi = params.gust_duration_s
            gust_start, gust_dur = t, float(rng.uniform(lo, hi))
            gust_amp = params.gust_amplitude_m_s * float(rng.uniform(0.5, 1.0))
    gust = 0.0
    if gust_start is not None and gust_dur > 0.0:
        phase = (t - gust_start) / gust_dur
        if 0.0 <= phase <= 1.0:
            gust = 0.5 * gust_amp * (1.0 - math.cos(2.0 * math.pi * phase))

    # Turbulence axes: u along the mean wind (north if calm), v to its right, w down.
    heading = math.atan2(mean[1], mean[0]) if params.speed_m_s > 0.0 else 0.0
    c, s = math.cos(heading), math.sin(heading)
    along = tu + gust
    wind: Vec3 = (
        mean[0] + along * c - tv * s,
        mean[1] + along * s + tv * c,
        mean[2] + tw,
    )
    return replace(
        state,
        u=u,
        v=v,
        w=w,
        t_s=t,
        gust_start_s=gust_start,
        gust_duration_s=gust_dur,
        gust_amplitude_m_s=gust_amp,
        wind_ned_m_s=wind,
    )
