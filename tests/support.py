"""Plain helpers shared by tests (importable; fixtures live in conftest.py)."""

from __future__ import annotations

from typing import Any


def two_room_dict(
    objects: list[dict[str, Any]] | None = None,
    *,
    connection: dict[str, Any] | None = None,
    name: str = "two rooms",
) -> dict[str, Any]:
    """Two 6 x 4 m rooms side by side (kitchen r-a, office r-b), by default with a door at
    (6, 3.2); `connection` replaces that connection (a far door, a portal length, ...)."""
    return {
        "schema": "seek.site/v1",
        "name": name,
        "rooms": [
            {"id": "r-a", "label": "kitchen", "polygon": [[0, 0], [6, 0], [6, 4], [0, 4]]},
            {"id": "r-b", "label": "office", "polygon": [[6, 0], [12, 0], [12, 4], [6, 4]]},
        ],
        "connections": [
            connection or {"rooms": ["r-a", "r-b"], "position": [6.0, 3.2], "width": 1.0}
        ],
        "objects": objects or [],
    }


def three_room_dict() -> dict[str, Any]:
    """Kitchen - hall (a box) - office in a row; a fire extinguisher and a mug."""
    return {
        "schema": "seek.site/v1",
        "name": "three rooms",
        "floors": [{"id": "F1", "elevation": 0.0, "height": 2.8}],
        "rooms": [
            {
                "id": "r-kitchen",
                "label": "kitchen",
                "floor": "F1",
                "polygon": [[0, 0], [6, 0], [6, 4], [0, 4]],
            },
            {
                "id": "r-hall",
                "label": "Corridor 2.01",
                "floor": "F1",
                "center": [8.0, 2.0, 1.4],
                "size": [4.0, 2.0, 2.8],
            },
            {
                "id": "r-office",
                "label": "office",
                "floor": "F1",
                "polygon": [[10, 0], [14, 0], [14, 4], [10, 4]],
            },
        ],
        "connections": [
            {"rooms": ["r-kitchen", "r-hall"], "position": [6.0, 2.0], "width": 0.9},
            {"rooms": ["r-hall", "r-office"], "position": [10.0, 2.0], "width": 0.9},
        ],
        "objects": [
            {
                "id": "fe-1",
                "label": "fire extinguisher",
                "room": "r-kitchen",
                "position": [5.6, 0.3, 0.4],
                "size": [0.2, 0.2, 0.6],
            },
            {
                "id": "mug-1",
                "label": "coffee mug",
                "room": "r-office",
                "position": [12.0, 3.0, 0.8],
                "size": [0.1, 0.1, 0.1],
            },
        ],
    }


def running_mission(store: Any, site_id: int, target: str = "coffee mug", query: str = "q") -> str:
    """A new mission on `site_id` moved to `running` (as a worker's claim leaves it); its id."""
    from storage.models import MissionCreate

    m, _ = store.create_mission(MissionCreate(site_id=site_id, query=query, target=target))
    store.set_status(m.id, "running")
    return str(m.id)


class StopAt:
    """A `should_stop` that counts its calls and says stop from call `at` on (never: None)."""

    def __init__(self, at: int | None = None) -> None:
        self.at = at
        self.calls = 0

    def __call__(self) -> bool:
        self.calls += 1
        return self.at is not None and self.calls >= self.at
