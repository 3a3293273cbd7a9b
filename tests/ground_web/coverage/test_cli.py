"""``python -m ground_web plan`` as users run it: real processes, real files."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.support.cli import run_module

from ._fields import FIELDS_DIR


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return run_module("ground_web", *args, timeout_s=120)


def test_plan_json_on_a_real_field() -> None:
    out = _run(
        "plan", str(FIELDS_DIR / "fiboa_cli.geojson"), "--feature", "fiboa_at_48",
        "--width-m", "6", "--bearing-deg", "30", "--margin-m", "1", "--v-max", "5",
        "--a-max", "2", "--json",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["direction_bearing_deg"] == pytest.approx(30.0)
    assert len(doc["segments"]) == len(doc["turning_points"]) - 1
    m = doc["metrics"]
    assert m["lines"] > 10 and m["flight_time_s"] > 0 and m["rate_ha_h"] > 0
    assert m["area_ha"] == pytest.approx(4.013, abs=0.01)
    # Slower limits than the default 8 / 3 give a longer flight.
    fast = json.loads(
        _run("plan", str(FIELDS_DIR / "fiboa_cli.geojson"), "--feature", "fiboa_at_48",
             "--width-m", "6", "--bearing-deg", "30", "--margin-m", "1", "--json").stdout
    )  # fmt: skip
    assert fast["metrics"]["flight_time_s"] < m["flight_time_s"]


def test_plan_summary_with_start_and_direction_vector() -> None:
    out = _run(
        "plan", str(FIELDS_DIR / "originals" / "fields2cover" / "ee_field_130.wkt"),
        "--width-m", "5", "--direction", "1,1", "--start", "58.845,23.806",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "bearing 45.0 deg" in out.stdout
    assert "ha/h" in out.stdout and "3 holes" in out.stdout


def test_paper_mode_reports_the_paper_numbers(tmp_path: Path) -> None:
    # The paper's 24 m x 55 m field near 52 N, lines along the 55 m side.
    lat0, lon0 = 52.0, 5.0
    dlat, dlon = 24 / 111_250.0, 55 / (111_320.0 * 0.6157)
    ring = [[lon0, lat0], [lon0 + dlon, lat0], [lon0 + dlon, lat0 + dlat], [lon0, lat0 + dlat]]
    path = tmp_path / "paper.geojson"
    path.write_text(json.dumps({"type": "Polygon", "coordinates": [[*ring, ring[0]]]}))
    out = _run(
        "plan",
        str(path),
        "--width-m",
        "4",
        "--bearing-deg",
        "90",
        "--mode",
        "paper",
        "--flight",
        "rest-to-rest",
        "--json",
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["metrics"]["lines"] == 7
    lines = [s["length_m"] for s in doc["segments"] if s["kind"] == "line"]
    assert lines == pytest.approx([51.57] * 7, abs=0.3)
    assert doc["metrics"]["flight_time_s"] == pytest.approx(87.4, abs=0.5)


@pytest.mark.parametrize(
    ("content", "name", "extra", "expect"),
    [
        ('{"type":"Polygon","coordinates":[[[5,52],[5.001,52.001],[5.001,52],[5,52.001],[5,52]]]}',
         "bowtie.geojson", [], "crosses or touches itself"),
        ("not a fence at all", "junk.geojson", [], "junk.geojson"),
        ("", "empty.kml", [], "empty.kml"),
    ],
)  # fmt: skip
def test_a_bad_fence_exits_1_with_one_line(
    tmp_path: Path, content: str, name: str, extra: list[str], expect: str
) -> None:
    path = tmp_path / name
    path.write_text(content)
    out = _run("plan", str(path), "--width-m", "4", *extra)
    assert out.returncode == 1
    assert out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert expect.lower() in lines[0].lower()
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize(
    ("args", "expect"),
    [
        (["plan", str(FIELDS_DIR / "fields2cover.geojson"), "--width-m", "4"], "f2c_ee_field_130"),
        (["plan", "/nonexistent/field.geojson", "--width-m", "4"], "cannot read"),
        (["plan", str(FIELDS_DIR / "isoxml_py.geojson"), "--feature", "isoxml_blt",
          "--width-m", "0"], "width_m must be positive"),
        (["plan", str(FIELDS_DIR / "isoxml_py.geojson"), "--feature", "isoxml_blt",
          "--width-m", "4", "--margin-m", "80"], "leaves no room"),
    ],
)  # fmt: skip
def test_unplannable_requests_exit_1_with_one_line(args: list[str], expect: str) -> None:
    out = _run(*args)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and expect in lines[0] and "Traceback" not in out.stderr


def test_bad_usage_exits_2() -> None:
    out = _run("plan", "x.geojson", "--width-m", "4", "--auto", "--bearing-deg", "3")
    assert out.returncode == 2
    assert "not allowed with argument" in out.stderr


def test_headland_passes_close_the_flat_ended_swath() -> None:
    args = ("plan", str(FIELDS_DIR / "fiboa_cli.geojson"), "--feature", "fiboa_at_48",
            "--width-m", "6", "--json")  # fmt: skip
    plain = json.loads(_run(*args).stdout)["metrics"]
    out = _run(*args, "--headland-passes", "1")
    assert out.returncode == 0, out.stderr
    laps = json.loads(out.stdout)["metrics"]
    assert plain["coverage_fraction_swath"] < 0.97 <= laps["coverage_fraction_swath"]
    assert laps["coverage_fraction"] >= 0.99
    bad = _run(*args, "--headland-passes", "-1")
    assert bad.returncode == 1 and "headland_passes" in bad.stderr


def test_plan_stop_free_with_a_turn_margin() -> None:
    field = ("plan", str(FIELDS_DIR / "fiboa_cli.geojson"), "--feature", "fiboa_jecam_36",
             "--width-m", "12", "--auto", "--json")  # fmt: skip
    rest = json.loads(_run(*field, "--flight", "rest-to-rest").stdout)
    out = _run(*field, "--flight", "stop-free", "--turn-margin-m", "15")
    assert out.returncode == 0, out.stderr
    free = json.loads(out.stdout)
    assert free["flight_style"] == "stop-free" and free["turn_margin_m"] == 15.0
    assert free["metrics"]["cruise_fraction"] == pytest.approx(1.0)
    assert rest["metrics"]["cruise_fraction"] < 0.95
    assert free["metrics"]["flight_time_s"] < rest["metrics"]["flight_time_s"]
    tight = _run(*field, "--flight", "stop-free")
    assert tight.returncode == 0, tight.stderr
    assert "flown slower than cruise" in tight.stderr
    assert json.loads(tight.stdout)["metrics"]["cruise_fraction"] < 1.0
