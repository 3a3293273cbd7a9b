"""How much of a field a flown track covered, measured on the simulator's ground truth.

The footprint model is the one the coverage planner states for its ``coverage_fraction``: a
``width_m`` square centred on the UAV, swept along the flown path, i.e. the flown polyline buffered
by half the working width with square ends. Only samples at or above ``min_altitude_m`` above home
count, so take-off and landing do not paint the field.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from shapely import LineString, MultiLineString
from shapely.geometry.base import BaseGeometry

from ground_web.fences import Fence

__all__ = ["TruthTrack", "read_truth_log", "track_coverage_fraction", "tracks_coverage_fraction"]


@dataclass(frozen=True)
class TruthTrack:
    """Ground-truth samples of one simulator run (WGS84 and altitude above home)."""

    t_s: tuple[float, ...]
    lat_deg: tuple[float, ...]
    lon_deg: tuple[float, ...]
    height_m: tuple[float, ...]
    mode: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.t_s)


def read_truth_log(path: Path) -> TruthTrack:
    """Read the simulator's ``--log`` CSV (``t_s, lat_deg, lon_deg, ..., down_m, ..., mode``)."""
    t_s: list[float] = []
    lat: list[float] = []
    lon: list[float] = []
    height: list[float] = []
    mode: list[str] = []
    with path.open(newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            try:
                values = (float(row["t_s"]), float(row["lat_deg"]), float(row["lon_deg"]))
                down_m = float(row["down_m"])
            except (KeyError, TypeError, ValueError):
                continue  # a row cut short by the process being stopped
            if not all(math.isfinite(v) for v in (*values, down_m)):
                continue
            t_s.append(values[0])
            lat.append(values[1])
            lon.append(values[2])
            height.append(-down_m)
            mode.append(row.get("mode") or "")
    return TruthTrack(tuple(t_s), tuple(lat), tuple(lon), tuple(height), tuple(mode))


def _airborne_runs(track: TruthTrack, min_altitude_m: float) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of consecutive samples at or above ``min_altitude_m``."""
    runs: list[tuple[int, int]] = []
    start: int | None = None
    for i, h in enumerate(track.height_m):
        if h >= min_altitude_m and start is None:
            start = i
        elif h < min_altitude_m and start is not None:
            runs.append((start, i))
            start = None
    if start is not None:
        runs.append((start, len(track)))
    return [(a, b) for a, b in runs if b - a >= 2]


def flown_paths(fence: Fence, track: TruthTrack, min_altitude_m: float) -> Sequence[LineString]:
    """The airborne parts of the track as ENU polylines in the fence's frame."""
    east, north = fence.frame().to_enu(np.array(track.lat_deg), np.array(track.lon_deg))
    return [
        LineString(np.column_stack([east[a:b], north[a:b]]))
        for a, b in _airborne_runs(track, min_altitude_m)
    ]


def track_coverage_fraction(
    fence: Fence, track: TruthTrack, width_m: float, min_altitude_m: float
) -> float:
    """Covered fraction of the field (0..1) by the square ``width_m`` footprint along the track.

    Examples
    --------
    >>> from shared.geo import GeoPoint
    >>> from ground_web.fences import fence_from_geojson
    >>> ring = [[5.0, 52.0], [5.001, 52.0], [5.001, 52.0003], [5.0, 52.0003], [5.0, 52.0]]
    >>> fence = fence_from_geojson({"type": "Polygon", "coordinates": [ring]})
    >>> lats = (52.00015, 52.00015)
    >>> track = TruthTrack((0.0, 10.0), lats, (5.0, 5.001), (20.0, 20.0), ("offboard",) * 2)
    >>> round(track_coverage_fraction(fence, track, width_m=40.0, min_altitude_m=10.0), 2)
    1.0
    """
    return tracks_coverage_fraction(fence, [(track, width_m)], min_altitude_m)


def tracks_coverage_fraction(
    fence: Fence, tracks: Sequence[tuple[TruthTrack, float]], min_altitude_m: float
) -> float:
    """Covered fraction of the field by several tracks, each swept at its own width (the parts
    of a flight whose mission versions flew different widths)."""
    field = fence.polygon_enu()
    swept: list[BaseGeometry] = []
    for track, width_m in tracks:
        if not width_m > 0.0:
            raise ValueError(f"width_m must be positive, got {width_m!r}")
        paths = flown_paths(fence, track, min_altitude_m)
        if paths:
            swept.append(
                MultiLineString(list(paths)).buffer(
                    width_m / 2.0, cap_style="square", join_style="mitre", mitre_limit=2.0
                )
            )
    if not swept or field.area <= 0.0:
        return 0.0
    return float(shapely.union_all(swept).intersection(field).area / field.area)
