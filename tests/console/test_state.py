"""MissionView: folding Contract-4 events into what the console draws."""

from __future__ import annotations

import random

import pytest

from console.state import EventError, MissionView
from tests.console.conftest import ev


def test_full_mission_folds_to_final_state(mission_events):
    view = MissionView(mission_id="m-1")
    view.apply_all(mission_events)
    assert view.status == "succeeded" and view.finished
    assert view.result is not None and view.result["success"] is True
    assert view.belief["r-kitchen"] == pytest.approx(0.85)
    assert view.target == "fire extinguisher"
    assert view.actions["r-office"].kind == "move" and view.actions["r-office"].room == "r-hall"
    assert view.actions["r-kitchen"].kind == "search"
    assert view.route == ["r-office", "r-hall", "r-kitchen"]
    assert view.controller_state == "inspect"
    det = view.detections["det-1"]
    assert det.status == "confirmed" and det.confidence == pytest.approx(0.93)
    assert len(view.detections) == 1  # candidate upgraded in place, not duplicated
    assert view.pose is not None and view.pose.room == "r-kitchen"
    assert view.trail[0][0] == pytest.approx(12.0) and view.trail[-1][0] == pytest.approx(2.5)
    assert view.events_applied == len(mission_events)


def test_each_event_reports_its_aspect(mission_events):
    view = MissionView()
    kinds = [view.apply(e) for e in mission_events]
    assert kinds[0] == {"status"}
    assert kinds[2] == {"belief"}
    assert kinds[3] == {"policy"}
    assert kinds[4] == {"controller"}
    assert kinds[5] == {"pose"}
    assert kinds[-1] == {"result"}
    assert view.mission_id == "m-1"  # learnt from the first event


def test_replayed_and_shuffled_duplicates_change_nothing(mission_events):
    """A reconnect replays from seq 0; the view must end exactly as with one pass."""
    once = MissionView(mission_id="m-1")
    once.apply_all(mission_events)
    twice = MissionView(mission_id="m-1")
    half = len(mission_events) // 2
    twice.apply_all(mission_events[:half])
    changed = twice.apply_all(mission_events[: half - 3])  # overlap after a reconnect
    assert changed == set()
    twice.apply_all(mission_events)
    assert twice.__dict__ == once.__dict__


def test_old_seq_after_newer_is_ignored():
    view = MissionView(mission_id="m-1")
    view.apply(ev(5, "state", {"status": "running"}))
    assert view.apply(ev(3, "state", {"status": "queued"})) == set()
    assert view.status == "running"


def test_events_of_another_mission_are_ignored():
    view = MissionView(mission_id="m-1")
    assert view.apply(ev(0, "state", {"status": "running"}, mission_id="m-2")) == set()
    assert view.status == "idle"


def test_unknown_event_type_is_skipped_but_consumes_seq():
    view = MissionView()
    assert view.apply(ev(0, "thermal", {"png": "..."})) == set()
    assert view.last_seq == 0


@pytest.mark.parametrize(
    "event, field",
    [
        (ev(0, "pose", {"y": 1.0}), "payload.x"),
        (ev(0, "pose", {"x": "nan", "y": 1.0}), "payload.x"),
        (ev(0, "belief", {"rooms": {"r": 1.5}}), "not in [0, 1]"),
        (ev(0, "belief", {"rooms": [0.1]}), "payload.rooms"),
        (ev(0, "policy", {"actions": {"r": {"kind": "fly"}}}), "kind"),
        (ev(0, "detection", {"label": "x", "position": [1], "status": "candidate"}), "position"),
        (ev(0, "detection", {"label": "x", "position": [1, 2], "status": "maybe"}), "status"),
        (ev(0, "state", {}), "payload.status"),
        (ev(0, "camera", {"png": "..."}), "payload.rgb"),
        ({"type": "state", "seq": "1", "payload": {}}, "seq"),
    ],
)
def test_malformed_events_name_the_field(event, field):
    view = MissionView()
    with pytest.raises(EventError, match=field.replace("[", r"\[").replace("]", r"\]")):
        view.apply(event)
    assert view.last_seq == -1  # nothing half-applied


def test_trail_is_bounded_and_keeps_ends():
    view = MissionView()
    rng = random.Random(0)
    x = y = 0.0
    first = None
    for seq in range(12000):
        x += rng.uniform(0.05, 0.2)
        y += rng.uniform(-0.1, 0.1)
        view.apply(ev(seq, "pose", {"x": x, "y": y, "yaw": 0.0}))
        first = first or (x, y)
    from console.state import MAX_TRAIL_POINTS

    assert len(view.trail) <= MAX_TRAIL_POINTS
    assert view.trail[0][:2] == pytest.approx(first)
    assert view.trail[-1][:2] == pytest.approx((x, y))


