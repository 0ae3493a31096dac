"""Mission executor: global planner + local controller + robot, until the target is found.

The executor runs SEEK's receding-horizon loop (paper, V.C and V.D) on any `Robot`:

1. plan: the planner maps (problem, search state) to the next global action;
2. act: the local controller (`mission.controller`) executes it, switching between
   navigate / active search / inspect, and fuses the camera frames into the target belief;
3. learn: the outcome becomes room evidence through `mission.planners.advance_state`
   (rooms entered, room searched, target seen) and a rejected false positive counts as a
   missed look at its room (`update_false_alarm`); then it replans.

It ends in success (a confirmed candidate inspected), `not_found` with outcome
`exhausted` (every reachable room searched without a confirmed sighting), failure
(distance, time or step budget; unreachable; blocked) or cancel (`should_stop()` true,
polled at every control tick). The distance budget defaults to `budget_factor` times the
site's coverage tour from the start (`mission.progress.coverage_tour_length`) and is
reported in the result.

The target is a `mission.vocabulary.TargetResolution`: the room prior was built for its
`prior_class`, and a detection is the target when its label is one of `matches` (the
detector labels of the target's class), never by comparing strings with what was typed.

It produces a `MissionTrace` (poses with time, global actions, controller transitions,
detections, room belief per step, result with SPL) and talks to its host through three
callables:

- `on_event(type, payload)`: Contract-4 events (docs/design.md "Events"): `state`, `pose`
  (every control tick: >= 10 Hz of mission time while moving), `policy`, `belief`,
  `progress` (rooms searched of all, mass left unsearched, distance / budget),
  `detection` (a candidate created or changing status), `controller`, `result`. With
  `emit_lifecycle=False` the `state` and `result` events are left to the host (the server's
  runner writes those itself).
- `on_step(step)`: once per completed global step with everything the step learned
  (`StepRecord`), so storage can write one transaction per step.
- `should_stop()`: cooperative cancel.

The executor imports no simulator: it lives in `mission/` and drives any `Robot`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import networkx as nx

from mission.actions import GlobalAction, Move, Search
from mission.belief import RoomBelief, update_false_alarm
from mission.controller import (
    ActionOutcome,
    ControllerHooks,
    ControllerParams,
    LocalController,
    Transition,
)
from mission.mdp import GlobalPolicy
from mission.metrics import spl
from mission.passages import Passage
from mission.planners import (
    Plan,
    Planner,
    PlanningProblem,
    SearchState,
    advance_state,
)
from mission.progress import coverage_tour_length, exhausted, reachable_rooms
from mission.robot import Detection, Pose2D, Robot
from mission.scene_graph import PlanningStopped, SceneGraph
from mission.shortest import goal_rooms, shortest_path_bound
from mission.target_belief import BeliefChange, BeliefParams, SensorModel, TargetBelief
from mission.vocabulary import TargetResolution

log = logging.getLogger(__name__)

CANCELLED_TEXT = "cancelled before the search finished"

MissionStatus = Literal["succeeded", "not_found", "failed", "cancelled"]
# Why a mission ended, as a code (machines) beside `MissionResult.reason` (plain words).
Outcome = Literal[
    "found",
    "exhausted",
    "false_positive",
    "distance_budget",
    "time_budget",
    "step_budget",
    "unreachable",
    "blocked",
    "cancelled",
]
EventFn = Callable[[str, dict[str, Any]], None]


@dataclass(frozen=True)
class MissionParams:
    """Budgets and evidence settings of a mission.

    - `max_distance_m` None, `max_time_s` 3600 (mission time), `max_steps` 200 global
      actions: the budget; running out fails the mission (outcome "distance_budget",
      "time_budget" or "step_budget", with the reason in plain words). With
      `max_distance_m` None the distance budget is `budget_factor` times the coverage tour
      of the site from the start room (greedy, over the DSG's room costs), so it grows
      with the site; the factor was set from searches for absent objects on generated
      `dev` buildings (`python -m server.bench.budget_study`, docs/sim.md).
    - `cover_below_p` 0.01: when every room's P(target in room) has fallen below this,
      the belief has collapsed (the target believed nowhere) and the executor searches the
      unsearched rooms nearest-first, so the mission ends `exhausted` (a design value, not
      tuned; None leaves every choice to the planner). Why it is needed: the room belief
      is exact naive Bayes (a room's odds are its prior odds times (1 - d) per look; a
      room nobody looked at keeps its prior; tested by hypothesis in
      tests/mission/test_belief.py), and it does go below the planners' floor legitimately:
      an absent object's prior under 1e-3, or rooms entered with a high `p_visible` (the
      RSN gives 0.95 for a refrigerator, so an entry glance takes 0.005 to 2.5e-4). The
      planners clip every probability to their floor (`MdpParams.p_floor`,
      `BeliefSearchParams.p_floor`, 1e-3), so then a searched room and an unsearched one
      are the same number to them, and searching the room the robot stands in again is
      the cheapest action: seek, seek_paper and seek_bs all search one room over and over
      (a janitor closet 95 times on a generated dev building;
      `test_a_collapsed_belief_is_covered_room_by_room`). The belief alone cannot tell a
      searched room at 0 from an unsearched one at 0; the executor knows which rooms were
      searched, so the cover is a policy for a belief with no information left, not a
      patch over a wrong update.
    - `p_detect_rejection` 0.5: a rejected false positive counts as a missed look at its
      room with this detection probability. The active search looked around the candidate,
      not the whole room, so this is weaker than a full search; None uses
      `p_detect_search` as the room-level episode simulator does (in the pybullet study
      that turns every look-alike in a corridor into near-certainty that the corridor is
      empty, and SEEK's SPL drops from 0.31 to 0.10; docs/sim.md).
    - `p_detect_search` 0.9: detection probability of a careful room search, for the room
      belief's naive-Bayes update (as in the episode simulator).
    - `success_radius_m` 1.0: with ground truth, success needs a real instance within this
      distance of the final pose, in the room the robot stands in (`mission.shortest.
      goal_rooms`: not through a wall; a confirmed false positive is a failure).
    """

    max_distance_m: float | None = None
    budget_factor: float = 2.5
    cover_below_p: float | None = 0.01
    max_time_s: float = 3600.0
    max_steps: int = 200
    p_detect_search: float = 0.9
    p_detect_rejection: float | None = 0.5
    success_radius_m: float = 1.0


@dataclass(frozen=True)
class GroundTruth:
    """Ground-truth instances (id, label, position) for evaluation only (SPL, success)."""

    objects: tuple[tuple[str, str, tuple[float, float, float]], ...]


@dataclass
class StepRecord:
    """Everything one global step learned (what `on_step` receives)."""

    index: int
    t: float
    action: dict[str, Any]
    plan_ms: float
    outcome: str
    reason: str
    room: str
    rooms_entered: list[str]
    distance: float
    belief: RoomBelief
    evidence: dict[str, str]
    confirmed: list[dict[str, Any]]
    rejected: list[dict[str, Any]]
    candidates: list[dict[str, Any]]
    transitions: list[dict[str, Any]]
    pose: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "t": self.t,
            "action": self.action,
            "plan_ms": self.plan_ms,
            "outcome": self.outcome,
            "reason": self.reason,
            "room": self.room,
            "rooms_entered": self.rooms_entered,
            "distance": self.distance,
            "belief": self.belief.as_dict(),
            "evidence": self.evidence,
            "confirmed": self.confirmed,
            "rejected": self.rejected,
            "candidates": self.candidates,
            "transitions": self.transitions,
            "pose": self.pose,
        }


@dataclass
class MissionResult:
    """The end of a mission (the `result` event's payload plus the final status)."""

    status: MissionStatus
    success: bool
    reason: str
    path_length: float
    shortest_path_length: float | None
    spl: float | None
    rooms_visited: list[str]
    steps: int
    mission_time_s: float
    wall_time_s: float
    found: dict[str, Any] | None = None
    outcome: Outcome | None = None
    max_distance_m: float | None = None
    progress: dict[str, Any] | None = None
    target_resolved: dict[str, Any] | None = None

    def payload(self) -> dict[str, Any]:
        return {
            "progress": self.progress,
            "target_resolved": self.target_resolved,
            "success": self.success,
            "outcome": self.outcome,
            "max_distance_m": self.max_distance_m,
            "path_length": self.path_length,
            "shortest_path_length": self.shortest_path_length,
            "spl": self.spl,
            "rooms_visited": self.rooms_visited,
            "reason": self.reason,
            "status": self.status,
            "steps": self.steps,
            "mission_time_s": self.mission_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": (
                self.mission_time_s / self.wall_time_s if self.wall_time_s > 0 else None
            ),
            "found": self.found,
        }


@dataclass
class MissionTrace:
    """The full record of a mission."""

    target: str
    planner: str
    start_room: str
    poses: list[tuple[float, float, float, float, float, str]] = field(default_factory=list)
    actions: list[dict[str, Any]] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    detections: list[dict[str, Any]] = field(default_factory=list)
    beliefs: list[dict[str, float]] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    result: MissionResult | None = None
    query: str | None = None
    """What the operator typed (`target` is the class the prior was built for)."""

    def distance_over_time(self) -> list[tuple[float, float]]:
        """(mission time, distance travelled so far) at every recorded pose."""
        out: list[tuple[float, float]] = []
        d = 0.0
        prev: tuple[float, float] | None = None
        for t, x, y, _z, _yaw, _room in self.poses:
            if prev is not None:
                d += math.hypot(x - prev[0], y - prev[1])
            prev = (x, y)
            out.append((t, d))
        return out

    def to_dict(self, poses: bool = True) -> dict[str, Any]:
        return {
            "target": self.target,
            "planner": self.planner,
            "start_room": self.start_room,
            "poses": (
                [
                    {"t": t, "x": x, "y": y, "z": z, "yaw": yaw, "room": room}
                    for t, x, y, z, yaw, room in self.poses
                ]
                if poses
                else len(self.poses)
            ),
            "actions": self.actions,
            "controller": [tr.to_dict() for tr in self.transitions],
            "detections": self.detections,
            "beliefs": self.beliefs,
            "steps": [s.to_dict() for s in self.steps],
            "result": self.result.payload() if self.result else None,
        }


def policy_payload(policy: GlobalPolicy | None, action: GlobalAction, room: str) -> dict[str, Any]:
    """The `policy` event payload: actions and values per room, and the route from `room`
    (`GlobalPolicy.route`: the rooms the policy leads through, up to its first search)."""
    if policy is None:
        return {"actions": {room: action.to_dict()}, "values": {}, "route": [action.room]}
    route = policy.route(room)
    return {
        "actions": {k: v.to_dict() for k, v in policy.actions.items()},
        "values": {k: float(v) for k, v in policy.values.items()},
        "route": route,
    }


class MissionExecutor:
    """Runs one mission; build it, then call `run()` once."""

    def __init__(
        self,
        graph: SceneGraph,
        passages: Sequence[Passage],
        planner: Planner,
        robot: Robot,
        belief: RoomBelief,
        *,
        params: MissionParams | None = None,
        controller_params: ControllerParams | None = None,
        sensor: SensorModel | None = None,
        belief_params: BeliefParams | None = None,
        ground_truth: GroundTruth | None = None,
        on_event: EventFn | None = None,
        on_step: Callable[[StepRecord], None] | None = None,
        should_stop: Callable[[], bool] | None = None,
        emit_lifecycle: bool = True,
        target: TargetResolution | None = None,
    ) -> None:
        self.graph = graph
        self.passages = list(passages)
        self.target = target or TargetResolution.literal(belief.target)
        self.planner = planner
        self.robot = robot
        self.params = params or MissionParams()
        self.problem = PlanningProblem.from_graph(graph, belief.target)
        if tuple(belief.rooms) != self.problem.rooms:
            raise ValueError("the room belief's rooms must be the scene graph's rooms, in order")
        self.initial_belief = belief
        self.ground_truth = ground_truth
        self._emit = on_event or (lambda _t, _p: None)
        self._on_step = on_step or (lambda _s: None)
        self._should_stop = should_stop or (lambda: False)
        self.emit_lifecycle = emit_lifecycle
        self.trace = MissionTrace(belief.target, getattr(planner, "name", "?"), "")
        self.target_belief = TargetBelief(
            belief.target,
            params=belief_params or BeliefParams(),
            sensor_max=(sensor or SensorModel()).p_detect_max,
            labels=self.target.match_keys,
        )
        self._rooms_visited: list[str] = []
        self._pose_room: str | None = None
        hooks = ControllerHooks(
            on_tick=self._on_tick,
            on_transition=self._on_transition,
            on_detections=self._on_detections,
            on_candidate=self._on_candidate,
            should_stop=self._should_stop,
        )
        self.controller = LocalController(
            graph, passages, belief.target, sensor, controller_params, hooks
        )

    # ------------------------------------------------------------------ hooks
    def _on_tick(self, pose: Pose2D) -> None:
        room = self.controller.room_at(pose)
        if room != self._pose_room:
            self._pose_room = room
            if not self._rooms_visited or self._rooms_visited[-1] != room:
                self._rooms_visited.append(room)
        self.trace.poses.append((pose.t, pose.x, pose.y, pose.z, pose.yaw, room))
        self._emit(
            "pose",
            {"x": pose.x, "y": pose.y, "z": pose.z, "yaw": pose.yaw, "room": room, "t": pose.t},
        )

    def _on_transition(self, tr: Transition) -> None:
        self.trace.transitions.append(tr)
        self._emit(
            "controller",
            {
                "state": tr.target,
                "from": tr.source,
                "reason": tr.reason,
                "candidate": tr.candidate,
                "action": tr.action or {},
                "t": tr.t,
            },
        )

    def _on_detections(self, pose: Pose2D, dets: list[Detection]) -> None:
        for d in dets:
            if self.target.is_match(d.label):
                self.trace.detections.append(
                    {
                        "t": d.t,
                        "label": d.label,
                        "confidence": d.confidence,
                        "position": list(d.position),
                        "range_m": d.range_m,
                    }
                )

    def _on_candidate(self, ch: BeliefChange) -> None:
        c = ch.candidate
        payload = {
            "label": c.label,
            "confidence": c.max_confidence,
            "p": c.p,
            "position": list(c.mean),
            "std": c.std,
            "status": c.status,
            "object_id": c.id,
        }
        self.trace.detections.append({"t": c.last_seen, "event": "candidate", **payload})
        self._emit("detection", payload)

    # ------------------------------------------------------------------ main loop
    def run(self) -> MissionTrace:
        """Execute the mission to its end and return the trace (also in `self.trace`)."""
        robot = self.robot
        pose0 = robot.pose()
        start_room = self.controller.room_at(pose0)
        start_node = self.graph.nearest_location((pose0.x, pose0.y, pose0.z), start_room)
        self.trace.start_room = start_room
        self._rooms_visited = [start_room]
        self._pose_room = start_room
        try:  # evaluation only: not in the wall time
            shortest = self._shortest(pose0, start_room)
        except PlanningStopped:  # cancelled: the loop below ends the mission at once
            shortest = None
        costs = self.graph.room_costs()
        rooms = reachable_rooms(costs, start_room)
        p = self.params
        self.budget_m = (
            p.max_distance_m
            if p.max_distance_m is not None
            else p.budget_factor * coverage_tour_length(costs, start_room)
        )
        budget = self.budget_m
        wall0 = time.perf_counter()
        if self.emit_lifecycle:
            self._emit("state", {"status": "running"})
        state = SearchState(room=start_room, belief=self.initial_belief, node=start_node)
        self._emit_belief(state.belief)
        self._emit_progress(state, 0.0)
        self._on_tick(pose0)
        distance = 0.0
        status: MissionStatus = "failed"
        p = self.params
        outcome_code: Outcome = "step_budget"
        reason = self._budget_reason("step_budget", distance)
        found: dict[str, Any] | None = None
        success = False
        for index in range(p.max_steps):
            if self._should_stop():
                status, outcome_code, reason = "cancelled", "cancelled", CANCELLED_TEXT
                break
            if exhausted(rooms, state.searched):
                status, outcome_code = "not_found", "exhausted"
                reason = (
                    f"no {self.target.cls} found: searched all {len(rooms)} rooms "
                    f"and walked {distance:.0f} m of the {budget:.0f} m budget"
                )
                break
            if distance >= budget or robot.pose().t >= p.max_time_s:
                outcome_code = "distance_budget" if distance >= budget else "time_budget"
                status, reason = "failed", self._budget_reason(outcome_code, distance)
                break
            plan = self._cover(state, rooms) or self.planner.plan(self.problem, state)
            action = plan.action
            self.trace.actions.append(
                {**action.to_dict(), "t": robot.pose().t, "plan_ms": plan.plan_ms}
            )
            self._emit("policy", policy_payload(plan.policy, action, state.room))
            try:
                outcome, self.target_belief = self.controller.execute(
                    action, robot, self.target_belief
                )
            except nx.NetworkXNoPath as exc:  # pragma: no cover - the controller catches it
                outcome = ActionOutcome("unreachable", reason=str(exc))
            distance += outcome.distance
            state, evidence = self._learn(state, action, outcome)
            self._emit_belief(state.belief)
            self._emit_progress(state, distance)
            step = self._step_record(
                index, plan.plan_ms, action, outcome, state, evidence, distance
            )
            self.trace.steps.append(step)
            self._on_step(step)
            if outcome.status == "found":
                assert outcome.confirmed is not None
                c = outcome.confirmed
                found = {"candidate": c.id, "position": list(c.mean), "p": c.p}
                success, why_not = self._judge_success(robot.pose())
                status = "succeeded" if success else "failed"
                outcome_code = "found" if success else "false_positive"
                where = self._room_text(self.controller.room_at(robot.pose()))
                if success:
                    reason = f"found the {self.target.cls} in {where} and inspected it"
                else:
                    reason = f"inspected a look-alike in {where}, not a {self.target.cls}: "
                    reason += why_not
                break
            if outcome.status == "stopped":
                status, outcome_code, reason = "cancelled", "cancelled", CANCELLED_TEXT
                break
            if outcome.status in ("unreachable", "blocked"):
                status, outcome_code = "failed", outcome.status
                goal = self._room_text(getattr(action, "room", state.room))
                verb = (
                    "could not reach"
                    if outcome.status == "unreachable"
                    else "was blocked on the way to"
                )
                reason = f"the robot {verb} {goal} ({outcome.reason})"
                break
        else:
            status, outcome_code = "failed", "step_budget"
            reason = self._budget_reason("step_budget", distance)
        pose = robot.pose()
        wall = time.perf_counter() - wall0
        spl_value: float | None = None
        if shortest is not None:
            spl_value = spl(success, shortest, distance)
        result = MissionResult(
            status=status,
            success=success,
            reason=reason,
            path_length=distance,
            shortest_path_length=shortest,
            spl=spl_value,
            rooms_visited=list(self._rooms_visited),
            steps=len(self.trace.steps),
            mission_time_s=pose.t,
            wall_time_s=wall,
            found=found,
            outcome=outcome_code,
            max_distance_m=budget,
            progress=self._progress_payload(state, distance),
            target_resolved=self.target.to_dict(),
        )
        self.trace.result = result
        if self.emit_lifecycle:
            self._emit("result", result.payload())
            state_payload: dict[str, Any] = {"status": status}
            if reason:
                state_payload["reason"] = reason
            self._emit("state", state_payload)
        return self.trace

    # ------------------------------------------------------------------ helpers
    def _learn(
        self, state: SearchState, action: GlobalAction, outcome: ActionOutcome
    ) -> tuple[SearchState, dict[str, str]]:
        """Room evidence of one global step, through the shared `advance_state`."""
        p = self.params
        pose = self.robot.pose()
        here = self.controller.room_at(pose)
        entered = list(outcome.rooms_entered)
        seen_in = None
        if outcome.status == "found" and outcome.confirmed is not None:
            c = outcome.confirmed
            seen_in = self.controller.room_of_position(c.mean)
        completed = outcome.status in ("completed", "found")
        # An interrupted search is no search: count only the rooms the robot entered.
        effective: GlobalAction = action if completed else Move(here)
        node = self.graph.nearest_location((pose.x, pose.y, pose.z), here)
        new = advance_state(
            state, effective, entered, p.p_detect_search, seen_in=seen_in, node=node
        )
        evidence: dict[str, str] = {}
        for r in entered:
            if r not in state.visited and r != state.room:
                evidence[r] = "entered"
        if isinstance(effective, Search) and seen_in != effective.room:
            evidence[effective.room] = "searched"
        b = new.belief
        for c in outcome.rejected:
            room = self.controller.room_of_position(c.mean)  # its storey, not the robot's
            p_rej = p.p_detect_search if p.p_detect_rejection is None else p.p_detect_rejection
            b = update_false_alarm(b, room, p_rej)
            evidence[room] = "rejected"
        if seen_in is not None:
            evidence[seen_in] = "seen"
        if b is not new.belief:
            new = SearchState(new.room, b, new.visited, new.searched, new.node, new.step)
        return new, evidence

    def _step_record(
        self,
        index: int,
        plan_ms: float,
        action: GlobalAction,
        outcome: ActionOutcome,
        state: SearchState,
        evidence: dict[str, str],
        distance: float,
    ) -> StepRecord:
        pose = self.robot.pose()
        return StepRecord(
            index=index,
            t=pose.t,
            action=action.to_dict(),
            plan_ms=plan_ms,
            outcome=outcome.status,
            reason=outcome.reason,
            room=state.room,
            rooms_entered=list(outcome.rooms_entered),
            distance=distance,
            belief=state.belief,
            evidence=evidence,
            confirmed=[outcome.confirmed.to_dict()] if outcome.confirmed else [],
            rejected=[c.to_dict() for c in outcome.rejected],
            candidates=[c.to_dict() for c in self.target_belief.candidates],
            transitions=[tr.to_dict() for tr in outcome.transitions],
            pose={"x": pose.x, "y": pose.y, "z": pose.z, "yaw": pose.yaw, "t": pose.t},
        )

    def _cover(self, state: SearchState, rooms: Sequence[str]) -> Plan | None:
        """A Search of the nearest unsearched room once the belief has collapsed, else None
        (see `MissionParams.cover_below_p`)."""
        limit = self.params.cover_below_p
        todo = [r for r in rooms if r not in state.searched]
        if limit is None or not todo or max(state.belief.p) >= limit:
            return None
        costs = self.graph.room_costs()
        here = costs.rooms.index(state.room)
        nxt = min(todo, key=lambda r: (float(costs.travel[here, costs.rooms.index(r)]), r))
        log.info("belief collapsed below %.3g: covering %s next", limit, nxt)
        return Plan(Search(nxt), None, 0.0)

    def _emit_belief(self, b: RoomBelief) -> None:
        self.trace.beliefs.append(b.as_dict())
        self._emit("belief", {"target": b.target, "rooms": b.as_dict()})

    def _emit_progress(self, state: SearchState, distance: float) -> None:
        """The `progress` event after every step (`_progress_payload`)."""
        self._emit("progress", self._progress_payload(state, distance))

    def _progress_payload(self, state: SearchState, distance: float) -> dict[str, Any]:
        """Rooms searched and entered of all, distance and time against their budgets (the
        distance budget as this mission computed it, `budget_m`), and `mass_left`: the room
        belief (sum of P(target in room)) still in rooms not yet searched, as a share of the
        belief the mission started with (entering a room and not seeing the target lowers
        it too)."""
        b = state.belief
        rooms = list(b.rooms)
        total = sum(self.initial_belief.prob(r) for r in rooms if r in self.initial_belief.rooms)
        left = sum(b.prob(r) for r in rooms if r not in state.searched)
        p = self.params
        return {
            "rooms_total": len(rooms),
            "rooms_searched": sorted(state.searched),
            "rooms_entered": sorted(state.visited | {state.room}),
            "distance_m": distance,
            "max_distance_m": self.budget_m,
            "mission_time_s": self.robot.pose().t,
            "max_time_s": p.max_time_s,
            "mass_left": min(1.0, left / total) if total > 0 else 0.0,
        }

    def _room_text(self, room: str | None) -> str:
        """A room as an operator reads it: its label, with the id when they differ."""
        if room is None or room not in self.graph.room_ids():
            return "an unknown room"
        label = self.graph.room_label(room)
        return label if label == room else f"{label} ({room})"

    def _budget_reason(self, code: Outcome, distance: float) -> str:
        p = self.params
        what = f"no {self.target.cls} found"
        if code == "distance_budget":
            budget = f"{self.budget_m:.0f} m"
            return f"{what}: walked {distance:.0f} m, the whole distance budget of {budget}"
        if code == "time_budget":
            return f"{what}: the time budget of {p.max_time_s / 60:.0f} minutes ran out"
        return f"{what} after {p.max_steps} planning steps, the most a mission may take"

    def _shortest(self, pose0: Pose2D, start_room: str) -> float | None:
        """The SPL reference: the shortest drive from the start pose to within the success
        radius of a true instance, on the scene graph and passages the controller drives
        (`mission.shortest`: a lower bound of the executed path, which a DSG distance on the
        location grid is not)."""
        if self.ground_truth is None:
            return None
        # instances of the target's class, whatever the site calls them
        goals = [pos for _i, lbl, pos in self.ground_truth.objects if self.target.is_match(lbl)]
        return shortest_path_bound(
            self.graph,
            self.passages,
            (pose0.x, pose0.y, pose0.z),
            start_room,
            goals,
            self.params.success_radius_m,
            self._should_stop,
        )

    def _judge_success(self, pose: Pose2D) -> tuple[bool, str]:
        """With ground truth, a real instance must lie within the success radius."""
        if self.ground_truth is None:
            return True, ""
        best = math.inf
        here = self.controller.room_at(pose)
        walled = False  # one within the radius, but behind a wall (another room's)
        for _oid, label, pos in self.ground_truth.objects:
            if self.target.is_match(label):
                d = math.hypot(pos[0] - pose.x, pos[1] - pose.y)
                if d <= self.params.success_radius_m and here not in goal_rooms(self.graph, pos):
                    walled = True
                    continue
                best = min(best, d)
        if best <= self.params.success_radius_m:
            return True, ""
        if walled:
            return False, "the real one nearby is on the other side of a wall"
        if math.isinf(best):
            return False, "this site has none"
        return False, (
            f"the nearest real one is {best:.1f} m away "
            f"(more than {self.params.success_radius_m:g} m)"
        )
