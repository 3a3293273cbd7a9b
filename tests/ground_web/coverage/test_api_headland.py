"""``POST /api/plans`` with headland passes, over a real socket."""

from __future__ import annotations

from tests.ground_web.api.conftest import Ground, ground, upload_fence

__all__ = ["ground"]


def test_headland_passes_go_through_the_api(ground: Ground) -> None:
    client = ground.client()
    fence = upload_fence(client)
    body = {"fence_id": fence["id"], "width_m": 6.0, "bearing_deg": 0.0}
    plain = client.post("/api/plans", json=body)
    laps = client.post("/api/plans", json={**body, "headland_passes": 1})
    assert plain.status_code == laps.status_code == 201, laps.text
    assert laps.json()["params"]["headland_passes"] == 1
    swath = laps.json()["metrics"]["coverage_fraction_swath"]
    assert plain.json()["metrics"]["coverage_fraction_swath"] < swath and swath >= 0.97
    bad = client.post("/api/plans", json={**body, "headland_passes": 1.5})
    assert bad.status_code == 422 and "headland_passes" in bad.text
