"""Fixtures of the console tests: a short mission's events in Contract-4 shape."""

from __future__ import annotations

from typing import Any

import pytest


def ev(seq: int, type_: str, payload: dict[str, Any], mission_id: str = "m-1") -> dict[str, Any]:
    return {
        "type": type_,
        "mission_id": mission_id,
        "seq": seq,
        "t": 1000.0 + seq * 0.1,
        "payload": payload,
    }


def three_room_mission() -> list[dict[str, Any]]:
    """Kitchen - hall - office: starts in the office, moves through the hall, finds it."""
    events = [
        ev(0, "state", {"status": "queued"}),
        ev(1, "state", {"status": "running"}),
        ev(
            2,
            "belief",
            {
                "target": "fire extinguisher",
                "rooms": {"r-kitchen": 0.7, "r-hall": 0.2, "r-office": 0.1},
            },
        ),
        ev(
            3,
            "policy",
            {
                "actions": {
                    "r-office": {"kind": "move", "room": "r-hall"},
                    "r-hall": {"kind": "move", "room": "r-kitchen"},
                    "r-kitchen": {"kind": "search", "room": "r-kitchen"},
                },
                "values": {"r-office": 9.0, "r-hall": 5.0, "r-kitchen": 1.0},
                "route": ["r-office", "r-hall", "r-kitchen"],
            },
        ),
        ev(4, "controller", {"state": "navigate", "action": {"kind": "move", "room": "r-hall"}}),
    ]
    seq = 5
    for k in range(20):
        x = 12.0 - k * 0.5
        room = "r-office" if x >= 10 else "r-hall" if x >= 6 else "r-kitchen"
        events.append(ev(seq, "pose", {"x": x, "y": 2.0, "z": 0.0, "yaw": 3.14159, "room": room}))
        seq += 1
    events += [
        ev(
            seq,
            "belief",
            {
                "target": "fire extinguisher",
                "rooms": {"r-kitchen": 0.85, "r-hall": 0.05, "r-office": 0.02},
            },
        ),
        ev(
            seq + 1,
            "controller",
            {"state": "search", "action": {"kind": "search", "room": "r-kitchen"}},
        ),
        ev(
            seq + 2,
            "detection",
            {
                "label": "fire extinguisher",
                "confidence": 0.55,
                "position": [5.6, 0.3, 0.4],
                "status": "candidate",
                "object_id": "det-1",
            },
        ),
        ev(
            seq + 3,
            "controller",
            {"state": "inspect", "action": {"kind": "search", "room": "r-kitchen"}},
        ),
        ev(
            seq + 4,
            "detection",
            {
                "label": "fire extinguisher",
                "confidence": 0.93,
                "position": [5.6, 0.3, 0.4],
                "status": "confirmed",
                "object_id": "det-1",
            },
        ),
        ev(seq + 5, "state", {"status": "succeeded"}),
        ev(
            seq + 6,
            "result",
            {
                "success": True,
                "path_length": 10.2,
                "shortest_path_length": 9.5,
                "spl": 0.93,
                "rooms_visited": ["r-office", "r-hall", "r-kitchen"],
            },
        ),
    ]
    return events


@pytest.fixture
def mission_events() -> list[dict[str, Any]]:
    return three_room_mission()
