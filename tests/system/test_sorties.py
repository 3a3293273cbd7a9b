"""A real field that needs three batteries, flown as an operator flies it: the ground station
plans the sorties from its configured pack, the vehicle lands at home after each, the operator
changes the battery and resumes over REST, and the flight record keeps one flight.

Separate processes over loopback (ground station, daemon with real MAVSDK, the project
simulator in Beaufort 3); the measurements come from the simulator's ground truth.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pytest

from ground_web.demo_stack import home_beside, truth_coverage
from ground_web.track_coverage import read_truth_log
from tests.support.fields import one_field
from tests.support.sim import SimControl
from tests.support.stack import inspection_stack

pytestmark = [pytest.mark.system, pytest.mark.timeout(600)]

FIELD_FILE, FIELD_NAME = "isoxml_py.geojson", "isoxml_blt"  # 0.36 ha, Austria
# Three lines at 16 m, one or two to a sortie: each sortie still takes off, flies to where the
# last one stopped, covers, flies home and lands, in as little real time as that takes.
WIDTH_M, ALTITUDE_M = 16.0, 6.0
# A small pack, so that the field needs three: the simulator's cells at 0.5 Ah, and the
# station's energy model of the same pack (capacity x 15.4 V, the rest left at its defaults).
# Flown stop-free (the default), the plan has each sortie use 0.65-0.67 of the pack (0.75 less
# the reserve, 0.70 less the margin too).
BATTERY_AH = 0.5
RESERVE = 0.25


def test_a_field_in_three_battery_sorties_through_the_station(tmp_path: Path) -> None:
    field_path, fence = one_field(tmp_path, FIELD_FILE, FIELD_NAME)
    stack = inspection_stack(
        tmp_path,
        seed=5,
        sim_args=("--battery-ah", str(BATTERY_AH)),
        ground_env={
            "FIELD_GROUND_ENERGY_USABLE_WH": str(BATTERY_AH * 15.4),
            "FIELD_GROUND_ENERGY_RESERVE_FRACTION": str(RESERVE),
        },
    )
    vehicle = stack.config.vehicle_id
    sim = SimControl("127.0.0.1", stack.control_port)
    started = time.monotonic()
    with stack.running(home_beside(fence)):
        fence_json = stack.upload_fence(field_path, None)
        stack.wait_vehicle()
        plan = stack.request(
            "POST",
            "/api/plans",
            json={"fence_id": fence_json["id"], "width_m": WIDTH_M, "bearing_deg": "auto",
                  "v_max_m_s": 7.0, "a_max_m_s2": 3.0, "altitude_m": ALTITUDE_M,
                  "vehicle_id": vehicle},
        )  # fmt: skip
        assert plan["energy"]["sortie_count"] == 3, plan["energy"]
        predicted = [s["energy_fraction"] for s in plan["sorties"]]
        flight_id = stack.send_mission(plan["id"])["flight_id"]

        def view() -> dict[str, Any]:
            return dict(stack.request("GET", f"/api/vehicles/{vehicle}").get("telemetry") or {})

        landings: list[dict[str, Any]] = []
        for sortie in (1, 2):

            def landed_between_sorties(n: int = sortie) -> dict[str, Any] | None:
                t = view()
                if t.get("phase") != "idle" or not t.get("resumable") or t.get("armed"):
                    return None
                if t.get("sortie_index") != n + 1:  # on the ground: the next sortie's
                    return None
                status = sim.status()
                return None if status["armed"] else status

            landings.append(stack.wait_for(f"landing {sortie}", landed_between_sorties, 240))
            # An open flight throughout: the sortie landing did not end it.
            assert stack.request("GET", f"/api/flights/{flight_id}")["ended_at"] is None
            assert sim.request({"op": "battery_swap"})["ok"]
            # As the operator does: resume once the station shows the full pack.
            stack.wait_for("the new pack", lambda: view().get("battery_fraction", 0.0) > 0.95, 30)
            resumed = stack.request(
                "POST", f"/api/vehicles/{vehicle}/commands", json={"kind": "resume"}
            )
            assert resumed["ack"]["result"] == "accepted", resumed

        def ended() -> dict[str, Any] | None:
            flight: dict[str, Any] = stack.request("GET", f"/api/flights/{flight_id}")
            return flight if flight.get("ended_at") is not None else None

        flight = stack.wait_for("the flight to end", ended, 300)
        landings.append(stack.wait_for("the last landing", lambda: (s := sim.status())["armed"] is False
                              and s, 60))  # fmt: skip
        vehicles = stack.request("GET", "/api/flights")
    wall_s = time.monotonic() - started

    codes = [e.get("code") for e in flight["events"]]
    assert "mission.completed" in codes, codes
    assert codes.count("phase.taking_off") == 3, codes
    assert codes.count("sortie.completed") == 2, codes
    assert "sortie.energy_low" not in codes and "battery.low" not in codes, codes
    assert "watchdog.hold" not in codes
    assert [f["id"] for f in vehicles] == [flight_id]  # the three sorties are one flight
    battery = [float(s["battery_fraction"]) for s in landings]
    for status in landings[:2]:  # the sortie landings at home, where the vehicle took off
        north, east, _ = status["position_ned_m"]
        assert math.hypot(north, east) < 2.0, status
    truth = read_truth_log(stack.truth_log)
    coverage = truth_coverage(fence, truth, WIDTH_M, ALTITUDE_M)
    used = [1.0 - b for b in battery]
    print(
        f"coverage {coverage:.4f}; battery at the landings {[round(b, 3) for b in battery]} "
        f"(reserve {RESERVE}); pack used per sortie {[round(u, 3) for u in used]}, predicted "
        f"{[round(p, 3) for p in predicted]}; wall time {wall_s:.0f} s"
    )
    assert all(b >= RESERVE for b in battery), battery
    assert coverage >= 0.97
