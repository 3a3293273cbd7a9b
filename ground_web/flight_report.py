"""Flight reports: planned vs flown track, error statistics and a Fig. 7 style plot.

Two errors are reported. ``tracking_error`` is what the vehicle measured against its own moving
reference (telemetry ``tracking_error_m``); ``path_deviation`` is the distance of each flown
position from the planned polyline, computed here in the fence's local ENU frame. The first says
how well the controller follows the trajectory, the second how well the field was covered.

The plot follows the paper's Fig. 7: the GPS fence in blue, the expected path in yellow and the
real flight path in red; a second panel shows both errors over time.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import shapely
from matplotlib.figure import Figure
from shapely import LineString

from shared.geo import GeoPoint, LocalFrame, bearing_deg_from_enu
from shared.messages import Phase

__all__ = [
    "FlightStats",
    "Planned",
    "TrackPoint",
    "WindStats",
    "csv_cell",
    "csv_row",
    "flight_stats",
    "on_the_path",
    "path_deviations_m",
    "plot_png",
    "track_csv",
    "track_geojson",
    "wind_stats",
]


@dataclass(frozen=True)
class TrackPoint:
    """One flown position with the vehicle's own tracking error, if it sent one."""

    t_s: float
    lat: float
    lon: float
    alt_m: float
    tracking_error_m: float | None
    mission_version: int | None = None
    phase: str | None = None


@dataclass(frozen=True)
class FlightStats:
    samples: int
    duration_s: float
    flown_length_m: float
    planned_length_m: float
    mean_error_m: float | None
    max_error_m: float | None
    rms_error_m: float | None
    mean_path_deviation_m: float | None
    max_path_deviation_m: float | None
    area_ha: float | None
    rate_ha_h: float | None
    wind_samples: int = 0
    wind_mean_m_s: float | None = None
    wind_from_deg: float | None = None
    wind_max_m_s: float | None = None

    def to_json_dict(self) -> dict[str, Any]:
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in self.__dict__.items()
        }


Planned = Mapping[int, Sequence[tuple[float, float]]]
"""Planned turning points (lat, lon) per mission version."""


def _frame(planned: Planned, track: Sequence[TrackPoint]) -> LocalFrame:
    points = [GeoPoint(lat, lon) for pts in planned.values() for lat, lon in pts] or [
        GeoPoint(p.lat, p.lon) for p in track
    ]
    return LocalFrame.centred_on(points)


def _enu(
    frame: LocalFrame, lats: Sequence[float], lons: Sequence[float]
) -> list[tuple[float, float]]:
    if not lats:
        return []
    east, north = frame.to_enu(list(lats), list(lons))
    return list(zip(east.tolist(), north.tolist(), strict=True))


def _length_m(points: Sequence[tuple[float, float]]) -> float:
    if len(points) < 2:
        return 0.0
    xy = np.asarray(points, dtype=np.float64)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum())


def _paths(frame: LocalFrame, planned: Planned) -> dict[int, LineString]:
    paths = {}
    for version, pts in planned.items():
        if len(pts) >= 2:
            paths[version] = LineString(_enu(frame, [p[0] for p in pts], [p[1] for p in pts]))
    return paths


def path_deviations_m(planned: Planned, track: Sequence[TrackPoint]) -> list[float]:
    """Distance of each flown point from the planned path of the version it flew.

    A point without a version (or with one not planned) is measured against the newest version.

    Examples
    --------
    >>> planned = {1: [(52.0, 5.0), (52.001, 5.0)]}
    >>> point = TrackPoint(0.0, 52.0005, 5.0001, 20.0, None)
    >>> [round(d, 1) for d in path_deviations_m(planned, [point])]
    [6.9]
    """
    if not track or not planned:
        return []
    frame = _frame(planned, track)
    paths = _paths(frame, planned)
    if not paths:
        return []
    newest = max(paths)
    east, north = frame.to_enu([p.lat for p in track], [p.lon for p in track])
    points = shapely.points(east, north)
    versions = np.array(
        [p.mission_version if p.mission_version in paths else newest for p in track]
    )
    # One vectorised distance per version: hours of telemetry in milliseconds, GIL released.
    deviations = np.empty(len(track), dtype=np.float64)
    for version, path in paths.items():
        mine = versions == version
        if mine.any():
            deviations[mine] = shapely.distance(path, points[mine])
    return [float(d) for d in deviations]


