"""``python -m ground_web plan --camera ...`` as users run it, and the camera's QGC export."""

from __future__ import annotations

import collections
import itertools
import json
import math
from pathlib import Path

import pytest
from shapely.geometry import Point

from ground_web.exports import plan_qgc
from shared.camera import PRESETS, survey
from shared.geo import GeoPoint

from ._fields import FIELDS_DIR, real_fence
from .test_cli import _run

FIELD = ("isoxml_py.geojson", "isoxml_blt")
ARGS = ("plan", str(FIELDS_DIR / FIELD[0]), "--feature", FIELD[1], "--bearing-deg", "30")


def _camera_plan(*extra: str) -> dict[str, object]:
    out = _run(*ARGS, "--camera", "dji-mavic-3e", *extra, "--json")
    assert out.returncode == 0, out.stderr
    doc: dict[str, object] = json.loads(out.stdout)
    return doc


def test_the_camera_sets_width_height_and_photos() -> None:
    doc = _camera_plan("--gsd-cm", "1.5", "--front-overlap", "0.8", "--side-overlap", "0.7")
    camera = doc["camera"]
    assert isinstance(camera, dict)
    figures = survey(PRESETS["dji-mavic-3e"], camera["altitude_m"], 0.8, 0.7)
    assert camera["gsd_cm"] == pytest.approx(1.5)
    assert camera["line_spacing_m"] == pytest.approx(figures.line_spacing_m)
    assert doc["spacing_m"] <= figures.line_spacing_m + 1e-9  # type: ignore[operator]
    assert camera["trigger_distance_m"] == pytest.approx(figures.trigger_distance_m)
    assert camera["footprint_coverage"] >= 0.995
    # Photos on lines only, each on its line, never further apart than the trigger distance.
    points = camera["trigger_points"]
    assert len(points) == camera["trigger_count"] > 0
    segments = doc["segments"]
    assert isinstance(segments, list)
    assert {segments[p["segment"]]["kind"] for p in points} == {"line"}
    fence = real_fence(*FIELD)
    frame = fence.frame()
    by_line: dict[int, list[tuple[float, float]]] = {}
    for p in points:
        e, n, _ = frame.point_to_enu(GeoPoint(p["lat"], p["lon"]))
        by_line.setdefault(p["segment"], []).append((e, n))
    for line in by_line.values():
        gaps = [math.dist(a, b) for a, b in itertools.pairwise(line)]
        assert max(gaps, default=0.0) <= camera["trigger_distance_m"] + 1e-6
    near_field = fence.polygon_enu().buffer(1.0)
    assert all(near_field.contains(Point(xy)) for line in by_line.values() for xy in line)


def test_summary_names_the_camera_and_the_photos() -> None:
    out = _run(*ARGS, "--camera", "micasense-rededge-mx", "--altitude-m", "60")
    assert out.returncode == 0, out.stderr
    assert "camera     micasense-rededge-mx at 60.0 m" in out.stdout
    assert "photos" in out.stdout and "of the field" in out.stdout


def test_the_camera_caps_the_speed(tmp_path: Path) -> None:
    slow = _run(*ARGS, "--camera", "dji-mavic-3e", "--gsd-cm", "1", "--exposure-s", "0.004")
    assert slow.returncode == 0, slow.stderr
    assert "speed capped at 1.25 m/s by the camera" in slow.stderr  # 0.5 px * 1 cm / 4 ms
    # One photo a second, 6.67 m apart at 40 m: 6.67 m/s on paper, 6.06 with the margin on
    # the long lines of the auto direction (the 13 m lines at 30 degrees never reach 6 m/s).
    rated = _run(*ARGS[:-2], "--camera", "micasense-rededge-mx", "--altitude-m", "40",
                 "--v-max", "8")  # fmt: skip
    assert rated.returncode == 0, rated.stderr
    assert "speed capped at 6.67 m/s by the camera" in rated.stderr
    assert "speed lowered to 6.06 m/s: the photos of a line come at least 1.10 s apart" in (
        rated.stderr
    )
    assert "speed      6.06 m/s at the most" in rated.stdout


def test_a_custom_camera_from_a_file(tmp_path: Path) -> None:
    spec = {
        "name": "bench-cam", "sensor_width_mm": 13.2, "sensor_height_mm": 8.8,
        "image_width_px": 5472, "image_height_px": 3648, "focal_length_mm": 8.8,
        "orientation": "portrait",
    }  # fmt: skip
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(spec), encoding="utf-8")
    out = _run(*ARGS, "--camera", str(path), "--altitude-m", "50", "--json")
    assert out.returncode == 0, out.stderr
    camera = json.loads(out.stdout)["camera"]
    assert camera["camera"]["orientation"] == "portrait"
    # Portrait: the short side (8.8 mm) across the line.
    assert camera["footprint_across_m"] == pytest.approx(8.8 * 50 / 8.8)


@pytest.mark.parametrize(
    ("extra", "code", "expect"),
    [
        (("--camera", "no-such-cam", "--gsd-cm", "1"), 1, "no camera named 'no-such-cam'"),
        (("--camera", "dji-mavic-3e"), 1, "needs the height to fly at or the ground resolution"),
        (("--camera", "dji-mavic-3e", "--altitude-m", "40", "--side-overlap", "1.5"), 1,
         "side_overlap must be a fraction in [0, 1), got 1.5"),
        (("--camera", "/nonexistent/cam.json", "--gsd-cm", "1"), 1, "cannot read camera file"),
        (("--camera", "dji-mavic-3e", "--gsd-cm", "1", "--width-m", "5"), 2, "not both"),
        (("--gsd-cm", "1", "--width-m", "5"), 2, "need --camera"),
    ],
)  # fmt: skip
def test_bad_camera_requests_say_what_is_wrong(
    extra: tuple[str, ...], code: int, expect: str
) -> None:
    out = _run(*ARGS, *extra)
    assert out.returncode == code, out.stderr
    assert expect in out.stderr and "Traceback" not in out.stderr


def test_qgc_export_triggers_on_each_line_only() -> None:
    doc = _camera_plan("--gsd-cm", "0.5")  # several photos on every line
    doc["params"] = {"altitude_m": 19.0, "v_max_m_s": 5.0}
    items = plan_qgc(doc)["mission"]["items"]
    commands = [i["command"] for i in items]
    kinds = [s["kind"] for s in doc["segments"]]  # type: ignore[attr-defined]
    starts = [i for i in items if i["command"] == 206 and i["params"][0] > 0]
    stops = [i for i in items if i["command"] == 206 and i["params"][0] == 0]
    per_line = collections.Counter(p["segment"] for p in doc["camera"]["trigger_points"])  # type: ignore[index]
    assert set(per_line) == {i for i, kind in enumerate(kinds) if kind == "line"}
    several = sum(1 for n in per_line.values() if n > 1)
    assert len(starts) == len(stops) == several > 0
    assert commands.count(203) == len(per_line) - several  # one shot on a one-photo line
    distance_m = doc["camera"]["trigger_distance_m"]  # type: ignore[index]
    assert all(i["params"][0] == distance_m for i in starts)
    # Each start sits right after a waypoint that begins a line; each stop after its end.
    waypoint_index = -1
    open_line = False
    for command, item in zip(commands, items, strict=True):
        if command == 16:
            waypoint_index += 1
        elif command == 206:
            starting = item["params"][0] > 0
            assert starting != open_line
            if starting:
                assert kinds[waypoint_index] == "line" and item["params"][2] == 1
            open_line = starting
    assert not open_line
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
