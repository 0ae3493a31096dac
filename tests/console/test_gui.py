"""GUI pieces without a browser: the camera panel's HTML and the mission picker following."""

from __future__ import annotations

import re

import pytest

from console.gui import ConsoleGui, camera_html, mission_option, resolution_html, room_options


def test_camera_html_shows_both_images_and_boxes_in_percent():
    frame = {
        "t": 12.5,
        "width": 200,
        "height": 100,
        "rgb": "AAAA",
        "semantic": "BBBB",
        "boxes": [{"label": "fire extinguisher", "confidence": 0.91, "box": [50, 10, 70, 60]}],
    }
    html = camera_html(frame)
    assert "src='data:image/jpeg;base64,AAAA'" in html and "base64,BBBB" in html
    assert "left:25.0%;top:10.0%;width:10.0%;height:50.0%" in html
    assert "fire extinguisher 0.91" in html and "mission time 12.5 s" in html
    assert "no camera image yet" in camera_html(None)
    # Text is escaped: a label cannot inject markup into the panel.
    frame["boxes"][0]["label"] = "<script>"
    assert "<script>" not in camera_html(frame)


@pytest.fixture
def gui():
    import viser

    from tests.console.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    g = ConsoleGui(server.gui, "http://x", None)
    g.build()
    yield g
    server.stop()


def test_picker_follows_the_mission_started_through_status_changes(gui):
    old = {"id": "m-old", "target": "mug", "status": "cancelled"}
    gui.set_missions([old])
    new = {"id": "m-new", "target": "fire extinguisher", "status": "queued"}
    gui.follow_mission(new)  # started before the next poll lists it
    assert gui.selected_mission() == "m-new"
    gui.set_missions([{**new, "status": "running"}, old])
    assert gui.selected_mission() == "m-new"
    gui.set_missions([{**new, "status": "succeeded"}, old])
    assert gui.selected_mission() == "m-new"
    assert gui.mission_pick.value == mission_option({**new, "status": "succeeded"})
    # The operator picks another one: from then on that one is followed.
    gui.mission_pick.value = mission_option(old)
    gui._picked()
    gui.set_missions([{**new, "status": "succeeded"}, old])
    assert gui.selected_mission() == "m-old"


def test_replay_folder_is_hidden_until_a_replay_is_loaded(gui):
    assert gui.replay_folder.visible is False
    assert re.search("Every room", gui.show_moves.label)


def test_start_rooms_are_listed_by_label_and_map_to_ids() -> None:
    opts = room_options([("r-1", "Kitchen"), ("r-2", "Office"), ("r-3", "Office")])
    assert opts == {"Kitchen": "r-1", "Office · r-2": "r-2", "Office · r-3": "r-3"}


def test_resolution_line_and_unknown_flag() -> None:
    known = {"query": "AED", "class": "defibrillator", "confidence": 0.93, "known": True}
    html = resolution_html(known)
    assert "searching for: <b>defibrillator</b> (from 'AED', 0.93)" in html
    assert "unknown" not in html
    unknown = {"query": "giraffe", "class": "giraffe", "confidence": 0.34, "known": False}
    assert "unknown to this site's detector" in resolution_html(unknown)
    assert resolution_html(None) == ""
    assert "&lt;b&gt;" in resolution_html({**known, "query": "<b>"})
