"""``/api/flights``: history, planned vs flown track, statistics, photos, CSV / GeoJSON / PNG.

A long flight is tens of thousands of samples: everything that reads or processes a whole track
runs in a worker thread (the store reads it on its own connection), and the answer leaves as
ready-made bytes or, for the CSV, a stream of pages. ``GET /api/flights/{id}`` thins the flown
track to :data:`DEFAULT_MAX_POINTS` unless asked otherwise; its statistics always use every sample.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, Response, status
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from ground_web import captures as photos
from ground_web.api.deps import Operator, hub_of, iso_utc, not_found, store_of
from ground_web.api.schemas import ERRORS, FlightOut, FlightSummary
from ground_web.cruise_share import flown_cruise_fraction, planned_cruise_fraction
from ground_web.fences import fence_from_geojson
from ground_web.flight_report import (
    Planned,
    TrackPoint,
    csv_row,
    flight_stats,
    plot_png,
    track_csv,
    track_geojson,
)
from ground_web.flight_style import flown_path_latlon
from ground_web.flight_versions import FlightVersions
from ground_web.planning import covered_area_enu
from ground_web.remainder_plan import flown_runs
from ground_web.store import FlightRecord, MissionRecord, Store, TelemetryRow
from shared.messages import MISSION_COMPLETED, SegmentKind
from shared.trajectory import Limits

MAX_POINTS_LIMIT = 1_000_000
DEFAULT_MAX_POINTS = 10_000
"""Flown-track points in ``GET /api/flights/{id}``: one every 0.6 s of a 100-minute flight."""

MaxPoints = Annotated[
    int | None,
    Query(
        ge=2, le=MAX_POINTS_LIMIT, description="thin the flown track to at most this many points"
    ),
]
MaxPointsView = Annotated[
    int,
    Query(
        ge=2,
        le=MAX_POINTS_LIMIT,
        description="thin the flown track to at most this many points (statistics use all)",
    ),
]


def decimate(points: list[TrackPoint], max_points: int | None) -> list[TrackPoint]:
    """Every k-th point so that at most ``max_points`` remain; first and last always kept.

    Examples
    --------
    >>> pts = [TrackPoint(float(i), 0.0, 0.0, 0.0, None) for i in range(10)]
    >>> [p.t_s for p in decimate(pts, 4)]
    [0.0, 3.0, 6.0, 9.0]
    """
    if max_points is None or len(points) <= max_points:
        return points
    step = math.ceil((len(points) - 1) / (max_points - 1))
    kept = points[::step]
    if kept[-1] is not points[-1]:
        kept = [*kept[: max_points - 1], points[-1]]
    return kept


router = APIRouter(
    prefix="/api/flights", tags=["flights"], dependencies=[Operator], responses=ERRORS
)


def _summary(
    store: Store, flight: FlightRecord, missions: Sequence[MissionRecord] | None = None
) -> dict[str, Any]:
    if missions is None:
        missions = store.missions_of_flight(flight.id)
    return {
        "id": flight.id,
        "vehicle_id": flight.vehicle_id,
        "mission_id": flight.mission_id,
        "versions": [
            {
                "version": m.version,
                "plan_id": m.plan_id,
                "sent_at": iso_utc(m.created_s),
                "ack_result": m.ack_result,
                "ack_error": m.ack_error,
            }
            for m in missions
        ],
        "started_at": iso_utc(flight.started_s),
        "ended_at": iso_utc(flight.ended_s),
        "end_reason": flight.end_reason,
    }


def _planned(versions: FlightVersions) -> Planned:
    # What each version flies: stop-free, the trajectory with its turns, not the chords.
    # Stop-free: the run-up and the run-out too, they are flown.
    return {m.version: flown_path_latlon(m.body, whole=True) for m in versions.flown()}


def _points(store: Store, flight_id: str) -> list[TrackPoint]:
    return [TrackPoint(*sample) for sample in store.track_samples(flight_id)]


_SLICE = 5000


def _json_bytes(value: object) -> bytes:
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode("utf-8")


def _json_list(values: list[Any]) -> bytes:
    """``values`` as a JSON array, encoded in slices: one call on 60,000 items holds the GIL."""
    parts = [_json_bytes(values[i : i + _SLICE])[1:-1] for i in range(0, len(values), _SLICE)]
    return b"[" + b",".join(parts) + b"]"


def _feature_bytes(feature: dict[str, Any]) -> bytes:
    """A flown-track Feature (:func:`track_geojson`) as JSON, its long arrays in slices."""
    t_s = feature["properties"]["t_s"]
    coordinates = feature["geometry"]["coordinates"]
    properties = {k: v for k, v in feature["properties"].items() if k != "t_s"}
    return b"".join(
        (
            b'{"type":"Feature","properties":',
            _json_bytes(properties)[:-1],
            b',"t_s":' if properties else b'"t_s":',
            _json_list(t_s),
            b'},"geometry":{"type":"LineString","coordinates":',
            _json_list(coordinates),
            b"}}",
        )
    )


def _json_response(content: bytes, headers: dict[str, str] | None = None) -> Response:
    return Response(content, media_type="application/json", headers=headers)


def _flight(request: Request, flight_id: str) -> FlightRecord:
    # Rows still in the hub's buffer belong to the answer.
    hub_of(request).flush_telemetry()
    flight = store_of(request).get_flight(flight_id)
    if flight is None:
        raise not_found("flight", flight_id)
    return flight


def _area_ha(versions: FlightVersions) -> float | None:
    for plan in versions.plans_newest_first():
        area = plan.result.get("metrics", {}).get("area_ha")
        if isinstance(area, int | float) and math.isfinite(area):
            return float(area)
    return None


def _covered_fraction(store: Store, flight_id: str, versions: FlightVersions) -> float | None:
    """Share of the field the flight's inspection lines swept, all versions and sorties."""
    plan = versions.latest_plan()
    if plan is None:
        return None
    fence = fence_from_geojson(plan.fence)
    field = fence.polygon_enu()
    runs = tuple(flown_runs(store, flight_id, versions))
    if not runs or field.area <= 0:
        return 0.0
    covered = covered_area_enu(fence.frame(), runs).intersection(field)
    return float(covered.area / field.area)


