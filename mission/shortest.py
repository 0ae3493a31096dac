"""The SPL reference of a mission on a robot: a shortest path no drive can beat.

SPL = S * l / max(p, l) (`mission.metrics.spl`) needs the shortest path `l` to be a lower
bound of every path `p` the robot can take to a success, or a lucky mission scores 1.0
having walked less than "the shortest" (a site whose door `position` was 20 m from its
rooms gave "path 23.7 m (shortest 49.3 m), SPL 1.000": the robot went through the wall
while the scene graph went by the door). The bound comes from the same scene graph and
passages the local controller drives on (`mission.controller.LocalController.waypoints`):

- a door (a non-portal `Passage`) is crossed through its point: the controller sends the
  robot through it and the robot lands on its waypoints;
- a portal (stairs, an elevator, a connection with a `length`, a door drawn away from its
  rooms) is crossed along a scene-graph edge between two location nodes and costs that
  edge's weight (`Waypoint.length`; the simulator charges exactly that);
- inside a room any path between two points is at least the straight line between them.

So the bound is Dijkstra over the crossing points (door points; portal ends, joined by
their edge weight), the start pose and the target instances, with straight lines between
the points of each room; it ends within `radius` of an instance (success), from a room
on the instance's floor whose outline is within `ROOM_SLACK_M` of it (`goal_rooms`: the
executor judges a success only from there, not through a wall). Within a room the scene
graph's 8-connected grid is up to 8 % longer than the straight line, so a DSG distance is
no lower bound there (a room-coverage mission went 8.49 m to a "shortest" of 8.63 m).
The episode simulator (`mission.episode`) walks the scene graph's edges themselves, so
its DSG distance is already the bound there.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

from shapely.geometry import Point

from mission.passages import Passage, passage_between
from mission.scene_graph import (
    STOP_CHECK_ITEMS,
    PlanningStopped,
    SceneGraph,
    StopFn,
    checked,
    room_node,
)

ROOM_SLACK_M = 0.3
"""A final pose may be this far outside its room's outline (`passages.TOUCH_TOLERANCE`)."""


def goal_rooms(graph: SceneGraph, goal: Sequence[float]) -> list[str]:
    """The rooms a success at `goal` (x, y, z of an object) is judged from: the rooms on
    its floor (the highest floor at or below it) whose outline is within `ROOM_SLACK_M` of
    it in the plane; an object on a shared wall belongs to both. The executor counts a
    success only from one of these (not through a wall from the next room), and the bound
    ends in one of them."""
    rooms = graph.room_ids()
    elevation = {r: float(graph.position(room_node(r))[2]) for r in rooms}
    floors = sorted(set(elevation.values()))
    gz = float(goal[2]) if len(goal) > 2 else floors[0]
    below = [z for z in floors if z <= gz + 1e-6]
    floor_z = max(below) if below else floors[0]
    pt = Point(float(goal[0]), float(goal[1]))
    return [
        r
        for r in rooms
        if abs(elevation[r] - floor_z) <= 1e-6 and graph.footprint(r).distance(pt) <= ROOM_SLACK_M
    ]


def shortest_path_bound(
    graph: SceneGraph,
    passages: Sequence[Passage],
    start: Sequence[float],
    start_room: str,
    goals: Sequence[Sequence[float]],
    radius: float,
    should_stop: StopFn | None = None,
) -> float | None:
    """A lower bound of any drive from `start` (x, y, z in `start_room`) to within
    `radius` (in the plane, as success is judged) of one of `goals` (x, y, z positions);
    None when no goal is reachable (or none is given). See the module docstring.

    `should_stop`: checked every `STOP_CHECK_ITEMS` edges, rooms and settled points; True
    raises `PlanningStopped`."""
    if not goals:
        return None
    items = list(passages)
    rooms = graph.room_ids()
    sx, sy, sz = (float(v) for v in start[:3])
    points: list[tuple[float, float, float]] = [(sx, sy, sz)]
    members: dict[str, list[int]] = {r: [] for r in rooms}
    members.setdefault(start_room, []).append(0)
    fixed: list[tuple[int, int, float]] = []
    door_point: dict[int, int] = {}
    loc_point: dict[str, int] = {}

    def add(p: tuple[float, float, float], *in_rooms: str) -> int:
        points.append(p)
        k = len(points) - 1
        for r in in_rooms:
            members.setdefault(r, []).append(k)
        return k

    what = "computing the shortest path"
    for u, v, data in checked(graph.graph.edges(data=True), should_stop, what):
        if data.get("kind") != "traverse":
            continue
        if graph.layer(u) != "location" or graph.layer(v) != "location":
            continue
        ru, rv = graph.room_of_node(u), graph.room_of_node(v)
        if ru == rv:
            continue
        door = passage_between(items, ru, rv)
        if door is not None and not door.portal:
            if id(door) not in door_point:
                door_point[id(door)] = add((door.x, door.y, door.z), door.a, door.b)
            continue
        ends = []
        for n, r in ((u, ru), (v, rv)):
            if n not in loc_point:
                pos = graph.position(n)
                loc_point[n] = add((float(pos[0]), float(pos[1]), float(pos[2])), r)
            ends.append(loc_point[n])
        fixed.append((ends[0], ends[1], float(data.get("weight", 0.0))))

    adj: list[list[tuple[int, float]]] = [[] for _ in points]
    for ids in checked(members.values(), should_stop, what, every=STOP_CHECK_ITEMS // 100):
        for i, a in enumerate(ids):
            for b in ids[i + 1 :]:
                d = math.dist(points[a], points[b])
                adj[a].append((b, d))
                adj[b].append((a, d))
    for a, b, w in fixed:
        adj[a].append((b, w))
        adj[b].append((a, w))
    dist = [math.inf] * len(points)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    popped = 0
    while heap:
        popped += 1
        if should_stop is not None and popped % STOP_CHECK_ITEMS == 0 and should_stop():
            raise PlanningStopped(f"stopped while {what}")
        d, a = heapq.heappop(heap)
        if d > dist[a]:
            continue
        for b, w in adj[a]:
            if d + w < dist[b]:
                dist[b] = d + w
                heapq.heappush(heap, (d + w, b))

    best = math.inf
    for goal in goals:
        gx, gy = float(goal[0]), float(goal[1])
        for r in goal_rooms(graph, goal):
            for k in members.get(r, []):
                if math.isfinite(dist[k]):
                    flat = math.hypot(points[k][0] - gx, points[k][1] - gy)
                    best = min(best, dist[k] + flat)
    if not math.isfinite(best):
        return None
    return max(0.0, best - radius)


__all__ = ["ROOM_SLACK_M", "goal_rooms", "shortest_path_bound"]
