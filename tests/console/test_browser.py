"""The console in a real browser: the real server (uvicorn), the console, headless Chromium.

Each test starts the mission server with the demo office on a free port, the console on
another, opens the console in Debian's Chromium with software WebGL at 1400x900 and at
1024x700, and checks both sides: the server (missions, events over its API) and the page
(GUI text, viser's scene tree, what the page's own three.js camera puts where on screen).
Screenshots and timings go to artifacts/console/ (gitignored).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest

from console.client import wait_for
from server.bench.console_latency import (
    GOAL_FIRST_FRAME_S,
    GOAL_POSE_TO_PAGE_MS,
    PAGE_PROBE_JS,
    page_load_figures,
    pose_latencies,
    summary_ms,
)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

DEMO_ROOMS = 21
# The building is in the page's scene: the room slabs (a few meshes, one per belief
# colour, sent before the labels), every room's label and the walls.
BUILDING_IN_SCENE = (
    "names.some(n => n.startsWith('/rooms/')) && names.includes('/building/walls')"
    f" && names.filter(n => n.startsWith('/labels/')).length === {DEMO_ROOMS}"
)
TERMINAL = {"succeeded", "not_found", "failed", "cancelled", "interrupted"}
VIEWPORTS = [(1400, 900), (1024, 700)]
VIEWPORT_IDS = ["1400x900", "1024x700"]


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
        polling="raf",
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


def wait_panel(page: Any, needle: str, timeout_ms: int = 30_000) -> str:
    """The page's text once it shows `needle`: a tab's GUI panel arrives on purpose after
    its building (console.app.PANEL_AFTER_BUILDING_S), so a test that saw the building
    waits for the panel rather than reading it at once."""
    page.wait_for_function(
        "(needle) => document.body.innerText.includes(needle)", arg=needle, timeout=timeout_ms
    )
    return panel_text(page)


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


def record_latency(artifacts: Path, viewport: str, run: dict[str, Any]) -> None:
    """Add one viewport's latency figures to artifacts/console/latency.json (the file
    `seek bench console` writes too; `source` says which produced it)."""
    path = artifacts / "latency.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    if data.get("source") != "pytest":
        data = {"source": "pytest", "command": "pytest tests/console/test_browser.py", "runs": []}
    data["runs"] = [r for r in data["runs"] if r.get("viewport") != viewport]
    data["runs"].append({"viewport": viewport, **run})
    data["goals"] = {"pose_to_page_median_ms": GOAL_POSE_TO_PAGE_MS,
                     "first_frame_s": GOAL_FIRST_FRAME_S}  # fmt: skip
    path.write_text(json.dumps(data, indent=2, sort_keys=True))


def tab_session(console: Any, n: int = 1, timeout: float = 30.0) -> Any:
    """The console's session of the (n-th) browser tab, once it has connected."""
    c = console.console
    assert wait_for(lambda: sum(k is not None for k in c.sessions) >= n, timeout)
    keys = sorted(k for k in c.sessions if k is not None)
    return c.sessions[keys[n - 1]]


