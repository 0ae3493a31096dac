"""Local finite-state controller: navigate, active semantic search, inspect (paper, V.D).

The controller executes one global action of the planner on a `Robot` and switches
between three controllers, following the SB2G pattern the paper uses:

- rho_nav ("navigate"): follow the DSG shortest path to the room of a `Move` (its anchor or
  the planner's goal node), or the room's coverage tour for a `Search`. Paths go through
  the door points of `mission.passages`, with a waypoint on each side of every door.
- rho_search ("search"): entered when the target belief b_k has a candidate in B^search
  (a detection of the target class that is neither confirmed nor rejected). The robot
  stops, then repeatedly moves to the viewpoint that best reduces the candidate's
  uncertainty (expected existence information and position-variance reduction at that
  range, a bonus for a new viewing angle, a cost for the distance to walk), faces the
  candidate and fuses a few frames, until the candidate is confirmed (B^inspect) or
  rejected.
- rho_inspect ("inspect"): go to the free pose nearest the confirmed object within
  `inspect_radius_m` (1.0 m), take a few frames facing it and signal finished only if the
  candidate is still confirmed after them; rejected there, the action ends "rejected"; in
  between, back to rho_search (issue 16: confirmation is not a latch).

Every switch is a `Transition` (time, from, to, reason, candidate) handed to the hooks and
kept in the outcome, so it shows in the mission trace and the event stream. A rejected
false positive ends the action with status "rejected": control returns to the global policy
with the belief updated.

The controller never touches I/O: it drives whatever implements `mission.robot.Robot`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import networkx as nx
from shapely.geometry import LineString, Point
from shapely.geometry.base import BaseGeometry
from shapely.prepared import PreparedGeometry, prep

from mission.actions import GlobalAction, Move, Search
from mission.passages import Passage, passage_between
from mission.robot import Detection, MotionResult, Pose2D, Robot, Waypoint
from mission.scene_graph import SceneGraph
from mission.target_belief import (
    BeliefChange,
    Candidate,
    SensorModel,
    TargetBelief,
    angular_novelty,
)

log = logging.getLogger(__name__)

STOREY_LIFT_M = 0.2
"""A candidate's storey is looked up this far above its estimate: an object's centre sits at
least half its height above its floor, and the camera's z noise (std up to ~0.2 m) can put
the estimate of a low one (a box on the floor, z 0.2 m) just under the slab; at the top,
the gap between a storey's ceiling and the next floor (0.2 m in the generated buildings)
takes the lift."""

ControllerState = Literal["idle", "navigate", "search", "inspect"]
OutcomeStatus = Literal["completed", "found", "rejected", "blocked", "stopped", "unreachable"]


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the local controller.

    - `inspect_radius_m` 1.0: the inspection pose lies within this distance of the object
      (the paper's epsilon); `inspect_standoffs_m` (0.6, 0.8, 1.0) are tried nearest first.
    - `clearance_m` 0.4: viewpoints and inspection poses keep this far inside a room's
      outline (robot radius 0.25 m + half a wall + margin).
    - `observe_every_s` 0.5: a camera frame every half second of mission time while moving.
    - `trigger_p` 0.35: a candidate in B^search starts rho_search only above this existence.
    - `view_distances_m` (1.2, 2.0, 3.0) x `view_directions` 12: the viewpoint candidates on
      rings around the candidate's estimated position; `travel_weight` 0.1 per metre trades
      information against walking; `novelty_weight` 0.5 rewards a new viewing angle.
    - `frames_per_view` 4: frames fused at each viewpoint (a small scan of +-`scan_rad`).
    - `max_views` 6: viewpoints before an undecided candidate is rejected as unconfirmable.
    - `door_offset_m` 0.5: waypoints this far before and after each door.
    """

    inspect_radius_m: float = 1.0
    inspect_standoffs_m: tuple[float, ...] = (0.6, 0.8, 1.0)
    inspect_recheck_m: float = 0.8
    clearance_m: float = 0.4
    observe_every_s: float = 0.5
    trigger_p: float = 0.35
    view_distances_m: tuple[float, ...] = (1.2, 2.0, 3.0)
    view_directions: int = 12
    travel_weight: float = 0.1
    novelty_weight: float = 0.5
    frames_per_view: int = 4
    scan_rad: float = 0.15
    max_views: int = 6
    door_offset_m: float = 0.5