def _cruise_fractions(
    store: Store, flight_id: str, versions: FlightVersions
) -> dict[str, float | None]:
    """Share of the line length at cruise speed: as the first version's plan predicts it (in its
    flight style), and as the stored track shows it (every version at its own cruise speed)."""
    kinds: dict[int, list[str]] = {}
    cruise: dict[int, float] = {}
    planned = None
    for mission in versions.flown():
        limits = mission.body.get("limits") or {}
        v_max, a_max = limits.get("v_max_m_s"), limits.get("a_max_m_s2")
        if not isinstance(v_max, int | float) or not isinstance(a_max, int | float):
            continue
        kinds[mission.version] = [str(k) for k in mission.body.get("segment_kinds", [])]
        cruise[mission.version] = float(v_max)
        plan = versions.plan_of(mission)
        stored = None if plan is None else plan.result.get("metrics", {}).get("cruise_fraction")
        if planned is None and isinstance(stored, int | float):
            planned = float(stored)  # the plan's own figure, in its flight style
        elif planned is None and plan is not None:  # a plan stored before it had one
            lengths = [
                float(seg["length_m"])
                for seg in plan.result.get("segments", [])
                if seg.get("kind") == SegmentKind.LINE
                and isinstance(seg.get("length_m"), int | float)
            ]
            planned = planned_cruise_fraction(lengths, Limits(float(v_max), float(a_max)))
    flown = flown_cruise_fraction(store.cruise_samples(flight_id), kinds, cruise)
    return {"cruise_fraction_planned": planned, "cruise_fraction_flown": flown}


def _fence_rings(versions: FlightVersions) -> list[list[list[float]]]:
    for plan in versions.plans_newest_first():
        geometry = plan.fence.get("geometry", plan.fence)
        if geometry.get("type") == "Polygon":
            rings: list[list[list[float]]] = geometry["coordinates"]
            return rings
    return []


def _camera_plan(versions: FlightVersions) -> tuple[int, dict[str, Any]] | None:
    """The last flown version made from a camera plan, and that plan's ``camera`` result."""
    for mission in reversed(versions.flown()):
        plan = versions.plan_of(mission)
        camera = plan.result.get("camera") if plan is not None else None
        if isinstance(camera, dict) and mission.body.get("photos"):
            return mission.version, camera
    return None


def _captures(
    store: Store, flight_id: str, versions: FlightVersions
) -> tuple[list[photos.CaptureRow], dict[str, Any]] | None:
    """The captures of the flight's camera version (their indices are its photos) and its plan."""
    found = _camera_plan(versions)
    if found is None:
        return None
    version, camera = found
    events = [e for e in store.events(flight_id) if e.get("mission_version") in (None, version)]
    captures = photos.captures_from_events(events)
    # An index the plan does not have is the vehicle's mistake: keep the rest.
    count = len(camera.get("trigger_points", []))
    return [c for c in captures if c.index < count], camera


