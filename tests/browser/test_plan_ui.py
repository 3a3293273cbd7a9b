"""The planning side of the UI in Chromium: token, fence upload and drawing, plan preview."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from playwright.sync_api import Page, Response, expect

from ground_web.api.schemas import plan_defaults
from tests.browser.conftest import FIELDS, GroundServer, start_server, stop_process
from tests.browser.helpers import (
    CONNECTION_RGB,
    LINE_RGB,
    count_pixels,
    expect_status,
    login,
    map_box,
    map_point,
    metric,
    open_fence,
    plan_via_api,
    scripted_vehicle,
    upload_fence,
    wait_for_pixels,
    wait_for_vehicle,
)

pytestmark = pytest.mark.browser


def _stored_fences(ground: GroundServer) -> list[dict[str, object]]:
    with ground.client() as client:
        fences: list[dict[str, object]] = client.get("/api/fences").json()
        return fences


def _default_plan_body(fence_id: object, **overrides: object) -> dict[str, object]:
    """What the page asks for with its fields untouched: the API's defaults, the page's width."""
    body: dict[str, object] = {
        "fence_id": fence_id, "width_m": 20.0, **plan_defaults(), "start": None, "vehicle_id": None,
    }  # fmt: skip
    body.update(overrides)
    return body


def test_plan_form_starts_from_the_api_defaults(ground: GroundServer, page: Page) -> None:
    login(page, ground)
    with ground.client() as client:
        defaults = client.get("/api/config").json()["plan_defaults"]
    assert defaults == plan_defaults()
    assert defaults["bearing_deg"] == "auto"
    expect(page.get_by_label("Direction", exact=True)).to_have_value("auto")
    for name, value in defaults.items():
        if name != "bearing_deg":  # "auto" is the Direction field's choice, checked above
            shown = page.evaluate("(value) => String(value)", value)  # 8.0 is "8" in the page
            expect(page.locator(f"#plan-form [name={name}]")).to_have_value(shown)


def test_token_is_asked_once_checked_and_kept(ground: GroundServer, page: Page) -> None:
    page.goto(ground.base_url)
    dialog = page.get_by_role("dialog", name="Operator token")
    expect(dialog).to_be_visible()
    page.get_by_label("Token", exact=True).fill("not-the-operator-token")
    page.get_by_role("button", name="Save token").click()
    expect(dialog.get_by_role("alert")).to_have_text("The ground station refused this token.")
    assert page.evaluate("localStorage.length") == 0

    page.get_by_label("Token", exact=True).fill(ground.operator_token)
    page.get_by_role("button", name="Save token").click()
    expect(dialog).to_be_hidden()
    expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")

    page.reload()
    expect(page.get_by_role("status", name="Live link")).to_have_text("Live: connected")
    expect(dialog).to_be_hidden()
    stored = page.evaluate("Object.values(localStorage)")
    assert stored == [ground.operator_token]


def test_uploaded_field_is_planned_drawn_and_replanned(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    summary = page.get_by_label("Fence summary")
    expect(summary).to_contain_text("fiboa_nl_24")
    (fence,) = _stored_fences(ground)
    expect(summary).to_contain_text(f"{fence['area_ha']:.2f} ha")

    # The plan the page shows is the plan the API makes for the same parameters.
    expected = plan_via_api(ground, _default_plan_body(fence["id"]))
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_have_text(
        f"Plan ready: {expected['metrics']['lines']} lines at "
        f"{expected['direction_bearing_deg']:.1f}°."
    )
    assert metric(page, "Lines") == str(expected["metrics"]["lines"])
    assert metric(page, "Turning points") == str(len(expected["turning_points"]))
    assert metric(page, "Coverage") == f"{expected['metrics']['coverage_fraction'] * 100:.1f} %"
    # ... and it is drawn: lines in blue, connections in orange.
    assert wait_for_pixels(page, LINE_RGB, 500) >= 500
    # Connections are a few short strokes, as long as the map is small: 40 px on a laptop.
    box = map_box(page)
    assert count_pixels(page, CONNECTION_RGB) > 0.05 * min(box["width"], box["height"])
    label = page.get_by_role("img", name=re.compile("^Map:"))
    expect(label).to_have_attribute("aria-label", re.compile(
        f"planned path with {expected['metrics']['lines']} lines"))  # fmt: skip

    # Narrower swaths and a fixed bearing: the metrics follow the inputs.
    page.get_by_label("Width (m)", exact=True).fill("10")
    page.get_by_label("Direction", exact=True).select_option("bearing")
    page.get_by_label("Bearing (°)", exact=True).fill("90")
    narrow = plan_via_api(ground, _default_plan_body(fence["id"], width_m=10.0, bearing_deg=90.0))
    assert narrow["metrics"]["lines"] > expected["metrics"]["lines"]
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_have_text(
        f"Plan ready: {narrow['metrics']['lines']} lines at 90.0°."
    )
    assert metric(page, "Direction") == "90.0°"

    # A value the server refuses: its message is shown, the field named.
    page.get_by_label("Width (m)", exact=True).fill("-3")
    alert = page.locator("#plan-state[role=alert]")
    expect(alert).to_contain_text("width_m")
    expect(page.get_by_role("table", name="Plan metrics")).to_be_hidden()


def test_stop_free_plan_asks_for_a_turn_margin_and_draws_the_turns(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    (fence,) = _stored_fences(ground)
    margin = page.get_by_label("Turn margin (m)", exact=True)
    flight = page.get_by_role("table", name="Plan metrics").get_by_role(
        "rowheader", name="Flight", exact=True
    )
    # Stop-free is the default: turns inside the fence do not fit at 8 m/s, so they are
    # slowed, and the plan says so.
    expect(margin).to_be_enabled()
    expect(flight.locator("xpath=following-sibling::td[1]")).to_have_text("stop-free")
    expect(page.get_by_label("Plan warnings")).to_contain_text("flown slower than cruise")
    assert metric(page, "Lines at cruise speed") != "100.0 %"
    # Rest to rest needs no turn margin: the straight connections alone are drawn.
    page.get_by_label("Flight", exact=True).select_option("rest-to-rest")
    expect(margin).to_be_disabled()
    expect(flight.locator("xpath=following-sibling::td[1]")).to_have_text("rest to rest")
    rest_to_rest = count_pixels(page, CONNECTION_RGB)
    page.get_by_label("Flight", exact=True).select_option("stop-free")
    expect(margin).to_be_enabled()
    margin.fill("40")
    body = _default_plan_body(fence["id"], flight_style="stop-free", turn_margin_m=40.0)
    expected = plan_via_api(ground, body)
    # The re-plan has arrived when the turn area row names the new margin.
    area = page.get_by_role("table", name="Plan metrics").get_by_role(
        "rowheader", name="Turn area", exact=True
    )
    expect(area.locator("xpath=following-sibling::td[1]")).to_have_text("fence + 40 m")
    assert metric(page, "Flight") == "stop-free"
    assert metric(page, "Lines at cruise speed") == "100.0 %"
    assert metric(page, "Turn area") == "fence + 40 m"
    assert expected["metrics"]["cruise_fraction"] == 1.0
    # The turns are drawn (in the connections' orange): longer than the straight connections
    # they replace, with the run-up and run-out besides.
    assert wait_for_pixels(page, CONNECTION_RGB, rest_to_rest + 1) > rest_to_rest


def test_file_with_many_fields_offers_a_choice(ground: GroundServer, page: Page) -> None:
    login(page, ground)
    collection = FIELDS / "fiboa_cli.geojson"
    names = [f["properties"]["name"] for f in json.loads(collection.read_text())["features"]]
    upload_fence(page, collection)
    # A choice to make, not an error: a plain status that names the file once.
    state = page.locator("#fence-state")
    expect(state).to_have_text(f"{collection.name} holds {len(names)} fields: choose one below.")
    expect(state).to_have_attribute("role", "status")
    expect(state).not_to_have_class(re.compile("error"))
    choice = page.get_by_label("Polygon in file")
    expect(choice).to_be_visible()
    assert choice.locator("option").all_inner_texts() == names
    choice.select_option("fiboa_at_97")  # one with a hole
    page.get_by_role("button", name="Load polygon").click()
    summary = page.get_by_label("Fence summary")
    expect(summary).to_contain_text("fiboa_at_97")
    expect(summary).to_contain_text(re.compile(r"Holes\s*1"))
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert wait_for_pixels(page, LINE_RGB, 200) >= 200


def test_isoxml_export_of_a_farm_terminal_is_planned(ground: GroundServer, page: Page) -> None:
    open_fence(page, ground, FIELDS / "originals/isoxml_py/v4/cnh_export/TASKDATA.XML")
    summary = page.get_by_label("Fence summary")
    expect(summary).to_contain_text("isoxml")
    (fence,) = _stored_fences(ground)
    expect(summary).to_contain_text(f"{fence['area_ha']:.2f} ha")
    page.get_by_label("Width (m)", exact=True).fill("6")
    expected = plan_via_api(ground, _default_plan_body(fence["id"], width_m=6.0))
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_have_text(
        re.compile(f"^Plan ready: {expected['metrics']['lines']} lines")
    )
    assert wait_for_pixels(page, LINE_RGB, 200) >= 200


def test_broken_file_shows_the_servers_reason(
    ground: GroundServer, page: Page, tmp_path: Path
) -> None:
    login(page, ground)
    broken = tmp_path / "field.geojson"
    broken.write_text('{"type": "FeatureCollection", "features": [')
    with ground.client() as client, broken.open("rb") as fh:
        response = client.post("/api/fences", files={"file": ("field.geojson", fh)})
    assert 400 <= response.status_code < 500
    upload_fence(page, broken)
    # The server's reason, under the file's name once (the API's message names it twice).
    reason = response.json()["detail"].rsplit("field.geojson: ", 1)[-1]
    expect(page.locator("#fence-state[role=alert]")).to_have_text(f"field.geojson: {reason}")
    assert _stored_fences(ground) == []


def test_fence_drawn_and_edited_on_the_map(ground: GroundServer, page: Page) -> None:
    login(page, ground)
    page.get_by_role("button", name="Draw fence").click()
    # Corners at fractions of the map, which is a strip on a phone and most of a laptop's screen.
    corners = [(0.3, 0.3), (0.7, 0.3), (0.7, 0.7), (0.3, 0.7), (0.5, 0.9)]
    for fx, fy in corners:
        page.mouse.click(*map_point(page, fx, fy))
    expect(page.locator("#fence-state")).to_have_text("Drawing: 5 corners")
    # right-click removes the last corner; dragging moves one
    page.mouse.click(*map_point(page, 0.5, 0.9), button="right")
    expect(page.locator("#fence-state")).to_have_text("Drawing: 4 corners")
    page.mouse.move(*map_point(page, 0.7, 0.7))
    page.mouse.down()
    page.mouse.move(*map_point(page, 0.75, 0.78), steps=5)
    page.mouse.up()
    page.get_by_role("button", name="Save drawn fence").click()
    summary = page.get_by_label("Fence summary")
    expect(summary).to_contain_text(re.compile(r"Vertices\s*4"))
    (fence,) = _stored_fences(ground)
    assert fence["vertices"] == 4
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert wait_for_pixels(page, LINE_RGB, 300) >= 300

    # Edit: insert a corner by dragging a mid-edge handle outwards.
    page.get_by_role("button", name="Edit fence").click()
    expect(page.locator("#fence-state")).to_have_text("Drawing: 4 corners")
    page.mouse.move(*map_point(page, 0.5, 0.3))  # the handle in the middle of the top edge
    page.mouse.down()
    page.mouse.move(*map_point(page, 0.5, 0.22), steps=5)
    page.mouse.up()
    expect(page.locator("#fence-state")).to_have_text("Drawing: 5 corners")
    page.get_by_role("button", name="Save drawn fence").click()
    expect(summary).to_contain_text(re.compile(r"Vertices\s*5"))
    assert len(_stored_fences(ground)) == 2

    # Delete the edited one, after saying yes.
    page.get_by_role("button", name="Delete selected fence").click()
    dialog = page.get_by_role("dialog", name="Delete fence")
    dialog.get_by_role("button", name="Delete").click()
    expect(dialog).to_be_hidden()
    expect(summary).to_be_empty()
    assert [f["vertices"] for f in _stored_fences(ground)] == [4]
    expect(page.get_by_role("table", name="Plan metrics")).to_be_hidden()


def test_fence_file_dropped_on_the_map(ground: GroundServer, page: Page) -> None:
    login(page, ground)
    original = FIELDS / "originals/fields2cover/ee_field_130.wkt"  # an Estonian field, 3 holes
    transfer = page.evaluate_handle(
        """([name, text]) => {
            const dt = new DataTransfer();
            dt.items.add(new File([text], name, { type: "text/plain" }));
            return dt;
        }""",
        [original.name, original.read_text()],
    )
    target = page.get_by_role("region", name="Map")
    target.dispatch_event("dragenter", {"dataTransfer": transfer})
    expect(page.get_by_text("Drop the fence file to upload it")).to_be_visible()
    target.dispatch_event("drop", {"dataTransfer": transfer})
    expect(page.get_by_text("Drop the fence file to upload it")).to_be_hidden()
    summary = page.get_by_label("Fence summary")
    expect(summary).to_contain_text(re.compile(r"Holes\s*3"))
    expect(summary).to_contain_text(re.compile(r"Format\s*wkt"))
    expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
    assert wait_for_pixels(page, LINE_RGB, 300) >= 300


def test_start_picked_on_the_map_and_plan_exports(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    open_fence(page, ground, one_field_geojson)
    ready = page.get_by_role("status").filter(has_text="Plan ready")
    expect(ready).to_be_visible()
    (fence,) = _stored_fences(ground)

    page.get_by_role("button", name="Pick start on map").click()

    def is_plan_from_start(response: Response) -> bool:
        # A re-plan still pending from the upload may go out first; wait for the one with a start.
        if response.request.method != "POST" or not response.url.endswith("/api/plans"):
            return False
        return bool(json.loads(response.request.post_data or "{}").get("start"))

    with page.expect_response(is_plan_from_start) as sent:
        page.mouse.click(*map_point(page, 0.8, 0.15))
    label = page.get_by_text(re.compile(r"^Start: -?\d+\.\d{6}, -?\d+\.\d{6}$"))
    expect(label).to_be_visible()
    lat, lon = (float(x) for x in label.inner_text().removeprefix("Start: ").split(", "))
    start = json.loads(sent.value.request.post_data or "{}")["start"]
    assert start == {"lat": pytest.approx(lat, abs=1e-6), "lon": pytest.approx(lon, abs=1e-6)}
    # The page shows the API's plan from that start.
    expected = plan_via_api(ground, _default_plan_body(fence["id"], start=start))
    expect(ready).to_have_text(
        f"Plan ready: {expected['metrics']['lines']} lines at "
        f"{expected['direction_bearing_deg']:.1f}°."
    )
    assert metric(page, "Turning points") == str(len(expected["turning_points"]))

    # Exports are fetched with the token and saved under the plan's id.
    with ground.client() as client:
        for kind, button in (("geojson", "GeoJSON"), ("kml", "KML"), ("plan", "QGC .plan")):
            with page.expect_download() as info:
                page.get_by_role("button", name=button, exact=True).click()
            download = info.value
            name = download.suggested_filename
            assert re.fullmatch(rf"plan-[\w-]+\.{kind}", name), name
            plan_id = name.removeprefix("plan-").removesuffix(f".{kind}")
            saved = Path(download.path()).read_bytes()
            served = client.get(f"/api/plans/{plan_id}/export.{kind}")
            assert served.status_code == 200
            assert saved == served.content
    page.get_by_role("button", name="Clear start").click()
    expect(page.get_by_text("Start: vehicle position")).to_be_visible()


def test_ui_rides_out_a_ground_station_restart(
    tmp_path: Path, page: Page, one_field_geojson: Path
) -> None:
    data_dir, log = tmp_path / "ground-data", tmp_path / "ground.log"
    ground, proc = start_server(data_dir, log)
    try:
        open_fence(page, ground, one_field_geojson)
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        live = page.get_by_role("status", name="Live link")

        stop_process(proc)
        expect(live).to_have_text("Live: reconnecting")
        ground, proc = start_server(data_dir, log, port=ground.port)
        expect(live).to_have_text("Live: connected")  # by itself, no reload

        # the stored fence is still there and plans are made again
        page.get_by_label("Width (m)", exact=True).fill("15")
        (fence,) = _stored_fences(ground)
        expected = plan_via_api(ground, _default_plan_body(fence["id"], width_m=15.0))
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_have_text(
            re.compile(f"^Plan ready: {expected['metrics']['lines']} lines")
        )
        page.reload()
        expect(live).to_have_text("Live: connected")
        expect(page.get_by_label("Stored fences")).to_contain_text("fiboa_nl_24")
    finally:
        stop_process(proc)


def test_a_vehicle_far_from_the_field_is_named_in_the_plans_warnings(
    ground: GroundServer, page: Page, one_field_geojson: Path
) -> None:
    login(page, ground)
    # The vehicle reports a position in another hemisphere: the plan starts there, and says so.
    with scripted_vehicle(ground, -33.9, 18.4):
        wait_for_vehicle(page)
        page.get_by_role("tab", name="Fly").click()
        expect_status(page, "Position", r"^-33\.9")  # its telemetry has arrived
        page.get_by_role("tab", name="Plan").click()
        upload_fence(page, one_field_geojson)
        expect(page.get_by_role("status").filter(has_text="Plan ready")).to_be_visible()
        warnings = page.get_by_role("list", name="Plan warnings")
        expect(warnings).to_contain_text(re.compile(r"the start is \d{4,5} km from the field"))
