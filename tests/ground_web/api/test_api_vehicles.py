"""Vehicles, missions and commands end to end: REST + the scripted vehicle on /ws/vehicle."""

from __future__ import annotations

import asyncio
import csv
import io
import json
import math

import httpx
import pytest
from websockets.asyncio.client import connect

from ground_web.cruise_share import planned_cruise_fraction
from shared.messages import Command, Mission
from shared.trajectory import Limits
from tests.ground_web.api.conftest import VEHICLE_TOKEN, Ground, new_plan, upload_fence
from tests.support.scripted_daemon import DaemonScript, ScriptedDaemon


async def _plan_id(ground: Ground, width_m: float = 20.0) -> str:
    async with ground.async_client() as api:
        # The scripted daemon flies the polyline of the turning points: the rest-to-rest path.
        plan = await new_plan(ground, api, width_m, bearing_deg=0.0, flight_style="rest-to-rest")
        plan_id: str = plan["id"]
    return plan_id


def _daemon(ground: Ground, **script: object) -> ScriptedDaemon:
    return ScriptedDaemon(
        ground.ws_vehicle_url,
        "uav1",
        VEHICLE_TOKEN,
        DaemonScript(**script),  # type: ignore[arg-type]
    )


async def _vehicle(api: httpx.AsyncClient) -> dict[str, object]:
    response = await api.get("/api/vehicles/uav1")
    assert response.status_code == 200
    body: dict[str, object] = response.json()
    return body


async def _until(predicate: object, timeout_s: float = 15.0) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout_s
    while not await predicate():  # type: ignore[operator]
        assert loop.time() < deadline, "condition not reached in time"
        await asyncio.sleep(0.05)


async def test_vehicle_connects_and_reports(ground: Ground, api: httpx.AsyncClient) -> None:
    listed = (await api.get("/api/vehicles")).json()
    assert [v["id"] for v in listed] == ["uav1"] and listed[0]["connected"] is False
    async with _daemon(ground) as daemon:
        await daemon.wait_connected()

        async def reporting() -> bool:
            v = await _vehicle(api)
            return bool(v["connected"]) and v["telemetry"] is not None

        await _until(reporting)
        vehicle = await _vehicle(api)
        assert vehicle["telemetry"]["lat"] == pytest.approx(52.0)  # type: ignore[index]
        assert vehicle["mission"] is None and vehicle["flight_id"] is None
    assert (await api.get("/api/vehicles/uav9")).status_code == 404


