"""The console against the real server (uvicorn, free port), without a browser.

Drives `Console` the way its GUI callbacks do and checks the server side over REST: start
and cancel, replay of a stored mission (scrub = folding the first k events), and the
event stream surviving a server restart with a visible "stream lost" state in between.
"""

from __future__ import annotations

import pytest

from console.client import wait_for
from console.state import MissionView

pytestmark = pytest.mark.slow

TERMINAL = {"succeeded", "not_found", "failed", "cancelled", "interrupted"}


def _session(handle):
    """The console's server-scope session: the GUI and view a script (no browser) drives."""
    return handle.console.session()


def _ready(console) -> None:
    assert wait_for(lambda: console.site_id is not None and console.scene.layout, 30)


def test_start_then_cancel_from_the_console(api_server, console_app):
    server = api_server(mission_pace=1.0)
    console = _session(console_app(server.url, server.tokens["operator"]))
    _ready(console)
    # Suggestions: the RSN's known objects, from GET /api/rsn/objects.
    with server.client() as c:
        # The first call waits for the RSN to load (tens of seconds on a loaded machine).
        rsn_objects = c.get("/api/rsn/objects", timeout=240).json()
    assert "fire extinguisher" in rsn_objects
    assert wait_for(lambda: console.gui.known_objects == sorted(set(rsn_objects)), 30)
    console.gui.target.value = "fire ext"
    assert wait_for(lambda: "fire extinguisher" in console.gui.suggestions.options, 5)
    console.gui.suggestions.value = "fire extinguisher"  # picking one fills the target
    assert wait_for(lambda: console.gui.target.value == "fire extinguisher", 5)
    console.gui.start_room.value = "Kitchen"  # rooms are listed by label
    assert console.gui.selected_start_room() == "r-kitchen"
    console.start_mission()
    mid = console.view.mission_id
    assert mid is not None
    with server.client() as c:
        m = c.get(f"/api/missions/{mid}").json()
        assert m["target"] == "fire extinguisher" and m["start"] == {"room": "r-kitchen"}
        assert wait_for(lambda: console.view.pose is not None, 180)
        assert console.view.pose.room == "r-kitchen" or console.view.trail
        console.cancel_mission()
        assert wait_for(lambda: c.get(f"/api/missions/{mid}").json()["status"] == "cancelled", 10)
    assert wait_for(lambda: console.view.status == "cancelled", 10)
    assert wait_for(lambda: console.stream_state == "closed", 10)
    assert wait_for(lambda: "**cancelled**" in console.gui.status.content, 5)


def test_start_without_target_or_token_role_is_refused_visibly(api_server, console_app):
    server = api_server(mission_pace=1.0)
    console = _session(console_app(server.url, server.tokens["viewer"]))
    _ready(console)
    console._safe(console.start_mission)()
    assert "type a target" in console.gui.message.content
    console.gui.target.value = "fire extinguisher"
    console._safe(console.start_mission)()  # a viewer token may not start missions
    assert "403" in console.gui.message.content
    with server.client() as c:
        assert c.get("/api/missions").json() == []


def test_replay_scrub_and_play(api_server, console_app):
    server = api_server(mission_pace=0.0)  # as fast as the machine allows
    with server.client("operator") as c:
        mid = c.post("/api/missions", json={"site_id": "1", "target": "coffee mug"}).json()["id"]
        assert wait_for(lambda: c.get(f"/api/missions/{mid}").json()["status"] in TERMINAL, 300)
        events = c.get(f"/api/missions/{mid}/events").json()
    console = _session(console_app(server.url, server.tokens["viewer"]))
    _ready(console)
    console.load_replay(mid)
    assert console.stream_state == "replay"
    assert console.view.events_applied == len(events)
    assert console.view.result is not None and console.view.finished
    for k in (1, len(events) // 3, len(events) // 2):
        console.scrub(k)
        expected = MissionView(mission_id=mid)
        expected.apply_all(events[:k])
        assert console.view.last_seq == expected.last_seq
        assert console.view.pose == expected.pose and console.view.belief == expected.belief
        assert console.view.status == expected.status
    assert console.view.result is None  # before the end, no result yet
    console.gui.speed.value = 20.0
    console.toggle_play()
    assert console.replay_playing
    assert wait_for(lambda: console.view.events_applied == len(events), 120)
    assert console.view.result is not None
    # The text follows the fold (drawn right after the events are applied).
    done = f"event {len(events)} / {len(events)}"
    assert wait_for(lambda: done in console.gui.replay_info.content, 10)


def test_stream_lost_on_server_stop_then_reconnects(api_server, console_app):
    server = api_server(mission_pace=1.0)
    console = _session(console_app(server.url, server.tokens["operator"]))
    _ready(console)
    console.gui.target.value = "fire extinguisher"
    console.start_mission()
    mid = console.view.mission_id
    assert wait_for(lambda: console.view.pose is not None and console.stream_state == "live", 180)
    server.stop()
    assert wait_for(lambda: console.stream_state == "lost", 30)
    assert "STREAM LOST" in console.gui.connection.content
    assert wait_for(lambda: "server unreachable" in console.gui.connection.content, 30)
    seen_before = console.view.last_seq
    server.start()  # same port, same database: the mission was recorded `interrupted`
    assert wait_for(lambda: console.stream_state == "closed", 60)
    with server.client() as c:
        final = c.get(f"/api/missions/{mid}").json()
        events = c.get(f"/api/missions/{mid}/events").json()
    assert final["status"] == "interrupted"
    assert console.view.status == "interrupted"
    assert console.view.last_seq == events[-1]["seq"] >= seen_before
    assert console.view.result is not None
    assert wait_for(lambda: "server unreachable" not in console.gui.connection.content, 10)


def test_typing_a_target_previews_its_room_probabilities(api_server, console_app):
    server = api_server(mission_pace=1.0)
    console = _session(console_app(server.url, server.tokens["viewer"]))
    _ready(console)
    console.gui.target.value = "coffee mug"
    with server.client() as c:
        expected = c.get("/api/sites/1/belief", params={"target": "coffee mug"}).json()["rooms"]
    assert wait_for(lambda: console.preview == pytest.approx(expected), 60)
    kitchen = console.scene.room_label_text("r-kitchen")
    assert kitchen == f"Kitchen\n{expected['r-kitchen']:.2f}"
    assert "coffee mug" in console.gui.status.content


def test_token_entered_in_the_panel_is_used(api_server, console_app):
    server = api_server(mission_pace=1.0)
    console = _session(console_app(server.url, None))
    assert wait_for(lambda: "401" in console.gui.message.content, 30)
    assert console.scene.layout is None  # nothing readable without a token
    console.gui.token_field.value = server.tokens["viewer"]
    console.gui._apply_token()
    _ready(console)
    assert console.gui.token_field.value == ""  # not left on the page
    assert console.gui.token_info.content.endswith(server.tokens["viewer"][-4:])
    assert server.tokens["viewer"] not in console.gui.token_info.content
