"""Inputs that once crashed the fence route answer 422 with the reason and store nothing."""

from __future__ import annotations

import json

import pytest

from tests.ground_web.api.conftest import Ground

SQUARE = [[5.0, 52.0], [5.001, 52.0], [5.001, 52.001], [5.0, 52.001], [5.0, 52.0]]


def _geojson(properties_json: str) -> bytes:
    geometry = json.dumps({"type": "Polygon", "coordinates": [SQUARE]})
    return (
        f'{{"type": "Feature", "properties": {properties_json}, "geometry": {geometry}}}'
    ).encode()


def _utf7_kml() -> bytes:
    coords = " ".join(f"{lon},{lat}" for lon, lat in SQUARE)
    return (
        '<?xml version="1.0" encoding="utf-7"?><kml xmlns="http://www.opengis.net/kml/2.2">'
        f"<Placemark><name>plot</name><Polygon><outerBoundaryIs><LinearRing><coordinates>{coords}"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark></kml>"
    ).encode()


CASES = {
    "utf7-xml": ("f.kml", _utf7_kml(), "encoding"),
    "nan-property": ("f.geojson", _geojson('{"name": "plot", "x": NaN}'), "NaN"),
    "lone-surrogate-name": ("f.geojson", _geojson('{"name": "a\\ud800b"}'), "surrogate"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_uploaded_file_is_refused_with_422(ground: Ground, case: str) -> None:
    filename, data, fragment = CASES[case]
    response = ground.client().post("/api/fences", files={"file": (filename, data)})
    assert response.status_code == 422, response.text
    assert fragment in response.json()["detail"]
    assert ground.client().get("/api/fences").json() == []


@pytest.mark.parametrize("case", ["nan-property", "lone-surrogate-name"])
def test_json_body_is_refused_with_422(ground: Ground, case: str) -> None:
    _, data, fragment = CASES[case]
    response = ground.client().post(
        "/api/fences", content=data, headers={"content-type": "application/json"}
    )
    assert response.status_code == 422, response.text
    assert fragment in response.json()["detail"]
    assert ground.client().get("/api/fences").json() == []


def test_cleaned_name_is_stored_and_a_huge_one_refused(ground: Ground) -> None:
    client = ground.client()
    body = _geojson(json.dumps({"name": "North\u202e\x00 field"}))
    response = client.post(
        "/api/fences", content=body, headers={"content-type": "application/json"}
    )
    assert response.status_code == 201, response.text
    assert response.json()["name"] == "North field"
    huge = _geojson(json.dumps({"name": "n" * 2**20}))
    response = client.post(
        "/api/fences", content=huge, headers={"content-type": "application/json"}
    )
    assert response.status_code == 422
    assert "at most 200 are allowed" in response.json()["detail"]
    assert len(client.get("/api/fences").json()) == 1
