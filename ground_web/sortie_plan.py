"""A plan's battery sorties as the plan result carries them, and back into the mission's fields.

Pure glue between :mod:`ground_web.energy_plan` / :mod:`ground_web.sorties` (metres, watt-hours)
and the stored plan result (JSON: GPS points, the model's numbers). ``planning`` calls it.

The mission carries ``home``, ``energy`` and ``sortie_starts`` only when the plan needs more
than one battery. A one-sortie mission stays exactly the message it was before sorties existed:
the daemon flies it as it always did (its low-battery action guards it), and nothing about a
plan that fits one pack changes on the wire, in the stored missions or in the system tests.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import StrEnum
from typing import Any

from ground_web.energy_plan import FlightEnergy, energy_table
from ground_web.sorties import Sortie, SortieError, split_sorties
from shared.geo import GeoPoint
from shared.messages import EnergyBudget, LatLon
from shared.trajectory import Limits, StopFreePath

__all__ = ["HomeSource", "mission_sortie_fields", "sorties_note", "sorties_result"]


class HomeSource(StrEnum):
    """Where a plan's home (take-off and landing point of every sortie) comes from."""

    REQUEST = "request"  # given with the plan
    START = "start"  # the vehicle's position at plan time (the plan's start)
    FIRST_POINT = "first_point"  # unknown: the vehicle is assumed to take off at the path's start


def _point(p: GeoPoint) -> dict[str, float]:
    return {"lat": p.lat_deg, "lon": p.lon_deg}


def _sortie_json(
    sortie: Sortie, points: Sequence[GeoPoint], last: bool, usable_wh: float
) -> dict[str, Any]:
    total = sortie.total
    return {
        "index": sortie.index,
        "first_segment": sortie.first_segment,
        "last_segment": sortie.last_segment,
        "start_point": _point(points[sortie.first_segment]),
        # Where the path breaks: the next sortie resumes here (None: the path's end).
        "break_point": None if last else _point(points[sortie.last_segment + 1]),
        "energy_wh": total.energy_wh,
        "energy_fraction": total.energy_wh / usable_wh,
        "time_s": total.time_s,
        "outbound_wh": sortie.outbound.energy_wh,
        "path_wh": sortie.path.energy_wh,
        "inbound_wh": sortie.inbound.energy_wh,
    }


def sorties_result(
    points_enu_m: Sequence[tuple[float, float]],
    points: Sequence[GeoPoint],
    kinds: Sequence[str],
    *,
    home_enu_m: tuple[float, float],
    home: tuple[GeoPoint, HomeSource],
    limits: Limits,
    flight: FlightEnergy,
    altitude_m: float,
    stop_free: StopFreePath | None = None,
) -> dict[str, Any]:
    """The ``energy`` and ``sorties`` entries of a plan result (flown along ``stop_free``, the
    plan's stop-free path, if given; rest to rest otherwise).

    A segment that does not fit one pack is not a failure of the plan (its path is still worth
    showing while the operator changes the home or the battery): ``energy.error`` says why,
    ``sorties`` is empty, and :func:`mission_sortie_fields` refuses to send it.

    Examples
    --------
    >>> from shared.energy import EnergyModel
    >>> flight = FlightEnergy(EnergyModel(77.0, 286.4, 292.0, 8.0, reserve_fraction=0.25))
    >>> pts = [GeoPoint(52.0, 5.0), GeoPoint(52.0, 5.01)]  # one line of 685 m
    >>> out = sorties_result([(0.0, 0.0), (684.6, 0.0)], pts, ["line"], home_enu_m=(0.0, 0.0),
    ...                      home=(pts[0], HomeSource.START), limits=Limits(8.0, 3.0),
    ...                      flight=flight, altitude_m=20.0)
    >>> out["energy"]["sortie_count"], out["sorties"][0]["break_point"]
    (1, None)
    >>> round(out["sorties"][0]["energy_fraction"], 3), round(out["sorties"][0]["time_s"])
    (0.228, 217)
    """
    home_point, source = home
    model = flight.model
    energy: dict[str, Any] = {
        "model": {
            "usable_wh": model.usable_wh,
            "hover_w": model.hover_w,
            "cruise_w": model.cruise_w,
            "cruise_speed_m_s": model.cruise_speed_m_s,
            "reserve_fraction": model.reserve_fraction,
        },
        "budget_wh": flight.sortie_budget_wh,
        "reserve_wh": model.reserve_wh,
        "margin_fraction": flight.margin_fraction,
        "climb_m_s": flight.climb_m_s,
        "descent_m_s": flight.descent_m_s,
        "altitude_m": altitude_m,
        "home": _point(home_point),
        "home_from": source.value,
    }
    table = energy_table(
        points_enu_m,
        kinds,
        home_enu_m,
        limits=limits,
        flight=flight,
        altitude_m=altitude_m,
        stop_free=stop_free,
    )
    try:
        sorties = split_sorties(table, flight.sortie_budget_wh)
    except SortieError as exc:
        energy.update(sortie_count=0, energy_wh=None, time_s=None, error=str(exc))
        return {"energy": energy, "sorties": []}
    energy.update(
        sortie_count=len(sorties),
        energy_wh=sum(s.total.energy_wh for s in sorties),
        time_s=sum(s.total.time_s for s in sorties),
        error=None,
    )
    last = len(sorties) - 1
    items = [_sortie_json(s, points, s.index == last, model.usable_wh) for s in sorties]
    return {"energy": energy, "sorties": items}


