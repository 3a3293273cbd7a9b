"""A camera survey of a real field as a crew flies it: the station plans from the camera, the
daemon triggers every photo through MAVSDK's camera API, the simulator's camera reports each
image at the vehicle's true position, and the flight record measures what the photos achieved.
Flown stop-free with a turn margin wide enough for every turn at cruise: every line is flown at
one speed, so its photos come at even intervals (rest to rest, the executor's photo tests).

Separate processes over loopback (ground station, daemon with real MAVSDK, the project
simulator in Beaufort 3, an RTK position estimate).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import shapely
from shapely.geometry import shape

from ground_web.demo_stack import home_beside
from shared.geo import LocalFrame
from tests.support.fields import one_field
from tests.support.stack import inspection_stack

pytestmark = [pytest.mark.system, pytest.mark.timeout(600)]

FIELD_FILE, FIELD_NAME = "isoxml_py.geojson", "isoxml_blt"  # 0.36 ha, Austria
# A camera with no shortest interval of its own, so the plan keeps the 5 m/s asked for (a
# rate-limited camera's speed is checked in tests/ground_web/coverage/test_camera_speed.py).
CAMERA = "sony-a6000-16mm"
# At 35 m the survey is two lines of 27 photos (four lines of 59 at 25 m): the same checks on
# every photo, in half the flight.
CAMERA_PLAN = {"name": CAMERA, "altitude_m": 35.0, "front_overlap": 0.75, "side_overlap": 0.65}
V_MAX_M_S = 5.0
TURN_MARGIN_M = 10.0  # turns at 5 m/s and 3 m/s^2 reach some 6 m beyond the line ends


def test_every_photo_of_a_camera_plan_is_taken_where_it_was_planned(tmp_path: Path) -> None:
    field_path, fence = one_field(tmp_path, FIELD_FILE, FIELD_NAME)
    stack = inspection_stack(tmp_path, seed=7, sim_args=("--camera", CAMERA))
    vehicle = stack.config.vehicle_id
    with stack.running(home_beside(fence)):
        fence_json = stack.upload_fence(field_path, None)
        stack.wait_vehicle()
        plan: dict[str, Any] = stack.request(
            "POST",
            "/api/plans",
            json={"fence_id": fence_json["id"], "camera": CAMERA_PLAN, "bearing_deg": "auto",
                  "v_max_m_s": V_MAX_M_S, "a_max_m_s2": 3.0, "vehicle_id": vehicle,
                  "flight_style": "stop-free", "turn_margin_m": TURN_MARGIN_M},
        )  # fmt: skip
        planned = plan["camera"]["trigger_count"]
        assert planned > 10
        assert plan["metrics"]["cruise_fraction"] == 1.0 and plan["point_speeds_m_s"] == []
        flight_id = stack.send_mission(plan["id"])["flight_id"]

        def ended() -> dict[str, Any] | None:
            flight: dict[str, Any] = stack.request("GET", f"/api/flights/{flight_id}")
            return flight if flight.get("ended_at") is not None else None

        flight = stack.wait_for("the flight to end", ended, 400)

    codes = [e.get("code") for e in flight["events"]]
    assert "mission.completed" in codes, codes
    assert "camera.not_answering" not in codes, codes
    captures = flight["captures"]
    # Every planned photo once, none missing, each at its planned point (the simulator's camera
    # reports the true position at the moment it took the image).
    taken = [e["capture"]["index"] for e in flight["events"] if e.get("code") == "camera.captured"]
    frame = fence.frame()
    field = fence.polygon_enu()
    footprints = [
        shapely.transform(shape(f["geometry"]), lambda lonlat: _enu(frame, lonlat))
        for f in captures["footprints"]["features"]
    ]
    seen = shapely.union_all(footprints).intersection(field).area / field.area
    print(
        f"{CAMERA} at {plan['camera']['altitude_m']:.0f} m: {len(taken)} photos of {planned}, "
        f"largest distance from the planned point {captures['planned_distance_max_m']} m, "
        f"front overlap min {captures['front_overlap_min']} (asked 0.75), side overlap min "
        f"{captures['side_overlap_min']} (asked 0.65), field seen {seen:.4f}"
    )
    assert sorted(taken) == list(range(planned)), "each planned photo exactly once"
    assert captures["taken"] == planned and captures["missing"] == []
    assert captures["planned_distance_max_m"] <= 0.3
    assert captures["shortfalls"] == [], captures["shortfalls"]
    assert seen >= 0.995
    # Stop-free: along each line the photos come at the cruise speed, evenly spaced in time.
    speeds = _speeds_between_photos(flight, plan, frame)
    print(f"speed between photos of a line: {min(speeds):.2f}-{max(speeds):.2f} m/s")
    assert len(speeds) >= planned // 2
    assert all(abs(s - V_MAX_M_S) <= 0.05 * V_MAX_M_S for s in speeds), speeds


def _speeds_between_photos(
    flight: dict[str, Any], plan: dict[str, Any], frame: LocalFrame
) -> list[float]:
    """Distance over time between consecutive captures of one line (true positions)."""
    segment = {i: p["segment"] for i, p in enumerate(plan["camera"]["trigger_points"])}
    taken = {
        e["capture"]["index"]: e["capture"]
        for e in flight["events"]
        if e.get("code") == "camera.captured" and e["capture"]["success"]
    }
    speeds = []
    for i in sorted(taken):
        j = i + 1
        if j not in taken or segment.get(i) != segment.get(j):
            continue
        a, b = taken[i], taken[j]
        east, north = frame.to_enu([a["lat"], b["lat"]], [a["lon"], b["lon"]])
        seconds = b["taken_at_s"] - a["taken_at_s"]
        speeds.append(float(np.hypot(east[1] - east[0], north[1] - north[0])) / seconds)
    return speeds


def _enu(frame: LocalFrame, lonlat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    east, north = frame.to_enu(lonlat[:, 1], lonlat[:, 0])
    return np.column_stack((east, north))
