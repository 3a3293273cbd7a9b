"""The wind the vehicle feels, estimated from the improved tracker's disturbance observer.

The improved tracker (:mod:`onboard_daemon.core.tracker`) models the horizontal motion as
``dv/dt = a_applied - k v + d`` with ``k`` the configured linear drag per unit mass
(``vehicle_drag_per_s``) and estimates ``d``, what the model misses. Drag acts on the velocity
relative to the *air*: in a steady wind ``w`` the vehicle feels ``-k (v - w) = -k v + k w``, so
the observer settles on ``d = k w`` and ``w = d / k``. Nothing tells ``d`` where it comes from,
though: a thrust or mass error, a hover-thrust estimate that is off, the velocity estimate's own
offset all end up in ``d`` and so in the wind; and so does a drag that is not the configured
``k``: with the vehicle's true drag ``k_t`` (which may grow with the air speed) ``d / k`` is
``w + (1 - k_t / k) (v - w)``, off by the drag's relative error times the air speed. On a
linear drag calibrated to within 1 % (PX4's SIH) the readout stays within 0.1 m/s of the wind;
on the simulator's light airframe (drag ``0.08 + 0.015 |v - w|`` per second, configured as its
5 m/s fit, 0.153 /s) flying 5 m/s into 3 m/s of wind it reads 1.4 m/s too much
(``tests/onboard_daemon/test_wind_closed_loop.py``). :func:`estimate_wind` therefore names its
result an *estimate*; it is what the operator reads, never something the vehicle steers by.

:class:`WindFilter` smooths the estimate for the readout with a first-order low-pass of time
constant :data:`WIND_TIME_CONSTANT_S`. The observer (poles at ``-observer_rad_s``, 2 rad/s by
default) passes within about a second whatever the model gets wrong for a moment: the response
lag in turns and braking, velocity noise. Five seconds average a turn away and still show a
change of the mean wind within 15 s (95 %).

Everything here is pure: values in, values out.

Examples
--------
>>> raw = estimate_wind(TrackerKind.IMPROVED, (0.45, 0.45, 0.0), 0.2, observed_s=10.0,
...                     tracking=True)
>>> smooth = WindFilter().update(raw, 0.02)
>>> smooth.estimate == raw, round(raw.speed_m_s, 2), round(raw.from_deg)
(True, 3.18, 225)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from onboard_daemon.core.tracker import Tracker, TrackerKind
from shared.geo import bearing_deg_from_enu
from shared.messages import MAX_WIND_M_S

__all__ = [
    "MIN_DRAG_PER_S",
    "SETTLE_OBSERVER_PERIODS",
    "WIND_TIME_CONSTANT_S",
    "WindEstimate",
    "WindFilter",
    "estimate_wind",
    "wind_of",
]

#: Below this drag (per second) the wind is not estimated: with no drag configured the observer
#: holds ``k w`` with ``k`` unknown, and a tiny ``k`` would blow its noise up ``1 / k`` times.
MIN_DRAG_PER_S = 0.02
#: The observer has settled after this many ``1 / observer_rad_s`` since its last full reset:
#: with both poles at ``-w`` a step is left at ``(1 + w t) exp(-w t)``, under 2 % at ``w t = 6``
#: (3 s at the default 2 rad/s).
SETTLE_OBSERVER_PERIODS = 6.0
#: Time constant of the readout's low-pass, seconds (see the module notes).
WIND_TIME_CONSTANT_S = 5.0

WindNE = tuple[float, float]


@dataclass(frozen=True, slots=True)
class WindEstimate:
    """A horizontal wind estimate: the air's velocity ``(north, east)`` in m/s.

    ``(0, 5)`` blows towards the east, so *from* the west: :attr:`from_deg` is 270.

    Examples
    --------
    >>> w = WindEstimate((0.0, 5.0))
    >>> w.speed_m_s, w.from_deg
    (5.0, 270.0)
    >>> WindEstimate((0.0, 0.0)).from_deg is None
    True
    """

    wind_ned_m_s: WindNE

    @property
    def speed_m_s(self) -> float:
        return math.hypot(self.wind_ned_m_s[0], self.wind_ned_m_s[1])

    @property
    def from_deg(self) -> float | None:
        """Where the wind blows from, degrees clockwise from north in [0, 360) (meteorological
        convention); None for a dead calm, which has no direction."""
        north, east = self.wind_ned_m_s
        if north == 0.0 and east == 0.0:
            return None
        # From is the opposite of the air's velocity; the bearing of (east, north) is geo's.
        return bearing_deg_from_enu(-east, -north)


def estimate_wind(
    kind: TrackerKind,
    disturbance_ned_m_s2: Sequence[float],
    drag_per_s: float | None,
    *,
    observed_s: float,
    tracking: bool,
    observer_rad_s: float = 2.0,
) -> WindEstimate | None:
    """The horizontal wind ``d / k`` from the observer's disturbance ``d`` and the drag ``k``.

    Parameters
    ----------
    kind
        The tracker flown: only the improved one has a disturbance observer.
    disturbance_ned_m_s2
        Its estimate ``d`` (``Tracker.disturbance_ned_m_s2``); north and east are used.
    drag_per_s
        The drag ``k`` the observer models (``TrackerGains.drag_per_s``); None or below
        :data:`MIN_DRAG_PER_S` means unknown.
    observed_s
        How long the observer has run since its last full reset (``Tracker.observed_s``).
    tracking
        Whether the vehicle is in the air flying this tracker's setpoints now (offboard, with
        fresh telemetry): otherwise ``d`` describes nothing the vehicle does.
    observer_rad_s
        The observer's pole (``TrackerGains.observer_rad_s``): it has settled after
        :data:`SETTLE_OBSERVER_PERIODS` of ``1 / observer_rad_s``.

    Returns
    -------
    WindEstimate or None
        None when the wind cannot be estimated: paper tracker, drag unknown, not tracking, not
        settled, a non-finite value, or a speed above :data:`shared.messages.MAX_WIND_M_S` (an
        observer at its clamp or a fault, not a wind).

    Examples
    --------
    Drag 0.2 /s and an estimated push of 1 m/s^2 north: 5 m/s of wind towards the north.

    >>> w = estimate_wind(TrackerKind.IMPROVED, (1.0, 0.0, 0.0), 0.2, observed_s=5.0,
    ...                   tracking=True)
    >>> w.wind_ned_m_s, w.from_deg
    ((5.0, 0.0), 180.0)
    >>> estimate_wind(TrackerKind.IMPROVED, (1.0, 0.0, 0.0), 0.0, observed_s=5.0, tracking=True)
    >>> estimate_wind(TrackerKind.IMPROVED, (1.0, 0.0, 0.0), 0.2, observed_s=1.0, tracking=True)
    """
    if kind is not TrackerKind.IMPROVED or not tracking:
        return None
    if drag_per_s is None or not (math.isfinite(drag_per_s) and drag_per_s >= MIN_DRAG_PER_S):
        return None
    if not (observer_rad_s > 0.0 and observed_s * observer_rad_s >= SETTLE_OBSERVER_PERIODS):
        return None  # NaN fails here too
    # Drag acts on the air-relative velocity: -k (v - w) = -k v + k w. The tracker models the
    # -k v, so a steady wind leaves d = k w. Any other steady bias (thrust or mass error, the
    # estimator's offset, drag that is not k) is in d as well: this is an estimate.
    north, east = disturbance_ned_m_s2[0] / drag_per_s, disturbance_ned_m_s2[1] / drag_per_s
    if not (math.isfinite(north) and math.isfinite(east)):
        return None
    if math.hypot(north, east) > MAX_WIND_M_S:
        return None
    return WindEstimate((north, east))


def wind_of(tracker: Tracker, *, tracking: bool) -> WindEstimate | None:
    """:func:`estimate_wind` for ``tracker``'s current state.

    Examples
    --------
    >>> from onboard_daemon.core.tracker import make_tracker
    >>> wind_of(make_tracker("improved"), tracking=True) is None  # no drag, nothing observed
    True
    """
    return estimate_wind(
        tracker.kind,
        tracker.disturbance_ned_m_s2,
        tracker.gains.drag_per_s,
        observed_s=tracker.observed_s,
        tracking=tracking,
        observer_rad_s=tracker.gains.observer_rad_s,
    )


@dataclass(frozen=True, slots=True)
class WindFilter:
    """The readout's first-order low-pass over wind estimates, per component.

    :meth:`update` returns the next filter. It starts at the first estimate (no ramp up from
    zero) and, for its first ``time_constant_s``, averages all estimates so far with equal
    weight, so the first one (often taken while the vehicle still brakes at the end of its
    transit) does not linger for a time constant. It forgets everything when there is no
    estimate: a readout of "unknown" is better than a stale wind. The components are filtered,
    not speed and direction, so a wind that swings through north averages right.

    Examples
    --------
    >>> f = WindFilter(time_constant_s=5.0).update(WindEstimate((2.0, 0.0)), 0.02)
    >>> f.update(WindEstimate((4.0, 0.0)), 0.02).wind_ned_m_s  # the mean of the two
    (3.0, 0.0)
    >>> f = WindFilter(time_constant_s=5.0, wind_ned_m_s=(2.0, 0.0), averaged_s=60.0)
    >>> f = f.update(WindEstimate((4.0, 0.0)), 5.0)  # one time constant later
    >>> round(f.estimate.wind_ned_m_s[0], 3)  # 63 % of the way
    3.264
    >>> f.update(None, 0.02).estimate is None
    True
    """

    time_constant_s: float = WIND_TIME_CONSTANT_S
    wind_ned_m_s: WindNE | None = None
    #: How long the current run of estimates has lasted (0 at its first estimate).
    averaged_s: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s > 0.0):
            raise ValueError(
                f"WindFilter.time_constant_s must be a finite number > 0, got "
                f"{self.time_constant_s!r}"
            )

    @property
    def estimate(self) -> WindEstimate | None:
        return None if self.wind_ned_m_s is None else WindEstimate(self.wind_ned_m_s)

    def update(self, raw: WindEstimate | None, dt_s: float | None) -> WindFilter:
        """The filter after ``dt_s`` seconds with the estimate ``raw`` (None: none now).

        A ``dt_s`` that is None, not finite or not positive moves nothing.
        """
        if raw is None:
            return WindFilter(self.time_constant_s)
        if self.wind_ned_m_s is None:
            return WindFilter(self.time_constant_s, raw.wind_ned_m_s)
        if dt_s is None or not (math.isfinite(dt_s) and dt_s > 0.0):
            return self
        averaged_s = self.averaged_s + dt_s
        # The low-pass (exact for an input held over dt), or while that would weigh the new
        # estimate less than a running mean does, the running mean of the run so far.
        alpha = max(-math.expm1(-dt_s / self.time_constant_s), dt_s / (averaged_s + dt_s))
        (n0, e0), (n1, e1) = self.wind_ned_m_s, raw.wind_ned_m_s
        wind_ned_m_s = (n0 + alpha * (n1 - n0), e0 + alpha * (e1 - e0))
        return WindFilter(self.time_constant_s, wind_ned_m_s, averaged_s)
