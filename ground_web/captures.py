"""A flight's photos: the captures the vehicle reported, their footprints and achieved overlap.

Pure: the flight's stored events and its camera plan in (``camera`` of the plan's result, as
:func:`ground_web.camera_plan.camera_json` made it), values and text out.

Front overlap is measured between consecutive successful captures of one line:
``1 - distance / footprint_along_m``. Side overlap between neighbouring lines:
``1 - spacing / footprint_across_m``, the spacing being each capture's distance across the lines
from the capture beside it on the neighbouring line. Neighbours are found on the ground, not in
flight order: the lines of a plan lie in rows across their direction, and a capture's neighbour
is the line of the next row that runs beside it (a concave field's blocks fly rows out of
order; a hole or the field's edge leaves a line with no neighbour there). A missing photo shows
as a missing index and as a lower front overlap across the gap.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

import numpy as np
import numpy.typing as npt

from shared.geo import GeoPoint, LocalFrame
from shared.messages import CAMERA_CAPTURED

__all__ = [
    "SHORTFALL_TOLERANCE",
    "CaptureRow",
    "CapturesSummary",
    "captures_csv",
    "captures_from_events",
    "footprints_geojson",
    "geo_txt",
    "image_name",
    "summarise",
]

SHORTFALL_TOLERANCE = 0.02
"""An achieved overlap more than this (2 percentage points) below the requested falls short."""


@dataclass(frozen=True)
class CaptureRow:
    """One photo the camera reported (``Event.capture``): ``index`` into ``Mission.photos``."""

    index: int
    taken_at_s: float
    lat: float
    lon: float
    alt_m: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    success: bool


@dataclass(frozen=True)
class Shortfall:
    """Where an overlap falls short: between captures ``index_a`` and ``index_b``."""

    kind: str  # "front" or "side"
    index_a: int
    index_b: int
    overlap: float
    lat: float
    lon: float

    def to_json_dict(self) -> dict[str, Any]:
        """The JSON form (overlap to 1e-4)."""
        return {
            "kind": self.kind,
            "index_a": self.index_a,
            "index_b": self.index_b,
            "overlap": round(self.overlap, 4),
            "lat": self.lat,
            "lon": self.lon,
        }


@dataclass(frozen=True)
class CapturesSummary:
    """What a flight's photos achieved against its camera plan."""

    planned: int
    taken: int
    missing: tuple[int, ...]
    front_overlap_min: float | None
    side_overlap_min: float | None
    front_overlap_requested: float
    side_overlap_requested: float
    shortfalls: tuple[Shortfall, ...]
    planned_distance_m: dict[int, float]
    """Each successful capture's distance from its planned point, by index."""

    def to_json_dict(self) -> dict[str, Any]:
        """The JSON form of the summary (``captures`` in ``GET /api/flights/{id}``)."""
        distances = list(self.planned_distance_m.values())
        return {
            "planned": self.planned,
            "taken": self.taken,
            "missing": list(self.missing),
            "front_overlap_min": _round(self.front_overlap_min),
            "side_overlap_min": _round(self.side_overlap_min),
            "front_overlap_requested": self.front_overlap_requested,
            "side_overlap_requested": self.side_overlap_requested,
            "planned_distance_max_m": round(max(distances), 3) if distances else None,
            "shortfalls": [s.to_json_dict() for s in self.shortfalls],
        }


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 4)


def captures_from_events(events: Iterable[Mapping[str, Any]]) -> list[CaptureRow]:
    """The captures of a flight's events, by index; a repeated index keeps its first success.

    Examples
    --------
    >>> capture = {"index": 0, "taken_at_s": 1.0e9, "lat": 52.0, "lon": 5.0, "alt_m": 40.0,
    ...            "roll_deg": 0.0, "pitch_deg": -90.0, "yaw_deg": 90.0, "success": False}
    >>> events = [{"code": "camera.captured", "capture": capture},
    ...           {"code": "mission.completed"},
    ...           {"code": "camera.captured", "capture": {**capture, "success": True}}]
    >>> [(c.index, c.success) for c in captures_from_events(events)]
    [(0, True)]
    """
    by_index: dict[int, CaptureRow] = {}
    for event in events:
        body = event.get("capture")
        if event.get("code") != CAMERA_CAPTURED or not isinstance(body, Mapping):
            continue
        row = CaptureRow(
            index=int(body["index"]),
            taken_at_s=float(body["taken_at_s"]),
            lat=float(body["lat"]),
            lon=float(body["lon"]),
            alt_m=float(body["alt_m"]),
            roll_deg=float(body["roll_deg"]),
            pitch_deg=float(body["pitch_deg"]),
            yaw_deg=float(body["yaw_deg"]),
            success=bool(body["success"]),
        )
        known = by_index.get(row.index)
        if known is None or (row.success and not known.success):
            by_index[row.index] = row
    return [by_index[i] for i in sorted(by_index)]