def sorties_note(result: Mapping[str, Any]) -> str | None:
    """The plan warning for a plan that needs several batteries, or cannot be flown on any.

    Examples
    --------
    >>> energy = {"error": None, "sortie_count": 2, "model": {"usable_wh": 77.0,
    ...           "reserve_fraction": 0.25}}
    >>> note = sorties_note({"energy": energy, "sorties": [{"last_segment": 40}, {}]})
    >>> note.split(": ")[0]
    'the plan needs 2 battery sorties (77 Wh packs, 25 % kept at every landing)'
    >>> note.split(": ")[1]
    'the vehicle lands at home for a new pack after segment 40'
    >>> sorties_note({"energy": {**energy, "sortie_count": 1}}) is None
    True
    """
    energy = result.get("energy")
    if energy is None:
        return None
    if energy.get("error"):
        return str(energy["error"])
    count = int(energy["sortie_count"])
    if count <= 1:
        return None
    model = energy["model"]
    ends = ", ".join(str(s["last_segment"]) for s in result["sorties"][:-1])
    return (
        f"the plan needs {count} battery sorties ({model['usable_wh']:g} Wh packs,"
        f" {100 * model['reserve_fraction']:g} % kept at every landing): the vehicle lands at"
        f" home for a new pack after segment{'s' if count > 2 else ''} {ends}"
    )


def mission_sortie_fields(result: Mapping[str, Any]) -> dict[str, Any]:
    """The mission's ``home``, ``energy`` and ``sortie_starts`` for a stored plan result.

    Empty for a plan of one sortie, and for a plan stored before sorties existed (see the
    module). Raises ``ValueError`` with the reason for a plan whose energy check failed.

    Examples
    --------
    >>> mission_sortie_fields({"turning_points": []})
    {}
    >>> fields = mission_sortie_fields({
    ...     "energy": {"error": None, "home": {"lat": 52.0, "lon": 5.0}, "home_from": "start",
    ...                "model": {"usable_wh": 77.0, "hover_w": 286.4, "cruise_w": 292.0,
    ...                          "cruise_speed_m_s": 8.0, "reserve_fraction": 0.25}},
    ...     "sorties": [{"first_segment": 0}, {"first_segment": 9}, {"first_segment": 17}]})
    >>> fields["sortie_starts"], fields["home"].lat, fields["energy"].usable_wh
    ((9, 17), 52.0, 77.0)
    """
    energy = result.get("energy")
    if energy is None:
        return {}
    if energy.get("error"):
        raise ValueError(energy["error"])
    sorties = result.get("sorties", [])
    if len(sorties) <= 1:
        return {}
    home = energy["home"]
    given = HomeSource(energy["home_from"]) is not HomeSource.FIRST_POINT
    return {
        "home": LatLon(lat=home["lat"], lon=home["lon"]) if given else None,
        "energy": EnergyBudget(**energy["model"]),
        "sortie_starts": tuple(int(s["first_segment"]) for s in sorties[1:]),
    }