def test_status_markdown_says_in_words_what_the_robot_does(mission_events):
    view = MissionView(mission_id="m-1", room_labels={"r-hall": "Corridor 2.01"})
    view.apply_all(mission_events[:6])
    text = view.status_markdown()
    assert "running" in text and "walking to Corridor 2.01 (r-hall)" in text
    assert "most likely room: r-kitchen" in text
    view.apply_all(mission_events)
    text = view.status_markdown()
    assert "succeeded" in text and "result: **found**" in text
    assert "walking" not in text and "plan:" not in text  # the plan is over


def test_result_banner_says_found_or_not_and_why(mission_events):
    view = MissionView(mission_id="m-1")
    view.apply_all(mission_events)
    banner = view.result_html()
    assert "FOUND: fire extinguisher" in banner and "SPL 0.93" in banner
    assert "data-success='true'" in banner and "walked 10.2 m" in banner
    failed = MissionView(mission_id="m-2")
    failed.apply_all(
        [
            ev(0, "belief", {"target": "mug", "rooms": {"r": 0.5}}, "m-2"),
            ev(1, "state", {"status": "failed"}, "m-2"),
            ev(
                2,
                "result",
                {
                    "success": False,
                    "outcome": "distance_budget",
                    "reason": "no mug found: walked 1500 m, the whole distance budget of 1500 m",
                    "path_length": 1500.0,
                    "spl": 0.0,
                },
                "m-2",
            ),
        ]
    )
    banner = failed.result_html()
    assert "NOT FOUND: mug" in banner and "No mug found: walked 1500 m" in banner
    assert "data-success='false'" in banner and failed.found_position() is None
    assert view.found_position() == (5.6, 0.3, 0.4)


def test_progress_counts_rooms_distance_time_and_mass(mission_events):
    view = MissionView(mission_id="m-1")
    events = list(mission_events)
    events.insert(
        3,
        ev(
            3,
            "progress",
            {
                "rooms_total": 3,
                "rooms_searched": ["r-office"],
                "rooms_entered": ["r-office", "r-hall"],
                "distance_m": 0.0,
                "max_distance_m": 1500.0,
                "mission_time_s": 0.0,
                "max_time_s": 3600.0,
                "mass_left": 0.8,
            },
        ),
    )
    for i, e in enumerate(events):
        e["seq"] = i
    poses = [e for e in events if e["type"] == "pose"]
    for k, e in enumerate(poses):
        e["payload"]["t"] = 10.0 + k * 0.5
    view.apply_all(events)
    n = view.progress_numbers()
    assert n["rooms_searched"] == 1 and n["rooms_total"] == 3 and n["rooms_entered"] == 2
    assert n["distance_m"] == pytest.approx(0.5 * (len(poses) - 1))  # x falls 0.5 a pose
    assert n["elapsed_s"] == pytest.approx(0.5 * (len(poses) - 1))
    assert n["mass_left"] == 0.8 and n["max_distance_m"] == 1500.0
    html = view.progress_html()
    assert "rooms visited <b>2 / 3</b>, searched room by room <b>1</b>" in html
    assert "80 %</b> of the start" in html and "/ 1500 m" in html


def test_an_interrupted_mission_says_interrupted_not_cancelled():
    view = MissionView(mission_id="m-3")
    view.apply_all(
        [
            ev(0, "state", {"status": "running"}, "m-3"),
            ev(1, "state", {"status": "interrupted", "reason": "the server stopped"}, "m-3"),
            ev(2, "result", {"success": False, "outcome": "cancelled", "reason": "x"}, "m-3"),
        ]
    )
    banner = view.result_html()
    assert "INTERRUPTED" in banner and "CANCELLED" not in banner
    assert "The server stopped." in banner


def test_a_not_found_mission_is_finished_and_says_not_found():
    """Issue 14: `not_found` (every room searched) is a terminal status like the others."""
    view = MissionView(mission_id="m-4")
    reason = "no giraffe found: searched all 3 rooms and walked 30 m of the 90 m budget"
    view.apply_all(
        [
            ev(1, "state", {"status": "running"}, "m-4"),
            ev(2, "state", {"status": "not_found", "reason": reason}, "m-4"),
            ev(
                3,
                "result",
                {"success": False, "status": "not_found", "outcome": "exhausted", "reason": reason},
                "m-4",
            ),
        ]
    )
    assert view.finished
    assert "**not found**" in view.status_markdown()
    banner = view.result_html()
    assert "NOT FOUND" in banner
    assert "No giraffe found: searched all 3 rooms" in banner
