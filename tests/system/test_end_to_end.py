"""The whole chain as separate processes over loopback: browser-less operator -> ground station ->
websocket link -> onboard daemon -> MAVSDK -> simulated PX4, on a real field, in wind.

The operator's side is the REST API over a real socket; the measurements come from the
simulator's ground-truth log, not from what the vehicle reports about itself.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import pytest

from ground_web.demo_stack import (
    Stack,
    arrival_s,
    flown_length_m,
    home_beside,
    path_deviation_m,
    planned_length_m,
    truth_between,
    truth_coverage,
    truth_now_s,
)
from ground_web.fences import Fence
from ground_web.track_coverage import read_truth_log, tracks_coverage_fraction
from tests.support.fields import one_field
from tests.support.stack import inspection_stack

pytestmark = [pytest.mark.system, pytest.mark.timeout(600)]

# A 0.36 ha real field (ISOXML export of a farm terminal, Austria): small enough to fly in CI.
FIELD_FILE, FIELD_NAME = "isoxml_py.geojson", "isoxml_blt"
WIDTH_M, NEW_WIDTH_M, ALTITUDE_M = 8.0, 7.0, 12.0
# The restart changes no plan: the field at 12 m (352 m of lines) is flight enough for the station
# to go away, come back and see the mission to its end.
RESTART_WIDTH_M = 12.0
# Path deviation on ground truth in Beaufort 3: the daemon's targets for that wind.
MEAN_DEVIATION_M, MAX_DEVIATION_M = 0.10, 0.25


def _telemetry(stack: Stack) -> dict[str, Any]:
    view = stack.request("GET", f"/api/vehicles/{stack.config.vehicle_id}")
    return dict(view.get("telemetry") or {})


def _event_codes(stack: Stack, flight_id: str) -> list[str]:
    flight = stack.request("GET", f"/api/flights/{flight_id}")
    return [str(e.get("code")) for e in flight.get("events", [])]


def _start(tmp_path: Path) -> tuple[Stack, Path, Fence]:
    field_path, fence = one_field(tmp_path, FIELD_FILE, FIELD_NAME)
    return inspection_stack(tmp_path, seed=11), field_path, fence


def _plan(stack: Stack, field_path: Path, width_m: float = WIDTH_M) -> dict[str, Any]:
    fence_json = stack.upload_fence(field_path, None)
    stack.wait_vehicle()
    plan: dict[str, Any] = stack.request(
        "POST",
        "/api/plans",
        json={
            "fence_id": fence_json["id"],
            "width_m": width_m,
            "bearing_deg": "auto",
            "v_max_m_s": 5.0,
            "a_max_m_s2": 3.0,
            "altitude_m": ALTITUDE_M,
            "vehicle_id": stack.config.vehicle_id,
        },
    )
    return plan


def _send(stack: Stack, plan: dict[str, Any]) -> str:
    started = stack.send_mission(plan["id"])
    assert started["version"] == 1
    return str(started["flight_id"])


def _finished_flight(stack: Stack, flight_id: str, timeout_s: float) -> dict[str, Any]:
    def ended() -> dict[str, Any] | None:
        flight: dict[str, Any] = stack.request("GET", f"/api/flights/{flight_id}")
        return flight if flight.get("ended_at") is not None else None

    flight: dict[str, Any] = stack.wait_for("the flight to end", ended, timeout_s)
    return flight


def _home_off_the_box(fence: Fence, offset_m: float = 15.0) -> tuple[float, float]:
    """A take-off point ``offset_m`` south-west of the field's bounding box: on this field about
    80 m from the first turning point.

    The drag fit this test expects needs 250 ticks of settled, steady cruise; the rest after the
    change is short lines with little cruise, and how much of the lines before it counts varies
    with the gusts, so without that transit's cruise the fit fell short in one run of three.
    """
    min_e, min_n, _, _ = fence.polygon_enu().bounds
    point = fence.frame().point_from_enu(min_e - offset_m, min_n - offset_m)
    return point.lat_deg, point.lon_deg


def test_real_field_with_a_mid_flight_change(tmp_path: Path) -> None:
    """Width and direction changed at 40 % of the path: only what is left is flown."""
    stack, field_path, fence = _start(tmp_path)
    with stack.running(_home_off_the_box(fence)):
        plan = _plan(stack, field_path)
        flight_id = _send(stack, plan)
        stack.wait_for("coverage", lambda: _telemetry(stack).get("phase") == "coverage", 120)
        t_v1_s = truth_now_s(stack.truth_log)
        stack.wait_for(
            "40 % of the path",
            lambda: _telemetry(stack).get("progress_fraction", 0.0) >= 0.4,
            180,
        )
        t_change_s = truth_now_s(stack.truth_log)
        new_bearing_deg = (plan["direction_bearing_deg"] + 90.0) % 180.0
        # What a fresh plan with the new parameters would fly over the whole field.
        fresh = stack.request(
            "POST",
            "/api/plans",
            json={"fence_id": plan["fence_id"], "width_m": NEW_WIDTH_M,
                  "bearing_deg": new_bearing_deg, "v_max_m_s": 5.0, "a_max_m_s2": 3.0},
        )  # fmt: skip
        changed = stack.request(
            "PUT",
            f"/api/vehicles/{stack.config.vehicle_id}/mission",
            json={"width_m": NEW_WIDTH_M, "bearing_deg": new_bearing_deg},
        )
        assert changed["version"] == 2
        rest = stack.request("GET", f"/api/plans/{changed['plan_id']}")
        # Version 2 starts with a transit from wherever the switch caught the vehicle; its
        # coverage begins with the second "phase.coverage" event of the flight.
        stack.wait_for(
            "coverage of version 2",
            lambda: _event_codes(stack, flight_id).count("phase.coverage") >= 2,
            120,
        )
        t_v2_s = truth_now_s(stack.truth_log)
        flight = _finished_flight(stack, flight_id, 300)

    codes = [e.get("code") for e in flight["events"]]
    assert "mission.completed" in codes, codes
    assert "watchdog.hold" not in codes
    assert "tracker.drag_fit" in codes, codes  # the calibration figure reaches the operator
    versions = flight["versions"]
    assert [v["version"] for v in versions] == [1, 2]
    assert all(v.get("ack_result") == "accepted" for v in versions), versions
    assert flight["flown_track"]["geometry"]["coordinates"], "no stored track"

    truth = read_truth_log(stack.truth_log)
    before = truth_between(truth, 0.0, t_change_s)
    # Each version's track swept at the width it flew.
    coverage = tracks_coverage_fraction(
        fence,
        [(before, WIDTH_M), (truth_between(truth, t_change_s), NEW_WIDTH_M)],
        0.8 * ALTITUDE_M,
    )
    # Fig. 7's error: the true track against the path of the version being flown (the plan
    # views: a stop-free plan's whole trajectory, run-up and run-out included).
    dev_v1 = path_deviation_m(fence, truth, plan, ALTITUDE_M, (t_v1_s + 0.5, t_change_s - 0.5))
    assert plan_of_version(flight, 2)["turning_points"], "no stored planned path of version 2"
    # Version 2's coverage from its first line's start: the daemon says "coverage" when the
    # reference comes to rest where the run-up starts, a moment before the vehicle does.
    t_v2_s = arrival_s(fence, truth, rest["turning_points"][0], t_v2_s - 1.0, t_v2_s + 10.0)
    t_end_s = arrival_s(fence, truth, rest["turning_points"][-1], t_v2_s)
    dev_v2 = path_deviation_m(fence, truth, rest, ALTITUDE_M, (t_v2_s, t_end_s))
    # Flown in all against what had been flown at the change plus a fresh plan of the rest.
    flown_before_m = flown_length_m(fence, truth, ALTITUDE_M, (t_v1_s, t_change_s))
    flown_m = flown_length_m(fence, truth, ALTITUDE_M, (t_v1_s, t_end_s))
    covered_before = truth_coverage(fence, before, WIDTH_M, ALTITUDE_M)
    # The lengths of the paths as flown: a stop-free plan's turns, run-up and run-out included.
    fresh_m = planned_length_m(fence, fresh)
    rest_m = planned_length_m(fence, rest)
    bound_m = flown_before_m + (1.0 - covered_before) * fresh_m
    print(
        f"coverage {coverage:.4f}, path deviation v1 {dev_v1}, v2 {dev_v2} (mean, max m); "
        f"flown {flown_m:.0f} m = {flown_m / bound_m:.3f} x ({flown_before_m:.0f} m flown at the "
        f"change, {covered_before:.3f} covered, + the rest of a fresh {fresh_m:.0f} m plan); "
        f"a whole fresh plan after the change: {(flown_before_m + fresh_m) / bound_m:.3f} x; "
        f"version 2 planned {rest_m:.0f} m"
    )
    assert coverage >= 0.97
    # Only what is left is planned and flown: far less than a fresh plan again. (Against the
    # fresh plan's share of the rest, "bound", stop-free flew 1.16-1.23 x, rest to rest within
    # 1.10 x: each of the remainder's short lines carries a turn beyond its ends that a fresh
    # plan's long lines share out over more length.)
    assert rest_m <= 0.8 * fresh_m
    assert flown_m <= 0.9 * (flown_before_m + fresh_m)
    for mean_m, max_m in (dev_v1, dev_v2):
        assert mean_m < MEAN_DEVIATION_M and max_m < MAX_DEVIATION_M, (dev_v1, dev_v2)


def plan_of_version(flight: dict[str, Any], version: int) -> dict[str, Any]:
    """The planned turning points of one version, from the flight's stored planned path."""
    points: list[dict[str, float]] = []
    for feature in flight["planned_path"]["features"]:
        if feature["properties"].get("version") != version:
            continue
        for lon, lat in feature["geometry"]["coordinates"]:
            points.append({"lat": lat, "lon": lon})
    assert points, f"no planned path for version {version}"
    return {"turning_points": points}


