"""The console in a real browser: the real server (uvicorn), the console, headless Chromium.

Each test starts the mission server with the demo office on a free port, the console on
another, opens the console in Debian's Chromium with software WebGL, and checks both sides:
the server (missions, events over its API) and the page (GUI text, viser's scene tree).
Screenshots and timings go to artifacts/console/ (gitignored).
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path
from typing import Any

import pytest

from console.client import wait_for

pytestmark = [pytest.mark.browser, pytest.mark.slow]

DEMO_ROOMS = 21
TERMINAL = {"succeeded", "failed", "cancelled", "interrupted"}


def _no_missions(ctx: Any) -> dict[str, Any]:
    raise AssertionError("this test starts no mission")


# --- page helpers -----------------------------------------------------------------------


def open_console(page: Any, url: str) -> float:
    """Load the console; seconds until viser's renderer has drawn its first frame."""
    t0 = time.perf_counter()
    page.goto(url)
    page.wait_for_function(
        "() => window.__viserTestpoints && window.__viserTestpoints.rendererInfo.render.frame > 0",
        timeout=60_000,
    )
    first_frame = time.perf_counter() - t0
    # viser shows a "software WebGL" toast (true here, by design); hide toasts so the
    # screenshots show the scene. The console reports its own errors in its panel.
    page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
    return first_frame


def scene_names(page: Any) -> list[str]:
    return page.evaluate("() => Object.keys(window.__viserSceneTree.getState())")


def wait_scene(page: Any, js_predicate: str, timeout_ms: int = 30_000) -> None:
    page.wait_for_function(
        "() => { const names = Object.keys(window.__viserSceneTree.getState());"
        f" return ({js_predicate}); }}",
        timeout=timeout_ms,
    )


def input_by_label(page: Any, label: str) -> Any:
    return page.locator(
        f"xpath=//label[normalize-space()='{label}']/ancestor::div[.//input][1]//input"
    ).first


def choose(page: Any, label: str, option: str) -> None:
    """Pick an option of a viser dropdown (a Mantine Select) by its text."""
    input_by_label(page, label).click(timeout=90_000)
    page.get_by_role("option", name=option, exact=True).click(timeout=30_000)


def panel_text(page: Any) -> str:
    return page.evaluate("() => document.body.innerText")


def screenshot(page: Any, path: Path) -> None:
    page.wait_for_timeout(400)  # let the demand-driven renderer settle a frame
    page.screenshot(path=str(path), timeout=120_000)


def record_timing(artifacts: Path, key: str, value: Any, test: str = "e2e") -> None:
    """Add one figure to artifacts/console/timings-<test>.json (one file per test, so
    parallel test workers never overwrite each other's figures)."""
    path = artifacts / f"timings-{test}.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    data[key] = value
    path.write_text(json.dumps(data, indent=2, sort_keys=True))


# --- tests ------------------------------------------------------------------------------


def test_console_page_renders_the_demo_office(api_server, console_app, browser_page, artifacts):
    server = api_server(mission_body=_no_missions)
    console = console_app(server.url, server.tokens["viewer"])
    page = browser_page
    first_frame = open_console(page, console.url)
    wait_scene(page, f"names.filter(n => n.startsWith('/rooms/')).length === {DEMO_ROOMS}")
    names = scene_names(page)
    assert sum(n.startswith("/labels/") for n in names) == DEMO_ROOMS
    assert "/building/walls" in names
    assert "/building/doors" in names
    text = panel_text(page)
    assert "SEEK console" in text and "demo-office" in text
    assert "Start mission" in text and "no stream" in text
    screenshot(page, artifacts / "smoke.png")
    record_timing(artifacts, "first_frame_s", round(first_frame, 3), test="smoke")


