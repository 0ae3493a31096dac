"""Fixtures for the importer tests: small hand-made sites to write as IFC models."""

from __future__ import annotations

from typing import Any

import pytest

from mission.site import Site


def rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def doorless_doc() -> dict[str, Any]:
    """Four rooms on one floor, drawn to wall centre lines (they touch where walls are).

    A -door- B; C touches B along 4 m with no door (written with no wall: a shared
    boundary); D stands 2 m away from everything with no door (unreachable).
    """
    return {
        "schema": "seek.site/v1",
        "name": "doorless",
        "floors": [{"id": "F1", "elevation": 0.0, "height": 3.0}],
        "rooms": [
            {"id": "A", "label": "Office 101", "floor": "F1", "polygon": rect(0, 0, 4, 4)},
            {"id": "B", "label": "Corridor", "floor": "F1", "polygon": rect(4, 0, 8, 4)},
            {"id": "C", "label": "STOR", "floor": "F1", "polygon": rect(8, 0, 12, 4)},
            {"id": "D", "label": "JAN CLO", "floor": "F1", "polygon": rect(14, 0, 16, 2)},
        ],
        "connections": [{"rooms": ["A", "B"], "position": [4.0, 2.0], "width": 0.9}],
        "objects": [
            {"id": "t1", "label": "toilet", "room": "C", "position": [10, 2, 0.4]},
            {"id": "m1", "label": "mop bucket", "room": "D", "position": [15, 1, 0.3]},
        ],
    }


@pytest.fixture
def doorless_site() -> Site:
    # shape-valid only: D is unreachable on purpose, which check_site would refuse
    return Site.model_validate(doorless_doc())


def two_storey_doc() -> dict[str, Any]:
    """Two floors of two rooms each, joined by a stair in the hall of each floor."""
    return {
        "schema": "seek.site/v1",
        "name": "two storeys",
        "floors": [
            {"id": "F1", "elevation": 0.0, "height": 3.0, "label": "Erdgeschoss"},
            {"id": "F2", "elevation": 3.5, "height": 3.0, "label": "1. Obergeschoss"},
        ],
        "rooms": [
            {"id": "h1", "label": "Flur 0.01", "floor": "F1", "polygon": rect(0, 0, 6, 3)},
            {"id": "k1", "label": "Küche 0.02", "floor": "F1", "polygon": rect(0, 3, 6, 8)},
            {"id": "h2", "label": "Flur 1.01", "floor": "F2", "polygon": rect(0, 0, 6, 3)},
            {"id": "b2", "label": "Büro 1.02", "floor": "F2", "polygon": rect(0, 3, 6, 8)},
        ],
        "connections": [
            {"rooms": ["h1", "k1"], "position": [3.0, 3.0], "width": 1.0, "kind": "door"},
            {"rooms": ["h2", "b2"], "position": [2.0, 3.0], "width": 0.9, "kind": "door"},
            {"rooms": ["h1", "h2"], "length": 7.0, "kind": "stairs"},
        ],
        "objects": [
            {"id": "fe", "label": "fire extinguisher", "room": "h1", "position": [5.5, 0.4, 0.5]},
            {"id": "sk", "label": "sink", "room": "k1", "position": [1.0, 7.5, 0.9]},
            {"id": "ch", "label": "chair", "room": "b2", "position": [3.0, 6.0, 0.45]},
        ],
    }


@pytest.fixture
def two_storey_site() -> Site:
    from mission.site import site_from_dict

    return site_from_dict(two_storey_doc())
