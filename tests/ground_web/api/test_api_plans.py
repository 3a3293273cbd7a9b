"""``/api/plans`` and the exports over a real socket."""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET

import pytest

from tests.ground_web.api.conftest import Ground, upload_fence


def _plan(ground: Ground, **params: object) -> dict[str, object]:
    client = ground.client()
    fence = upload_fence(client)
    body = {"fence_id": fence["id"], "width_m": 6.0, **params}
    response = client.post("/api/plans", json=body)
    assert response.status_code == 201, response.text
    plan: dict[str, object] = response.json()
    return plan


def test_plan_has_turning_points_path_metrics_and_fence(ground: Ground) -> None:
    plan = _plan(ground, bearing_deg=30.0, v_max_m_s=8.0, a_max_m_s2=3.0, altitude_m=25.0)
    points = plan["turning_points"]
    segments = plan["segments"]
    assert isinstance(points, list) and isinstance(segments, list)
    assert len(points) >= 2 and len(segments) == len(points) - 1
    assert {s["kind"] for s in segments} <= {"line", "connection"}
    metrics = plan["metrics"]
    assert isinstance(metrics, dict)
    assert metrics["lines"] >= 1 and metrics["flight_time_s"] > 0 and metrics["rate_ha_h"] > 0
    assert plan["params"]["altitude_m"] == 25.0  # type: ignore[index]
    assert plan["path"]["type"] == "FeatureCollection"  # type: ignore[index]
    assert plan["fence"]["type"] == "Feature"  # type: ignore[index]
    # Lines run along the requested bearing (or its reverse).
    bearing = float(plan["direction_bearing_deg"])  # type: ignore[arg-type]
    assert min(abs(bearing - 30.0) % 180.0, 180.0 - abs(bearing - 30.0) % 180.0) < 1e-6
    again = ground.client().get(f"/api/plans/{plan['id']}")
    assert again.json() == plan


def test_auto_direction_and_start(ground: Ground) -> None:
    plan = _plan(ground, bearing_deg="auto", start={"lat": 51.98, "lon": 4.37})
    assert math.isfinite(float(plan["direction_bearing_deg"]))  # type: ignore[arg-type]
    assert plan["params"]["start"] == {"lat": 51.98, "lon": 4.37}  # type: ignore[index]


def test_a_start_far_from_the_field_is_a_warning_of_the_plan(ground: Ground) -> None:
    # A start given in the wrong hemisphere is named; one on the field is not.
    far = _plan(ground, bearing_deg=0.0, start={"lat": -33.9, "lon": 18.4})
    (warning,) = [w for w in far["warnings"] if "from the field" in w]  # type: ignore[union-attr]
    assert re.match(r"^the start is \d{4,5} km from the field: ", warning), warning
    on_field = far["turning_points"][0]  # type: ignore[index]
    near = _plan(ground, bearing_deg=0.0, start={"lat": on_field["lat"], "lon": on_field["lon"]})
    assert not [w for w in near["warnings"] if "from the field" in w]  # type: ignore[union-attr]