# What the page's own camera shows where: every visible label's box (text measured with
# the page's canvas font, as viser's label renderer lays it out), the robot's screen
# point, and the building's corners. Coordinates in CSS px of the canvas.
SCREEN_JS = """
() => {
  const m = window.__viserMutable, cam = m.camera, st = window.__viserSceneTree.getState();
  const root = m.nodeRefFromName[''] || m.nodeRefFromName['/'];
  const canvas = m.canvas || document.querySelector('canvas');
  const rect = canvas.getBoundingClientRect();
  const V = root.position.constructor;
  const toScreen = (w) => {
    const p = w.clone().project(cam);
    return [(p.x + 1) / 2 * rect.width, (1 - p.y) / 2 * rect.height, p.z];
  };
  const local = (xyz) => root.localToWorld(new V(xyz[0], xyz[1], xyz[2]));
  const font = '-apple-system, BlinkMacSystemFont, "Segoe UI", "Roboto", '
    + '"Helvetica Neue", Arial, sans-serif';
  const ctx = document.createElement('canvas').getContext('2d');
  const labels = [];
  for (const [name, node] of Object.entries(st)) {
    const msg = node && node.message;
    if (!msg || msg.type !== 'LabelMessage' || !node.effectiveVisibility) continue;
    const pose = m.nodePoseData[name];
    if (!pose) continue;
    const pr = msg.props, em = 12 * pr.font_screen_scale;
    ctx.font = `${em}px ${font}`;
    const lines = pr.text.split('\\n');
    const probe = ctx.measureText('Mg');
    const lh = (probe.fontBoundingBoxAscent || em * 0.8)
      + (probe.fontBoundingBoxDescent || em * 0.25);
    const pad = 0.2 * lh;
    const w = Math.max(...lines.map((l) => ctx.measureText(l).width)) + pad;
    const h = lh * lines.length + pad;
    const [u, v, z] = toScreen(local(pose.position));
    if (z > 1) continue;
    let y0 = v - h / 2;
    if (pr.anchor === 'bottom-center') y0 = v - h;
    if (pr.anchor === 'top-center') y0 = v;
    labels.push({name, text: pr.text, box: [u - w / 2, y0, u + w / 2, y0 + h]});
  }
  let robot = null;
  const r = m.nodeRefFromName['/robot'];
  if (r) { const wp = new V(); r.getWorldPosition(wp); robot = toScreen(wp).slice(0, 2); }
  return {labels, robot, width: rect.width, height: rect.height};
}
"""


def screen_state(page: Any) -> dict[str, Any]:
    return page.evaluate(SCREEN_JS)


def overlaps(a: list[float], b: list[float]) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def check_legible(page: Any, where: str) -> dict[str, Any]:
    """No two visible labels overlap, and none covers the robot's screen point."""
    s = screen_state(page)
    labels = s["labels"]
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            assert not overlaps(a["box"], b["box"]), (where, a, b)
    if s["robot"] is not None:
        u, v = s["robot"]
        for a in labels:
            x0, y0, x1, y1 = a["box"]
            assert not (x0 <= u <= x1 and y0 <= v <= y1), (where, "label over the robot", a)
    return s


