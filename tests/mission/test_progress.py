"""Coverage tour and exhaustion of a mission."""

from __future__ import annotations

import numpy as np

from mission.progress import coverage_tour_length, exhausted, reachable_rooms
from mission.scene_graph import RoomCosts

ROOMS = ("a", "b", "c")
TRAVEL = np.array([[0.0, 2.0, 5.0], [2.0, 0.0, 3.0], [5.0, 3.0, 0.0]])
COSTS = RoomCosts(ROOMS, TRAVEL, np.array([1.0, 4.0, 2.0]))


def test_coverage_tour_searches_every_room_nearest_first() -> None:
    # a (search 1) -> b (2 + 4) -> c (3 + 2)
    assert coverage_tour_length(COSTS, "a") == 12.0
    assert coverage_tour_length(COSTS, "c") == 2.0 + 3.0 + 4.0 + 2.0 + 1.0


def test_unreachable_rooms_are_left_out() -> None:
    t = TRAVEL.copy()
    t[2, :2] = t[:2, 2] = np.inf
    costs = RoomCosts(ROOMS, t, np.array([1.0, 4.0, 2.0]))
    assert reachable_rooms(costs, "a") == ("a", "b")
    assert coverage_tour_length(costs, "a") == 7.0


def test_exhausted_needs_every_room() -> None:
    assert not exhausted(ROOMS, {"a", "b"})
    assert exhausted(ROOMS, {"a", "b", "c", "x"})
    assert not exhausted((), set())
