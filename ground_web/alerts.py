"""Alerts that demand the operator's attention: raised, escalated, cleared, acknowledged.

A pure core: no clock, no I/O. The hub feeds it the vehicle's warning and error events, its own
warnings, and the conditions :func:`telemetry_conditions` finds in each telemetry frame (and
:func:`silence_condition` between frames); it stores and publishes what :class:`AlertBook`
returns as changed.

Rules
-----
* A **condition** (a station check on telemetry: tracking error, over-speed, low battery, an
  implausible ETA, a vehicle far from its field, silence while flying) raises one alert per code
  while it lasts; a worse level escalates the same alert. It clears once the condition has been
  absent for :attr:`AlertLimits.clear_after_s`, so a value hovering at the threshold does not
  flash alerts on and off.
* An **event** (the vehicle's warning or error, or one of the station's own warnings) raises an
  alert that is cleared at once (nothing to wait for); the same code again while it is
  unacknowledged counts up instead of stacking.
* An alert is shown until it is both acknowledged and cleared: acknowledging an active condition
  keeps it listed (as acknowledged) until it clears; a cleared alert stays until acknowledged,
  so nothing that happened while nobody looked is lost. A condition that comes back after its
  alert was acknowledged and cleared raises a new alert.

Examples
--------
>>> book = AlertBook("uav1")
>>> low = Condition("low_battery", AlertLevel.WARNING, "battery at 25 %")
>>> [a.code for a in book.observe(10.0, [low], CONDITION_CODES, flight_id="f-1")]
['low_battery']
>>> book.observe(11.0, [low], CONDITION_CODES, flight_id="f-1")  # still the same alert
[]
>>> [a.state for a in book.ack(book.shown()[0].id, 12.0)]
['acknowledged']
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, replace
from enum import StrEnum
from typing import Any

from shared.geo import GeoPoint, geodesic_distance_m
from shared.messages import Phase

__all__ = [
    "CONDITION_CODES",
    "MAX_ALERTS_KEPT",
    "SILENCE_CODES",
    "Alert",
    "AlertBook",
    "AlertError",
    "AlertLevel",
    "AlertLimits",
    "Condition",
    "FieldArea",
    "silence_condition",
    "telemetry_conditions",
]

MAX_ALERTS_KEPT = 200
"""Alerts a vehicle's book keeps in memory (the flight record keeps every one)."""


class AlertError(ValueError):
    """An alert request names no alert of the vehicle."""


class AlertLevel(StrEnum):
    """How urgent: a warning asks for attention, a critical alert for action now."""

    WARNING = "warning"
    CRITICAL = "critical"

    @property
    def rank(self) -> int:
        return 1 if self is AlertLevel.CRITICAL else 0


@dataclass(frozen=True)
class AlertLimits:
    """Thresholds of the station's own checks (see :class:`ground_web.settings.GroundSettings`)."""

    tracking_error_m: float = 5.0
    over_speed_margin_m_s: float = 1.0
    low_battery_fraction: float = 0.3
    critical_battery_fraction: float = 0.15
    eta_max_s: float = 12 * 3600.0
    far_from_field_m: float = 1000.0
    silent_s: float = 5.0
    clear_after_s: float = 3.0

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"alert limit {name}={value!r} must be a finite number >= 0")


@dataclass(frozen=True)
class Condition:
    """A check that fails now: ``code`` names the check, ``text`` says what is wrong."""

    code: str
    level: AlertLevel
    text: str


CONDITION_CODES = frozenset(
    {
        "tracking_error",
        "over_speed",
        "low_battery",
        "eta_implausible",
        "far_from_field",
    }
)
"""The codes :func:`telemetry_conditions` decides on each frame (absent ones are clear)."""

SILENCE_CODES = frozenset({"link_silent"})
"""The code :func:`silence_condition` decides between frames."""


