"""Plan exports (GeoJSON, KML, QGroundControl .plan) and flight reports on real fields."""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ground_web.exports import ExportError, plan_geojson, plan_kml, plan_qgc
from ground_web.fences import load_fence
from ground_web.flight_report import (
    TrackPoint,
    flight_stats,
    path_deviations_m,
    plot_png,
    track_csv,
)
from ground_web.planning import PlanRequest, plan_fence

FIELDS = Path(__file__).resolve().parents[1] / "data" / "fields"
KML = {"k": "http://www.opengis.net/kml/2.2"}


@functools.cache
def _api_plan(feature: str = "f2c_ee_field_130", width_m: float = 12.0) -> dict[str, Any]:
    """A plan shaped like the REST API's answer, planned over a real field with holes."""
    fence = load_fence((FIELDS / "fields2cover.geojson").read_bytes(), "f.geojson", feature=feature)
    geo = plan_fence(fence, PlanRequest(width_m=width_m, auto=True))
    return {
        "id": "plan-x",
        **geo.to_json_dict(),
        "fence": fence.to_geojson(),
        "params": {"altitude_m": 35.0, "v_max_m_s": 7.0},
    }


def test_geojson_export_has_fence_segments_and_points() -> None:
    plan = _api_plan()
    fc = plan_geojson(plan)
    roles = [f["properties"]["role"] for f in fc["features"]]
    assert roles.count("fence") == 1
    assert roles.count("segment") == len(plan["segments"])
    assert roles.count("turning_point") == len(plan["turning_points"])
    fence = fc["features"][0]["geometry"]
    assert len(fence["coordinates"]) == 4  # exterior + 3 holes
    kinds = [
        f["properties"]["kind"] for f in fc["features"] if f["properties"]["role"] == "segment"
    ]
    assert kinds == [s["kind"] for s in plan["segments"]]
    json.dumps(fc, allow_nan=False)


def test_kml_export_is_valid_xml_with_holes_and_altitude() -> None:
    plan = _api_plan()
    root = ET.fromstring(plan_kml(plan, name="a <field> & more"))
    assert root.find("k:Document/k:name", KML).text == "a <field> & more"  # type: ignore[union-attr]
    assert len(root.findall(".//k:innerBoundaryIs", KML)) == 3
    coords = root.find(".//k:LineString/k:coordinates", KML).text.split()  # type: ignore[union-attr]
    assert len(coords) == len(plan["turning_points"])
    lon, lat, alt = (float(c) for c in coords[0].split(","))
    first = plan["turning_points"][0]
    assert (lat, lon, alt) == (first["lat"], first["lon"], 35.0)


def test_qgc_export_flies_every_turning_point_inside_its_fence() -> None:
    plan = _api_plan()
    qgc = plan_qgc(plan)
    items = qgc["mission"]["items"]
    assert items[0]["command"] == 22 and items[1]["command"] == 178
    assert items[1]["params"][1] == 7.0
    waypoints = [i["params"][4:7] for i in items if i["command"] == 16]
    assert waypoints == [[p["lat"], p["lon"], 35.0] for p in plan["turning_points"]]
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    polygons = qgc["geoFence"]["polygons"]
    assert [p["inclusion"] for p in polygons] == [True, False, False, False]
    exterior = polygons[0]["polygon"]
    assert exterior[0] != exterior[-1]  # QGC wants open rings
    assert all(-90 <= lat <= 90 and -180 <= lon <= 180 for lat, lon in exterior)


def test_exports_refuse_a_plan_without_points() -> None:
    for export in (plan_geojson, plan_kml, plan_qgc):
        with pytest.raises(ExportError, match="at least 2 turning points"):
            export({"turning_points": [{"lat": 1.0, "lon": 2.0}]})


def test_flight_report_of_an_exact_flight() -> None:
    plan = _api_plan("f2c_nl_test_parcel", 20.0)
    points = [(p["lat"], p["lon"]) for p in plan["turning_points"]]
    track = [TrackPoint(float(i), lat, lon, 30.0, 0.0, 1) for i, (lat, lon) in enumerate(points)]
    stats = flight_stats({1: points}, track, plan["metrics"]["area_ha"])
    assert stats.max_path_deviation_m == pytest.approx(0.0, abs=1e-6)
    assert stats.flown_length_m == pytest.approx(stats.planned_length_m, rel=1e-9)
    length_m = plan["metrics"]["line_length_m"] + plan["metrics"]["connection_length_m"]
    assert stats.planned_length_m == pytest.approx(length_m, rel=1e-3)
    assert stats.rate_ha_h == pytest.approx(plan["metrics"]["area_ha"] / (stats.duration_s / 3600))
    png = plot_png(plan["fence"]["geometry"]["coordinates"], {1: points}, track, "exact")
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_deviations_use_each_points_own_version() -> None:
    v1 = [(52.0, 5.0), (52.001, 5.0)]
    v2 = [(52.0, 5.001), (52.001, 5.001)]
    on_v1 = TrackPoint(0.0, 52.0005, 5.0, 20.0, None, 1)
    on_v2 = TrackPoint(1.0, 52.0005, 5.001, 20.0, None, 2)
    deviations = path_deviations_m({1: v1, 2: v2}, [on_v1, on_v2])
    assert deviations == pytest.approx([0.0, 0.0], abs=1e-6)
    # Without its version, a point is measured against the newest plan.
    unknown = TrackPoint(2.0, 52.0005, 5.0, 20.0, None, None)
    assert path_deviations_m({1: v1, 2: v2}, [unknown])[0] == pytest.approx(68.6, abs=0.5)


