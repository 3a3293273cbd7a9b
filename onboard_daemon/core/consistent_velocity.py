"""A velocity consistent with the position it comes with: the estimate's velocity, de-biased.

The tracker feeds back the estimate's position and its velocity. When the two disagree, the
velocity feedback steers against the position feedback and the vehicle settles off the path by
``kv / kp`` times the velocity's error. On PX4 SITL (the SIH quad, EKF2 at v1.16) the estimate's
velocity was measured up to 0.9 m/s away from both SIH's true velocity and the estimate's own
position derivative for several seconds at a time (EKF2's heading was 3 degrees off and GNSS
velocity is fused at 0.3 m/s noise), while the estimate's position stayed within 0.3 m of the
truth. A real EKF with a disturbed magnetometer does the same.

This filter keeps the velocity's fast part and takes its slow part from the position: a
complementary filter with a bias state,

    p_hat' = v + b + k1 (p - p_hat)
    b'     = k2 (p - p_hat)

with both error poles at ``-rate_rad_s`` (``k1 = 2 w``, ``k2 = w^2``). The corrected velocity
``v + b`` follows the position's derivative below ``w`` and the measured velocity above it. With
a consistent estimate ``b`` stays at zero, whatever the motion.

Safety: ``b`` is bounded by ``bias_max_m_s``, and a position step larger than ``jump_m`` (an
estimator reset, a new origin) restarts the filter at the new position rather than feeding a
velocity transient to the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.checks import check_fields

__all__ = ["ConsistentVelocity", "VelocityBlend"]

Vec2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class VelocityBlend:
    """The filter's parameters; ``rate_rad_s`` 0 passes the velocity through unchanged.

    Examples
    --------
    >>> VelocityBlend(jump_m=0.0)
    Traceback (most recent call last):
    ...
    ValueError: VelocityBlend.jump_m must be a finite number > 0, got 0.0
    """

    rate_rad_s: float = 3.0
    bias_max_m_s: float = 1.5
    jump_m: float = 2.0

    def __post_init__(self) -> None:
        check_fields(self, ("rate_rad_s",), where="VelocityBlend.")
        check_fields(self, ("bias_max_m_s", "jump_m"), positive=True, where="VelocityBlend.")


class ConsistentVelocity:
    """The complementary filter of the module notes, horizontal (north, east). Pure.

    Examples
    --------
    A velocity that reads 0.5 m/s east while the position stands still is corrected to rest:

    >>> f = ConsistentVelocity(VelocityBlend(rate_rad_s=3.0))
    >>> for _ in range(500):
    ...     v = f.update((0.0, 0.0), (0.0, 0.5), 0.02)
    >>> tuple(round(c, 3) for c in v)
    (0.0, 0.0)

    A consistent estimate passes unchanged:

    >>> g = ConsistentVelocity(VelocityBlend())
    >>> [g.update((2.0 * k * 0.02, 0.0), (2.0, 0.0), 0.02) for k in range(3)][-1]
    (2.0, 0.0)
    """

    def __init__(self, blend: VelocityBlend) -> None:
        self.blend = blend
        self._last: tuple[Vec2, Vec2] | None = None  # (filtered position, measured velocity)
        self._bias: Vec2 = (0.0, 0.0)

    @property
    def bias_ne_m_s(self) -> Vec2:
        """The current correction added to the measured velocity."""
        return self._bias

    def reset(self, *, keep_bias: bool = True) -> None:
        """Restart from the next position; keep the bias unless the estimate is meaningless."""
        self._last = None
        if not keep_bias:
            self._bias = (0.0, 0.0)

    def update(self, position_ne_m: Vec2, velocity_ne_m_s: Vec2, dt_s: float) -> Vec2:
        """The corrected velocity now; ``dt_s`` outside ``(0, 0.5]`` restarts from this sample."""
        if self.blend.rate_rad_s <= 0.0:
            return velocity_ne_m_s
        (pn, pe), (vn, ve) = position_ne_m, velocity_ne_m_s
        last, (bn, be) = self._last, self._bias
        if last is None or not 0.0 < dt_s <= 0.5:
            self._last = ((pn, pe), (vn, ve))
            return (vn + bn, ve + be)
        (hn, he), (ln, le) = last
        # Predict with the mean of the two velocities: exact for a constant acceleration.
        en = pn - (hn + dt_s * (0.5 * (ln + vn) + bn))
        ee = pe - (he + dt_s * (0.5 * (le + ve) + be))
        if math.hypot(en, ee) > self.blend.jump_m:
            self._last = ((pn, pe), (vn, ve))  # an estimator reset: start again where it says
            return (vn + bn, ve + be)
        w = self.blend.rate_rad_s
        w_dt = min(w * dt_s, 0.5)  # capped so that a long tick cannot make the update overshoot
        bn, be = bn + w * w_dt * en, be + w * w_dt * ee
        norm = math.hypot(bn, be)
        if norm > self.blend.bias_max_m_s:
            bn, be = bn * self.blend.bias_max_m_s / norm, be * self.blend.bias_max_m_s / norm
        self._bias = (bn, be)
        self._last = ((pn - (1.0 - 2.0 * w_dt) * en, pe - (1.0 - 2.0 * w_dt) * ee), (vn, ve))
        return (vn + bn, ve + be)
