"""``/api/cameras`` over a real socket: presets, the operator's cameras across a restart,
survey figures, and bad input that changes nothing."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np
import pytest

from ground_web.camera_speed import INTERVAL_MARGIN
from shared.camera import PRESETS, survey
from shared.trajectory import Limits, rest_to_rest_profile
from tests.ground_web.api.conftest import Ground, upload_fence

MINE = {
    "sensor_width_mm": 13.2, "sensor_height_mm": 8.8, "image_width_px": 5472,
    "image_height_px": 3648, "focal_length_mm": 10.0, "min_trigger_interval_s": 1.5,
}  # fmt: skip


def test_presets_are_listed_and_cannot_be_changed(ground: Ground) -> None:
    client = ground.client()
    listed = client.get("/api/cameras").json()
    assert {c["name"] for c in listed if c["preset"]} == set(PRESETS)
    name = "dji-mavic-3e"
    assert client.put(f"/api/cameras/{name}", json=MINE).status_code == 409
    assert client.delete(f"/api/cameras/{name}").status_code == 409
    assert client.get("/api/cameras").json() == listed


def test_an_own_camera_is_stored_kept_over_a_restart_and_removed(ground: Ground) -> None:
    client = ground.client()
    stored = client.put("/api/cameras/field-cam", json=MINE)
    assert stored.status_code == 200, stored.text
    assert stored.json() == {
        **MINE, "name": "field-cam", "orientation": "landscape", "exposure_s": None,
        "preset": False,
    }  # fmt: skip
    ground.restart()
    client = ground.client()
    mine = [c for c in client.get("/api/cameras").json() if not c["preset"]]
    assert mine == [stored.json()]
    # What the list shows can be sent back as it is.
    again = client.put("/api/cameras/field-cam", json={**mine[0], "focal_length_mm": 12.0})
    assert again.status_code == 200 and again.json()["focal_length_mm"] == 12.0
    assert client.delete("/api/cameras/field-cam").status_code == 204
    assert client.delete("/api/cameras/field-cam").status_code == 404
    assert ground.store.count("cameras") == 0


@pytest.mark.parametrize(
    ("name", "body", "status", "expect"),
    [
        ("Bad Name", MINE, 422, "lower-case letters"),
        ("cam", {**MINE, "focal_length_mm": 0}, 422, "focal_length_mm must be a finite number > 0"),
        ("cam", {**MINE, "image_width_px": 10.5}, 422, "image_width_px must be a whole number"),
        ("cam", {**MINE, "zoom": 3}, 422, "unknown keys ['zoom']"),
        ("cam", {k: v for k, v in MINE.items() if k != "focal_length_mm"}, 422,
         "focal_length_mm is missing"),
        ("cam", {**MINE, "name": "other"}, 422, "the body names camera 'other'"),
        ("cam", {**MINE, "orientation": "sideways"}, 422, "landscape or portrait"),
        ("cam", [1, 2], 422, "expected a JSON object"),
    ],
)  # fmt: skip
def test_bad_cameras_say_what_is_wrong_and_store_nothing(
    ground: Ground, name: str, body: object, status: int, expect: str
) -> None:
    client = ground.client()
    response = client.put(f"/api/cameras/{name}", json=body)
    assert response.status_code == status, response.text
    assert expect in response.json()["detail"]
    assert ground.store.count("cameras") == 0


def test_survey_figures_match_the_model(ground: Ground) -> None:
    client = ground.client()
    got = client.get(
        "/api/cameras/dji-phantom-4-rtk/survey",
        params={"altitude_m": 80, "front_overlap": 0.8, "side_overlap": 0.7},
    ).json()
    want = survey(PRESETS["dji-phantom-4-rtk"], 80.0, 0.8, 0.7)
    assert got["gsd_cm"] == pytest.approx(100 * want.gsd_m)
    assert got["line_spacing_m"] == pytest.approx(want.line_spacing_m)
    assert got["trigger_distance_m"] == pytest.approx(want.trigger_distance_m)
    assert got["v_max_m_s"] == pytest.approx(want.v_max_m_s)  # the 2 s trigger interval
    by_gsd = client.get("/api/cameras/dji-phantom-4-rtk/survey", params={"gsd_cm": 2}).json()
    assert by_gsd["altitude_m"] == pytest.approx(73.0, abs=0.05)


@pytest.mark.parametrize(
    ("params", "status", "expect"),
    [
        ({}, 422, "needs the height to fly at or the ground resolution"),
        ({"altitude_m": 50, "gsd_cm": 2}, 422, "not both"),
        ({"altitude_m": 50, "side_overlap": 1}, 422, "side_overlap"),
    ],
)
def test_bad_survey_requests(
    ground: Ground, params: dict[str, float], status: int, expect: str
) -> None:
    response = ground.client().get("/api/cameras/dji-mavic-3e/survey", params=params)
    assert response.status_code == status
    assert expect in str(response.json()["detail"])
    missing = ground.client().get("/api/cameras/nope/survey", params={"altitude_m": 50})
    assert missing.status_code == 404 and "no camera with id 'nope'" in missing.json()["detail"]


def _fence_id(ground: Ground) -> str:
    return str(upload_fence(ground.client())["id"])


def _photo_gaps_s(plan: dict[str, Any], limits: Limits) -> list[float]:
    """The time between consecutive photos of each line, from the profile sampled densely."""
    gaps: list[float] = []
    points = plan["camera"]["trigger_points"]
    for segment in sorted({p["segment"] for p in points}):
        profile = rest_to_rest_profile(plan["segments"][segment]["length_m"], limits)
        t_s = np.linspace(0.0, profile.duration_s, 20001)
        along_m = np.array([profile.sample(t)[0] for t in t_s])
        photo_m = [p["along_m"] for p in points if p["segment"] == segment]
        gaps += np.diff(np.interp(photo_m, along_m, t_s)).tolist()
    return gaps


def test_a_plan_made_with_a_camera(ground: Ground) -> None:
    client = ground.client()
    assert client.put("/api/cameras/field-cam", json=MINE).status_code == 200
    camera = {"name": "field-cam", "gsd_cm": 1.2, "front_overlap": 0.8, "side_overlap": 0.7}
    response = client.post(
        "/api/plans",
        json={"fence_id": _fence_id(ground), "camera": camera, "v_max_m_s": 12.0},
    )
    assert response.status_code == 201, response.text
    plan = response.json()
    want = survey(dataclasses.replace(PRESETS["dji-phantom-4-rtk"], focal_length_mm=10.0,
                                      min_trigger_interval_s=1.5),
                  plan["params"]["altitude_m"], 0.8, 0.7)  # fmt: skip
    photos = plan["camera"]
    assert photos["gsd_cm"] == pytest.approx(1.2)
    assert plan["params"]["width_m"] == pytest.approx(want.line_spacing_m)
    assert plan["spacing_m"] <= want.line_spacing_m + 1e-9
    assert photos["trigger_distance_m"] == pytest.approx(want.trigger_distance_m)
    assert photos["trigger_count"] == len(photos["trigger_points"]) > 0
    assert photos["footprint_coverage"] >= 0.995
    # One photo per 1.5 s at the most: the speed is capped below the 12 m/s asked for, and
    # lowered again where the evenly spaced photos are closer than the trigger distance.
    v_m_s = plan["params"]["v_max_m_s"]
    assert v_m_s == photos["flight_v_max_m_s"] <= want.trigger_distance_m / 1.5
    assert any("speed capped" in w for w in plan["warnings"])
    gaps_s = _photo_gaps_s(plan, Limits(v_m_s, plan["params"]["a_max_m_s2"]))
    assert min(gaps_s) >= 1.5 * (1 + INTERVAL_MARGIN) - 1e-3
    # The camera is stored whole with the plan: removing it keeps the plan flyable.
    assert client.delete("/api/cameras/field-cam").status_code == 204
    assert client.get(f"/api/plans/{plan['id']}").json()["camera"] == photos
    qgc = client.get(f"/api/plans/{plan['id']}/export.plan")
    assert qgc.status_code == 200
    starts = [i for i in qgc.json()["mission"]["items"] if i["command"] == 206 and i["params"][0]]
    assert len(starts) == [s["kind"] for s in plan["segments"]].count("line")


@pytest.mark.parametrize(
    ("extra", "expect"),
    [
        ({"width_m": 5.0, "camera": {"name": "dji-mavic-3e", "gsd_cm": 1.0}}, "one of them"),
        ({}, "give width_m or a camera"),
        ({"camera": {"name": "dji-mavic-3e", "gsd_cm": 1.0}, "altitude_m": 30.0},
         "its altitude_m or gsd_cm sets the height"),
        ({"camera": {"name": "dji-mavic-3e"}}, "altitude_m or its gsd_cm"),
        ({"camera": {"name": "no-such-cam", "altitude_m": 30.0}}, "no camera named 'no-such-cam'"),
        ({"camera": {"name": "dji-mavic-3e", "altitude_m": 300.0}}, "altitude_m"),
    ],
)  # fmt: skip
def test_bad_camera_plans_say_why_and_store_nothing(
    ground: Ground, extra: dict[str, object], expect: str
) -> None:
    client = ground.client()
    response = client.post("/api/plans", json={"fence_id": _fence_id(ground), **extra})
    assert response.status_code == 422, response.text
    assert expect in json.dumps(response.json()["detail"])
    assert ground.store.count("plans") == 0