def _captures_json(store: Store, flight_id: str, versions: FlightVersions) -> Any:
    found = _captures(store, flight_id, versions)
    if found is None:
        return None
    captures, camera = found
    return {
        **photos.summarise(captures, camera).to_json_dict(),
        "footprints": photos.footprints_geojson(captures, camera),
    }


@router.get("", summary="All flights, newest first", response_model=list[FlightSummary])
async def list_flights(request: Request) -> list[dict[str, Any]]:
    store = store_of(request)
    return [_summary(store, f) for f in store.list_flights()]


def _planned_features(versions: FlightVersions) -> list[dict[str, Any]]:
    """The planned path of every flown version, each feature tagged with its version."""
    features = []
    for mission in versions.flown():
        plan = versions.plan_of(mission)
        path = (plan.result.get("path") if plan else None) or {"features": []}
        turns = (plan.result.get("turns") if plan else None) or {}
        for feature in path.get("features", []):
            props = {**feature.get("properties", {}), "version": mission.version}
            if turns and props.get("kind") == SegmentKind.CONNECTION:
                continue  # stop-free: the turns as flown instead of the straight connections
            features.append({**feature, "properties": props})
        for coords in (
            turns.get("coordinates", []) if turns.get("type") == "MultiLineString" else []
        ):
            features.append(
                {
                    "type": "Feature",
                    "geometry": {"type": "LineString", "coordinates": coords},
                    "properties": {"kind": SegmentKind.CONNECTION, "version": mission.version},
                }
            )
    return features


def _flight_detail(store: Store, flight: FlightRecord, max_points: int) -> bytes:
    """The body of ``GET /api/flights/{id}`` (in a worker thread: it reads the whole track)."""
    versions = FlightVersions.read(store, flight.id)
    points = _points(store, flight.id)
    completed = flight.end_reason == MISSION_COMPLETED
    stats = flight_stats(
        _planned(versions),
        points,
        _area_ha(versions),
        completed=completed,
        winds_ne_m_s=store.track_winds(flight.id),
    )
    features = _planned_features(versions)
    flown = track_geojson(decimate(points, max_points))
    flown["properties"]["samples"] = len(points)
    rings = _fence_rings(versions)
    rest = _json_bytes(
        {
            **_summary(store, flight, versions.missions),
            "planned_path": {"type": "FeatureCollection", "features": features},
            "fence": {"type": "Polygon", "coordinates": rings} if rings else None,
            "stats": {
                **stats.to_json_dict(),
                "covered_fraction": _covered_fraction(store, flight.id, versions),
                **_cruise_fractions(store, flight.id, versions),
            },
            "events": store.events(flight.id),
            "alerts": store.alerts(flight.id),
            "captures": _captures_json(store, flight.id, versions),
        }
    )
    return rest[:-1] + b',"flown_track":' + _feature_bytes(flown) + b"}"


@router.get(
    "/{flight_id}",
    summary="One flight: planned vs flown (thinned), statistics, events",
    response_model=FlightOut,
)
async def get_flight(
    flight_id: str, request: Request, max_points: MaxPointsView = DEFAULT_MAX_POINTS
) -> Response:
    flight = _flight(request, flight_id)
    body = await run_in_threadpool(_flight_detail, store_of(request), flight, max_points)
    return _json_response(body)


def _csv_row(row: TelemetryRow) -> dict[str, Any]:
    return csv_row(row.body, row.mission_version)


def _csv_pages(store: Store, flight_id: str, max_points: int | None) -> Iterator[str]:
    # A sync iterator: Starlette pulls each page in a worker thread.
    step = 1
    if max_points is not None:
        total = store.track_count(flight_id)
        if total > max_points:
            step = math.ceil((total - 1) / (max_points - 1))
    yield track_csv([], header=True)
    index = 0
    for page in store.track_pages(flight_id):
        kept = [row for i, row in enumerate(page, start=index) if i % step == 0]
        index += len(page)
        yield track_csv([_csv_row(r) for r in kept], header=False)


@router.get("/{flight_id}/track.csv", summary="Flown track as CSV (streamed)")
async def flight_csv(flight_id: str, request: Request, max_points: MaxPoints = None) -> Response:
    flight = _flight(request, flight_id)
    return StreamingResponse(
        _csv_pages(store_of(request), flight.id, max_points),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{flight.id}.csv"'},
    )


