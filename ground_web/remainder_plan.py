"""The parameters of a change in flight: the plan of what is left, with what did not change kept.

Reads the flight's stored telemetry (call it in a worker thread) and turns it into the runs the
vehicle flew along inspection lines (:mod:`ground_web.flown_cover`); the planner then covers the
field minus their swaths, from the vehicle's position.
"""

from __future__ import annotations

from typing import Any

from ground_web.flight_versions import FlightVersions
from ground_web.flown_cover import CoveredRun, flown_line_runs
from ground_web.store import PlanRecord, Store

__all__ = ["flown_runs", "remainder_params"]


def flown_runs(
    store: Store, flight_id: str, versions: FlightVersions | None = None
) -> list[CoveredRun]:
    """The runs a flight flew along inspection lines, every version at the width it flew
    (``versions``: the flight's, when the caller has read them already)."""
    if versions is None:
        versions = FlightVersions.read(store, flight_id)
    kinds: dict[int, list[str]] = {}
    widths: dict[int, float] = {}
    for record in versions.missions:
        plan = versions.plan_of(record)
        width = plan.params.get("width_m") if plan is not None else None
        if isinstance(width, int | float):
            kinds[record.version] = [str(k) for k in record.body.get("segment_kinds", [])]
            widths[record.version] = float(width)
    return flown_line_runs(store.coverage_samples(flight_id), kinds, widths)


def remainder_params(
    store: Store,
    base: PlanRecord,
    changes: dict[str, Any],
    flight_id: str,
    telemetry: dict[str, Any],
) -> dict[str, Any]:
    """``base``'s parameters with ``changes``, started at the vehicle, minus what was covered.

    What the operator did not change stays as it was flown: a width change keeps the lines'
    direction, also when ``base`` chose it automatically (``bearing_deg`` "auto" again picks
    a direction for what is left).
    """
    params = dict(base.params)
    params.update(changes)
    if "bearing_deg" not in changes and params.get("bearing_deg") in (None, "auto"):
        bearing = base.result.get("direction_bearing_deg")
        if isinstance(bearing, int | float):
            params["bearing_deg"] = float(bearing)
    params["start"] = {"lat": telemetry["lat"], "lon": telemetry["lon"]}
    params["replanned_from"] = base.id
    params["covered"] = [run.to_json() for run in flown_runs(store, flight_id)]
    return params