async def test_full_flight(ground: Ground, api: httpx.AsyncClient) -> None:
    plan_id = await _plan_id(ground)
    plan = (await api.get(f"/api/plans/{plan_id}")).json()
    async with _daemon(ground, speed_m_s=400.0) as daemon:
        await daemon.wait_connected()
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        assert response.status_code == 200, response.text
        started = response.json()
        assert started["version"] == 1 and started["ack"]["result"] == "accepted"
        mission = daemon.mission
        assert mission is not None and mission.mission_id == started["mission_id"]
        assert [(p.lat, p.lon) for p in mission.turning_points] == [
            (p["lat"], p["lon"]) for p in plan["turning_points"]
        ]
        assert mission.fence is not None and len(mission.fence) >= 3
        flight_id = started["flight_id"]

        async def ended() -> bool:
            flight = (await api.get(f"/api/flights/{flight_id}")).json()
            return flight["ended_at"] is not None

        await _until(ended, timeout_s=60.0)
    flight = (await api.get(f"/api/flights/{flight_id}")).json()
    assert flight["end_reason"] == "mission.completed" and flight["vehicle_id"] == "uav1"
    assert [v["version"] for v in flight["versions"]] == [1]
    stats = flight["stats"]
    assert stats["samples"] >= 5
    assert stats["max_error_m"] <= DaemonScript().offset_amplitude_m + 1e-9
    # The scripted vehicle flies the plan exactly, up to its sideways offset.
    assert stats["max_path_deviation_m"] <= DaemonScript().offset_amplitude_m + 0.05
    assert stats["flown_length_m"] == pytest.approx(stats["planned_length_m"], rel=0.1)
    assert stats["rate_ha_h"] > 0
    coords = flight["flown_track"]["geometry"]["coordinates"]
    assert len(coords) == stats["samples"]
    assert flight["planned_path"]["features"]
    # The field flown, as the plan's fence.
    assert flight["fence"]["type"] == "Polygon"
    assert flight["fence"]["coordinates"][0][0] == flight["fence"]["coordinates"][0][-1]

    listed = (await api.get("/api/flights")).json()
    assert [f["id"] for f in listed] == [flight_id]
    text = (await api.get(f"/api/flights/{flight_id}/track.csv")).text
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == stats["samples"] and rows[0]["mission_version"] == "1"
    assert rows[0]["time_utc"].endswith("Z") and "T" in rows[0]["time_utc"]
    geo = (await api.get(f"/api/flights/{flight_id}/track.geojson")).json()
    assert geo["geometry"]["coordinates"] == coords
    # One file with everything: the fence, each version's planned path, the flown track.
    whole = await api.get(f"/api/flights/{flight_id}/flight.geojson")
    assert "attachment" in whole.headers["content-disposition"]
    collection = whole.json()
    assert collection["type"] == "FeatureCollection"
    assert collection["properties"]["flight_id"] == flight_id
    roles = [f["properties"].get("role") for f in collection["features"]]
    assert roles[0] == "fence" and roles[-1] == "flown" and set(roles[1:-1]) == {"planned"}
    assert collection["features"][-1]["geometry"]["coordinates"] == coords
    assert {f["properties"]["version"] for f in collection["features"][1:-1]} == {1}
    thin = (await api.get(f"/api/flights/{flight_id}/track.geojson?max_points=3")).json()
    kept = thin["geometry"]["coordinates"]
    assert len(kept) <= 3 and kept[0] == coords[0] and kept[-1] == coords[-1]
    thin_flight = (await api.get(f"/api/flights/{flight_id}?max_points=3")).json()
    assert thin_flight["stats"] == stats  # statistics always use every sample
    assert len(thin_flight["flown_track"]["geometry"]["coordinates"]) <= 3
    assert (await api.get(f"/api/flights/{flight_id}?max_points=1")).status_code == 422
    png = await api.get(f"/api/flights/{flight_id}/plot.png")
    assert png.headers["content-type"] == "image/png" and png.content[:4] == b"\x89PNG"
    for suffix in ("", "/track.csv", "/track.geojson", "/flight.geojson", "/plot.png"):
        assert (await api.get(f"/api/flights/f-nope{suffix}")).status_code == 404


