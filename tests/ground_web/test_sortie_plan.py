"""A plan's battery sorties on real fields, and the mission built from them (ground_web.planning)."""

from __future__ import annotations

import itertools
import json
import math
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from ground_web.energy_plan import FlightEnergy
from ground_web.planning import FAR_START_M, MissionOptions, PlanRequest, mission_from_plan
from ground_web.planning import plan_result_json as planned
from ground_web.settings import DEFAULT_ENERGY
from shared.energy import EnergyModel
from shared.geo import GeoPoint, LocalFrame
from shared.messages import EnergyBudget, FlightStyle, LatLon

FIELDS = Path(__file__).resolve().parents[1] / "data" / "fields"
LARGE = ("fields2cover.geojson", "f2c_nl_gaos_parcel_test1")  # 17 ha
SMALL = ("fiboa_cli.geojson", "fiboa_at_97")  # 1.56 ha, the demo's field
FLIGHT = FlightEnergy(DEFAULT_ENERGY)
OPTIONS = MissionOptions("m-1", 1)


@cache
def _feature_json(file_name: str, name: str) -> str:
    doc = json.loads((FIELDS / file_name).read_text(encoding="utf-8"))
    return json.dumps(next(f for f in doc["features"] if f["properties"]["name"] == name))


def _feature(field: tuple[str, str]) -> dict[str, Any]:
    feature: dict[str, Any] = json.loads(_feature_json(*field))
    return feature


def _beside(field: tuple[str, str], east_m: float = -30.0) -> GeoPoint:
    """A point ``east_m`` east of the field's first vertex (a home beside the field)."""
    lon, lat = _feature(field)["geometry"]["coordinates"][0][0]
    return LocalFrame(GeoPoint(lat, lon)).point_from_ned(0.0, east_m)


def _request(**kwargs: Any) -> PlanRequest:
    values: dict[str, Any] = {"width_m": 6.0, "bearing_deg": 0.0, "energy": FLIGHT, **kwargs}
    return PlanRequest(**values)


@pytest.mark.parametrize("style", ["rest-to-rest", "stop-free"])
def test_a_large_field_is_split_into_sorties_that_each_fit_the_pack(style: str) -> None:
    home = _beside(LARGE)
    result = planned(
        _feature(LARGE), _request(start=home, altitude_m=15.0, flight_style=FlightStyle(style))
    )
    assert result["flight_style"] == style
    energy, sorties = result["energy"], result["sorties"]
    assert energy["error"] is None and energy["home_from"] == "start"
    assert energy["home"] == {"lat": home.lat_deg, "lon": home.lon_deg}
    assert energy["sortie_count"] == len(sorties) >= 3
    segments = result["segments"]
    # Every segment once, in order; each sortie breaks at a turning point, after a line.
    assert sorties[0]["first_segment"] == 0 and sorties[-1]["last_segment"] == len(segments) - 1
    for before, after in itertools.pairwise(sorties):
        assert after["first_segment"] == before["last_segment"] + 1
        assert before["break_point"] == result["turning_points"][after["first_segment"]]
        assert segments[before["last_segment"]]["kind"] == "line"
    assert sorties[-1]["break_point"] is None
    for s in sorties:
        assert s["energy_wh"] <= DEFAULT_ENERGY.budget_wh + 1e-9
        assert s["energy_fraction"] == pytest.approx(s["energy_wh"] / DEFAULT_ENERGY.usable_wh)
        assert s["energy_fraction"] <= 1.0 - DEFAULT_ENERGY.reserve_fraction + 1e-9
        parts = s["outbound_wh"] + s["path_wh"] + s["inbound_wh"]
        assert s["energy_wh"] == pytest.approx(parts)
    # The path's energy lies between hover power and cruise power while accelerating at a_max
    # over the coverage time; the sorties' time adds take-offs, transits and landings to it.
    coverage_s = result["metrics"]["flight_time_s"]
    path_wh = sum(s["path_wh"] for s in sorties)
    assert DEFAULT_ENERGY.energy_wh(coverage_s, 0.0) <= path_wh
    assert path_wh <= DEFAULT_ENERGY.power_w(8.0, 3.0) * coverage_s / 3600.0
    assert energy["time_s"] > coverage_s + len(sorties) * 15.0 / FLIGHT.climb_m_s
    assert any(
        w.startswith(f"the plan needs {len(sorties)} battery sorties") for w in result["warnings"]
    )


def test_the_mission_of_a_split_plan_carries_home_energy_and_sortie_starts() -> None:
    home = _beside(LARGE)
    result = planned(_feature(LARGE), _request(start=home))
    mission = mission_from_plan(result, {"altitude_m": 20.0}, _feature(LARGE), OPTIONS)
    starts = tuple(s["first_segment"] for s in result["sorties"][1:])
    assert mission.sortie_starts == starts and len(starts) >= 2
    assert mission.home == LatLon(lat=home.lat_deg, lon=home.lon_deg)
    assert mission.energy == EnergyBudget(
        usable_wh=DEFAULT_ENERGY.usable_wh,
        hover_w=DEFAULT_ENERGY.hover_w,
        cruise_w=DEFAULT_ENERGY.cruise_w,
        cruise_speed_m_s=DEFAULT_ENERGY.cruise_speed_m_s,
        reserve_fraction=DEFAULT_ENERGY.reserve_fraction,
    )