def on_the_path(track: Sequence[TrackPoint]) -> list[bool]:
    """Which points count towards the deviation from the planned path.

    Only the coverage phase flies the planned path: take-off, transits (to the first line, to a
    new version's path, back after a resume) and landing do not, and counting them gives
    "deviations" of tens of metres that say nothing about the coverage. A track stored without
    phases counts whole.

    Examples
    --------
    >>> on_the_path([TrackPoint(0.0, 52.0, 5.0, 0.0, None, 1, "transit"),
    ...              TrackPoint(1.0, 52.0, 5.0, 0.0, None, 1, "coverage")])
    [False, True]
    >>> on_the_path([TrackPoint(0.0, 52.0, 5.0, 0.0, None)])
    [True]
    """
    if all(p.phase is None for p in track):
        return [True] * len(track)
    return [p.phase == Phase.COVERAGE for p in track]


@dataclass(frozen=True)
class WindStats:
    """The vehicle's wind estimates over a flight (``None``: it sent none)."""

    samples: int
    mean_m_s: float | None
    from_deg: float | None
    max_m_s: float | None


#: The mean wind has a direction only if the mean vector is at least this share of the mean
#: speed: a wind that turned round during the flight blew from no one direction.
WIND_STEADY_SHARE = 0.5


def wind_stats(winds_ne_m_s: Iterable[Sequence[float] | None]) -> WindStats:
    """Mean speed, the direction the mean wind blows from, and the top speed of a flight.

    Parameters
    ----------
    winds_ne_m_s
        The vehicle's estimate at each telemetry sample, the air's (north, east) velocity in m/s
        (telemetry ``wind_ned_m_s``); ``None`` or non-finite where it had none.

    Returns
    -------
    WindStats
        ``mean_m_s`` is the mean of the speeds; ``from_deg`` is where the mean vector blows from
        (degrees clockwise from north, the meteorological convention), ``None`` in dead calm or
        when the mean vector is under :data:`WIND_STEADY_SHARE` of the mean speed.

    Examples
    --------
    >>> w = wind_stats([(2.0, 2.0), None, (3.0, 3.0)])  # the air moves to the north-east
    >>> w.samples, round(w.mean_m_s, 2), w.from_deg, round(w.max_m_s, 2)
    (2, 3.54, 225.0, 4.24)
    >>> wind_stats([(3.0, 0.0), (-3.0, 0.0)]).from_deg is None  # it turned round
    True
    >>> wind_stats([None]).mean_m_s is None
    True
    """
    vectors = [
        (float(w[0]), float(w[1]))
        for w in winds_ne_m_s
        if w is not None and len(w) >= 2 and math.isfinite(w[0]) and math.isfinite(w[1])
    ]
    if not vectors:
        return WindStats(samples=0, mean_m_s=None, from_deg=None, max_m_s=None)
    ne = np.asarray(vectors, dtype=np.float64)
    speeds = np.hypot(ne[:, 0], ne[:, 1])
    mean_north, mean_east = ne.mean(axis=0)
    mean_speed = float(speeds.mean())
    steady = (
        mean_speed > 0.0 and math.hypot(mean_north, mean_east) >= WIND_STEADY_SHARE * mean_speed
    )
    # It blows from where the air comes: the bearing of the reversed velocity.
    from_deg = bearing_deg_from_enu(-mean_east, -mean_north) if steady else None
    return WindStats(
        samples=len(vectors), mean_m_s=mean_speed, from_deg=from_deg, max_m_s=float(speeds.max())
    )


def flight_stats(
    planned: Planned,
    track: Sequence[TrackPoint],
    area_ha: float | None,
    *,
    completed: bool = True,
    winds_ne_m_s: Iterable[Sequence[float] | None] = (),
) -> FlightStats:
    """Statistics of a flight from its planned turning points per version and its flown track.

    The working rate (field area per hour) is given only for a ``completed`` flight: an aborted
    one did not work the whole field. ``winds_ne_m_s`` are the vehicle's wind estimates
    (:func:`wind_stats`), summed up as the ``wind_*`` fields.

    Examples
    --------
    >>> planned = {1: [(52.0, 5.0), (52.001, 5.0)]}
    >>> track = [TrackPoint(0.0, 52.0, 5.00001, 20.0, 0.5, 1),
    ...          TrackPoint(10.0, 52.001, 5.00001, 20.0, 1.5, 1)]
    >>> s = flight_stats(planned, track, area_ha=1.0)
    >>> s.duration_s, s.mean_error_m, s.max_error_m, round(s.max_path_deviation_m, 2)
    (10.0, 1.0, 1.5, 0.69)
    >>> s.rate_ha_h, flight_stats(planned, track, area_ha=1.0, completed=False).rate_ha_h
    (360.0, None)
    """
    frame = _frame(planned, track) if (planned or track) else None
    flown_enu = _enu(frame, [p.lat for p in track], [p.lon for p in track]) if frame else []
    paths = _paths(frame, planned) if frame else {}
    errors = [p.tracking_error_m for p in track if p.tracking_error_m is not None]
    errors = [e for e in errors if math.isfinite(e)]
    deviations = [
        d
        for d, counts in zip(path_deviations_m(planned, track), on_the_path(track), strict=True)
        if counts
    ]
    duration_s = (track[-1].t_s - track[0].t_s) if len(track) >= 2 else 0.0
    wind = wind_stats(winds_ne_m_s)
    rate = (
        area_ha / (duration_s / 3600.0)
        if completed and area_ha is not None and duration_s > 0
        else None
    )
    return FlightStats(
        samples=len(track),
        duration_s=duration_s,
        flown_length_m=_length_m(flown_enu),
        planned_length_m=paths[max(paths)].length if paths else 0.0,
        mean_error_m=sum(errors) / len(errors) if errors else None,
        max_error_m=max(errors) if errors else None,
        rms_error_m=math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else None,
        mean_path_deviation_m=sum(deviations) / len(deviations) if deviations else None,
        max_path_deviation_m=max(deviations) if deviations else None,
        area_ha=area_ha,
        rate_ha_h=rate,
        wind_samples=wind.samples,
        wind_mean_m_s=wind.mean_m_s,
        wind_from_deg=wind.from_deg,
        wind_max_m_s=wind.max_m_s,
    )