@dataclass(frozen=True)
class Transition:
    """One explicit switch of the finite-state controller."""

    t: float
    source: ControllerState
    target: ControllerState
    reason: str
    candidate: str | None = None
    action: dict[str, object] | None = None

    def to_dict(self) -> dict[str, object]:
        return {
            "t": self.t,
            "from": self.source,
            "to": self.target,
            "reason": self.reason,
            "candidate": self.candidate,
            "action": self.action,
        }


def _noop(*_args: object) -> None:
    return None


@dataclass
class ControllerHooks:
    """Callbacks from the controller to its executor (all optional).

    on_tick(pose): every control tick (>= 10 Hz of mission time).
    on_transition(transition): every state switch.
    on_detections(pose, detections): every camera frame (all classes).
    on_candidate(change): a target candidate created or changed status.
    should_stop(): polled every tick; True stops the robot (cancel).
    """

    on_tick: Callable[[Pose2D], None] = _noop
    on_transition: Callable[[Transition], None] = _noop
    on_detections: Callable[[Pose2D, list[Detection]], None] = _noop
    on_candidate: Callable[[BeliefChange], None] = _noop
    should_stop: Callable[[], bool] = lambda: False


@dataclass
class ActionOutcome:
    """How one global action ended.

    completed: the action's path was walked to its end; found: a candidate was confirmed
    and still confirmed after its inspection (`confirmed`); rejected: a candidate was
    rejected after active search or on inspection and control returns to the global
    policy; blocked / unreachable: the robot could not get there; stopped: cancelled.
    """

    status: OutcomeStatus
    rooms_entered: list[str] = field(default_factory=list)
    confirmed: Candidate | None = None
    rejected: list[Candidate] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    distance: float = 0.0
    reason: str = ""