@dataclass(frozen=True)
class FieldArea:
    """Where the mission's field is, as a circle around its turning points."""

    centre: GeoPoint
    radius_m: float

    @classmethod
    def around(cls, points: Sequence[GeoPoint]) -> FieldArea | None:
        """The circle about the points' mean position that holds them all; None for no point.

        Examples
        --------
        >>> area = FieldArea.around([GeoPoint(52.0, 5.0), GeoPoint(52.001, 5.0)])
        >>> round(area.radius_m, 1)
        55.6
        """
        if not points:
            return None
        centre = GeoPoint(
            sum(p.lat_deg for p in points) / len(points),
            sum(p.lon_deg for p in points) / len(points),
        )
        return cls(centre, max(geodesic_distance_m(centre, p) for p in points))


# Phases in which the vehicle flies a planned path: speed and tracking are judged only there.
_TRACKING_PHASES = frozenset({Phase.TRANSIT.value, Phase.COVERAGE.value})


def _hours(t_s: float) -> str:
    return f"{t_s / 3600:,.0f} h" if t_s >= 3600 else f"{t_s / 60:.0f} min"


def telemetry_conditions(
    telemetry: dict[str, Any],
    limits: AlertLimits,
    *,
    v_max_m_s: float | None,
    field: FieldArea | None,
) -> list[Condition]:
    """The station's checks that fail on one telemetry frame (the JSON of a Telemetry body).

    Examples
    --------
    >>> frame = {"phase": "coverage", "in_air": True, "velocity_ned_m_s": [6.5, 0.0, 0.0],
    ...          "tracking_error_m": 0.4, "battery_fraction": 0.9}
    >>> [c.text for c in telemetry_conditions(frame, AlertLimits(), v_max_m_s=5.0, field=None)]
    ['ground speed 6.5 m/s, above the mission limit of 5.0 m/s']
    """
    found: list[Condition] = []
    phase = str(telemetry.get("phase", ""))
    flying = bool(telemetry.get("in_air"))
    error_m = telemetry.get("tracking_error_m")
    limit_m = limits.tracking_error_m
    if phase in _TRACKING_PHASES and isinstance(error_m, int | float) and error_m > limit_m:
        level = AlertLevel.CRITICAL if error_m > 3 * limit_m else AlertLevel.WARNING
        text = f"tracking error {error_m:.1f} m (alert above {limit_m:g} m)"
        found.append(Condition("tracking_error", level, text))
    velocity = telemetry.get("velocity_ned_m_s")
    if flying and v_max_m_s is not None and isinstance(velocity, list | tuple) and velocity:
        speed_m_s = math.hypot(float(velocity[0]), float(velocity[1]))
        if speed_m_s > v_max_m_s + limits.over_speed_margin_m_s:
            found.append(
                Condition(
                    "over_speed",
                    AlertLevel.WARNING,
                    f"ground speed {speed_m_s:.1f} m/s, above the mission limit of "
                    f"{v_max_m_s:.1f} m/s",
                )
            )
    battery = telemetry.get("battery_fraction")
    if isinstance(battery, int | float) and battery < limits.low_battery_fraction:
        level = (
            AlertLevel.CRITICAL
            if battery < limits.critical_battery_fraction
            else AlertLevel.WARNING
        )
        found.append(Condition("low_battery", level, f"battery at {battery * 100:.0f} %"))
    eta_s = telemetry.get("eta_s")
    if isinstance(eta_s, int | float) and eta_s > limits.eta_max_s:
        found.append(
            Condition(
                "eta_implausible",
                AlertLevel.WARNING,
                f"estimated time to finish {_hours(eta_s)}: the vehicle is not making progress "
                "along its path",
            )
        )
    lat, lon = telemetry.get("lat"), telemetry.get("lon")
    if field is not None and isinstance(lat, int | float) and isinstance(lon, int | float):
        away_m = geodesic_distance_m(field.centre, GeoPoint(lat, lon)) - field.radius_m
        if away_m > limits.far_from_field_m:
            found.append(
                Condition(
                    "far_from_field",
                    AlertLevel.CRITICAL if flying else AlertLevel.WARNING,
                    f"the vehicle is {away_m / 1000:,.1f} km from its field",
                )
            )
    return found


