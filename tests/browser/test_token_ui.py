"""The Fly panel's link-token controls in Chromium: a new token is shown once and the old one
stops working; a revoked vehicle is refused."""

from __future__ import annotations

import asyncio
from concurrent.futures import ThreadPoolExecutor

import pytest
from playwright.sync_api import Page, expect

from tests.browser.conftest import GroundServer
from tests.browser.helpers import confirm, login
from tests.support.scripted_daemon import ScriptedDaemon

pytestmark = pytest.mark.browser


def _link_result(ground: GroundServer, token: str) -> str:
    """'welcomed' or 'refused': one real vehicle link attempt with ``token``."""

    async def attempt() -> str:
        daemon = ScriptedDaemon(ground.ws_vehicle_url, ground.vehicle_id, token)
        async with daemon:
            await daemon.wait_for(lambda: daemon.welcomes >= 1 or len(daemon.close_codes) >= 1)
        return "welcomed" if daemon.welcomes >= 1 else "refused"

    # Playwright's sync API owns this thread's event loop; the link runs in a thread of its own.
    with ThreadPoolExecutor(max_workers=1) as pool:
        return pool.submit(asyncio.run, attempt()).result(timeout=60)


def test_rotate_then_revoke_from_the_fly_panel(page: Page, ground: GroundServer) -> None:
    login(page, ground)
    page.get_by_role("tab", name="Fly").click()
    page.locator("#fly-vehicle").select_option(ground.vehicle_id)
    card = page.get_by_role("region", name="Link token")

    card.get_by_role("button", name="New token").click()
    confirm(page, "New link token", "Issue new token")
    shown = card.get_by_label("New token (shown only now)")
    expect(shown).to_be_visible()
    new_token = shown.input_value()
    assert len(new_token) >= 16 and new_token != ground.vehicle_token
    assert _link_result(ground, ground.vehicle_token) == "refused"
    assert _link_result(ground, new_token) == "welcomed"

    card.get_by_role("button", name="Revoke token").click()
    confirm(page, "Revoke link token", "Revoke")
    expect(card.get_by_role("status")).to_have_text(f"The token of {ground.vehicle_id} is revoked.")
    expect(shown).to_be_hidden()
    assert _link_result(ground, new_token) == "refused"
