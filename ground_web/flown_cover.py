"""The ground a flight covered so far, from its stored telemetry: runs along inspection lines.

A sample counts when the vehicle flew an inspection line (phase ``coverage`` on a segment of kind
``line`` of the mission version it reported); consecutive samples on the same segment form a
run, swept at the working width of the plan that version flew. A change in flight re-plans the
field minus these runs (:mod:`ground_web.coverage.remainder`). Pure: samples in, runs out.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from shared.geo import GeoPoint

__all__ = ["CoveredRun", "flown_line_runs"]

# Samples closer than this to the last one kept add nothing to a swept swath.
_MIN_STEP_M = 0.5
# A pause in the samples longer than this (a lost link) starts a new run: the gap is not drawn
# across as if flown.
_MAX_GAP_S = 3.0
_M_PER_DEG = 111_320.0


@dataclass(frozen=True)
class CoveredRun:
    """A stretch flown along an inspection line at ``width_m``."""

    width_m: float
    points: tuple[GeoPoint, ...]

    def to_json(self) -> dict[str, object]:
        return {"width_m": self.width_m, "points": [[p.lat_deg, p.lon_deg] for p in self.points]}

    @classmethod
    def from_json(cls, data: Mapping[str, object]) -> CoveredRun:
        """The run :meth:`to_json` wrote; ValueError naming what is wrong otherwise."""
        width = data.get("width_m")
        points = data.get("points")
        if not isinstance(width, int | float) or not width > 0 or not isinstance(points, list):
            raise ValueError("a covered run needs a positive width_m and a list of points")
        return cls(float(width), tuple(GeoPoint(float(p[0]), float(p[1])) for p in points))


def _step_m(a: GeoPoint, b: GeoPoint) -> float:
    east = (b.lon_deg - a.lon_deg) * math.cos(math.radians(a.lat_deg)) * _M_PER_DEG
    return math.hypot(east, (b.lat_deg - a.lat_deg) * _M_PER_DEG)


def flown_line_runs(
    samples: Iterable[tuple[float, float, float, int, int]],
    kinds: Mapping[int, Sequence[str]],
    widths_m: Mapping[int, float],
) -> list[CoveredRun]:
    """Runs along inspection lines from ``(t_s, lat, lon, version, segment_index)`` samples.

    ``kinds`` are each mission version's segment kinds, ``widths_m`` the working width each
    version flew. Samples of an unknown version, or on a connection, are left out.

    Examples
    --------
    >>> s = [(0.0, 52.0, 5.0, 1, 0), (1.0, 52.0001, 5.0, 1, 0), (2.0, 52.0002, 5.0, 1, 1),
    ...      (3.0, 52.0002, 5.0001, 1, 2), (4.0, 52.0001, 5.0001, 1, 2)]
    >>> runs = flown_line_runs(s, {1: ["line", "connection", "line"]}, {1: 4.0})
    >>> [(r.width_m, len(r.points)) for r in runs]
    [(4.0, 2), (4.0, 2)]
    """
    runs: list[CoveredRun] = []
    points: list[GeoPoint] = []
    key: tuple[int, int] | None = None
    last_t_s = -math.inf

    def close() -> None:
        if key is not None and len(points) >= 2:
            runs.append(CoveredRun(widths_m[key[0]], tuple(points)))

    for t_s, lat, lon, version, index in samples:
        version_kinds = kinds.get(version)
        on_line = (
            version_kinds is not None
            and version in widths_m
            and 0 <= index < len(version_kinds)
            and version_kinds[index] == "line"
        )
        here = (version, index)
        if not on_line or here != key or t_s - last_t_s > _MAX_GAP_S:
            close()
            points = []
            key = here if on_line else None
        last_t_s = t_s
        if not on_line:
            continue
        point = GeoPoint(lat, lon)
        if len(points) >= 2 and _step_m(points[-2], point) < _MIN_STEP_M:
            points[-1] = point  # the newest stays the run's end
        else:
            points.append(point)
    close()
    return runs
