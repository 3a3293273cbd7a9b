"""Heavy inputs for load tests and ``benchmarks/ground_load.py``: jagged fences, long flights."""

from __future__ import annotations

import math
from typing import Any

from ground_web.store import FlightRecord, MissionRecord, Store, TelemetryRow
from shared.geo import GeoPoint, LocalFrame
from shared.messages import Telemetry

ORIGIN = GeoPoint(52.0, 5.0)


def jagged_fence_geojson(vertices: int, radius_m: float, depth: float = 0.15) -> dict[str, Any]:
    """A saw-tooth star: ``vertices`` corners alternating between ``radius_m`` and less.

    Every line across it is cut into pieces by the teeth: the planner's worst case per vertex.
    """
    frame = LocalFrame.centred_on([ORIGIN])
    east, north = [], []
    for i in range(vertices):
        angle = 2.0 * math.pi * i / vertices
        r = radius_m * (1.0 - depth * (i % 2))
        east.append(r * math.cos(angle))
        north.append(r * math.sin(angle))
    lat, lon = frame.to_geo(east, north)
    ring = [[o, a] for a, o in zip(lat.tolist(), lon.tolist(), strict=True)]
    ring.append(ring[0])
    return {
        "type": "Feature",
        "properties": {"name": f"jagged {vertices}"},
        "geometry": {"type": "Polygon", "coordinates": [ring]},
    }


def add_long_flight(
    store: Store,
    samples: int,
    *,
    flight_id: str = "flight-long",
    vehicle_id: str = "uav1",
    lines: int = 40,
    line_m: float = 400.0,
    spacing_m: float = 5.0,
) -> str:
    """Store an ended flight of ``samples`` telemetry rows over a boustrophedon of ``lines``.

    The mission (version 1) has the boustrophedon's turning points; the track follows it with
    a small, varying offset, one sample every 0.1 s. Returns the flight id.
    """
    frame = LocalFrame.centred_on([ORIGIN])
    corners_e, corners_n = [], []
    for k in range(lines):
        ends = (0.0, line_m) if k % 2 == 0 else (line_m, 0.0)
        for e in ends:
            corners_e.append(e)
            corners_n.append(k * spacing_m)
    lat, lon = frame.to_geo(corners_e, corners_n)
    turning = [{"lat": a, "lon": o} for a, o in zip(lat.tolist(), lon.tolist(), strict=True)]
    mission_id = f"m-{flight_id}"
    t0 = 1.7e9
    store.create_flight(FlightRecord(flight_id, vehicle_id, mission_id, t0, None, None))
    store.add_mission(
        MissionRecord(
            mission_id=mission_id,
            version=1,
            vehicle_id=vehicle_id,
            plan_id="plan-none",
            flight_id=flight_id,
            body={"mission_id": mission_id, "version": 1, "turning_points": turning},
            created_s=t0,
            ack_result="accepted",
            ack_error=None,
            acked_s=t0,
        )
    )
    path_m = line_m * lines + spacing_m * (lines - 1)
    east, north, errors = [], [], []
    for i in range(samples):
        s = path_m * i / max(samples - 1, 1)
        k = min(int(s // (line_m + spacing_m)), lines - 1)
        along = min(s - k * (line_m + spacing_m), line_m)
        offset_m = 0.5 * math.sin(i / 50.0)
        east.append(along if k % 2 == 0 else line_m - along)
        north.append(k * spacing_m + offset_m)
        errors.append(abs(offset_m))
    lats, lons = frame.to_geo(east, north)
    template = Telemetry(
        vehicle_id=vehicle_id, t_s=t0, lat=ORIGIN.lat_deg, lon=ORIGIN.lon_deg, alt_m=20.0,
        velocity_ned_m_s=(0.0, 8.0, 0.0), heading_deg=90.0, mode="offboard", armed=True,
        in_air=True, mission_id=mission_id, mission_version=1, phase="coverage",
    ).model_dump(mode="json")  # fmt: skip
    rows = []
    for i, (lat_deg, lon_deg, error_m) in enumerate(
        zip(lats.tolist(), lons.tolist(), errors, strict=True)
    ):
        t_s = t0 + 0.1 * i
        body = {**template, "t_s": t_s, "lat": lat_deg, "lon": lon_deg, "tracking_error_m": error_m}
        rows.append(
            TelemetryRow(flight_id, t_s, t_s, lat_deg, lon_deg, 20.0, 1, error_m, None, None, body)
        )
    store.append_telemetry(rows)
    store.end_flight(flight_id, t0 + 0.1 * samples, "completed")
    return flight_id