def _track_geojson_bytes(store: Store, flight_id: str, max_points: int | None) -> bytes:
    return _feature_bytes(track_geojson(decimate(_points(store, flight_id), max_points)))


@router.get("/{flight_id}/track.geojson", summary="Flown track as GeoJSON (full resolution)")
async def flight_geojson(
    flight_id: str, request: Request, max_points: MaxPoints = None
) -> Response:
    flight = _flight(request, flight_id)
    body = await run_in_threadpool(_track_geojson_bytes, store_of(request), flight.id, max_points)
    return _json_response(body)


def _flight_geojson_bytes(store: Store, flight: FlightRecord, max_points: int | None) -> bytes:
    versions = FlightVersions.read(store, flight.id)
    rings = _fence_rings(versions)
    fence = (
        [{"type": "Feature", "properties": {"role": "fence"},
          "geometry": {"type": "Polygon", "coordinates": rings}}]
        if rings
        else []
    )  # fmt: skip
    planned = [
        {**f, "properties": {"role": "planned", **f["properties"]}}
        for f in _planned_features(versions)
    ]
    flown = track_geojson(decimate(_points(store, flight.id), max_points))
    head = _json_bytes(
        {"type": "FeatureCollection", "properties": {"flight_id": flight.id,
         "vehicle_id": flight.vehicle_id}, "features": fence + planned}
    )  # fmt: skip
    # The flown track goes last, its long arrays encoded in slices.
    glue = b"," if head.endswith(b"}]}") else b""
    return head[:-2] + glue + _feature_bytes(flown) + b"]}"


@router.get(
    "/{flight_id}/flight.geojson",
    summary="Fence, planned path of every version and the flown track, as one GeoJSON",
)
async def flight_everything_geojson(
    flight_id: str, request: Request, max_points: MaxPoints = None
) -> Response:
    flight = _flight(request, flight_id)
    body = await run_in_threadpool(_flight_geojson_bytes, store_of(request), flight, max_points)
    return _json_response(
        body, {"Content-Disposition": f'attachment; filename="{flight.id}.geojson"'}
    )


def _plot(store: Store, flight: FlightRecord) -> bytes:
    versions = FlightVersions.read(store, flight.id)
    return plot_png(
        _fence_rings(versions),
        _planned(versions),
        _points(store, flight.id),
        f"flight {flight.id} ({flight.vehicle_id})",
    )


@router.get("/{flight_id}/plot.png", summary="Fence, expected and flown paths, errors (Fig. 7)")
async def flight_plot(flight_id: str, request: Request) -> Response:
    flight = _flight(request, flight_id)
    png = await run_in_threadpool(_plot, store_of(request), flight)
    return Response(png, media_type="image/png")


def _photo_files(store: Store, flight: FlightRecord) -> tuple[str, str] | None:
    """``geo.txt`` and ``captures.csv`` of a flight; None without a camera plan."""
    found = _captures(store, flight.id, FlightVersions.read(store, flight.id))
    if found is None:
        return None
    captures, camera = found
    return photos.geo_txt(captures), photos.captures_csv(
        captures, photos.summarise(captures, camera).planned_distance_m
    )


async def _photo_file(request: Request, flight_id: str, name: str) -> Response:
    """A photo download (``geo.txt`` or ``captures.csv``) as an attachment."""
    flight = _flight(request, flight_id)
    files = await run_in_threadpool(_photo_files, store_of(request), flight)
    if files is None:
        raise HTTPException(
            status.HTTP_404_NOT_FOUND,
            f"flight {flight.id!r} was not flown from a camera plan: it has no photos",
        )
    text, media_type = (files[0], "text/plain") if name == "geo.txt" else (files[1], "text/csv")
    disposition = f'attachment; filename="{flight.id}-{name}"'
    return Response(text, media_type=media_type, headers={"Content-Disposition": disposition})


@router.get(
    "/{flight_id}/geo.txt",
    summary="The captures' positions and angles in OpenDroneMap's geo.txt format",
)
async def flight_geo_txt(flight_id: str, request: Request) -> Response:
    return await _photo_file(request, flight_id, "geo.txt")


@router.get("/{flight_id}/captures.csv", summary="Every capture of the flight as CSV")
async def flight_captures_csv(flight_id: str, request: Request) -> Response:
    return await _photo_file(request, flight_id, "captures.csv")