@settings(deadline=None, max_examples=40)
@given(
    st.floats(0.0, 1.0),
    st.floats(-30.0, 30.0),
    st.lists(st.floats(0.0, 5.0), min_size=1, max_size=20),
)
def test_deviation_of_an_offset_point_is_the_offset(
    u: float, offset_m: float, errors: list[float]
) -> None:
    # A north-going line; a point offset east by offset_m at fraction u is |offset_m| away.
    planned = {1: [(10.0, 20.0), (10.01, 20.0)]}
    lat = 10.0 + 0.01 * u
    lon = 20.0 + offset_m / (111_320.0 * math.cos(math.radians(lat)))
    track = [TrackPoint(float(i), lat, lon, 0.0, e, 1) for i, e in enumerate(errors)]
    stats = flight_stats(planned, track, None)
    assert stats.max_path_deviation_m == pytest.approx(
        abs(offset_m), abs=0.05 + 0.01 * abs(offset_m)
    )
    assert stats.max_error_m == max(errors) and stats.rate_ha_h is None


def test_track_csv_escapes_and_keeps_columns() -> None:
    text = track_csv([{"t_s": 1.0, "phase": "a,b"}, {"lat": 2.0}])
    header, first, second = csv.reader(io.StringIO(text, newline=""))
    assert header[:4] == ["t_s", "time_utc", "lat", "lon"]
    assert len(first) == len(header) == len(second)
    assert first[header.index("phase")] == "a,b" and first[0] == "1.0"
    assert first[1] == "1970-01-01T00:00:01.000Z" and second[1] == ""


def test_track_csv_rounds_float_noise_and_gives_the_time_in_utc() -> None:
    row = {"t_s": 1798060922.1199777, "lat": 48.260228299999994, "lon": 11.000000049,
           "alt_m": 12.004999, "tracking_error_m": 0.30000000000000004, "segment_index": 3}  # fmt: skip
    header, cells = csv.reader(io.StringIO(track_csv([row]), newline=""))
    got = dict(zip(header, cells, strict=True))
    assert got["t_s"] == "1798060922.12" and got["time_utc"] == "2026-12-23T21:22:02.120Z"
    assert got["lat"] == "48.2602283" and got["lon"] == "11.0"
    assert got["alt_m"] == "12.0" and got["tracking_error_m"] == "0.3"
    assert got["segment_index"] == "3"


@pytest.mark.parametrize("t_s", [math.inf, math.nan, 1e300, "soon", True])
def test_track_csv_time_of_a_bad_clock_is_left_empty(t_s: object) -> None:
    header, cells = csv.reader(io.StringIO(track_csv([{"t_s": t_s}]), newline=""))
    assert cells[header.index("time_utc")] == ""


@pytest.mark.parametrize(
    "text",
    ['=HYPERLINK("http://evil.example","x")', "+1+2", "-2+3", "@SUM(A1)", "\tx", "\rx"],
)
def test_track_csv_cells_never_start_a_formula(text: str) -> None:
    _, row = csv.reader(io.StringIO(track_csv([{"phase": text, "lat": -3.5}]), newline=""))
    assert row[6] == "'" + text
    assert row[2] == "-3.5"  # numbers stay numbers


@settings(deadline=None, max_examples=200)
@given(st.text())
def test_track_csv_vehicle_text_stays_in_its_cell(text: str) -> None:
    rows = list(csv.reader(io.StringIO(track_csv([{"phase": text, "t_s": 1.0}]), newline="")))
    assert len(rows) == 2 and len(rows[1]) == len(rows[0])
    cell = rows[1][6]
    assert cell in (text, "'" + text)
    assert not cell.startswith(("=", "+", "-", "@", "\t", "\r"))


@settings(deadline=None, max_examples=60)
@given(st.integers(1, 300), st.integers(2, 50))
def test_decimate_keeps_ends_and_bound(n: int, max_points: int) -> None:
    from ground_web.api.routes_flights import decimate

    points = [TrackPoint(float(i), 0.0, 0.0, 0.0, None) for i in range(n)]
    kept = decimate(points, max_points)
    assert len(kept) <= max(max_points, 1) and kept[0] is points[0] and kept[-1] is points[-1]
    assert [p.t_s for p in kept] == sorted({p.t_s for p in kept})
    if n <= max_points:
        assert kept == points


def test_deviation_counts_the_coverage_only() -> None:
    # Take-off 70 m from the line and a transit to it: not the planned path, not counted.
    planned = {1: [(52.0, 5.0), (52.001, 5.0)]}
    track = [
        TrackPoint(0.0, 52.0005, 5.001, 20.0, None, 1, "taking_off"),
        TrackPoint(1.0, 52.0005, 5.0005, 20.0, 0.2, 1, "transit"),
        TrackPoint(2.0, 52.0005, 5.0, 20.0, 0.1, 1, "coverage"),
        TrackPoint(3.0, 52.0008, 5.000001, 20.0, 0.1, 1, "coverage"),
    ]
    stats = flight_stats(planned, track, None)
    assert stats.max_path_deviation_m == pytest.approx(0.07, abs=0.01)
    assert stats.samples == 4 and stats.duration_s == 3.0
    # An old store without phases: every point counts, as before.
    old = [dataclasses.replace(p, phase=None) for p in track]
    assert flight_stats(planned, old, None).max_path_deviation_m == pytest.approx(68.6, abs=0.5)
