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
    assert view.apply(ev(0, "camera", {"png": "..."})) == set()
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


def test_status_markdown_mentions_status_controller_and_result(mission_events):
    view = MissionView(mission_id="m-1")
    view.apply_all(mission_events[:6])
    text = view.status_markdown()
    assert "running" in text and "navigate" in text and "r-kitchen" in text
    view.apply_all(mission_events)
    text = view.status_markdown()
    assert "succeeded" in text and "found" in text and "SPL 0.93" in text
