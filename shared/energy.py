"""The vehicle's energy model: electrical power against ground speed, and what a flight costs.

Both sides use it: the ground station predicts a plan's consumption and splits it into battery
sorties; the daemon compares the battery's remaining energy with what the flight home needs.

The power curve is calibrated at two points an operator can measure (or read from a log): hover
power and power at one cruise speed. Between and beyond them it is quadratic in speed, which is
the first term of momentum theory for a drag-dominated multirotor (thrust grows with the square of
the drag tilt, power with thrust to the power 1.5). Translational lift can make cruise cheaper than
hover; above the cruise speed the curve then stays at the cruise power rather than turning
negative.

Energies are in watt-hours, powers in watts, so ``usable_wh`` times the battery's remaining
fraction is the energy left.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.checks import check_fields

__all__ = ["STANDARD_GRAVITY_M_S2", "EnergyModel"]

STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class EnergyModel:
    """Usable pack energy, the power curve, and the share of the pack kept at every landing.

    Parameters
    ----------
    usable_wh
        Energy the pack delivers from full to empty (the cut-off the autopilot lands at).
    hover_w
        Electrical power at hover.
    cruise_w
        Electrical power in level flight at ``cruise_speed_m_s``.
    cruise_speed_m_s
        The speed ``cruise_w`` was measured at.
    reserve_fraction
        Share of ``usable_wh`` that must be left at every landing.

    Examples
    --------
    >>> m = EnergyModel(usable_wh=77.0, hover_w=286.0, cruise_w=300.0, cruise_speed_m_s=8.0)
    >>> round(m.power_w(0.0)), round(m.power_w(4.0), 1), round(m.power_w(8.0))
    (286, 289.5, 300)
    >>> round(m.energy_wh(duration_s=600.0, speed_m_s=0.0), 1)
    47.7
    >>> round(m.budget_wh, 1)
    61.6
    """

    usable_wh: float
    hover_w: float
    cruise_w: float
    cruise_speed_m_s: float
    reserve_fraction: float = 0.2

    def __post_init__(self) -> None:
        check_fields(
            self,
            ("usable_wh", "hover_w", "cruise_w", "cruise_speed_m_s"),
            positive=True,
            where="energy model: ",
        )
        if not (0.0 <= self.reserve_fraction < 1.0):
            raise ValueError(
                f"energy model: reserve_fraction must be in [0, 1), got {self.reserve_fraction}"
            )

    @classmethod
    def from_endurance(
        cls,
        usable_wh: float,
        hover_endurance_s: float,
        cruise_endurance_s: float,
        cruise_speed_m_s: float,
        reserve_fraction: float = 0.2,
    ) -> EnergyModel:
        """The model from flight times on a full pack: at hover and at a cruise speed.

        Examples
        --------
        >>> m = EnergyModel.from_endurance(80.0, 960.0, 900.0, 8.0)
        >>> round(m.hover_w), round(m.cruise_w)
        (300, 320)
        """
        for name, value in (("hover", hover_endurance_s), ("cruise", cruise_endurance_s)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"energy model: {name} endurance must be > 0 s, got {value}")
        return cls(
            usable_wh=usable_wh,
            hover_w=usable_wh * 3600.0 / hover_endurance_s,
            cruise_w=usable_wh * 3600.0 / cruise_endurance_s,
            cruise_speed_m_s=cruise_speed_m_s,
            reserve_fraction=reserve_fraction,
        )

    @property
    def reserve_wh(self) -> float:
        """Energy that must be left at every landing."""
        return self.usable_wh * self.reserve_fraction

    @property
    def budget_wh(self) -> float:
        """Energy one sortie may spend, take-off to landing: the pack less the reserve."""
        return self.usable_wh - self.reserve_wh

    def power_w(self, speed_m_s: float, acceleration_m_s2: float = 0.0) -> float:
        """Electrical power in level flight at a ground speed (calm air), while accelerating.

        ``acceleration_m_s2`` is the horizontal acceleration (either sign: braking costs the
        same): accelerating at ``a`` takes ``sqrt(1 + (a / g)^2)`` times the thrust, and a
        rotor's power grows as thrust^1.5 (momentum theory), so the power of steady flight at
        that speed is scaled by ``(1 + (a / g)^2)^0.75``; 7 % more at 3 m/s^2.

        Examples
        --------
        >>> m = EnergyModel(usable_wh=80.0, hover_w=300.0, cruise_w=270.0, cruise_speed_m_s=6.0)
        >>> round(m.power_w(3.0), 1), m.power_w(12.0)
        (292.5, 270.0)
        >>> round(m.power_w(0.0, acceleration_m_s2=3.0) / m.power_w(0.0), 3)
        1.069
        """
        ratio = abs(speed_m_s) / self.cruise_speed_m_s
        if self.cruise_w < self.hover_w:
            ratio = min(ratio, 1.0)
        level_w = self.hover_w + (self.cruise_w - self.hover_w) * ratio * ratio
        if acceleration_m_s2 == 0.0:
            return level_w
        return level_w * math.pow(1.0 + (acceleration_m_s2 / STANDARD_GRAVITY_M_S2) ** 2, 0.75)

    def energy_wh(self, duration_s: float, speed_m_s: float) -> float:
        """Energy of ``duration_s`` seconds at a steady ground speed (hover and climbs: 0)."""
        return self.power_w(speed_m_s) * max(duration_s, 0.0) / 3600.0

    def home_wh(
        self, distance_m: float, height_m: float, speed_m_s: float, descent_m_s: float
    ) -> float:
        """Energy to fly ``distance_m`` home at ``speed_m_s`` and descend ``height_m``.

        The descent is costed at hover power: a multirotor descending slowly draws about that.

        Examples
        --------
        >>> m = EnergyModel(usable_wh=77.0, hover_w=286.0, cruise_w=300.0, cruise_speed_m_s=8.0)
        >>> round(m.home_wh(distance_m=400.0, height_m=10.0, speed_m_s=8.0, descent_m_s=1.0), 2)
        4.96
        """
        if speed_m_s <= 0.0 or descent_m_s <= 0.0:
            raise ValueError("energy model: home speed and descent rate must be > 0")
        cruise = self.energy_wh(max(distance_m, 0.0) / speed_m_s, speed_m_s)
        return cruise + self.energy_wh(max(height_m, 0.0) / descent_m_s, 0.0)