def _planned(camera: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    points = camera.get("trigger_points")
    if not isinstance(points, list):
        raise ValueError(f"camera plan: trigger_points must be a list, got {points!r}")
    return points


def _footprint_m(camera: Mapping[str, Any], key: str) -> float:
    value = camera.get(key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ValueError(f"camera plan: {key} must be a number > 0 m, got {value!r}")
    return float(value)


def _line_directions(
    planned_enu: npt.NDArray[np.float64], segments: npt.NDArray[np.int64]
) -> dict[int, npt.NDArray[np.float64]]:
    """Unit vector (east, north) of each line, from its first to its last planned point."""
    directions = {}
    for segment in np.unique(segments).tolist():
        points = planned_enu[segments == segment]
        delta = points[-1] - points[0]
        length = float(np.hypot(*delta))
        directions[int(segment)] = delta / length if length > 0 else np.array([1.0, 0.0])
    return directions


def summarise(captures: Sequence[CaptureRow], camera: Mapping[str, Any]) -> CapturesSummary:
    """Missing photos and achieved overlap of ``captures`` against a camera plan.

    ``camera`` is the plan's ``camera`` result: ``trigger_points`` ({lat, lon, segment}),
    ``footprint_along_m``, ``footprint_across_m``, ``front_overlap`` and ``side_overlap``.
    A capture whose index the plan does not have raises ``ValueError``.

    Examples
    --------
    Two lines 22 m apart, three photos 10 m apart on each, the middle one of the second line
    missing; a 40 m by 30 m footprint: side overlap 1 - 22 / 40, front overlap 1 - 10 / 30 on
    the first line and 1 - 20 / 30 across the gap (short of the 0.65 asked for).

    >>> frame = LocalFrame(GeoPoint(52.0, 5.0))
    >>> lat, lon = frame.to_geo([0.0, 10.0, 20.0, 20.0, 10.0, 0.0], [0.0] * 3 + [22.0] * 3)
    >>> plan = {"trigger_points": [{"lat": a, "lon": o, "segment": 2 * (i // 3)}
    ...                            for i, (a, o) in enumerate(zip(lat, lon))],
    ...         "footprint_along_m": 30.0, "footprint_across_m": 40.0,
    ...         "front_overlap": 0.65, "side_overlap": 0.45}
    >>> shot = [CaptureRow(i, 0.0, a, o, 40.0, 0.0, -90.0, 0.0, True)
    ...         for i, (a, o) in enumerate(zip(lat, lon)) if i != 4]
    >>> s = summarise(shot, plan)
    >>> s.taken, s.missing, round(s.side_overlap_min, 3)
    (5, (4,), 0.45)
    >>> round(s.front_overlap_min, 3), [(f.kind, f.index_a, f.index_b) for f in s.shortfalls]
    (0.333, [('front', 3, 5)])
    """
    planned = _planned(camera)
    along_m = _footprint_m(camera, "footprint_along_m")
    across_m = _footprint_m(camera, "footprint_across_m")
    front_req = float(camera.get("front_overlap", 0.0))
    side_req = float(camera.get("side_overlap", 0.0))
    for capture in captures:
        if not 0 <= capture.index < len(planned):
            raise ValueError(
                f"capture index {capture.index} is not one of the plan's {len(planned)} photos"
            )
    taken = [c for c in captures if c.success]
    done = {c.index for c in taken}
    missing = tuple(i for i in range(len(planned)) if i not in done)
    if not planned:
        return CapturesSummary(0, len(taken), missing, None, None, front_req, side_req, (), {})
    frame = LocalFrame.centred_on(GeoPoint(float(p["lat"]), float(p["lon"])) for p in planned)
    px, py = frame.to_enu([float(p["lat"]) for p in planned], [float(p["lon"]) for p in planned])
    planned_enu = np.column_stack([px, py])
    segments = np.array([int(p["segment"]) for p in planned], dtype=np.int64)
    cx, cy = frame.to_enu([c.lat for c in taken], [c.lon for c in taken])
    shot_enu = {c.index: np.array([x, y]) for c, x, y in zip(taken, cx, cy, strict=True)}
    distances = {i: round(float(np.hypot(*(xy - planned_enu[i]))), 3) for i, xy in shot_enu.items()}
    directions = _line_directions(planned_enu, segments)
    lines = {
        int(s): [i for i in sorted(shot_enu) if segments[i] == s]
        for s in np.unique(segments).tolist()
    }
    front = [
        (a, b, 1.0 - float(np.hypot(*(shot_enu[b] - shot_enu[a]))) / along_m)
        for indices in lines.values()
        for a, b in itertools.pairwise(indices)
    ]
    side = [
        (a, b, 1.0 - spacing_m / across_m)
        for a, b, spacing_m in _side_pairs(planned_enu, segments, directions, lines, shot_enu)
    ]
    shortfalls = []
    for kind, pairs, requested in (("front", front, front_req), ("side", side, side_req)):
        for a, b, overlap in pairs:
            if overlap < requested - SHORTFALL_TOLERANCE:
                mid = (shot_enu[a] + shot_enu[b]) / 2.0
                lat, lon = frame.to_geo([mid[0]], [mid[1]])
                shortfalls.append(Shortfall(kind, a, b, overlap, float(lat[0]), float(lon[0])))
    return CapturesSummary(
        planned=len(planned),
        taken=len(taken),
        missing=missing,
        front_overlap_min=min(o for _, _, o in front) if front else None,
        side_overlap_min=min(o for _, _, o in side) if side else None,
        front_overlap_requested=front_req,
        side_overlap_requested=side_req,
        shortfalls=tuple(shortfalls),
        planned_distance_m=distances,
    )


#: Lines whose offsets across differ by less than this lie in one row (blocks of one row).
_ROW_TOLERANCE_M = 0.05
#: A capture this far beyond a line's planned ends still counts as beside it.
_END_TOLERANCE_M = 1.0


def _rows(offset_m: Mapping[int, float]) -> dict[int, int]:
    """Each line's row, counted across: offsets closer than the tolerance share one."""
    row_of: dict[int, int] = {}
    row, last = -1, -math.inf
    for segment in sorted(offset_m, key=offset_m.__getitem__):
        if offset_m[segment] - last > _ROW_TOLERANCE_M:
            row += 1
        row_of[segment], last = row, offset_m[segment]
    return row_of


def _side_pairs(
    planned_enu: npt.NDArray[np.float64],
    segments: npt.NDArray[np.int64],
    directions: Mapping[int, npt.NDArray[np.float64]],
    lines: Mapping[int, list[int]],
    shot_enu: Mapping[int, npt.NDArray[np.float64]],
) -> list[tuple[int, int, float]]:
    """(capture, capture beside it on the neighbouring line, spacing across in metres) for each
    capture that has a neighbouring line beside it: the line of the next row up (across the
    lines), whose planned extent along reaches the capture. Each pair of rows is measured once,
    from the lower row's captures. Lines of another direction are rows of their own group."""
    pairs: list[tuple[int, int, float]] = []
    groups: dict[int, list[int]] = {}
    for segment, u in directions.items():
        # Lines flown either way share a direction group (angle modulo 180 degrees, to 1 degree).
        groups.setdefault(round(math.degrees(math.atan2(u[1], u[0])) % 180.0) % 180, []).append(
            segment
        )
    for members in groups.values():
        u = directions[members[0]]
        if u[1] < 0 or (u[1] == 0 and u[0] < 0):
            u = -u  # one sense for the whole group
        n = np.array([-u[1], u[0]])
        offset = {s: float(np.mean(planned_enu[segments == s] @ n)) for s in members}
        extent = {
            s: (
                float(np.min(planned_enu[segments == s] @ u)),
                float(np.max(planned_enu[segments == s] @ u)),
            )
            for s in members
        }
        row_of = _rows(offset)
        for line_a in members:
            above = [s for s in members if row_of[s] == row_of[line_a] + 1 and lines.get(s)]
            for a in lines.get(line_a, []):
                xy = shot_enu[a]
                t_m = float(xy @ u)
                beside = [
                    s
                    for s in above
                    if extent[s][0] - _END_TOLERANCE_M <= t_m <= extent[s][1] + _END_TOLERANCE_M
                ]
                if not beside:
                    continue
                points = [(b, shot_enu[b]) for s in beside for b in lines[s]]
                b, xy_b = min(points, key=lambda p: abs(float(p[1] @ u) - t_m))
                pairs.append((a, b, abs(float((xy - xy_b) @ n))))
    return pairs


def footprints_geojson(captures: Sequence[CaptureRow], camera: Mapping[str, Any]) -> dict[str, Any]:
    """The successful captures' footprints: the plan's rectangle, centred on each, along its line.

    Examples
    --------
    >>> plan = {"trigger_points": [{"lat": 52.0, "lon": 5.0, "segment": 0},
    ...                            {"lat": 52.001, "lon": 5.0, "segment": 0}],
    ...         "footprint_along_m": 30.0, "footprint_across_m": 40.0}
    >>> shot = [CaptureRow(1, 0.0, 52.001, 5.0, 40.0, 0.0, -90.0, 0.0, True)]
    >>> f = footprints_geojson(shot, plan)["features"][0]
    >>> f["properties"]["index"], len(f["geometry"]["coordinates"][0])
    (1, 5)
    """
    planned = _planned(camera)
    along_m = _footprint_m(camera, "footprint_along_m")
    across_m = _footprint_m(camera, "footprint_across_m")
    taken = [c for c in captures if c.success and 0 <= c.index < len(planned)]
    if not taken:
        return {"type": "FeatureCollection", "features": []}
    frame = LocalFrame.centred_on(GeoPoint(c.lat, c.lon) for c in taken)
    px, py = frame.to_enu([float(p["lat"]) for p in planned], [float(p["lon"]) for p in planned])
    segments = np.array([int(p["segment"]) for p in planned], dtype=np.int64)
    directions = _line_directions(np.column_stack([px, py]), segments)
    cx, cy = frame.to_enu([c.lat for c in taken], [c.lon for c in taken])
    features = []
    for capture, x, y in zip(taken, cx.tolist(), cy.tolist(), strict=True):
        u = directions[int(segments[capture.index])]
        n = np.array([-u[1], u[0]])
        corners = [
            np.array([x, y]) + sa * along_m / 2 * u + sc * across_m / 2 * n
            for sa, sc in ((-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1))
        ]
        lat, lon = frame.to_geo([c[0] for c in corners], [c[1] for c in corners])
        ring = [[round(o, 7), round(a, 7)] for a, o in zip(lat.tolist(), lon.tolist(), strict=True)]
        features.append(
            {
                "type": "Feature",
                "properties": {"index": capture.index},
                "geometry": {"type": "Polygon", "coordinates": [ring]},
            }
        )
    return {"type": "FeatureCollection", "features": features}


def image_name(index: int) -> str:
    """The camera's file name of photo ``index`` (0-based), numbered from 1 as cameras do.

    Examples
    --------
    >>> image_name(0), image_name(41)
    ('IMG_0001.JPG', 'IMG_0042.JPG')
    """
    if index < 0:
        raise ValueError(f"a photo index is >= 0, got {index}")
    return f"IMG_{index + 1:04d}.JPG"


def geo_txt(captures: Sequence[CaptureRow]) -> str:
    """OpenDroneMap's image geolocation file of the successful captures.

    The first line is the projection (``EPSG:4326``), then one line per image: ``image_name
    geo_x geo_y geo_z yaw pitch roll`` with x the longitude, y the latitude (degrees), z the
    altitude above home (m) and the camera's angles in degrees, as ODM's docs describe.

    Examples
    --------
    >>> shot = CaptureRow(0, 0.0, 52.1234567, 5.7654321, 40.0, 1.5, -90.0, 87.25, True)
    >>> print(geo_txt([shot, CaptureRow(1, 0.0, 52.0, 5.0, 40.0, 0.0, 0.0, 0.0, False)]), end="")
    EPSG:4326
    IMG_0001.JPG 5.7654321 52.1234567 40.000 87.250 -90.000 1.500
    """
    lines = ["EPSG:4326"]
    for c in captures:
        if c.success:
            lines.append(
                f"{image_name(c.index)} {c.lon:.7f} {c.lat:.7f} {c.alt_m:.3f}"
                f" {c.yaw_deg:.3f} {c.pitch_deg:.3f} {c.roll_deg:.3f}"
            )
    return "\n".join(lines) + "\n"


CSV_COLUMNS = (
    "index", "image", "time_utc", "lat", "lon", "alt_m", "roll_deg", "pitch_deg", "yaw_deg",
    "success", "planned_distance_m",
)  # fmt: skip


def _time_utc(t_s: float) -> str:
    moment = datetime.fromtimestamp(round(t_s, 3), UTC)
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def captures_csv(captures: Sequence[CaptureRow], planned_distance_m: Mapping[int, float]) -> str:
    """Every capture as CSV (:data:`CSV_COLUMNS`); ``planned_distance_m`` empty where unknown.

    Examples
    --------
    >>> shot = CaptureRow(0, 1.0e9, 52.0, 5.0, 40.0, 0.0, -90.0, 90.0, True)
    >>> print(captures_csv([shot], {0: 0.12}), end="")
    index,image,time_utc,lat,lon,alt_m,roll_deg,pitch_deg,yaw_deg,success,planned_distance_m
    0,IMG_0001.JPG,2001-09-09T01:46:40.000Z,52.0000000,5.0000000,40.000,0.000,-90.000,90.000,true,0.120
    """
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for c in captures:
        distance = planned_distance_m.get(c.index)
        writer.writerow(
            [
                c.index, image_name(c.index), _time_utc(c.taken_at_s), f"{c.lat:.7f}",
                f"{c.lon:.7f}", f"{c.alt_m:.3f}", f"{c.roll_deg:.3f}", f"{c.pitch_deg:.3f}",
                f"{c.yaw_deg:.3f}", "true" if c.success else "false",
                "" if distance is None or not math.isfinite(distance) else f"{distance:.3f}",
            ]
        )  # fmt: skip
    return out.getvalue()