def test_exports(ground: Ground) -> None:
    plan = _plan(ground, altitude_m=30.0, v_max_m_s=6.0)
    client = ground.client()
    n = len(plan["turning_points"])  # type: ignore[arg-type]

    geo = client.get(f"/api/plans/{plan['id']}/export.geojson")
    assert geo.status_code == 200 and "attachment" in geo.headers["content-disposition"]
    features = geo.json()["features"]
    assert sum(f["properties"]["role"] == "turning_point" for f in features) == n

    kml = client.get(f"/api/plans/{plan['id']}/export.kml")
    root = ET.fromstring(kml.content)
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    coords = root.find(".//k:LineString/k:coordinates", ns)
    assert coords is not None and coords.text is not None
    assert len(coords.text.split()) == n
    assert coords.text.split()[0].endswith(",30.0")

    qgc = client.get(f"/api/plans/{plan['id']}/export.plan").json()
    assert qgc["fileType"] == "Plan" and qgc["mission"]["firmwareType"] == 12
    waypoints = [i for i in qgc["mission"]["items"] if i["command"] == 16]
    assert len(waypoints) == n
    first = plan["turning_points"][0]  # type: ignore[index]
    assert waypoints[0]["params"][4:] == [first["lat"], first["lon"], 30.0]
    assert qgc["geoFence"]["polygons"][0]["inclusion"] is True


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        ({"width_m": 0}, "width_m"),
        ({"width_m": -3}, "width_m"),
        ({"width_m": "wide"}, "width_m"),
        ({"bearing_deg": "north"}, "bearing_deg"),
        ({"v_max_m_s": 0}, "v_max_m_s"),
        ({"a_max_m_s2": 500}, "a_max_m_s2"),
        ({"altitude_m": -1}, "altitude_m"),
        ({"altitude_m": 999}, "altitude_m: 999 m is above the station's ceiling of 120 m"),
        ({"mode": "fast"}, "mode"),
        ({"start": {"lat": 95, "lon": 0}}, "lat"),
        ({"fence_id": "fence-nope"}, "fence-nope"),
        ({"colour": "red"}, "colour"),
        ({"margin_m": 400}, "cannot plan"),
        ({"vehicle_id": "uav9"}, "uav9"),
    ],
)
def test_bad_plan_requests_say_why_and_store_nothing(
    ground: Ground, change: dict[str, object], fragment: str
) -> None:
    client = ground.client()
    fence = upload_fence(client)
    body = {"fence_id": fence["id"], "width_m": 6.0, **change}
    response = client.post("/api/plans", json=body)
    assert response.status_code == 422, response.text
    assert fragment in response.json()["detail"]
    assert ground.store.count("plans") == 0


def test_missing_plan_and_bad_json(ground: Ground) -> None:
    client = ground.client()
    for suffix in ("", "/export.geojson", "/export.kml", "/export.plan"):
        response = client.get(f"/api/plans/plan-nope{suffix}")
        assert response.status_code == 404 and "plan-nope" in response.json()["detail"]
    response = client.post("/api/plans", content=b"{", headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert isinstance(response.json()["detail"], str)
    json.dumps(response.json())


def test_plans_are_listed_newest_first_without_their_paths(ground: Ground) -> None:
    client = ground.client()
    assert client.get("/api/plans").json() == []
    first = _plan(ground, altitude_m=20.0)
    second = _plan(ground, altitude_m=25.0)
    listed = client.get("/api/plans", params={"limit": 1}).json()
    assert [p["id"] for p in listed] == [second["id"]]
    assert listed[0]["params"]["altitude_m"] == 25.0
    assert listed[0]["metrics"] == second["metrics"] and "turning_points" not in listed[0]
    assert [p["id"] for p in client.get("/api/plans").json()] == [second["id"], first["id"]]
    refused = client.get("/api/plans", params={"limit": 0})
    assert refused.status_code == 422 and "limit" in refused.text
    unknown = client.get("/api/plans", params={"newest": "yes"})
    assert unknown.status_code == 422 and "newest" in unknown.text


def test_a_stop_free_plan_has_its_time_cruise_share_and_turn_margin(ground: Ground) -> None:
    rest = _plan(ground, bearing_deg=0.0, flight_style="rest-to-rest")
    free = _plan(ground, bearing_deg=0.0, flight_style="stop-free", turn_margin_m=40.0)
    assert free["turning_points"] == rest["turning_points"]
    assert free["flight_style"] == "stop-free" and free["turn_margin_m"] == 40.0
    assert free["params"]["flight_style"] == "stop-free"  # type: ignore[index]
    m_free, m_rest = free["metrics"], rest["metrics"]
    assert isinstance(m_free, dict) and isinstance(m_rest, dict)
    assert m_free["cruise_fraction"] == pytest.approx(1.0)
    assert m_rest["cruise_fraction"] < m_free["cruise_fraction"]
    assert rest["flight_style"] == "rest-to-rest" and m_free["flight_time_s"] > 0


def test_a_stop_free_plan_without_a_margin_slows_its_turns_and_says_so(ground: Ground) -> None:
    plan = _plan(ground, bearing_deg=0.0, flight_style="stop-free")
    metrics = plan["metrics"]
    assert isinstance(metrics, dict) and metrics["cruise_fraction"] < 1.0
    speeds = plan["point_speeds_m_s"]
    assert isinstance(speeds, list) and len(speeds) == len(plan["turning_points"])  # type: ignore[arg-type]
    warnings = plan["warnings"]
    assert isinstance(warnings, list) and any("slower than cruise" in w for w in warnings)