def silence_condition(
    silent_s: float | None, *, in_air: bool, connected: bool, limits: AlertLimits
) -> list[Condition]:
    """A critical condition when a flying vehicle has been silent longer than allowed.

    Examples
    --------
    >>> silence_condition(8.0, in_air=True, connected=True, limits=AlertLimits())[0].text
    'no telemetry for 8 s while the vehicle flies'
    >>> silence_condition(8.0, in_air=False, connected=True, limits=AlertLimits())
    []
    """
    if not in_air or silent_s is None:
        return []
    if not connected:
        return [
            Condition(
                "link_silent", AlertLevel.CRITICAL, "the link is down while the vehicle flies"
            )
        ]
    if silent_s > limits.silent_s:
        return [
            Condition(
                "link_silent",
                AlertLevel.CRITICAL,
                f"no telemetry for {silent_s:.0f} s while the vehicle flies",
            )
        ]
    return []


@dataclass(frozen=True)
class Alert:
    """One alert as stored and shown; ``id`` is unique per vehicle."""

    id: str
    vehicle_id: str
    flight_id: str | None
    code: str
    level: AlertLevel
    source: str  # "station" (its own checks and warnings) or "vehicle" (the daemon's events)
    text: str
    raised_s: float
    count: int = 1
    cleared_s: float | None = None
    acked_s: float | None = None
    # When the condition was last seen (not shown: it times the clearing).
    seen_s: float = 0.0

    @classmethod
    def from_view(cls, view: dict[str, Any]) -> Alert:
        """The alert a stored :meth:`view` describes."""
        return cls(
            id=str(view["id"]),
            vehicle_id=str(view["vehicle_id"]),
            flight_id=view.get("flight_id"),
            code=str(view["code"]),
            level=AlertLevel(view["level"]),
            source=str(view["source"]),
            text=str(view["text"]),
            raised_s=float(view["raised_s"]),
            count=int(view.get("count", 1)),
            cleared_s=view.get("cleared_s"),
            acked_s=view.get("acked_s"),
            seen_s=float(view["raised_s"]),
        )

    @property
    def state(self) -> str:
        """``active``, ``acknowledged`` (still active), ``cleared`` (not yet acknowledged) or
        ``closed``."""
        if self.cleared_s is None:
            return "active" if self.acked_s is None else "acknowledged"
        return "cleared" if self.acked_s is None else "closed"

    @property
    def shown(self) -> bool:
        return self.state != "closed"

    def view(self) -> dict[str, Any]:
        """The JSON the views and the flight record show."""
        return {
            "id": self.id,
            "vehicle_id": self.vehicle_id,
            "flight_id": self.flight_id,
            "code": self.code,
            "level": self.level.value,
            "source": self.source,
            "text": self.text,
            "raised_s": self.raised_s,
            "count": self.count,
            "cleared_s": self.cleared_s,
            "acked_s": self.acked_s,
            "state": self.state,
        }