def corners_on_screen(page: Any, layout: Any) -> list[list[float]]:
    """Screen points of the building's bounding corners, projected by the page's camera."""
    x0, y0, x1, y1 = layout.bounds
    pts = [[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (0.0, 1.1)]
    return page.evaluate(
        """(pts) => { const m = window.__viserMutable, cam = m.camera;
        const root = m.nodeRefFromName[''] || m.nodeRefFromName['/'];
        const rect = (m.canvas || document.querySelector('canvas')).getBoundingClientRect();
        const V = root.position.constructor;
        return pts.map((q) => { const p = root.localToWorld(new V(q[0], q[1], q[2])).project(cam);
          return [(p.x + 1) / 2 * rect.width, (1 - p.y) / 2 * rect.height]; }); }""",
        pts,
    )


def wait_camera_still(page: Any, timeout_s: float = 30.0) -> None:
    """Wait until the page's camera stops moving (viser animates camera moves)."""
    last = None
    deadline = time.monotonic() + timeout_s
    page.wait_for_timeout(500)
    while time.monotonic() < deadline:
        pos = page.evaluate("() => window.__viserMutable.camera.position.toArray()")
        if last is not None and max(abs(a - b) for a, b in zip(pos, last, strict=True)) < 1e-3:
            return
        last = pos
        page.wait_for_timeout(700)
    raise AssertionError("the camera kept moving")


# --- tests ------------------------------------------------------------------------------


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=VIEWPORT_IDS)
def test_console_page_renders_the_demo_office(
    api_server, console_app, browser_page, artifacts, viewport, monkeypatch
):
    w, h = viewport
    server = api_server(mission_body=_no_missions)
    console = console_app(server.url, server.tokens["viewer"])
    page = browser_page
    page.set_viewport_size({"width": w, "height": h})
    first_frame = open_console(page, console.url)
    wait_scene(page, BUILDING_IN_SCENE)
    names = scene_names(page)
    assert sum(n.startswith("/labels/") for n in names) == DEMO_ROOMS
    assert "/building/walls" in names and "/building/doors" in names
    text = wait_panel(page, "Start mission")
    assert "SEEK console" in text and "demo-office" in text
    assert "Start mission" in text and "no stream" in text
    assert "P(target in room)" in text and "steps of 0.1" in text  # the legend
    # The camera shows the whole building at this size (after the tab reported it).
    tab = tab_session(console)
    layout = tab.scene.layout
    # Every room is in one of the few room meshes (one per belief colour), exactly once.
    meshes = tab.scene.room_meshes()
    assert all(n in names for n in meshes), (meshes.keys(), names)
    drawn = [r for rooms in meshes.values() for r in rooms]
    assert sorted(drawn) == sorted(layout.rooms)
    assert wait_for(lambda: tab._camera_size is not None, 30)
    wait_camera_still(page)  # viser animates the move to the fitted view
    state = check_legible(page, f"start {w}x{h}")
    for u, v in corners_on_screen(page, layout):
        assert 0 <= u <= state["width"] and 0 <= v <= state["height"], (u, v, state)
    # Labels were thinned out, not all dropped: the big rooms keep theirs.
    shown = {a["text"].split("\n")[0] for a in state["labels"]}
    assert {"Kitchen", "Reception", "Corridor 1.02"} <= shown, shown
    screenshot(page, artifacts / f"smoke-{w}x{h}.png")

    # A click on a room whose label the declutter hid shows its full label (viser offers
    # clicks on scene nodes, no hover callback), and the view stays legible.
    import console.scene

    monkeypatch.setattr(console.scene, "TIP_SECONDS", 60.0)  # a slow page still shows it
    placements = tab.scene.placements
    rooms = [k for k in placements if k.startswith("room:")]
    candidates = [k for k in rooms if placements[k].text is None] + [
        k for k in rooms if placements[k].text is not None
    ]
    rect = page.evaluate(
        "() => { const r = (window.__viserMutable.canvas || document.querySelector('canvas'))"
        ".getBoundingClientRect(); return [r.left, r.top]; }"
    )
    shown = None
    for key in candidates[:6]:
        room = layout.rooms[key.split(":", 1)[1]]
        (u, v), *_ = corners_on_screen(page, _Box([*room.centroid, room.z]))
        page.mouse.click(rect[0] + u, rect[1] + v)
        if wait_for(lambda key=key: tab.scene.tip_of == key, 5):
            shown = key
            break
    assert shown is not None, "no click on a room showed its label"
    full = tab.scene._label_items[shown].texts[0]
    page.wait_for_function(
        "(t) => Object.values(window.__viserSceneTree.getState()).some("
        "(n) => n && n.message && n.message.type === 'LabelMessage'"
        " && n.message.props.text === t && n.effectiveVisibility)",
        arg=full,
        timeout=15_000,
    )
    page.wait_for_timeout(500)
    check_legible(page, f"tip {w}x{h}")
    screenshot(page, artifacts / f"tip-{w}x{h}.png")
    record_timing(artifacts, f"first_frame_s_{w}x{h}", round(first_frame, 3), test="smoke")
    record_timing(artifacts, "load_average_1min", round(os.getloadavg()[0], 2), test="smoke")
    assert first_frame < 30.0, (first_frame, os.getloadavg())  # figure above; goal 1 s


# Counts the building's messages as the page's WebSocket worker hands them over, and when
# the page sent its first camera message (viser's `on_client_connect` waits for that one).
SOCKET_OPEN_JS = """
(() => {
  const t = window.__seekSocket = {walls: 0, wallsAt: null, cameraAt: null};
  const W = window.Worker;
  window.Worker = function (url, opts) {
    const w = new W(url, opts);
    const post = w.postMessage.bind(w);
    w.postMessage = (d, tr) => {
      if (d && d.type === 'send' && d.message && d.message.type === 'ViewerCameraMessage'
          && t.cameraAt === null) t.cameraAt = performance.now();
      return post(d, tr);
    };
    w.addEventListener('message', (e) => {
      if (!e.data || e.data.type !== 'message_batch') return;
      for (const m of e.data.messages) {
        if (m.type === 'MeshMessage' && m.name === '/building/walls') {
          t.walls += 1;
          if (t.wallsAt === null) t.wallsAt = performance.now();
        }
      }
    });
    return w;
  };
  window.Worker.prototype = W.prototype;
})();
"""


