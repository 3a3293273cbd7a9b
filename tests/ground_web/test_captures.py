"""Captures against a camera plan: missing photos, achieved overlap, footprints, geo.txt."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from ground_web.captures import (
    CaptureRow,
    captures_csv,
    captures_from_events,
    footprints_geojson,
    geo_txt,
    summarise,
)
from shared.geo import GeoPoint, LocalFrame

FRAME = LocalFrame(GeoPoint(51.5, 6.0))
ALONG_M, ACROSS_M = 30.0, 40.0


def _plan(lines_enu: list[list[tuple[float, float]]], front: float, side: float) -> dict[str, Any]:
    points = []
    for n, line in enumerate(lines_enu):
        lat, lon = FRAME.to_geo([p[0] for p in line], [p[1] for p in line])
        points += [{"lat": a, "lon": o, "segment": 2 * n} for a, o in zip(lat, lon, strict=True)]
    return {"trigger_points": points, "footprint_along_m": ALONG_M,
            "footprint_across_m": ACROSS_M, "front_overlap": front, "side_overlap": side}  # fmt: skip


def _shots(plan: dict[str, Any], moved_enu: dict[int, tuple[float, float]]) -> list[CaptureRow]:
    shots = []
    for i, p in enumerate(plan["trigger_points"]):
        east, north = FRAME.to_enu([p["lat"]], [p["lon"]])
        dx, dy = moved_enu.get(i, (0.0, 0.0))
        lat, lon = FRAME.to_geo([east[0] + dx], [north[0] + dy])
        shots.append(CaptureRow(i, 1.0e9 + i, float(lat[0]), float(lon[0]), 40.0,
                                0.0, -90.0, 0.0, True))  # fmt: skip
    return shots


def _diagonal_lines(spacing_m: float) -> list[list[tuple[float, float]]]:
    """Two lines at 45 degrees, ``spacing_m`` apart, photos every 7.5 m (overlap 0.75)."""
    u, n = np.array([1.0, 1.0]) / math.sqrt(2), np.array([-1.0, 1.0]) / math.sqrt(2)
    return [
        [(float(p[0]), float(p[1])) for p in (k * 7.5 * u + j * spacing_m * n for k in range(6))]
        for j in (0, 1)
    ]


def test_exact_captures_achieve_the_plan_on_a_diagonal_line() -> None:
    plan = _plan(_diagonal_lines(14.0), front=0.75, side=0.65)
    s = summarise(_shots(plan, {}), plan)
    assert (s.planned, s.taken, s.missing, s.shortfalls) == (12, 12, (), ())
    assert s.front_overlap_min == pytest.approx(0.75, abs=1e-6)
    assert s.side_overlap_min == pytest.approx(1 - 14.0 / ACROSS_M, abs=1e-6)
    assert max(s.planned_distance_m.values()) < 1e-3


def test_a_line_flown_too_far_out_falls_short_on_the_side_only() -> None:
    plan = _plan(_diagonal_lines(14.0), front=0.75, side=0.65)
    out = np.array([-1.0, 1.0]) / math.sqrt(2) * 2.0  # the second line 2 m further out
    shots = _shots(plan, {i: (float(out[0]), float(out[1])) for i in range(6, 12)})
    s = summarise(shots, plan)
    assert s.side_overlap_min == pytest.approx(1 - 16.0 / ACROSS_M, abs=1e-6)
    assert {f.kind for f in s.shortfalls} == {"side"} and len(s.shortfalls) == 6
    # 1 point short is within the 2-point tolerance.
    slight = _shots(plan, {i: (float(out[0]) / 5, float(out[1]) / 5) for i in range(6, 12)})
    assert summarise(slight, plan).shortfalls == ()


def _row(row: int, east_from_m: float, east_to_m: float) -> list[tuple[float, float]]:
    """Photos every 7.5 m along east on row ``row`` (14 m apart across: overlap 0.65)."""
    count = round((east_to_m - east_from_m) / 7.5) + 1
    return [(east_from_m + 7.5 * k, 14.0 * row) for k in range(count)]


def test_side_overlap_is_between_rows_on_the_ground_not_lines_in_flight_order() -> None:
    # A concave field: block A (rows 0-2, long) flown first, then block B (rows 3-4, short)
    # from its far side, so rows 2 and 4 follow each other in flight and rows 2 and 3 do not.
    lines = [_row(0, 0, 90), _row(1, 0, 90), _row(2, 0, 90), _row(4, 0, 30), _row(3, 0, 30)]
    plan = _plan(lines, front=0.75, side=0.65)
    s = summarise(_shots(plan, {}), plan)
    assert s.shortfalls == ()
    assert s.side_overlap_min == pytest.approx(1 - 14.0 / ACROSS_M, abs=1e-6)
    # Row 3 flown 3 m towards row 4: it falls short of row 2 (17 m apart) at each of its 5
    # photos, which flight order would never have compared.
    row3 = range(sum(len(line) for line in lines[:4]), sum(len(line) for line in lines))
    s = summarise(_shots(plan, {i: (0.0, 3.0) for i in row3}), plan)
    short = [(f.kind, round(f.overlap, 6)) for f in s.shortfalls]
    assert short == [("side", round(1 - 17.0 / ACROSS_M, 6))] * 5
    assert s.side_overlap_min == pytest.approx(1 - 17.0 / ACROSS_M, abs=1e-6)


def test_a_hole_between_rows_leaves_the_captures_beside_it_without_a_neighbour() -> None:
    # Row 1 is split by a hole from 30 m to 60 m east; the blocks are side by side in one row.
    lines = [_row(0, 0, 90), _row(1, 60, 90), _row(1, 0, 30), _row(2, 0, 90)]
    plan = _plan(lines, front=0.75, side=0.65)
    s = summarise(_shots(plan, {}), plan)
    assert s.shortfalls == ()
    assert s.side_overlap_min == pytest.approx(1 - 14.0 / ACROSS_M, abs=1e-6)


def test_missing_photos_and_a_failed_one() -> None:
    plan = _plan(_diagonal_lines(14.0), front=0.75, side=0.65)
    shots = [s for s in _shots(plan, {}) if s.index != 8]
    shots[0] = CaptureRow(**{**shots[0].__dict__, "success": False})
    s = summarise(shots, plan)
    assert s.missing == (0, 8) and s.taken == 10
    assert [(f.kind, f.index_a, f.index_b) for f in s.shortfalls] == [("front", 7, 9)]
    assert s.front_overlap_min == pytest.approx(0.5, abs=1e-6)
    assert 0 not in s.planned_distance_m


def test_bad_plans_and_captures_say_what_is_wrong() -> None:
    plan = _plan(_diagonal_lines(14.0), front=0.75, side=0.65)
    shots = _shots(plan, {})
    with pytest.raises(ValueError, match="capture index 12 is not one of the plan's 12 photos"):
        summarise([*shots, CaptureRow(12, 0.0, 51.5, 6.0, 40.0, 0.0, -90.0, 0.0, True)], plan)
    with pytest.raises(ValueError, match="footprint_along_m must be a number > 0 m, got 0"):
        summarise(shots, {**plan, "footprint_along_m": 0})
    with pytest.raises(ValueError, match="trigger_points must be a list, got None"):
        footprints_geojson(shots, {**plan, "trigger_points": None})


def test_footprints_are_the_plans_rectangle_along_the_line() -> None:
    plan = _plan(_diagonal_lines(14.0), front=0.75, side=0.65)
    features = footprints_geojson(_shots(plan, {}), plan)["features"]
    assert len(features) == 12
    ring = features[0]["geometry"]["coordinates"][0]
    east, north = FRAME.to_enu([c[1] for c in ring], [c[0] for c in ring])
    first_side = (east[1] - east[0], north[1] - north[0])
    assert math.hypot(*first_side) == pytest.approx(ALONG_M, abs=0.01)
    assert math.degrees(math.atan2(first_side[1], first_side[0])) == pytest.approx(45.0, abs=0.05)
    assert math.hypot(east[2] - east[1], north[2] - north[1]) == pytest.approx(ACROSS_M, abs=0.01)
    centre = (float(np.mean(east[:4])), float(np.mean(north[:4])))
    assert centre == pytest.approx((0.0, 0.0), abs=0.01)


def test_events_to_files() -> None:
    capture = {"index": 1, "taken_at_s": 1.7e9, "lat": 51.5, "lon": 6.0, "alt_m": 40.0,
               "roll_deg": 1.0, "pitch_deg": -89.0, "yaw_deg": 270.0, "success": True}  # fmt: skip
    events: list[dict[str, Any]] = [
        {"code": "camera.not_answering", "level": "error"},
        {"code": "camera.captured", "capture": capture},
        {"code": "camera.captured", "capture": {**capture, "index": 0, "success": False}},
        {"code": "camera.captured", "capture": {**capture, "lat": 0.0}},  # a repeat: the first
    ]
    rows = captures_from_events(events)
    assert [(r.index, r.success, r.lat) for r in rows] == [(0, False, 51.5), (1, True, 51.5)]
    assert geo_txt(rows).splitlines() == [
        "EPSG:4326",
        "IMG_0002.JPG 6.0000000 51.5000000 40.000 270.000 -89.000 1.000",
    ]
    lines = captures_csv(rows, {1: 0.25}).splitlines()
    assert lines[1].startswith("0,IMG_0001.JPG,2023-11-14T22:13:20.000Z,") and lines[1].endswith(
        ",false,"
    )
    assert lines[2].endswith(",true,0.250")
