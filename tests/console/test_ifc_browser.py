"""The console draws a building imported from BIM: an IFC model written by the test is
uploaded through `POST /api/sites/import?format=ifc`, chosen in the console and drawn in
headless Chromium (screenshot in artifacts/console/ifc-building.png)."""

from __future__ import annotations

from typing import Any

import httpx
import pytest

from tests.console.test_browser import (
    choose,
    open_console,
    scene_names,
    screenshot,
    wait_panel,
    wait_scene,
)

pytestmark = [pytest.mark.browser, pytest.mark.slow]


def _no_missions(ctx: Any) -> dict[str, Any]:
    raise AssertionError("this test starts no mission")


def test_console_draws_an_imported_ifc_building(
    api_server: Any, console_app: Any, browser_page: Any, artifacts: Any
) -> None:
    from mission.generate import GeneratorParams, generate_site
    from server.bench.bim_model import BimWriteParams, write_bim_model

    server = api_server(mission_body=_no_missions)
    admin, _ = server.app.state.seek.store.create_token("ifc test admin", "admin")
    truth = generate_site(GeneratorParams(kind="office", n_rooms=16, floors=2, seed=2))
    model = write_bim_model(
        truth, BimWriteParams(unit="millimetre", rotation_deg=30, offset=(40.0, 10.0, 0.0))
    )
    r = httpx.post(
        f"{server.url}/api/sites/import",
        params={"format": "ifc", "name": "BIM office"},
        content=str(model.to_string()).encode(),
        headers={
            "Authorization": f"Bearer {admin}",
            "Content-Type": "application/x-step",
        },
        timeout=60,
    )
    assert r.status_code == 201, r.text
    site_id = r.json()["id"]
    assert r.json()["report"]["storeys"] == 2
    console = console_app(server.url, server.tokens["viewer"])
    page = browser_page
    open_console(page, console.url)
    choose(page, "Site", f"BIM office (#{site_id})")
    page.wait_for_function(
        "() => document.body.innerText.includes('BIM office') &&"
        " document.body.innerText.includes('16 rooms')",
        timeout=60_000,
    )
    wait_scene(
        page,
        "names.some(n => n.startsWith('/rooms/'))"
        " && names.filter(n => n.startsWith('/labels/')).length === 16",
    )
    names = scene_names(page)
    assert sum(n.startswith("/labels/") for n in names) == 16
    assert "/building/walls" in names and "/building/doors" in names
    wait_panel(page, "BIM office")  # times out (fails) when the panel never names the site
    page.mouse.move(5, 5)  # no dropdown tooltip over the panel in the screenshot
    screenshot(page, artifacts / "ifc-building.png")