def test_new_tab_gets_its_building_when_its_socket_opens(
    api_server, console_app, browser_page, artifacts
):
    """viser 1.1.1 calls `on_client_connect` only after the page's first camera message;
    the console sends a new tab its building when the tab's socket opens (a connection-
    level hook), and the tab's session keeps that scene: the page gets the building once,
    clicks on it still reach the console, and the panel follows."""
    server = api_server(mission_body=_no_missions)
    console = console_app(server.url, server.tokens["viewer"])
    c = console.console
    # The console has the first site's meshes before the page opens (as in a deployment).
    assert wait_for(
        lambda: c.connected and c.cached_layout(c.preferred_site() or "") is not None, 60
    )
    page = browser_page
    page.set_viewport_size({"width": 1024, "height": 700})
    page.add_init_script(PAGE_PROBE_JS)
    page.add_init_script(SOCKET_OPEN_JS)
    page.goto(console.url)
    load = page_load_figures(page, timeout_ms=60_000)
    tab = tab_session(console)
    assert tab.building_at_socket_open
    assert tab.site_id == c.preferred_site() and tab.scene.layout is not None
    wait_panel(page, "Start mission")
    page.wait_for_timeout(1000)  # anything the session sent after the panel has arrived
    seen = page.evaluate("() => window.__seekSocket")
    assert seen["walls"] == 1, seen  # sent once: the session did not build it again
    # A click on a room still reaches the console (the click handlers are the early
    # scene's): the room's full label is shown.
    wait_for(lambda: tab._camera_size is not None, 30)
    wait_camera_still(page)
    rect = page.evaluate(
        "() => { const r = (window.__viserMutable.canvas || document.querySelector('canvas'))"
        ".getBoundingClientRect(); return [r.left, r.top]; }"
    )
    clicked = None
    for rid, room in list(tab.scene.layout.rooms.items())[:6]:
        (u, v), *_ = corners_on_screen(page, _Box([*room.centroid, room.z]))
        page.mouse.click(rect[0] + u, rect[1] + v)
        if wait_for(lambda rid=rid: tab.scene.tip_of == f"room:{rid}", 5):
            clicked = rid
            break
    assert clicked is not None, "no click on a room reached the console"
    record_timing(
        artifacts,
        "socket_open_1024x700",
        {
            **load,
            "walls_arrived_s": round(seen["wallsAt"] / 1000.0, 3),
            "first_camera_message_s": round((seen["cameraAt"] or 0) / 1000.0, 3),
            "load_average_1min": round(os.getloadavg()[0], 2),
        },
        test="socket-open",
    )


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=VIEWPORT_IDS)
def test_mission_from_the_browser_finds_the_target_end_to_end(
    api_server, console_app, browser_page, artifacts, viewport
):
    w, h = viewport
    tag = f"{w}x{h}"
    server = api_server(mission_pace=2.0)  # 2x real time: poses at 20 Hz of wall time
    console = console_app(server.url, server.tokens["operator"])
    page = browser_page
    page.set_viewport_size({"width": w, "height": h})
    page.add_init_script(PAGE_PROBE_JS)  # page-load times and the robot's poses, in the page
    open_console(page, console.url)
    wait_scene(page, BUILDING_IN_SCENE)
    load_figures = page_load_figures(page)
    tab = tab_session(console)
    nodes_before = len(scene_names(page))
    page.wait_for_timeout(1500)  # viser fades new nodes in

    target = input_by_label(page, "Target")
    target.fill("fire extinguisher", timeout=90_000)
    target.press("Enter")
    # Start far from every fire extinguisher, so the mission lasts long enough to watch.
    choose(page, "Start room", "Office 1.16")  # rooms are listed by label
    assert wait_for(lambda: tab.gui.target.value == "fire extinguisher", 10)
    assert wait_for(lambda: tab.gui.selected_start_room() == "r-office-116", 10)
    page.get_by_role("button", name="Start mission").click()
    frames0 = page.evaluate("() => window.__viserTestpoints.rendererInfo.render.frame")
    wall0 = time.monotonic()

    # Server side: exactly one mission, for what was typed, on the demo office. (The page
    # shows the building within seconds of the server's start, before the server has
    # loaded the target resolver the first POST /api/missions waits for: tens of seconds
    # on a loaded machine.)
    with server.client() as c:
        assert wait_for(lambda: len(c.get("/api/missions").json()) == 1, 120)
        mission = c.get("/api/missions").json()[0]
    assert mission["target"] == "fire extinguisher"
    assert mission["start"] == {"room": "r-office-116"}
    mid = mission["id"]
    # The picker follows the mission just started.
    assert wait_for(lambda: tab.gui.selected_mission() == mid, 10)

    # Mid-mission: the robot moves, a camera image has arrived, progress is shown.
    # (The first mission of a process loads the RSN's encoder first: tens of seconds.)
    page.wait_for_function(
        "() => window.__viserSceneTree.getState()['/robot'] !== undefined"
        " && window.__seekProbe.poses.length >= 3"
        " && document.body.innerText.includes(': running')",
        timeout=240_000,
    )
    page.wait_for_function(
        "() => { const i = document.querySelector('img.seek-camera-rgb');"
        " return i && i.complete && i.naturalWidth > 0; }",
        timeout=30_000,
    )
    assert page.locator("img.seek-camera-semantic").count() == 1
    text = panel_text(page)
    assert "rooms visited" in text and "distance walked" in text
    assert "probability left in rooms not yet searched" in text and "robot: walking" in text
    # Legible while it moves: sample the screen a few times.
    for k in range(4):
        check_legible(page, f"mid {tag} #{k}")
        page.wait_for_timeout(700)
    screenshot(page, artifacts / f"mid-{tag}.png")

    with server.client() as c:
        assert wait_for(lambda: c.get(f"/api/missions/{mid}").json()["status"] in TERMINAL, 400)
        final = c.get(f"/api/missions/{mid}").json()
        events = c.get(f"/api/missions/{mid}/events").json()
    # The mission this test is named for: the robot finds the fire extinguisher (from
    # Office 1.16 the simulated robot is deterministic given its seed; `seek sim run`
    # finds it in Reception).
    assert final["status"] == "succeeded", final
    assert final["result"]["success"] is True, final
    kinds = {e["type"] for e in events}
    assert {"state", "pose", "policy", "belief", "controller", "camera", "progress"} <= kinds
    assert "result" in kinds
    # >= 1 camera image per wall-clock second while running.
    cams = [e["t"] for e in events if e["type"] == "camera"]
    running = [e["t"] for e in events if e["type"] == "pose"]
    assert len(cams) >= 0.9 * (running[-1] - running[0]), (len(cams), running[-1] - running[0])

    frames = page.evaluate("() => window.__viserTestpoints.rendererInfo.render.frame") - frames0
    fps = frames / (time.monotonic() - wall0)
    # Page side: the console saw every event and says how it ended.
    assert wait_for(lambda: tab.view.last_seq == events[-1]["seq"], 15)
    page.wait_for_function(
        "() => { const r = document.getElementById('seek-result');"
        " return r && r.dataset.success === 'true'"
        " && document.body.innerText.includes('stream ended'); }",
        timeout=15_000,
    )
    text = panel_text(page)
    assert "FOUND: fire extinguisher" in text and "SPL" in text
    assert "Found the fire extinguisher in " in text  # why, in plain words
    # The policy and route are gone once the mission ended; the path walked stays.
    wait_scene(page, "!names.some(n => n.startsWith('/policy'))", 15_000)
    names = scene_names(page)
    assert "/trail" in names and len(names) > nodes_before
    detections = {e["payload"].get("object_id") for e in events if e["type"] == "detection"}
    drawn = [n for n in names if n.startswith("/detections/")]
    assert len(drawn) == len(detections)
    page.wait_for_timeout(800)
    check_legible(page, f"end {tag}")
    screenshot(page, artifacts / f"end-{tag}.png")

    # "Show where" brings the camera to the object found.
    found = final["result"]["found"]["position"]
    page.get_by_role("button", name="Show where").click()
    wait_camera_still(page)
    s = screen_state(page)
    uv = corners_on_screen(page, _Box(found))[0]
    screenshot(page, artifacts / f"found-{tag}.png")
    assert 0.2 * s["width"] < uv[0] < 0.8 * s["width"], (uv, s["width"])
    assert 0.2 * s["height"] < uv[1] < 0.8 * s["height"], (uv, s["height"])
    check_legible(page, f"show where {tag}")

    # Latency (issue 17, item 5): recorded with the load, not asserted against the goals
    # (performance goals are `seek bench console`'s); asserted: the measurement worked.
    seen = page.evaluate("() => window.__seekProbe.poses")
    lat = pose_latencies(events, seen)
    trace = [tr for tr in tab.console.pose_trace if tr[0] == mid]
    load = round(os.getloadavg()[0], 2)
    record_latency(
        artifacts,
        tag,
        {
            "page_load": load_figures,
            "pose_ms": {
                "console_received": summary_ms([rcv - t for _, _, t, rcv, _ in trace]),
                "console_drawn": summary_ms([d - t for _, _, t, _, d in trace if d is not None]),
                "page": summary_ms(lat),
            },
            "page_fps": round(fps, 2),
            "load_average_1m": load,
            "meets_goals": {
                "pose_to_page_median": summary_ms(lat)["median"] <= GOAL_POSE_TO_PAGE_MS,
                "first_frame": load_figures["building_frame_s"] <= GOAL_FIRST_FRAME_S,
            },
        },
    )
    assert len(lat) >= 5, (len(lat), len(seen))  # the page followed the robot live...
    assert all(0.0 < x < 60.0 for x in lat), summary_ms(lat)  # ...after each publication
    assert len(trace) >= len(lat) and all(rcv >= t for _, _, t, rcv, _ in trace)
    ff = load_figures
    assert 0.0 < ff["first_frame_s"] <= ff["building_frame_s"] < 120.0, ff

    # Replay follows: Load replay opens the Replay folder on this very mission.
    page.get_by_role("button", name="Load replay").click()
    n = len(events)
    page.wait_for_function(
        f"() => document.body.innerText.includes('event {n} / {n}')", timeout=60_000
    )
    assert tab.stream_state == "replay" and tab.view.mission_id == mid
    assert wait_for(lambda: tab.view.events_applied == n, 10)
    assert page.get_by_text("Play / Pause").is_visible()  # the folder is open
    text = panel_text(page)
    assert f"replay of mission {mid}" in text and "FOUND: fire extinguisher" in text
    screenshot(page, artifacts / f"replay-{tag}.png")


