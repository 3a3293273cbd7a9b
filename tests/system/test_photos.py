"""A camera survey of a real field as a crew flies it: the station plans from the camera, the
daemon triggers every photo through MAVSDK's camera API, the simulator's camera reports each
image at the vehicle's true position, and the flight record measures what the photos achieved.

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
CAMERA_PLAN = {"name": CAMERA, "altitude_m": 25.0, "front_overlap": 0.75, "side_overlap": 0.65}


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
                  "v_max_m_s": 5.0, "a_max_m_s2": 3.0, "vehicle_id": vehicle},
        )  # fmt: skip
        planned = plan["camera"]["trigger_count"]
        assert planned > 10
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


def _enu(frame: LocalFrame, lonlat: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    east, north = frame.to_enu(lonlat[:, 1], lonlat[:, 0])
    return np.column_stack((east, north))