def test_mission_from_the_browser_end_to_end(api_server, console_app, browser_page, artifacts):
    server = api_server(mission_pace=2.0)  # 2x real time: poses at 20 Hz of wall time
    console = console_app(server.url, server.tokens["operator"])
    page = browser_page
    first_frame = open_console(page, console.url)
    wait_scene(page, f"names.filter(n => n.startsWith('/rooms/')).length === {DEMO_ROOMS}")
    nodes_before = len(scene_names(page))
    page.wait_for_timeout(1500)  # viser fades new nodes in
    screenshot(page, artifacts / "start.png")

    # Record, in the page, when the robot node's pose changes (epoch ms, x, y).
    page.evaluate(
        """() => {
        window.__seekPoses = [];
        let last = null;
        const tick = () => {
            const r = window.__viserMutable.nodeRefFromName['/robot'];
            if (r) {
                const key = r.position.x.toFixed(4) + ',' + r.position.y.toFixed(4);
                if (key !== last) {
                    last = key;
                    window.__seekPoses.push(
                        [performance.timeOrigin + performance.now(), r.position.x, r.position.y]);
                }
            }
            requestAnimationFrame(tick);
        };
        requestAnimationFrame(tick);
    }"""
    )

    target = input_by_label(page, "Target")
    target.fill("fire extinguisher", timeout=90_000)
    target.press("Enter")
    # Start far from every fire extinguisher, so the mission lasts long enough to watch.
    choose(page, "Start room", "r-office-116")
    assert wait_for(lambda: console.console.gui.target.value == "fire extinguisher", 10)
    assert wait_for(lambda: console.console.gui.start_room.value == "r-office-116", 10)
    page.get_by_role("button", name="Start mission").click()

    # Server side: exactly one mission, for what was typed, on the demo office.
    with server.client() as c:
        assert wait_for(lambda: len(c.get("/api/missions").json()) == 1, 10)
        mission = c.get("/api/missions").json()[0]
    assert mission["target"] == "fire extinguisher"
    assert mission["start"] == {"room": "r-office-116"}
    mid = mission["id"]

    # Mid-mission: the page shows the robot while the mission is running.
    # (The first mission of a process loads the RSN's encoder first: tens of seconds.)
    page.wait_for_function(
        "() => window.__viserSceneTree.getState()['/robot'] !== undefined"
        " && window.__seekPoses.length >= 3"
        " && document.body.innerText.includes(': running')",
        timeout=240_000,
    )
    screenshot(page, artifacts / "mid.png")
    assert "controller:" in panel_text(page)

    with server.client() as c:
        assert wait_for(lambda: c.get(f"/api/missions/{mid}").json()["status"] in TERMINAL, 400)
        final = c.get(f"/api/missions/{mid}").json()
        events = c.get(f"/api/missions/{mid}/events").json()
    # The mission ran to its end on the server (found or not is the planner's business).
    assert final["status"] in {"succeeded", "failed"}, final
    assert final["result"] is not None, final
    kinds = {e["type"] for e in events}
    assert {"state", "pose", "policy", "belief", "controller", "result"} <= kinds

    # Page side: the console saw every event and says how it ended.
    assert wait_for(lambda: console.console.view.last_seq == events[-1]["seq"], 15)
    status = final["status"]
    page.wait_for_function(
        f"() => document.body.innerText.includes('**{status}**'.replaceAll('*', ''))"
        " && document.body.innerText.includes('stream ended')",
        timeout=15_000,
    )
    text = panel_text(page)
    assert ("result: found" if final["result"].get("success") else "result: not found") in text
    names = scene_names(page)
    assert len(names) > nodes_before
    assert "/policy/route" in names or "/policy/arrows" in names
    detections = {e["payload"].get("object_id") for e in events if e["type"] == "detection"}
    drawn = [n for n in names if n.startswith("/detections/") and not n.endswith("/label")]
    assert len(drawn) == len(detections)
    screenshot(page, artifacts / "end.png")

    # Pose latency: server publish time (event t) -> the page's robot node at that pose.
    poses = [e for e in events if e["type"] == "pose"]
    seen = page.evaluate("() => window.__seekPoses")
    latencies = []
    for t_ms, x, y in seen:
        # The latest pose event at this position published before the page showed it.
        before = [
            e["t"]
            for e in poses
            if abs(e["payload"]["x"] - x) < 2e-4
            and abs(e["payload"]["y"] - y) < 2e-4
            and e["t"] <= t_ms / 1000.0
        ]
        if before:
            latencies.append(t_ms / 1000.0 - max(before))
    assert len(latencies) >= 5
    lat = sorted(latencies)
    record_timing(artifacts, "first_frame_s", round(first_frame, 3))
    record_timing(
        artifacts,
        "pose_to_view_ms",
        {
            "n": len(lat),
            "median": round(1000 * statistics.median(lat), 1),
            "p95": round(1000 * lat[int(0.95 * (len(lat) - 1))], 1),
            "max": round(1000 * lat[-1], 1),
            "pose_events": len(poses),
        },
    )
    lag = sorted(console.console.pose_draw_lag_s)
    record_timing(
        artifacts,
        "pose_to_console_draw_ms",
        {
            "n": len(lag),
            "median": round(1000 * statistics.median(lag), 1),
            "p95": round(1000 * lag[int(0.95 * (len(lag) - 1))], 1),
        },
    )
    record_timing(artifacts, "load_average_1min", round(os.getloadavg()[0], 2))
    # The view converged on the robot's last pose, and it followed it live, not in bulk
    # at the end: a loose bound, as software WebGL on a shared 2-core machine is slow.
    last = poses[-1]["payload"]
    page.wait_for_function(
        "([x, y]) => { const r = window.__viserMutable.nodeRefFromName['/robot'];"
        " return Math.abs(r.position.x - x) < 1e-4 && Math.abs(r.position.y - y) < 1e-4; }",
        arg=[last["x"], last["y"]],
        timeout=10_000,
    )
    assert statistics.median(lat) < 5.0

    # Replay of the finished mission from its stored events, from the page's buttons.
    page.get_by_role("button", name="Load replay").click()
    page.get_by_text("Replay", exact=True).click()  # open the folder to show the slider
    n = len(events)
    page.wait_for_function(
        f"() => document.body.innerText.includes('event {n} / {n}')", timeout=60_000
    )
    assert "replay" in panel_text(page)
    assert wait_for(lambda: console.console.view.events_applied == n, 10)
    screenshot(page, artifacts / "replay.png")


def test_page_shows_stream_lost_and_recovers(api_server, console_app, browser_page, artifacts):
    server = api_server(mission_pace=1.0)
    console = console_app(server.url, server.tokens["operator"])
    page = browser_page
    open_console(page, console.url)
    wait_scene(page, f"names.filter(n => n.startsWith('/rooms/')).length === {DEMO_ROOMS}")
    target = input_by_label(page, "Target")
    target.fill("fire extinguisher", timeout=90_000)
    target.press("Enter")
    assert wait_for(lambda: console.console.gui.target.value == "fire extinguisher", 10)
    page.get_by_role("button", name="Start mission").click()
    page.wait_for_function("() => document.body.innerText.includes('stream live')", timeout=240_000)
    wait_scene(page, "names.includes('/robot')", 240_000)
    server.stop()
    page.wait_for_function(
        "() => document.body.innerText.includes('STREAM LOST')"
        " && document.body.innerText.includes('server unreachable')",
        timeout=60_000,
    )
    screenshot(page, artifacts / "lost.png")
    server.start()
    page.wait_for_function(
        "() => document.body.innerText.includes('stream ended')"
        " && document.body.innerText.includes('interrupted')"
        " && !document.body.innerText.includes('server unreachable')",
        timeout=60_000,
    )
    screenshot(page, artifacts / "recovered.png")