class _Box:
    """A one-point 'layout' so `corners_on_screen` projects a single point."""

    def __init__(self, p: list[float]) -> None:
        self.bounds = (p[0], p[1], p[0], p[1])


def test_each_tab_has_its_own_state(api_server, console_app, browser_page, artifacts):
    server = api_server(mission_pace=1.0)
    console = console_app(server.url, server.tokens["operator"])
    page_a = browser_page
    open_console(page_a, console.url)
    a = tab_session(console, 1)
    page_b = page_a.context.browser.new_page(viewport={"width": 1024, "height": 700})
    open_console(page_b, console.url)
    b = tab_session(console, 2)
    assert a is not b and a.gui is not b.gui
    for page in (page_a, page_b):
        wait_scene(page, BUILDING_IN_SCENE)

    # Typing in one tab leaves the other's target box empty.
    input_by_label(page_a, "Target").fill("fire ext", timeout=90_000)
    assert wait_for(lambda: a.gui.target.value == "fire ext", 10)
    page_b.wait_for_timeout(500)
    assert input_by_label(page_b, "Target").input_value() == ""
    assert b.gui.target.value == ""
    input_by_label(page_a, "Target").fill("fire extinguisher")
    input_by_label(page_b, "Target").fill("coffee mug")
    assert wait_for(lambda: a.gui.target.value == "fire extinguisher", 10)
    assert wait_for(lambda: b.gui.target.value == "coffee mug", 10)
    assert input_by_label(page_a, "Target").input_value() == "fire extinguisher"

    # A mission started in tab A is watched in A only; B's status and picker stay its own.
    page_a.get_by_role("button", name="Start mission").click()
    with server.client() as c:
        assert wait_for(lambda: len(c.get("/api/missions").json()) == 1, 120)
        mid = c.get("/api/missions").json()[0]["id"]
    assert wait_for(lambda: a.view.mission_id == mid, 10)
    page_a.wait_for_function(
        "() => document.body.innerText.includes('stream live')", timeout=240_000
    )
    assert b.view.mission_id is None and b.stream_state == "idle"
    text_b = panel_text(page_b)
    assert "Mission: none" in text_b and "stream live" not in text_b
    assert "coffee mug" == input_by_label(page_b, "Target").input_value()
    screenshot(page_a, artifacts / "tabs-a.png")
    screenshot(page_b, artifacts / "tabs-b.png")
    with server.client("operator") as c:
        c.post(f"/api/missions/{mid}/cancel")
    page_b.close()