def test_a_plan_that_fits_one_pack_is_the_mission_it_always_was() -> None:
    request = _request(start=_beside(SMALL))
    with_energy = planned(_feature(SMALL), request)
    without = planned(_feature(SMALL), _request(start=request.start, energy=None))
    assert "energy" not in without and "sorties" not in without
    assert with_energy["energy"]["sortie_count"] == 1
    # The path is the same, and so is the mission: no home, energy or sortie starts.
    same = ("turning_points", "segments", "metrics", "direction_bearing_deg", "warnings", "path")
    assert {k: with_energy[k] for k in same} == {k: without[k] for k in same}
    params, fence = {"altitude_m": 20.0}, _feature(SMALL)
    mission = mission_from_plan(with_energy, params, fence, OPTIONS)
    assert mission == mission_from_plan(without, params, fence, OPTIONS)
    assert mission.home is None and mission.energy is None and mission.sortie_starts == ()
    (only,) = with_energy["sorties"]
    assert only["energy_fraction"] < 1.0 - DEFAULT_ENERGY.reserve_fraction


def test_home_is_the_request_s_then_the_start_then_the_first_point() -> None:
    start, home = _beside(SMALL, -30.0), _beside(SMALL, -60.0)
    given = planned(_feature(SMALL), _request(start=start, home=home))["energy"]
    assert given["home_from"] == "request"
    assert given["home"] == {"lat": home.lat_deg, "lon": home.lon_deg}
    first = planned(_feature(SMALL), _request())
    assert first["energy"]["home_from"] == "first_point"
    assert first["energy"]["home"] == first["turning_points"][0]
    # A home far away is taken for a mistake (the plan warns of the far start).
    far = _beside(SMALL, -3.0 * FAR_START_M)
    far_plan = planned(_feature(SMALL), _request(start=far))
    assert far_plan["energy"]["home_from"] == "first_point"
    assert any("from the field" in w for w in far_plan["warnings"])


def test_a_segment_no_pack_can_fly_is_named_and_the_plan_cannot_be_sent() -> None:
    tiny = FlightEnergy(EnergyModel(0.5, 286.4, 292.0, 8.0, reserve_fraction=0.25))
    result = planned(_feature(SMALL), _request(energy=tiny, start=_beside(SMALL)))
    error = result["energy"]["error"]
    assert error.startswith("segment ") and "cannot be flown on one battery" in error
    assert "0.4 Wh a sortie may use" in error  # 0.5 Wh less a quarter
    assert result["sorties"] == [] and error in result["warnings"]
    with pytest.raises(ValueError, match="cannot be flown on one battery"):
        mission_from_plan(result, {}, _feature(SMALL), OPTIONS)


def test_a_plan_stored_before_sorties_existed_is_one_sortie() -> None:
    result = planned(_feature(SMALL), _request(energy=None))
    mission = mission_from_plan(result, {}, _feature(SMALL), OPTIONS)
    assert mission.sortie_starts == () and mission.home is None and mission.energy is None


def test_a_margin_leaves_more_than_the_reserve_at_every_landing() -> None:
    margin = FlightEnergy(DEFAULT_ENERGY, margin_fraction=0.1)
    home = _beside(LARGE)
    without = planned(_feature(LARGE), _request(start=home))["sorties"]
    result = planned(_feature(LARGE), _request(start=home, energy=margin))
    assert result["energy"]["budget_wh"] == pytest.approx(margin.sortie_budget_wh)
    left = [1.0 - s["energy_fraction"] for s in result["sorties"]]
    assert min(left) >= DEFAULT_ENERGY.reserve_fraction + 0.1 - 1e-9
    assert min(1.0 - s["energy_fraction"] for s in without) < min(left)
    assert len(result["sorties"]) >= len(without)


def test_sortie_times_add_up_to_the_plan_s() -> None:
    result = planned(_feature(LARGE), _request(start=_beside(LARGE)))
    assert result["energy"]["time_s"] == pytest.approx(sum(s["time_s"] for s in result["sorties"]))
    assert result["energy"]["energy_wh"] == pytest.approx(
        sum(s["energy_wh"] for s in result["sorties"])
    )
    assert all(math.isfinite(s["time_s"]) and s["time_s"] > 0 for s in result["sorties"])


def test_a_stop_free_plan_predicts_its_sorties_on_the_stop_free_trajectory() -> None:
    """Flown stop-free, the same path takes less time: the sorties are predicted on the
    trajectory the daemon flies, not on the rest-to-rest profile."""
    home = _beside(LARGE)
    rest = planned(_feature(LARGE), _request(start=home, flight_style=FlightStyle.REST_TO_REST))
    free = planned(_feature(LARGE), _request(start=home, flight_style=FlightStyle.STOP_FREE))
    assert free["turning_points"] == rest["turning_points"]
    saved_s = rest["metrics"]["flight_time_s"] - free["metrics"]["flight_time_s"]
    assert saved_s > 60.0
    # The sorties may break elsewhere (other transits), but take less time and energy in all.
    assert free["energy"]["time_s"] < rest["energy"]["time_s"] - 60.0
    path_wh = {r["flight_style"]: sum(s["path_wh"] for s in r["sorties"]) for r in (rest, free)}
    assert path_wh["stop-free"] < path_wh["rest-to-rest"]