def test_ground_station_restart_mid_mission(tmp_path: Path) -> None:
    stack, field_path, fence = _start(tmp_path)
    with stack.running(home_beside(fence)):
        plan = _plan(stack, field_path, RESTART_WIDTH_M)
        flight_id = _send(stack, plan)
        stack.wait_for(
            "coverage",
            lambda: _telemetry(stack).get("phase") == "coverage",
            120,
        )
        t_v1_s = truth_now_s(stack.truth_log)
        stack.stop("ground")  # SIGTERM; the vehicle must keep flying its stored mission
        time.sleep(5.0)
        stack.start_ground()
        view = stack.wait_vehicle(timeout_s=60)
        assert view["connected"]
        assert (view.get("mission") or {}).get("version") == 1
        flight = _finished_flight(stack, flight_id, 300)

    codes = [e.get("code") for e in flight["events"]]
    assert "mission.completed" in codes, codes
    truth = read_truth_log(stack.truth_log)
    # The vehicle never stopped flying while the station was away.
    coverage = truth_coverage(fence, truth, RESTART_WIDTH_M, ALTITUDE_M)
    t_end_s = arrival_s(fence, truth, plan["turning_points"][-1], t_v1_s)
    mean_m, max_m = path_deviation_m(fence, truth, plan, ALTITUDE_M, (t_v1_s + 0.5, t_end_s))
    print(f"coverage {coverage:.4f}, path deviation mean {mean_m:.3f} m, max {max_m:.3f} m")
    assert coverage >= 0.97
    assert mean_m < MEAN_DEVIATION_M and max_m < MAX_DEVIATION_M, (mean_m, max_m)
    assert flight["flown_track"]["geometry"]["coordinates"]