def test_page_shows_stream_lost_and_recovers(api_server, console_app, browser_page, artifacts):
    server = api_server(mission_pace=1.0)
    console = console_app(server.url, server.tokens["operator"])
    page = browser_page
    open_console(page, console.url)
    wait_scene(page, BUILDING_IN_SCENE)
    tab = tab_session(console)
    target = input_by_label(page, "Target")
    target.fill("fire extinguisher", timeout=90_000)
    target.press("Enter")
    assert wait_for(lambda: tab.gui.target.value == "fire extinguisher", 10)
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
        timeout=180_000,  # the restarted server reloads the RSN first
    )
    # The banner says how it ended (drawn by the console's draw thread, a moment later).
    tab_ok = wait_for(lambda: "INTERRUPTED" in tab.gui.result.content, 30)
    assert tab_ok, (tab.view.status, tab.view.result, tab.gui.result.content[:300])
    page.wait_for_function("() => document.body.innerText.includes('INTERRUPTED')", timeout=30_000)
    screenshot(page, artifacts / "recovered.png")


def test_mission_from_the_browser_by_room_name_and_synonym(
    api_server, console_app, browser_page, artifacts
):
    """Issue 14: the start room picked by its name, the target typed as a synonym ("AED" for
    the site's "defibrillator"): the mission starts there, searches for the class, says so
    on the page, and finds it."""
    server = api_server(mission_pace=8.0)
    console = console_app(server.url, server.tokens["operator"])
    page = browser_page
    open_console(page, console.url)
    wait_scene(page, BUILDING_IN_SCENE)
    tab = tab_session(console)
    target = input_by_label(page, "Target")
    target.fill("AED", timeout=90_000)
    target.press("Enter")
    choose(page, "Start room", "Reception")
    assert wait_for(lambda: tab.gui.selected_start_room() == "r-reception", 10)
    page.wait_for_function(
        "() => document.body.innerText.includes('room id r-reception')", timeout=15_000
    )
    page.get_by_role("button", name="Start mission").click()

    with server.client() as c:
        assert wait_for(lambda: len(c.get("/api/missions").json()) == 1, 30)
        mission = c.get("/api/missions").json()[0]
    assert mission["start"] == {"room": "r-reception"}
    resolved = mission["target_resolved"]
    assert resolved["class"] == "defibrillator" and "defibrillator" in resolved["matches"]
    assert resolved["known"] is True
    page.wait_for_function(
        "() => document.body.innerText.includes('searching for: defibrillator (from ')",
        timeout=30_000,
    )
    screenshot(page, artifacts / "synonym-start.png")
    mid = mission["id"]
    with server.client() as c:
        assert wait_for(lambda: c.get(f"/api/missions/{mid}").json()["status"] in TERMINAL, 400)
        final = c.get(f"/api/missions/{mid}").json()
    assert final["status"] == "succeeded", final
    assert final["result"]["target_resolved"]["query"] == "aed"
    page.wait_for_function(
        "() => document.body.innerText.includes('result: found')", timeout=30_000
    )
    screenshot(page, artifacts / "synonym-end.png")
