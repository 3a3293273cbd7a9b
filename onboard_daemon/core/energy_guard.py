"""The energy guard: end a battery sortie while the pack still holds the flight home and reserve.

Pure: the battery's remaining fraction, the distance and height to the landing point, the mission's
speed and the time come in; a verdict and the guard's memory go out. The executor ends the sortie
early (flies home, lands, waits for a battery change and ``resume``) when the verdict says so.

The energy left is ``battery_fraction x usable_wh`` (:class:`shared.energy.EnergyModel`). It is
compared with what the flight home needs (:meth:`~shared.energy.EnergyModel.home_wh` at the
mission's speed, descending at the landing rate), plus the reserve that must be left at every
landing, plus a small margin. The margin also pays for the confirmation time: the level must stay
at the threshold for ``confirm_s`` before the guard acts, so one low reading (a load spike sags
the voltage) does not end a sortie, and it only clears again once the level is a margin above the
threshold, so a reading that wavers around it does not restart the wait (no chattering). A missing
or non-finite reading never acts: the low-battery failsafe stays the last line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.checks import check_fields
from shared.energy import EnergyModel

__all__ = ["EnergyNeed", "EnergyPolicy", "EnergyWatch", "energy_due", "resume_energy_need"]


@dataclass(frozen=True, slots=True)
class EnergyPolicy:
    """How the guard judges: the landing rate, the margin and the confirmation time.

    ``margin_fraction`` of the usable energy is kept on top of the reserve, plus what the vehicle
    spends at the mission's speed during ``confirm_s``.

    Examples
    --------
    >>> EnergyPolicy(descent_m_s=0.0)
    Traceback (most recent call last):
    ...
    ValueError: EnergyPolicy.descent_m_s must be a finite number > 0, got 0.0
    """

    descent_m_s: float = 0.7
    margin_fraction: float = 0.02
    confirm_s: float = 2.0

    def __post_init__(self) -> None:
        check_fields(self, ("descent_m_s",), positive=True, where="EnergyPolicy.")
        check_fields(self, ("margin_fraction", "confirm_s"), where="EnergyPolicy.")

    def margin_wh(self, model: EnergyModel, speed_m_s: float) -> float:
        """The margin on top of the reserve, in Wh."""
        return model.usable_wh * self.margin_fraction + model.energy_wh(self.confirm_s, speed_m_s)


@dataclass(frozen=True, slots=True)
class EnergyNeed:
    """The energy left and what it is held against, in Wh."""

    remaining_wh: float
    home_wh: float
    reserve_wh: float
    margin_wh: float

    @property
    def threshold_wh(self) -> float:
        """At or below this the sortie must end."""
        return self.home_wh + self.reserve_wh + self.margin_wh

    def describe(self) -> str:
        """The figures for an event text."""
        return (
            f"{self.remaining_wh:.1f} Wh left; the flight home needs {self.home_wh:.1f} Wh,"
            f" the reserve {self.reserve_wh:.1f} Wh, the margin {self.margin_wh:.1f} Wh"
        )


@dataclass(frozen=True, slots=True)
class EnergyWatch:
    """The guard's memory: since when the level has been at the threshold (None: above it)."""

    low_since_s: float | None = None


def _need(
    model: EnergyModel,
    policy: EnergyPolicy,
    *,
    battery_fraction: float,
    distance_m: float,
    height_m: float,
    speed_m_s: float,
) -> EnergyNeed:
    return EnergyNeed(
        remaining_wh=battery_fraction * model.usable_wh,
        home_wh=model.home_wh(distance_m, height_m, speed_m_s, policy.descent_m_s),
        reserve_wh=model.reserve_wh,
        margin_wh=policy.margin_wh(model, speed_m_s),
    )


def energy_due(
    watch: EnergyWatch,
    model: EnergyModel,
    policy: EnergyPolicy,
    *,
    now_s: float,
    battery_fraction: float | None,
    distance_home_m: float,
    height_m: float,
    speed_m_s: float,
) -> tuple[EnergyWatch, EnergyNeed | None]:
    """The guard's memory after this reading, and the need if the sortie must end now.

    Examples
    --------
    >>> m = EnergyModel(usable_wh=77.0, hover_w=286.0, cruise_w=300.0, cruise_speed_m_s=8.0)
    >>> p = EnergyPolicy()
    >>> kw = dict(distance_home_m=400.0, height_m=10.0, speed_m_s=8.0)
    >>> w, due = energy_due(EnergyWatch(), m, p, now_s=0.0, battery_fraction=0.5, **kw)
    >>> w.low_since_s, due
    (None, None)
    >>> w, due = energy_due(w, m, p, now_s=1.0, battery_fraction=0.28, **kw)
    >>> w.low_since_s, due   # at the threshold: wait for the confirmation
    (1.0, None)
    >>> w, due = energy_due(w, m, p, now_s=3.0, battery_fraction=0.28, **kw)
    >>> round(due.remaining_wh, 1), round(due.threshold_wh, 1)
    (21.6, 22.4)
    >>> energy_due(w, m, p, now_s=9.0, battery_fraction=None, **kw)
    (EnergyWatch(low_since_s=1.0), None)
    """
    if battery_fraction is None or not math.isfinite(battery_fraction) or speed_m_s <= 0.0:
        return watch, None
    need = _need(
        model,
        policy,
        battery_fraction=battery_fraction,
        distance_m=distance_home_m,
        height_m=height_m,
        speed_m_s=speed_m_s,
    )
    if need.remaining_wh <= need.threshold_wh:
        since = watch.low_since_s if watch.low_since_s is not None else now_s
        due = need if now_s - since >= policy.confirm_s else None
        return EnergyWatch(since), due
    if need.remaining_wh > need.threshold_wh + need.margin_wh:
        return EnergyWatch(), None
    return watch, None  # between the two: the hysteresis band keeps what it had


def resume_energy_need(
    model: EnergyModel,
    policy: EnergyPolicy,
    *,
    battery_fraction: float,
    out_and_back_m: float,
    height_m: float,
    speed_m_s: float,
) -> EnergyNeed | None:
    """What a resume from the ground lacks: the need if the pack cannot even fly out to the
    breakpoint and back (climb, ``out_and_back_m`` and the descent) with the reserve, else None.

    Examples
    --------
    >>> m = EnergyModel(usable_wh=77.0, hover_w=286.0, cruise_w=300.0, cruise_speed_m_s=8.0)
    >>> kw = dict(out_and_back_m=800.0, height_m=10.0, speed_m_s=8.0)
    >>> resume_energy_need(m, EnergyPolicy(), battery_fraction=1.0, **kw) is None
    True
    >>> round(resume_energy_need(m, EnergyPolicy(), battery_fraction=0.25, **kw).threshold_wh, 1)
    27.7
    """
    need = _need(
        model,
        policy,
        battery_fraction=battery_fraction,
        distance_m=out_and_back_m,
        height_m=2.0 * height_m,  # the climb costed as a descent: at hover power, and slower
        speed_m_s=speed_m_s,
    )
    return need if need.remaining_wh <= need.threshold_wh else None
