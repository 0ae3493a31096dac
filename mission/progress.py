"""Mission coverage: the reachable rooms, the coverage tour a budget scales with, exhaustion.

- `coverage_tour_length(costs, start)`: a tour that searches every reachable room once
  (nearest unsearched room next, each room's search tour walked), the reference a
  mission's default distance budget is a multiple of.
- `exhausted(rooms, searched)`: every reachable room searched: the mission can stop.
"""

from __future__ import annotations

import math
from collections.abc import Collection

from mission.scene_graph import RoomCosts


def reachable_rooms(costs: RoomCosts, start: str) -> tuple[str, ...]:
    """The rooms whose anchor the start room's anchor can reach."""
    i = costs.rooms.index(start)
    return tuple(r for j, r in enumerate(costs.rooms) if math.isfinite(costs.travel[i, j]))


def coverage_tour_length(costs: RoomCosts, start: str) -> float:
    """Length of a greedy coverage tour from `start`: search it, go to the nearest
    unsearched reachable room, search it, and so on (metres)."""
    rooms = costs.rooms
    todo = {rooms.index(r) for r in reachable_rooms(costs, start)}
    here = rooms.index(start)
    total = 0.0
    while todo:
        nxt = min(todo, key=lambda j: (costs.travel[here, j], j))
        total += float(costs.travel[here, nxt]) + float(costs.search[nxt])
        todo.discard(nxt)
        here = nxt
    return total


def exhausted(rooms: Collection[str], searched: Collection[str]) -> bool:
    """Every room of `rooms` (the reachable ones) has been searched."""
    return bool(rooms) and all(r in searched for r in rooms)
