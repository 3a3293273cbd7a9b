"""LocalFrame: round trips, any latitude, both hemispheres, the antimeridian."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shared.geo import (
    GeoError,
    GeoPoint,
    LocalFrame,
    bearing_deg_from_enu,
    enu_from_bearing_deg,
    enu_to_ned,
    ned_to_enu,
)


@settings(max_examples=200, deadline=None)
@given(
    lat=st.floats(-84.0, 84.0),
    lon=st.floats(-180.0, 180.0),
    east=st.floats(-10_000.0, 10_000.0),
    north=st.floats(-10_000.0, 10_000.0),
)
def test_round_trip_under_a_millimetre_within_10_km(
    lat: float, lon: float, east: float, north: float
) -> None:
    frame = LocalFrame(GeoPoint(lat, lon))
    lat2, lon2 = frame.to_geo([east], [north])
    e2, n2 = frame.to_enu(lat2, lon2)
    assert math.hypot(e2[0] - east, n2[0] - north) < 1e-3


def test_metric_distance_matches_the_ellipsoid() -> None:
    # 0.001 deg of latitude at 52 N is about 111.26 m on WGS84.
    frame = LocalFrame(GeoPoint(52.0, 5.0))
    _, north = frame.to_enu([52.0005, 51.9995], [5.0, 5.0])
    assert abs((north[0] - north[1]) - 111.26) < 0.05


def test_antimeridian_field_stays_small() -> None:
    points = [GeoPoint(-16.5, 179.999), GeoPoint(-16.5, -179.999), GeoPoint(-16.499, -179.999)]
    frame = LocalFrame.centred_on(points)
    east, north = frame.to_enu([p.lat_deg for p in points], [p.lon_deg for p in points])
    assert np.ptp(east) < 250.0 and np.ptp(north) < 250.0
    lat, lon = frame.to_geo(east, north)
    assert np.allclose(lat, [p.lat_deg for p in points], atol=1e-9)
    assert np.allclose(np.abs(lon), 179.999, atol=1e-9)


@pytest.mark.parametrize("lat", [-63.0, -33.9, 0.0, 11.2, 63.4])
def test_east_is_east_in_both_hemispheres(lat: float) -> None:
    frame = LocalFrame(GeoPoint(lat, 0.0))
    east, north = frame.to_enu([lat], [0.001])
    assert east[0] > 0.0 and abs(north[0]) < 1e-2


def test_utm_zone_edge_is_not_special() -> None:
    # 6 E is a UTM zone edge; a 200 m square across it keeps its shape.
    frame = LocalFrame(GeoPoint(50.0, 6.0))
    east, _ = frame.to_enu([50.0, 50.0], [5.9986, 6.0014])
    assert abs((east[1] - east[0]) - 2 * 0.0014 * 111_320 * math.cos(math.radians(50))) < 1.0


def test_ned_enu_swap_and_points() -> None:
    assert ned_to_enu(enu_to_ned((1.0, 2.0, 3.0))) == (1.0, 2.0, 3.0)
    frame = LocalFrame(GeoPoint(45.0, 7.0, 300.0))
    p = frame.point_from_ned(10.0, -5.0, -20.0)
    n, e, d = frame.point_to_ned(p)
    assert (round(n, 6), round(e, 6), round(d, 6)) == (10.0, -5.0, -20.0)
    assert p.alt_m == pytest.approx(320.0)


def test_bearings() -> None:
    for bearing in [0.0, 45.0, 90.0, 180.0, 270.0, 359.0]:
        east, north = enu_from_bearing_deg(bearing)
        assert bearing_deg_from_enu(east, north) == pytest.approx(bearing)
    with pytest.raises(GeoError):
        bearing_deg_from_enu(0.0, 0.0)
    # A hair west of north is 359.99...; less than a float can hold below 360 is north, not 360.
    assert bearing_deg_from_enu(-1e-79, 1.0) == 0.0


@pytest.mark.parametrize(
    ("lat", "lon"), [(91.0, 0.0), (0.0, 181.0), (math.nan, 0.0), (0.0, math.inf)]
)
def test_bad_points_are_refused(lat: float, lon: float) -> None:
    with pytest.raises(GeoError):
        GeoPoint(lat, lon)