class AlertBook:
    """The alerts of one vehicle, newest last."""

    def __init__(
        self,
        vehicle_id: str,
        *,
        limits: AlertLimits | None = None,
        id_prefix: str = "a",
        kept: Iterable[Alert] = (),
    ) -> None:
        """``id_prefix`` makes ids unique across restarts of the station; ``kept`` are the
        alerts still shown when it stopped (from the flight record)."""
        self.vehicle_id = vehicle_id
        self.limits = limits or AlertLimits()
        self._alerts: list[Alert] = [a for a in kept if a.shown]
        self._prefix = id_prefix
        self._serial = 0

    def shown(self) -> list[Alert]:
        """The alerts the operator must still see: newest first, critical before warning."""
        shown = [a for a in reversed(self._alerts) if a.shown]
        return sorted(shown, key=lambda a: -a.level.rank)

    def unacknowledged(self) -> int:
        return sum(1 for a in self._alerts if a.acked_s is None)

    def observe(
        self,
        now_s: float,
        conditions: Iterable[Condition],
        codes: Collection[str],
        *,
        flight_id: str | None,
    ) -> list[Alert]:
        """Apply the outcome of the checks deciding ``codes``: those in ``conditions`` hold,
        the other ``codes`` do not. Returns the alerts raised, escalated or cleared."""
        changed: list[Alert] = []
        active = {c.code: c for c in conditions}
        for code, condition in active.items():
            open_alert = self._open(code)
            if open_alert is None:
                changed.append(self._raise(now_s, condition, "station", flight_id))
                continue
            escalated = condition.level.rank > open_alert.level.rank
            updated = replace(
                open_alert,
                seen_s=now_s,
                level=condition.level if escalated else open_alert.level,
                text=condition.text if escalated else open_alert.text,
                # A worse level needs a new acknowledgement.
                acked_s=None if escalated else open_alert.acked_s,
            )
            self._put(updated)
            if escalated:
                changed.append(updated)
        for code in codes:
            open_alert = self._open(code)
            if (
                code not in active
                and open_alert is not None
                and now_s - open_alert.seen_s >= self.limits.clear_after_s
            ):
                cleared = replace(open_alert, cleared_s=now_s)
                self._put(cleared)
                changed.append(cleared)
        return changed

    def event(
        self,
        now_s: float,
        code: str,
        level: AlertLevel,
        text: str,
        *,
        source: str,
        flight_id: str | None,
    ) -> Alert:
        """An event that demands attention; repeats of an unacknowledged one count up."""
        for alert in reversed(self._alerts):
            if alert.code == code and alert.acked_s is None and alert.source == source:
                level = level if level.rank > alert.level.rank else alert.level
                counted = replace(alert, count=alert.count + 1, text=text, level=level)
                self._put(counted)
                return counted
        return self._raise(now_s, Condition(code, level, text), source, flight_id, cleared=True)

    def ack(self, alert_id: str, now_s: float) -> list[Alert]:
        """Acknowledge one alert (``"all"``: every unacknowledged one); returns them."""
        if alert_id != "all" and not any(a.id == alert_id for a in self._alerts):
            raise AlertError(f"vehicle {self.vehicle_id!r} has no alert {alert_id!r}")
        acked = [
            replace(a, acked_s=now_s)
            for a in self._alerts
            if a.acked_s is None and alert_id in ("all", a.id)
        ]
        for alert in acked:
            self._put(alert)
        return acked

    def _open(self, code: str) -> Alert | None:
        return next(
            (
                a
                for a in self._alerts
                if a.code == code and a.cleared_s is None and a.source == "station"
            ),
            None,
        )

    def _raise(
        self,
        now_s: float,
        condition: Condition,
        source: str,
        flight_id: str | None,
        *,
        cleared: bool = False,
    ) -> Alert:
        self._serial += 1
        alert = Alert(
            id=f"{self._prefix}{self._serial}",
            vehicle_id=self.vehicle_id,
            flight_id=flight_id,
            code=condition.code,
            level=condition.level,
            source=source,
            text=condition.text,
            raised_s=now_s,
            cleared_s=now_s if cleared else None,
            seen_s=now_s,
        )
        self._alerts.append(alert)
        # Forget the oldest closed alerts first; the flight record keeps them all.
        while len(self._alerts) > MAX_ALERTS_KEPT:
            closed = next((a for a in self._alerts if not a.shown), self._alerts[0])
            self._alerts.remove(closed)
        return alert

    def _put(self, alert: Alert) -> None:
        for i, old in enumerate(self._alerts):
            if old.id == alert.id:
                self._alerts[i] = alert
                return
