"""Arrival at the end of a transit that stops: start the line once the vehicle is there.

A transit that ends at rest (from the take-off, a resume, a restart) hands over to the line when
its reference has arrived. A vehicle that lags (PX4 with 0.2 s of response, in wind, on an
estimate whose velocity wanders) is still settling then, and starts the line from a few tenths of
a metre off it, with its wind estimate still catching up: on PX4 SITL the largest path deviation
of a flight came from such starts. So the vehicle hovers at the transit's end until its position
has stayed within ``tolerance_m`` of the reference, and its horizontal velocity within
``speed_tolerance_m_s`` of the reference's, for ``window_s``, or the whole transit long,
or ``timeout_s`` after the reference arrived (a vehicle that cannot settle still flies, as
before). A vehicle that tracks exactly does not wait at all. (The velocity counts too: on PX4
SITL a vehicle inside 0.1 m but still drifting across at 0.2 m/s started its line that way and
left it by 0.27 m in the run-up.)
"""

from __future__ import annotations

from dataclasses import dataclass

from shared.checks import check_fields

__all__ = ["Arrival", "ArrivalPolicy"]


@dataclass(frozen=True, slots=True)
class ArrivalPolicy:
    """How near (position and velocity), for how long, and how long to wait at most after the
    reference arrived.

    Examples
    --------
    >>> ArrivalPolicy().tolerance_m
    0.1
    >>> ArrivalPolicy(window_s=-1.0)
    Traceback (most recent call last):
    ...
    ValueError: ArrivalPolicy.window_s must be a finite number >= 0, got -1.0
    """

    tolerance_m: float = 0.1
    speed_tolerance_m_s: float = 0.1
    window_s: float = 0.5
    timeout_s: float = 4.0

    def __post_init__(self) -> None:
        check_fields(self, where="ArrivalPolicy.")


@dataclass(frozen=True, slots=True)
class Arrival:
    """What has been seen of one transit: when it started, since when the vehicle has been near
    its reference (None: not now), and when its reference arrived (None: not yet).

    Examples
    --------
    >>> policy = ArrivalPolicy(tolerance_m=0.1, window_s=0.5, timeout_s=4.0)
    >>> a = Arrival(started_s=0.0).watch(0.0, 0.3, policy)   # 0.3 m behind its reference
    >>> a = a.watch(1.0, 0.05, policy).arrived_at(1.0)       # near it as the reference arrives
    >>> a.settled(1.2, policy), a.settled(1.5, policy)
    (False, True)
    >>> exact = Arrival(started_s=0.0).watch(0.0, 0.0, policy).arrived_at(0.0)
    >>> exact.settled(0.0, policy)  # near it the whole transit: no wait
    True
    """

    started_s: float
    near_since_s: float | None = None
    arrived_s: float | None = None

    def watch(
        self, now_s: float, error_m: float, policy: ArrivalPolicy, speed_error_m_s: float = 0.0
    ) -> Arrival:
        """Note the vehicle's distance from the transit's reference at ``now_s``, and how far its
        velocity is from the reference's."""
        near = error_m <= policy.tolerance_m and speed_error_m_s <= policy.speed_tolerance_m_s
        if not near:  # NaN counts as far
            return Arrival(self.started_s, None, self.arrived_s)
        since = now_s if self.near_since_s is None else self.near_since_s
        return Arrival(self.started_s, since, self.arrived_s)

    def arrived_at(self, now_s: float) -> Arrival:
        """Note that the transit's reference has arrived (the first time only)."""
        if self.arrived_s is not None:
            return self
        return Arrival(self.started_s, self.near_since_s, now_s)

    def settled(self, now_s: float, policy: ArrivalPolicy) -> bool:
        """Whether the line may start: near long enough, near all along, or waited enough."""
        since = self.near_since_s
        if since is not None and (since <= self.started_s or now_s - since >= policy.window_s):
            return True
        return self.arrived_s is not None and now_s - self.arrived_s >= policy.timeout_s
