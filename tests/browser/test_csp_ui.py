"""Chromium under the station's Content-Security-Policy: the UI and the API docs still work,
and no request or script is blocked by it."""

from __future__ import annotations

import pytest
from playwright.sync_api import ConsoleMessage, Page, expect

from tests.browser.conftest import GroundServer
from tests.browser.helpers import login

pytestmark = pytest.mark.browser


def _csp_reports(page: Page) -> list[str]:
    reports: list[str] = []

    def on_console(message: ConsoleMessage) -> None:
        if "Content Security Policy" in message.text or "Refused to" in message.text:
            reports.append(message.text)

    page.on("console", on_console)
    return reports


def test_ui_logs_in_and_goes_live_under_the_policy(page: Page, ground: GroundServer) -> None:
    reports = _csp_reports(page)
    login(page, ground)  # loads the modules, stores the token, opens /ws/ui
    assert reports == []


def test_swagger_ui_renders_the_api_under_the_policy(page: Page, ground: GroundServer) -> None:
    reports = _csp_reports(page)
    page.goto(f"{ground.base_url}/docs")
    expect(page.locator(".swagger-ui .info .title")).to_contain_text("ground station")
    expect(page.locator(".opblock").first).to_be_visible()
    assert reports == []


def test_redoc_renders_the_api_under_the_policy(page: Page, ground: GroundServer) -> None:
    reports = _csp_reports(page)
    page.goto(f"{ground.base_url}/redoc")
    expect(page.locator("h1").first).to_contain_text("ground station")
    expect(page.get_by_role("heading", name="Upload a fence").first).to_be_visible()
    # ReDoc's "powered by" logo is fetched from its CDN; blocking it keeps the page offline.
    assert [r for r in reports if "cdn.redoc.ly" not in r] == []


def test_the_ui_cannot_be_framed(page: Page, ground: GroundServer) -> None:
    reports = _csp_reports(page)
    page.goto(f"{ground.base_url}/healthz")
    page.set_content(f'<iframe id="f" src="{ground.base_url}/"></iframe>')
    page.wait_for_load_state("load")
    assert any("frame-ancestors" in r for r in reports), reports
    expect(page.frame_locator("#f").get_by_role("dialog", name="Operator token")).to_have_count(0)