async def test_offline_vehicle_gets_503_and_nothing_is_stored(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    plan_id = await _plan_id(ground)
    response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
    assert response.status_code == 503 and "offline" in response.json()["detail"]
    response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
    assert response.status_code == 503
    assert ground.store.count("missions") == 0 and ground.store.count("flights") == 0


async def test_refused_mission_is_409_with_the_reason(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    plan_id = await _plan_id(ground)
    async with _daemon(ground, refuse_missions="battery below 30 %") as daemon:
        await daemon.wait_connected()
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
    assert response.status_code == 409
    assert "battery below 30 %" in response.json()["detail"]
    assert (await _vehicle(api))["mission"] is None


async def test_lost_frames_are_redelivered(ground: Ground, api: httpx.AsyncClient) -> None:
    plan_id = await _plan_id(ground)
    async with _daemon(ground, ignore_missions=2) as daemon:
        await daemon.wait_connected()
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        assert response.status_code == 200, response.text
        copies = [m for m in daemon.received if isinstance(m, Mission)]
        # Two were ignored, the third acked (a fourth may cross that ack on the wire).
        assert len(copies) >= 3 and len({(m.mission_id, m.version) for m in copies}) == 1
        assert daemon.acks_sent >= 1


async def test_reconnect_reconciles_by_version(ground: Ground, api: httpx.AsyncClient) -> None:
    plan_id = await _plan_id(ground)
    async with _daemon(ground, speed_m_s=1.0) as daemon:
        await daemon.wait_connected()
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        assert response.status_code == 200
        started = response.json()
        received = len(daemon.received)
        # The vehicle holds the current version: a reconnect sends nothing again.
        await daemon.drop_link()
        await daemon.wait_connected()
        await asyncio.sleep(0.5)  # more than two resend intervals
        assert len(daemon.received) == received and daemon.welcomes == 2
        # The vehicle lost its mission (a restart without its state): an acknowledged mission
        # is never sent again; only a fresh request from the operator may make it fly.
        daemon.mission = None
        await daemon.drop_link()
        await daemon.wait_connected()
        await asyncio.sleep(0.5)
        assert len(daemon.received) == received and daemon.mission is None
        assert (await _vehicle(api))["mission"]["id"] == started["mission_id"]  # type: ignore[index]
        flight = (await api.get(f"/api/flights/{started['flight_id']}")).json()
        assert any(e["code"] == "mission_not_resent" for e in flight["events"]), flight["events"]


async def test_change_in_flight_replans_from_the_vehicle_position(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    plan_id = await _plan_id(ground)
    async with _daemon(ground, speed_m_s=20.0) as daemon:
        await daemon.wait_connected()
        started = (await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})).json()
        await daemon.wait_for(lambda: daemon._s_m > 50.0)
        # Hover in place, so that "the vehicle's position" is one well-defined point.
        daemon.script.speed_m_s = 0.0
        await asyncio.sleep(0.3)
        hovering_at = daemon.position
        response = await api.put(
            "/api/vehicles/uav1/mission", json={"width_m": 12.0, "bearing_deg": 90.0}
        )
        assert response.status_code == 200, response.text
        changed = response.json()
        assert changed["mission_id"] == started["mission_id"] and changed["version"] == 2
        assert changed["flight_id"] == started["flight_id"]
        new_plan = (await api.get(f"/api/plans/{changed['plan_id']}")).json()
        assert new_plan["params"]["width_m"] == 12.0 and new_plan["params"]["bearing_deg"] == 90.0
        start = new_plan["params"]["start"]
        # The start is the position the vehicle reported.
        assert math.dist((start["lat"], start["lon"]), hovering_at) < 1e-9
        assert daemon.mission is not None and daemon.mission.version == 2
        vehicle = await _vehicle(api)
        assert vehicle["mission"]["version"] == 2  # type: ignore[index]

        # A stored plan can replace it as well, as version 3.
        response = await api.put("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        assert response.status_code == 200 and response.json()["version"] == 3

        for body, status in [
            ({}, 422),
            ({"plan_id": plan_id, "width_m": 5.0}, 422),
            ({"width_m": -1}, 422),
            ({"plan_id": "plan-nope"}, 422),
        ]:
            response = await api.put("/api/vehicles/uav1/mission", json=body)
            assert response.status_code == status, (body, response.text)
        assert (await _vehicle(api))["mission"]["version"] == 3  # type: ignore[index]


async def test_a_change_in_flight_plans_only_what_is_left_and_keeps_the_direction(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    fence = await asyncio.to_thread(upload_fence, ground.client())
    created = await api.post("/api/plans", json={"fence_id": fence["id"], "width_m": 20.0})
    assert created.status_code == 201, created.text
    first = created.json()  # direction chosen automatically
    line_m = first["metrics"]["line_length_m"]
    async with _daemon(ground, speed_m_s=300.0) as daemon:
        await daemon.wait_connected()
        started = await api.post("/api/vehicles/uav1/mission", json={"plan_id": first["id"]})
        assert started.status_code == 200, started.text
        route = daemon._route
        assert route is not None
        # About 40 % of the path flown (the flown share of the lines is what counts).
        await daemon.wait_for(lambda: daemon._s_m > 0.4 * route.length_m, timeout_s=30.0)
        daemon.script.speed_m_s = 0.0
        await asyncio.sleep(0.3)
        changed = await api.put("/api/vehicles/uav1/mission", json={"width_m": 15.0})
        assert changed.status_code == 200, changed.text
        rest = (await api.get(f"/api/plans/{changed.json()['plan_id']}")).json()
    # Only the width changed: the lines keep the direction they were flown in.
    assert rest["params"]["bearing_deg"] == first["direction_bearing_deg"]
    assert rest["direction_bearing_deg"] == first["direction_bearing_deg"]
    assert "covered" not in rest["params"]  # the flown runs stay in the store
    assert rest["covered"]["type"] in ("Polygon", "MultiPolygon")
    assert any(w.startswith("planned what is left") for w in rest["warnings"])
    fresh = await api.post(
        "/api/plans",
        json={
            "fence_id": fence["id"],
            "width_m": 15.0,
            "bearing_deg": first["direction_bearing_deg"],
        },
    )
    fresh_line_m = fresh.json()["metrics"]["line_length_m"]
    # What is left is the unflown part of the field, not the whole field again.
    assert rest["metrics"]["line_length_m"] < 0.8 * fresh_line_m
    assert rest["metrics"]["coverage_fraction"] >= 0.97
    assert line_m > 0


async def test_the_flight_record_says_how_much_of_the_field_was_covered(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    fence = await asyncio.to_thread(upload_fence, ground.client())
    # Rest to rest: the scripted daemon flies the turning points' polyline.
    body = {"fence_id": fence["id"], "width_m": 20.0, "flight_style": "rest-to-rest"}
    plan = (await api.post("/api/plans", json=body)).json()
    async with _daemon(ground, speed_m_s=150.0) as daemon:
        await daemon.wait_connected()
        started = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan["id"]})
        flight_id = started.json()["flight_id"]
        route = daemon._route
        assert route is not None
        await daemon.wait_for(lambda: daemon._s_m > 0.5 * route.length_m, timeout_s=30.0)
        daemon.script.speed_m_s = 0.0
        await asyncio.sleep(0.5)  # the station stores telemetry in batches
        half = (await api.get(f"/api/flights/{flight_id}")).json()["stats"]["covered_fraction"]
        daemon.script.speed_m_s = 150.0

        async def ended() -> bool:
            flight = (await api.get(f"/api/flights/{flight_id}")).json()
            return flight["ended_at"] is not None

        await _until(ended, timeout_s=30.0)
    stats = (await api.get(f"/api/flights/{flight_id}")).json()["stats"]
    whole = stats["covered_fraction"]
    # Swept along the lines at the plan's width, against the planner's own figure.
    assert 0.2 < half < 0.8
    assert whole == pytest.approx(plan["metrics"]["coverage_fraction"], abs=0.03)
    # The share of the lines at cruise speed: planned rest-to-rest at the plan's limits, and
    # flown: none, as the scripted vehicle flies far faster than cruise.
    lines_m = [s["length_m"] for s in plan["segments"] if s["kind"] == "line"]
    assert stats["cruise_fraction_planned"] == pytest.approx(
        planned_cruise_fraction(lines_m, Limits(8.0, 3.0))
    )
    assert stats["cruise_fraction_flown"] == 0.0


async def test_change_without_a_flight_is_409(ground: Ground, api: httpx.AsyncClient) -> None:
    async with _daemon(ground) as daemon:
        await daemon.wait_connected()
        response = await api.put("/api/vehicles/uav1/mission", json={"width_m": 5.0})
    assert response.status_code == 409 and "POST" in response.json()["detail"]


async def test_commands(ground: Ground, api: httpx.AsyncClient) -> None:
    plan_id = await _plan_id(ground)
    async with _daemon(ground, speed_m_s=5.0) as daemon:
        await daemon.wait_connected()
        await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        response = await api.post("/api/vehicles/uav1/commands", json={"kind": "pause"})
        assert response.status_code == 200, response.text
        assert response.json()["ack"]["result"] == "accepted"
        assert daemon.phase == "paused"
        command = daemon.received[-1]
        assert isinstance(command, Command) and command.command_id == response.json()["command_id"]
        response = await api.post(
            "/api/vehicles/uav1/commands",
            json={"kind": "change_limits", "v_max_m_s": 4.0, "a_max_m_s2": 1.0},
        )
        assert response.status_code == 200
        for body in (
            {"kind": "fly"},
            {"kind": "pause", "v_max_m_s": 3.0},
            {"kind": "change_limits"},
        ):
            response = await api.post("/api/vehicles/uav1/commands", json=body)
            assert response.status_code == 422 and isinstance(response.json()["detail"], str)
        response = await api.post("/api/vehicles/uav9/commands", json={"kind": "pause"})
        assert response.status_code == 404

        daemon.script.refuse_commands = "not flying a mission"
        response = await api.post("/api/vehicles/uav1/commands", json={"kind": "resume"})
        assert response.status_code == 409 and "not flying a mission" in response.json()["detail"]


async def test_unanswered_command_is_504(tmp_path: object) -> None:
    from tests.ground_web.api.conftest import make_settings

    g = Ground(tmp_path, make_settings(tmp_path, ack_timeout_s=0.5))  # type: ignore[arg-type]
    await asyncio.to_thread(g.start)
    try:
        async with _daemon(g, ignore_commands=True) as daemon, g.async_client() as client:
            await daemon.wait_connected()
            response = await client.post("/api/vehicles/uav1/commands", json={"kind": "land"})
        assert response.status_code == 504 and "0.5 s" in response.json()["detail"]
    finally:
        await asyncio.to_thread(g.stop)


async def test_register_vehicle_token_shown_once(ground: Ground, api: httpx.AsyncClient) -> None:
    response = await api.post("/api/vehicles", json={"id": "uav2"})
    assert response.status_code == 201
    token = response.json()["token"]
    assert len(token) >= 16
    assert (await api.post("/api/vehicles", json={"id": "uav2"})).status_code == 409
    assert (await api.post("/api/vehicles", json={"id": "bad id!"})).status_code == 422
    daemon = ScriptedDaemon(ground.ws_vehicle_url, "uav2", token)
    async with daemon:
        await daemon.wait_connected()
    assert token not in json.dumps((await api.get("/api/vehicles")).json())


async def test_wrong_vehicle_token_is_closed_with_4401(ground: Ground) -> None:
    daemon = ScriptedDaemon(ground.ws_vehicle_url, "uav1", "wrong-token-0123456789")
    async with daemon:
        await daemon.wait_for(lambda: len(daemon.close_codes) >= 1)
    assert daemon.close_codes[0] == 4401 and daemon.welcomes == 0
    async with connect(ground.ws_vehicle_url, proxy=None) as ws:
        await ws.send("not a hello")
        reply = json.loads(await ws.recv())
        assert reply["body"]["type"] == "error" and "JSON" in reply["body"]["error"]
        await ws.wait_closed()
        assert ws.close_code == 4401


async def test_bad_mission_starts_say_why_and_store_nothing(
    ground: Ground, api: httpx.AsyncClient
) -> None:
    plan_id = await _plan_id(ground)
    # The fence may go: a plan keeps its own copy and can still be flown.
    plan = (await api.get(f"/api/plans/{plan_id}")).json()
    assert (await api.delete(f"/api/fences/{plan['fence_id']}")).status_code == 204
    async with _daemon(ground) as daemon:
        await daemon.wait_connected()
        cases = [
            ("uav1", {"plan_id": "plan-nope"}, 422, "plan-nope"),
            ("uav1", {}, 422, "plan_id"),
            ("uav1", {"plan_id": plan_id, "tracker": "pid"}, 422, "tracker"),
            ("uav1", {"plan_id": plan_id, "end_behaviour": "crash"}, 422, "end_behaviour"),
            ("uav1", {"plan_id": plan_id, "start_behaviour": 1}, 422, "start_behaviour"),
            ("uav1", {"plan_id": plan_id, "fence_margin_m": -1}, 422, "fence_margin_m"),
            ("uav9", {"plan_id": plan_id}, 404, "uav9"),
        ]
        for vehicle_id, body, status, fragment in cases:
            response = await api.post(f"/api/vehicles/{vehicle_id}/mission", json=body)
            assert response.status_code == status, (body, response.text)
            assert fragment in response.json()["detail"]
        assert not daemon.received
        assert ground.store.count("missions") == 0 and ground.store.count("flights") == 0
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": plan_id})
        assert response.status_code == 200, response.text


async def test_silent_connection_is_closed_after_the_hello_timeout(tmp_path: object) -> None:
    from tests.ground_web.api.conftest import make_settings

    g = Ground(tmp_path, make_settings(tmp_path, hello_timeout_s=0.3))  # type: ignore[arg-type]
    await asyncio.to_thread(g.start)
    try:
        async with connect(g.ws_vehicle_url, proxy=None) as ws:
            await asyncio.wait_for(ws.wait_closed(), 10)
            assert ws.close_code == 4401 and "hello" in (ws.close_reason or "")
    finally:
        await asyncio.to_thread(g.stop)


async def test_a_plan_above_the_ceiling_is_not_sent(ground: Ground, api: httpx.AsyncClient) -> None:
    """A plan stored before the ceiling was lowered: the mission is refused with a 422."""
    import dataclasses

    plan_id = await _plan_id(ground)
    record = ground.store.get_plan(plan_id)
    assert record is not None
    high = dataclasses.replace(record, id="plan-high", params={**record.params, "altitude_m": 300})
    ground.store.add_plan(high)
    async with _daemon(ground) as daemon:
        await daemon.wait_connected()
        response = await api.post("/api/vehicles/uav1/mission", json={"plan_id": "plan-high"})
        assert response.status_code == 422, response.text
        assert response.json()["detail"] == (
            "plan 'plan-high' altitude_m: 300 m is above the station's ceiling of 120 m above"
            " home (FIELD_GROUND_CEILING_M)"
        )
        assert not daemon.received and ground.store.count("missions") == 0