def track_geojson(track: Sequence[TrackPoint]) -> dict[str, Any]:
    """The flown track as a GeoJSON Feature (LineString with altitude; times in properties).

    Examples
    --------
    >>> track_geojson([TrackPoint(0.0, 52.0, 5.0, 20.0, None)])["geometry"]["coordinates"]
    [[5.0, 52.0, 20.0]]
    """
    return {
        "type": "Feature",
        "properties": {"role": "flown", "t_s": [p.t_s for p in track]},
        "geometry": {
            "type": "LineString",
            "coordinates": [[p.lon, p.lat, p.alt_m] for p in track],
        },
    }


#: Decimals kept per CSV column: 1e-7 degree is about 1 cm, positions are good to centimetres,
#: and more digits are float noise (48.260228299999994), not information.
_CSV_DECIMALS = {
    "t_s": 3,
    "lat": 7,
    "lon": 7,
    "alt_m": 2,
    "distance_along_m": 2,
    "tracking_error_m": 3,
    "reference_lat": 7,
    "reference_lon": 7,
    "speed_m_s": 2,
    "battery_fraction": 3,
    "wind_north_m_s": 2,
    "wind_east_m_s": 2,
}


_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def _time_utc(t_s: object) -> str | None:
    if isinstance(t_s, bool) or not isinstance(t_s, int | float) or not math.isfinite(t_s):
        return None
    try:
        # Whole milliseconds first: isoformat truncates, and t_s is rounded to them.
        moment = _EPOCH + timedelta(milliseconds=round(float(t_s) * 1000.0))
    except (OverflowError, ValueError):
        return None
    return moment.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def csv_row(body: Mapping[str, Any], mission_version: int | None) -> dict[str, Any]:
    """The cells of one telemetry body for :func:`track_csv`: the body, its ground speed and
    the vehicle's wind estimate (north, east; empty when it had none).

    Examples
    --------
    >>> row = csv_row({"velocity_ned_m_s": [3.0, 4.0, 0.0], "wind_ned_m_s": [1.5, -2.0]}, 2)
    >>> row["speed_m_s"], row["wind_north_m_s"], row["wind_east_m_s"], row["mission_version"]
    (5.0, 1.5, -2.0, 2)
    >>> csv_row({}, None)["wind_north_m_s"] is None
    True
    """
    velocity = body.get("velocity_ned_m_s") or [0.0, 0.0, 0.0]
    wind = body.get("wind_ned_m_s") or (None, None)
    return {
        **body,
        "mission_version": mission_version,
        "speed_m_s": math.hypot(velocity[0], velocity[1]),
        "wind_north_m_s": wind[0],
        "wind_east_m_s": wind[1],
    }


def track_csv(rows: Sequence[Mapping[str, Any]], *, header: bool = True) -> str:
    """CSV text of telemetry rows (one per line, header first, fixed column order).

    ``t_s`` is the vehicle's clock in seconds since 1970 (UTC), ``time_utc`` the same moment in
    ISO 8601; numbers keep the decimals :data:`_CSV_DECIMALS` says. Cells come from the vehicle:
    text is quoted (RFC 4180) and formula-like text escaped.

    ``header=False`` leaves the header out, for the pages after the first of a long track.

    Examples
    --------
    >>> text = track_csv([{"t_s": 1798060922.1199777, "lat": 48.260228299999994, "lon": 5.0}])
    >>> print(text.splitlines()[1][:48])
    1798060922.12,2026-12-23T21:22:02.120Z,48.260228
    """
    columns = (
        "t_s", "time_utc", "lat", "lon", "alt_m", "mission_version", "phase", "segment_index",
        "distance_along_m", "tracking_error_m", "reference_lat", "reference_lon",
        "speed_m_s", "battery_fraction", "wind_north_m_s", "wind_east_m_s",
    )  # fmt: skip
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\r\n")  # RFC 4180; a lone CR gets quoted too
    if header:
        writer.writerow(columns)
    for row in rows:
        values = {**row, "time_utc": _time_utc(row.get("t_s"))}
        writer.writerow([csv_cell(values.get(c), _CSV_DECIMALS.get(c)) for c in columns])
    return out.getvalue()