class LocalController:
    """The finite-state controller for one mission (keeps state across global actions)."""

    def __init__(
        self,
        graph: SceneGraph,
        passages: Sequence[Passage],
        target: str,
        sensor: SensorModel | None = None,
        params: ControllerParams | None = None,
        hooks: ControllerHooks | None = None,
    ) -> None:
        self.graph = graph
        self.passages = list(passages)
        self.target = target
        self.sensor = sensor or SensorModel()
        self.params = params or ControllerParams()
        self.hooks = hooks or ControllerHooks()
        self.state: ControllerState = "idle"
        self._free: dict[str, BaseGeometry] = {}
        self._last_obs_t = -math.inf
        self._room: str | None = None
        self._entered: list[str] = []
        self._transitions: list[Transition] = []
        self._action_dict: dict[str, object] | None = None
        self._distance = 0.0
        self._robot: Robot | None = None
        self._room_hint: str | None = None
        self._point_rooms: dict[tuple[int, int, int], str] = {}
        self._prepared: dict[str, PreparedGeometry] = {}
        self._room_z: dict[str, float] = {}
        self._room_box: dict[str, tuple[float, float, float, float, bool]] = {}
        self.belief = TargetBelief(target)

    # ------------------------------------------------------------------ public
    def execute(
        self, action: GlobalAction, robot: Robot, belief: TargetBelief
    ) -> tuple[ActionOutcome, TargetBelief]:
        """Run one global action to its end (or until found, rejected, blocked, stopped)."""
        self._entered = []
        self._transitions = []
        self._distance = 0.0
        self._robot = robot
        self._action_dict = action.to_dict()
        self._room = self.room_at(robot.pose())
        self.belief = belief
        self._switch("navigate", robot.pose(), f"global action {action.kind} {action.room}")
        try:
            outcome = self._navigate(action, robot)
        except nx.NetworkXNoPath as exc:
            outcome = ActionOutcome("unreachable", reason=f"no path: {exc}")
        self._switch("idle", robot.pose(), f"action ended: {outcome.status}")
        outcome.rooms_entered = list(self._entered)
        outcome.transitions = list(self._transitions)
        outcome.distance = self._distance
        return outcome, self.belief

    def _bot(self) -> Robot:
        if self._robot is None:
            raise RuntimeError("the controller drives no robot outside execute()")
        return self._robot

    # ------------------------------------------------------------------ states
    def _switch(
        self, target: ControllerState, pose: Pose2D, reason: str, candidate: str | None = None
    ) -> None:
        if target == self.state and candidate is None:
            return
        tr = Transition(pose.t, self.state, target, reason, candidate, self._action_dict)
        log.debug("controller %s -> %s: %s", self.state, target, reason)
        self.state = target
        self._transitions.append(tr)
        self.hooks.on_transition(tr)

    def _navigate(self, action: GlobalAction, robot: Robot) -> ActionOutcome:
        """rho_nav, with the switch to rho_search when a candidate appears."""
        pose = robot.pose()
        here = self.room_at(pose)
        start = self.graph.nearest_location(_xyz(pose), here)
        if isinstance(action, Search) and action.room == here:
            nodes = self.graph.search_tour(action.room, start=start)
        elif isinstance(action, Search):
            entry = self.graph.shortest_path(start, self.graph.anchor(action.room))
            nodes = entry + self.graph.search_tour(action.room, start=entry[-1])[1:]
        else:
            assert isinstance(action, Move)
            goal = action.goal_node or self.graph.anchor(action.room)
            nodes = self.graph.shortest_path(start, goal)
        path = self.waypoints(nodes, pose)
        # Look once before moving (the robot may already see something).
        trig = self._observe()
        if trig is None:
            res = self._follow(robot, path, None, watch="any")
            if res.status == "stopped":
                return ActionOutcome("stopped", reason="cancelled")
            if res.status == "blocked":
                return ActionOutcome("blocked", reason=res.reason)
            trig = self._pending_trigger()
            if trig is None:
                return ActionOutcome("completed")
        return self._search(robot, trig)

    def _search(self, robot: Robot, cid: str) -> ActionOutcome:
        """rho_search on candidate `cid`; then rho_inspect if it is confirmed."""
        p = self.params
        robot.stop()
        c = self.belief.get(cid)
        self._switch(
            "search",
            robot.pose(),
            f"candidate {cid} in B^search (p={c.p:.2f}, std={c.std:.2f} m)",
            cid,
        )
        views = 0
        while True:
            c = self.belief.get(cid)
            if c.status == "confirmed":
                inspected = self._inspect(robot, c)
                if inspected is not None:
                    return inspected
                # Back in B^search after the close look: more viewpoints, and the
                # inspection counts as one of them, so the view budget bounds the loop.
                views += 1
                c = self.belief.get(cid)
                self._switch(
                    "search",
                    robot.pose(),
                    f"candidate {cid} unconfirmed by inspection (p={c.p:.2f})",
                    cid,
                )
                continue
            if c.status == "rejected":
                self._switch(
                    "navigate", robot.pose(), f"candidate {cid} rejected (p={c.p:.2f})", cid
                )
                return ActionOutcome(
                    "rejected", rejected=[c], reason=f"false positive {cid} rejected"
                )
            if views >= p.max_views:
                self.belief = self.belief.reject(cid)
                c = self.belief.get(cid)
                self.hooks.on_candidate(BeliefChange(c, "candidate"))
                self._switch(
                    "navigate",
                    robot.pose(),
                    f"candidate {cid} unconfirmed after {views} views",
                    cid,
                )
                return ActionOutcome("rejected", rejected=[c], reason=f"{cid} unconfirmed")
            views += 1
            view = self.best_viewpoint(robot.pose(), c)
            if view is None:
                self.belief = self.belief.reject(cid)
                c = self.belief.get(cid)
                self.hooks.on_candidate(BeliefChange(c, "candidate"))
                self._switch("navigate", robot.pose(), f"no free viewpoint for {cid}", cid)
                return ActionOutcome("rejected", rejected=[c], reason=f"no viewpoint for {cid}")
            res = self._go_to(
                robot, view, face=c.mean, watch_cid=cid, room=self.room_of_position(c.mean)
            )
            if res.status == "stopped":
                return ActionOutcome("stopped", reason="cancelled")
            if res.status == "blocked":
                continue  # try another viewpoint; the view budget bounds this
            # Fuse a few frames while scanning slightly around the candidate.
            for k in range(p.frames_per_view):
                c = self.belief.get(cid)
                if c.status != "candidate":
                    break
                yaw = math.atan2(c.mean[1] - robot.pose().y, c.mean[0] - robot.pose().x)
                offset = p.scan_rad * (1 if k % 2 == 0 else -1) if k else 0.0
                r = self._move([], yaw + offset, self._tick_fn(None))
                if r.status == "stopped" or self.hooks.should_stop():
                    return ActionOutcome("stopped", reason="cancelled")
                self._observe()

    def _inspect(self, robot: Robot, c: Candidate) -> ActionOutcome | None:
        """rho_inspect: the free pose nearest the object within the radius, facing it.

        Found is decided at the end, not at the confirmation that started it (issue 16):
        frames are fused on the way and `frames_per_view` more at the inspection pose, and
        the object is reported found only when the candidate is still confirmed after them.
        One that falls to rejected (on the way or there) ends the action "rejected", as in
        rho_search, so the global search continues; None means it is back in B^search
        (confirmed no more, not rejected either) and rho_search goes on with it.
        """
        self._switch(
            "inspect",
            robot.pose(),
            f"candidate {c.id} confirmed (p={c.p:.2f}, std={c.std:.2f} m)",
            c.id,
        )
        # The estimate keeps improving on the way (frames are still fused); when the final
        # pose ends up farther than the standoff from the refined estimate, go again.
        for _attempt in range(3):
            goal = self.inspection_pose(c.mean, robot.pose())
            if goal is None:
                return ActionOutcome(
                    "unreachable",
                    confirmed=c,
                    reason=f"no free pose within {self.params.inspect_radius_m} m of {c.id}",
                )
            res = self._go_to(
                robot,
                goal,
                face=c.mean,
                watch_cid=None,
                room=self.room_of_position(c.mean),
                until_rejected=c.id,
            )
            if res.status == "stopped":
                return ActionOutcome("stopped", reason="cancelled")
            c = self.belief.get(c.id)
            if c.status == "rejected":
                return self._rejected_on_inspection(robot, c)
            if res.status == "blocked":
                return ActionOutcome("blocked", confirmed=c, reason=res.reason)
            p = robot.pose()
            if math.hypot(c.mean[0] - p.x, c.mean[1] - p.y) <= self.params.inspect_recheck_m:
                break
        # The inspection views: a small scan around the estimate, as at a viewpoint of
        # rho_search, then face it.
        for k in range(self.params.frames_per_view):
            c = self.belief.get(c.id)
            if c.status == "rejected":
                break
            yaw = math.atan2(c.mean[1] - robot.pose().y, c.mean[0] - robot.pose().x)
            offset = self.params.scan_rad * (1 if k % 2 == 0 else -1) if k else 0.0
            r = self._move([], yaw + offset, self._tick_fn(None))
            if r.status == "stopped" or self.hooks.should_stop():
                return ActionOutcome("stopped", reason="cancelled")
            self._observe()
        c = self.belief.get(c.id)
        if c.status == "rejected":
            return self._rejected_on_inspection(robot, c)
        yaw = math.atan2(c.mean[1] - robot.pose().y, c.mean[0] - robot.pose().x)
        if self._move([], yaw, self._tick_fn(None)).status == "stopped":
            return ActionOutcome("stopped", reason="cancelled")
        c = self.belief.get(c.id)
        if c.status == "confirmed":
            return ActionOutcome("found", confirmed=c, reason=f"inspected {c.id}")
        if c.status == "rejected":
            return self._rejected_on_inspection(robot, c)
        return None

    def _rejected_on_inspection(self, robot: Robot, c: Candidate) -> ActionOutcome:
        self._switch(
            "navigate",
            robot.pose(),
            f"candidate {c.id} rejected on inspection (p={c.p:.2f})",
            c.id,
        )
        return ActionOutcome(
            "rejected", rejected=[c], reason=f"false positive {c.id} rejected on inspection"
        )

    # ------------------------------------------------------------------ motion helpers
    def _go_to(
        self,
        robot: Robot,
        goal: tuple[float, float],
        face: Sequence[float],
        watch_cid: str | None,
        room: str | None = None,
        until_rejected: str | None = None,
    ) -> MotionResult:
        """Walk to `goal` in `room` (default: the room at the goal on the robot's storey) and
        face `face`; a goal room on another storey is reached over the scene graph (stairs,
        elevators) and the goal is on that room's floor. `until_rejected`: a candidate whose
        rejection interrupts the walk (rho_inspect)."""
        pose = robot.pose()
        here = self.room_at(pose)
        goal_room = room if room is not None else self.room_of_point(goal[0], goal[1], pose.z)
        z = pose.z if goal_room == here else self.floor_z(goal_room)
        if goal_room == here and self._straight_ok(here, pose.xy, goal):
            path = [Waypoint(goal[0], goal[1], z)]
        else:
            a = self.graph.nearest_location(_xyz(pose), here)
            b = self.graph.nearest_location((goal[0], goal[1], z), goal_room)
            nodes = self.graph.shortest_path(a, b)
            path = self.waypoints(nodes, pose) + [Waypoint(goal[0], goal[1], z)]
        yaw = math.atan2(face[1] - goal[1], face[0] - goal[0])
        return self._follow(robot, path, yaw, watch=watch_cid, until_rejected=until_rejected)

    def _straight_ok(self, room: str, a: tuple[float, float], b: tuple[float, float]) -> bool:
        return bool(self.graph.footprint(room).buffer(-0.2).covers(LineString([a, b])))

    def _move(
        self, path: list[Waypoint], final_yaw: float | None, tick: Callable[[Pose2D], bool]
    ) -> MotionResult:
        res = self._bot().follow_path(path, final_yaw=final_yaw, on_tick=tick)
        self._distance += res.distance
        return res

    def _follow(
        self,
        robot: Robot,
        path: list[Waypoint],
        final_yaw: float | None,
        watch: str | None,
        until_rejected: str | None = None,
    ) -> MotionResult:
        """Follow a path; `watch` "any" interrupts on a new trigger, a candidate id when that
        candidate leaves B^search, None never (only cancel); `until_rejected` a candidate id
        whose rejection interrupts."""
        tick = self._tick_fn(watch, until_rejected)
        res = self._move(path, final_yaw, tick)
        if res.status == "blocked" and not self.hooks.should_stop():
            # One recovery: back to the nearest location node, then the rest of the path.
            pose = robot.pose()
            here = self.room_at(pose)
            loc = self.graph.position(self.graph.nearest_location(_xyz(pose), here))
            back = self._move([Waypoint(float(loc[0]), float(loc[1]), pose.z)], None, tick)
            if back.status == "reached":
                res = self._move(self._remaining(path, robot.pose()), final_yaw, tick)
        if res.status in ("interrupted", "stopped") and self.hooks.should_stop():
            robot.stop()
            return MotionResult("stopped", res.pose, res.distance, res.duration, "cancelled")
        return res

    @staticmethod
    def _remaining(path: list[Waypoint], pose: Pose2D) -> list[Waypoint]:
        if not path:
            return []
        k = min(range(len(path)), key=lambda i: math.hypot(path[i].x - pose.x, path[i].y - pose.y))
        return path[k + 1 :] if k + 1 < len(path) else path[-1:]

    def _tick_fn(
        self, watch: str | None, until_rejected: str | None = None
    ) -> Callable[[Pose2D], bool]:
        """The per-tick callback: pose hook, room tracking, frames, interrupts."""

        def tick(pose: Pose2D) -> bool:
            self.hooks.on_tick(pose)
            room = self.room_at(pose)
            if room != self._room:
                self._room = room
                self._entered.append(room)
            if self.hooks.should_stop():
                return False
            if pose.t - self._last_obs_t + 1e-9 >= self.params.observe_every_s:
                trig = self._observe()
                if watch == "any" and trig is not None:
                    return False
                if watch is not None and watch != "any":
                    c = self.belief.get(watch)
                    if c.status != "candidate":
                        return False
                if until_rejected is not None:
                    if self.belief.get(until_rejected).status == "rejected":
                        return False
            return True

        return tick

    def _observe(self) -> str | None:
        """One frame: fuse into the target belief; return a candidate id to search, if any."""
        pose = self._bot().pose()
        self._last_obs_t = pose.t
        dets = self._bot().observe()
        self.hooks.on_detections(pose, dets)
        here = self.room_at(pose)

        def p_detect(p: Pose2D, position: tuple[float, float, float]) -> float:
            # No evidence of absence through walls: only candidates in the robot's room, or
            # in a neighbouring room seen straight through the door between the two.
            # The candidate's room on its own storey: from another floor the robot cannot see
            # it, so a frame there is no evidence of absence (issue 16: the real extinguisher
            # on floor 1, seen from the stairs, was rejected by frames taken on floor 2).
            there = self.room_of_position(position)
            if there != here and not self.through_door(p.xy, position[:2], here, there):
                return 0.0
            return self.sensor.p_detect(p, position)

        self.belief, changes = self.belief.update(dets, pose, p_detect, self.sensor.sigma)
        for ch in changes:
            self.hooks.on_candidate(ch)
        return self._pending_trigger()

    def _pending_trigger(self) -> str | None:
        best: Candidate | None = None
        for c in self.belief.candidates:
            if c.status == "confirmed" or (
                c.status == "candidate" and c.p >= self.params.trigger_p
            ):
                if best is None or c.p > best.p:
                    best = c
        return best.id if best is not None else None

    # ------------------------------------------------------------------ geometry
    def room_at(self, pose: Pose2D) -> str:
        """The robot's room, cached: while the robot stays inside the room it was last in,
        that room (no flicker on shared walls, and no full lookup at every tick)."""
        r = self._room_hint
        if r is not None and self._in_room(r, pose.x, pose.y, pose.z):
            return r
        r = self.graph.room_of(_xyz(pose))
        self._room_hint = r
        return r

    def room_of_position(self, position: Sequence[float]) -> str:
        """The room of a 3D point such as a candidate's estimate: on the storey of its own
        z (`SceneGraph.room_of`, `STOREY_LIFT_M` above it), not the robot's."""
        z = float(position[2]) + STOREY_LIFT_M
        return self.room_of_point(float(position[0]), float(position[1]), z)

    def floor_z(self, room: str) -> float:
        """The floor height of a room (its storey's elevation)."""
        return float(self.graph.position(f"room:{room}")[2])

    def room_of_point(self, x: float, y: float, z: float) -> str:
        """`SceneGraph.room_of` memoised on a 5 cm grid (candidate positions repeat)."""
        key = (round(x * 20), round(y * 20), round(z * 20))
        hit = self._point_rooms.get(key)
        if hit is None:
            hit = self.graph.room_of((x, y, z))
            if len(self._point_rooms) > 50_000:
                self._point_rooms.clear()
            self._point_rooms[key] = hit
        return hit

    def _in_room(self, room: str, x: float, y: float, z: float) -> bool:
        prepared = self._prepared.get(room)
        if prepared is None:
            fp = self.graph.footprint(room)
            prepared = prep(fp)
            self._prepared[room] = prepared
            self._room_z[room] = float(self.graph.position(f"room:{room}")[2])
            minx, miny, maxx, maxy = fp.bounds
            box_area = (maxx - minx) * (maxy - miny)
            self._room_box[room] = (minx, miny, maxx, maxy, abs(fp.area - box_area) < 1e-9)
        if abs(self._room_z[room] - z) > 0.5:
            return False
        minx, miny, maxx, maxy, is_box = self._room_box[room]
        if not (minx <= x <= maxx and miny <= y <= maxy):
            return False
        return is_box or bool(prepared.covers(Point(x, y)))

    def free_area(self, room: str) -> BaseGeometry:
        """The part of a room the robot can stand in (footprint shrunk by the clearance)."""
        if room not in self._free:
            fp = self.graph.footprint(room)
            free = fp.buffer(-self.params.clearance_m)
            self._free[room] = free if not free.is_empty else fp
        return self._free[room]

    def waypoints(self, nodes: Sequence[str], start: Pose2D) -> list[Waypoint]:
        """Turn a DSG node path into waypoints, passing each door through its middle."""
        out: list[Waypoint] = []
        prev_room = self.room_at(start)
        prev_xy = start.xy
        prev_node: str | None = None
        for n in nodes:
            pos = self.graph.position(n)
            room = self.graph.room_of_node(n)
            x, y, z = float(pos[0]), float(pos[1]), float(pos[2])
            if room != prev_room:
                door = passage_between(self.passages, prev_room, room)
                if door is None or door.portal:
                    # the passage's length on the scene graph (the edge just walked)
                    edge = self.graph.graph.get_edge_data(prev_node, n) if prev_node else None
                    w = edge.get("weight") if edge else None
                    length = float(w) if w is not None else None
                    out.append(Waypoint(x, y, z, portal=True, length=length))
                    prev_room, prev_xy, prev_node = room, (x, y), n
                    continue
                out.extend(self._door_waypoints(door, prev_room, room, z))
            if math.hypot(x - prev_xy[0], y - prev_xy[1]) > 1e-6 or not out:
                out.append(Waypoint(x, y, z))
            prev_room, prev_xy, prev_node = room, (x, y), n
        return out

    def through_door(
        self, a: Sequence[float], b: Sequence[float], room_a: str, room_b: str
    ) -> bool:
        """Whether the sight line a -> b passes through the door between the two rooms
        (its middle 80 %, so grazing a door jamb does not count)."""
        door = passage_between(self.passages, room_a, room_b)
        if door is None or door.portal:
            return False
        ring = self.graph.footprint(room_a).exterior
        s = ring.project(Point(door.x, door.y))
        p0 = ring.interpolate(max(0.0, s - 0.05))
        p1 = ring.interpolate(min(ring.length, s + 0.05))
        tx, ty = p1.x - p0.x, p1.y - p0.y
        norm = math.hypot(tx, ty) or 1.0
        h = 0.4 * door.width
        ux, uy = tx / norm * h, ty / norm * h
        opening = LineString([(door.x - ux, door.y - uy), (door.x + ux, door.y + uy)])
        return bool(opening.intersects(LineString([tuple(a[:2]), tuple(b[:2])])))

    def _door_waypoints(self, door: Passage, a: str, b: str, z: float) -> list[Waypoint]:
        off = self.params.door_offset_m
        fa = self.graph.footprint(a)
        ring = fa.exterior
        # The wall normal at the door: perpendicular to room a's nearest boundary stretch.
        s = ring.project(Point(door.x, door.y))
        p0 = ring.interpolate(max(0.0, s - 0.05))
        p1 = ring.interpolate(min(ring.length, s + 0.05))
        tx, ty = p1.x - p0.x, p1.y - p0.y
        norm = math.hypot(tx, ty) or 1.0
        nx_, ny_ = -ty / norm, tx / norm
        if not fa.covers(Point(door.x + nx_ * 0.1, door.y + ny_ * 0.1)):
            nx_, ny_ = -nx_, -ny_
        return [
            Waypoint(door.x + nx_ * off, door.y + ny_ * off, z),
            Waypoint(door.x, door.y, z),
            Waypoint(door.x - nx_ * off, door.y - ny_ * off, z),
        ]

    def best_viewpoint(self, pose: Pose2D, c: Candidate) -> tuple[float, float] | None:
        """The free viewpoint that best reduces the candidate's uncertainty, net of walking.

        Score = H(p) * p_d(view) + var reduction at that range (relative) + novelty bonus
        - travel_weight * distance from the robot, over rings around the estimate, in the
        candidate's room (on the candidate's storey, which need not be the robot's).
        """
        p = self.params
        room = self.room_of_position(c.mean)
        floor = pose.z if room == self.room_at(pose) else self.floor_z(room)
        free = self.free_area(room)
        prob = min(max(c.p, 1e-6), 1 - 1e-6)
        entropy = -(prob * math.log(prob) + (1 - prob) * math.log(1 - prob))
        var = max(c.var[0], c.var[1])
        best: tuple[float, tuple[float, float]] | None = None
        for d in p.view_distances_m:
            for k in range(p.view_directions):
                ang = 2 * math.pi * k / p.view_directions
                vx, vy = c.mean[0] + d * math.cos(ang), c.mean[1] + d * math.sin(ang)
                if not free.covers(Point(vx, vy)):
                    continue
                facing = Pose2D(vx, vy, math.atan2(c.mean[1] - vy, c.mean[0] - vx), floor)
                pd = self.sensor.p_detect(facing, c.mean)
                s = self.sensor.sigma(d)
                var_gain = (var - var * s * s / (var + s * s)) / var if var > 0 else 0.0
                novelty = angular_novelty(ang, c.view_bearings) / math.pi
                walk = math.hypot(vx - pose.x, vy - pose.y)
                score = (
                    pd * (entropy + var_gain)
                    + p.novelty_weight * novelty * pd
                    - p.travel_weight * walk
                )
                if best is None or score > best[0]:
                    best = (score, (vx, vy))
        return best[1] if best else None

    def inspection_pose(self, target: Sequence[float], pose: Pose2D) -> tuple[float, float] | None:
        """The free point nearest the object within the inspection radius (nearest the robot
        among equally near ones), or None when there is none. The room is the target's on its
        own storey when `target` has a z, else on the robot's."""
        p = self.params
        z = float(target[2]) if len(target) > 2 else pose.z
        room = self.room_of_point(target[0], target[1], z)
        free = self.free_area(room)
        for d in p.inspect_standoffs_m:
            pts = []
            for k in range(24):
                ang = 2 * math.pi * k / 24
                x, y = target[0] + d * math.cos(ang), target[1] + d * math.sin(ang)
                if free.covers(Point(x, y)):
                    pts.append((math.hypot(x - pose.x, y - pose.y), (x, y)))
            if pts:
                return min(pts)[1]
        # Fall back to the nearest point of the free area, if within the radius.
        from shapely.ops import nearest_points

        q = nearest_points(free, Point(target[0], target[1]))[0]
        if math.hypot(q.x - target[0], q.y - target[1]) <= p.inspect_radius_m:
            return (q.x, q.y)
        return None


def _xyz(pose: Pose2D) -> tuple[float, float, float]:
    return (pose.x, pose.y, pose.z)
