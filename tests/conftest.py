"""Shared fixtures: small sites built in code, and an isolated data directory per test."""

from __future__ import annotations

import pytest

from mission.site import Site, site_from_dict


@pytest.fixture(autouse=True)
def _isolated_data_dir(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Tests never touch a user's real data directory."""
    monkeypatch.setenv("SEEK_DATA_DIR", str(tmp_path_factory.mktemp("seek-data")))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")


def three_room_dict() -> dict:
    """Kitchen - hall - office in a row, one fire extinguisher in the kitchen."""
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


@pytest.fixture
def three_room_site() -> Site:
    return site_from_dict(three_room_dict())