# A spreadsheet runs a cell that starts with one of these as a formula (OWASP "CSV injection").
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value: object, decimals: int | None = None) -> str:
    """One CSV cell: numbers as they are (rounded to ``decimals`` if given), text that a
    spreadsheet would run as a formula prefixed with a quote. The csv writer then quotes commas,
    quotes and line breaks.

    Examples
    --------
    >>> csv_cell(-3.5), csv_cell(None), csv_cell("hold"), csv_cell(0.30000000000000004, 3)
    ('-3.5', '', 'hold', '0.3')
    >>> print(csv_cell("=HYPERLINK(1)"), csv_cell("@SUM(A1)"))
    '=HYPERLINK(1) '@SUM(A1)
    """
    if value is None:
        return ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        text = str(value)
        return "'" + text if text.startswith(_FORMULA_START) else text
    if decimals is not None and isinstance(value, float) and math.isfinite(value):
        return str(round(value, decimals))
    return str(value)


def plot_png(
    fence_rings: Sequence[Sequence[Sequence[float]]],
    planned: Planned,
    track: Sequence[TrackPoint],
    title: str = "",
) -> bytes:
    """A PNG: fence (blue), planned path (yellow), flown path (red), and errors over time.

    ``fence_rings`` are GeoJSON rings of [lon, lat]; ``planned`` maps each mission version to
    its (lat, lon) turning points.

    Examples
    --------
    >>> plot_png([], {1: [(52.0, 5.0), (52.001, 5.0)]}, [])[:4]
    b'\x89PNG'
    """
    ring_points = [GeoPoint(c[1], c[0]) for ring in fence_rings[:1] for c in ring]
    anchors = ring_points or [GeoPoint(a, b) for pts in planned.values() for a, b in pts]
    anchors = anchors or [GeoPoint(p.lat, p.lon) for p in track]
    fig = Figure(figsize=(11.0, 5.0), dpi=100)
    ax_map, ax_err = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.2, 1.0]})
    if anchors:
        frame = LocalFrame.centred_on(anchors)
        for ring in fence_rings:
            xy = _enu(frame, [c[1] for c in ring], [c[0] for c in ring])
            ax_map.plot(*zip(*xy, strict=True), color="tab:blue", lw=1.5)
        for index, (version, pts) in enumerate(sorted(planned.items())):
            if len(pts) >= 2:
                xy = _enu(frame, [p[0] for p in pts], [p[1] for p in pts])
                label = "expected path" if index == 0 else f"expected path v{version}"
                ax_map.plot(*zip(*xy, strict=True), color="gold", lw=1.6, label=label,
                            ls="-" if index == len(planned) - 1 else "--")  # fmt: skip
        if track:
            xy = _enu(frame, [p.lat for p in track], [p.lon for p in track])
            ax_map.plot(*zip(*xy, strict=True), color="red", lw=1.0, label="flight path")
    ax_map.set_aspect("equal", adjustable="datalim")
    ax_map.set_xlabel("east [m]")
    ax_map.set_ylabel("north [m]")
    ax_map.grid(True, lw=0.3)
    if planned or track:
        ax_map.legend(loc="best", fontsize=8)
    if track:
        t0 = track[0].t_s
        pairs = [(p.t_s - t0, p.tracking_error_m) for p in track if p.tracking_error_m is not None]
        if pairs:
            ax_err.plot(*zip(*pairs, strict=True), color="red", lw=1.0, label="tracking error")
        # Outside coverage the line breaks (NaN): transits do not fly the planned path.
        deviations = [
            d if counts else math.nan
            for d, counts in zip(path_deviations_m(planned, track), on_the_path(track), strict=True)
        ]
        if deviations:
            ax_err.plot([p.t_s - t0 for p in track], deviations, color="tab:orange", lw=1.0,
                        label="distance from planned path (coverage)")  # fmt: skip
        if pairs or deviations:
            ax_err.legend(loc="best", fontsize=8)
    ax_err.set_xlabel("time [s]")
    ax_err.set_ylabel("error [m]")
    ax_err.grid(True, lw=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()
