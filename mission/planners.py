"""Global planners behind one interface: SEEK and the paper's baselines (section VI-A).

A planner maps the planning problem (rooms, labels, cost table, target) and the search
state (current room, belief, rooms visited and searched) to the next global action. The
episode simulator and the mission executor call `plan` after every global action, so
every planner runs in a receding-horizon loop; only the SEEK planners use the belief.

- `seek`: the project's default. Value iteration on the room MDP (`mission.mdp`) with two
  deviations from the paper, both `MdpParams` fields: a failed search hands over to the
  expected cost of a greedy base policy (`continuation="rollout"`), and each room's entry
  look counts once (`reveal_model="first-entry"`). With first-entry reveals the sweeps
  propagate moves at stay factor 1, so the decision is in effect the rollout's value of
  searching each room plus one Bellman backup crediting the next room's entry look.
- `seek_paper`: the paper's MDP exactly (section V.C): value iteration to convergence on its
  stationary model (a failed search self-loops, every entry of a room is a look with the
  current belief), no memory of visited rooms inside the solve, receding horizon.

The baselines choose rooms only (section VI-A). What happens on arrival is the same for
every method and set by the perception model through `PlannerContext.arrival`: under
reveal-on-entry (`arrival="reveal"`) entering a room shows everything in it, so a baseline
moves there (no tour); under geometric perception (`arrival="search"`) arriving at the room
it chose runs the same coverage tour SEEK's Search action runs. Any room entered, also when
passed through, counts as visited, the start room included. When every room has been
visited, the baselines search the rooms not yet searched, nearest first.

- `room_coverage`: the nearest unvisited room by path distance (no semantics).
- `random`: unvisited rooms in a random order fixed per episode (seeded).
- `semantic_utility`: the unvisited room maximising 1 / (dist_sem(y_G, room) * dist(x, room))
  (Chen et al. 2023, as the paper adapts it), dist_sem the cosine distance of text
  embeddings; the paper used BERT, we use the project's encoder (all-MiniLM-L6-v2).
- `oracle`: knows the nearest instance and goes straight to it (the SPL = 1 reference).
- `seek_bs`: plans the whole remaining search over the belief (`mission.belief_search`).

`PLANNERS` is a plain dict from name to a factory taking a `PlannerContext`.

`advance_state` is the one place where a global action's outcome becomes evidence: every
room entered for the first time is a miss at p_visible (later re-entries add nothing, as
in the MDP), a search without a sighting is a miss at p_detect, a sighting makes its room
certain. The episode simulator and the mission executor both call it.
"""

from __future__ import annotations

import logging
import random as _random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np

from mission.actions import GlobalAction, Move, Search
from mission.belief import RoomBelief, update_entered, update_searched, update_seen
from mission.mdp import GlobalPolicy, MdpParams, value_iteration
from mission.scene_graph import PlanningStopped, RoomCosts, SceneGraph

log = logging.getLogger(__name__)

SemanticDistance = Callable[[str, str], float]
Arrival = Literal["reveal", "search"]


@dataclass(frozen=True)
class PlanningProblem:
    """What does not change during a mission: rooms, their labels, costs, the target."""

    target: str
    rooms: tuple[str, ...]
    labels: tuple[str, ...]
    costs: RoomCosts

    @classmethod
    def from_graph(
        cls, graph: SceneGraph, target: str, should_stop: Callable[[], bool] | None = None
    ) -> PlanningProblem:
        costs = graph.room_costs(should_stop)
        return cls(target, costs.rooms, tuple(graph.room_label(r) for r in costs.rooms), costs)

    def label(self, room: str) -> str:
        return self.labels[self.rooms.index(room)]


@dataclass(frozen=True)
class SearchState:
    """Where the robot is and what it has learned so far in this mission."""

    room: str
    belief: RoomBelief
    visited: frozenset[str] = frozenset()
    searched: frozenset[str] = frozenset()
    node: str | None = None
    step: int = 0


@dataclass(frozen=True)
class Plan:
    """A planner's answer: the next action, and for SEEK the whole policy."""

    action: GlobalAction
    policy: GlobalPolicy | None = None
    plan_ms: float = 0.0


class Planner(Protocol):
    """Anything that picks the next global action."""

    name: str

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan: ...


@dataclass(frozen=True)
class PlannerContext:
    """What a planner factory may be given (per episode or mission).

    seed: for planners with randomness (Random).
    semantic_distance: (object label, room label) -> distance in embedding space.
    oracle_goal: (room id, node id) of the nearest instance, for the Oracle only.
    mdp: SEEK's MDP parameters (`seek`; `seek_paper` always uses `PAPER_MDP`).
    chat: an OpenAI-compatible chat function (messages -> reply text), for `llm` only.
    arrival: what a baseline does on reaching the room it chose: "reveal" (move in; under
        reveal-on-entry perception entering shows the whole room) or "search" (run the room's
        coverage tour, as SEEK's Search does; the default, since a real camera looks ahead).
    should_stop: polled by planners with a long solve; True means the mission was
        cancelled. `seek_bs` returns its best action so far at once; `seek` and
        `seek_paper` stop their solve at the next check and answer with a cheap Search
        (`cancel_action`); the room-cost solve raises `mission.scene_graph.PlanningStopped`.
    plan_deadline_ms: a planner's time budget per replan; None = the planner's default
        (`seek_bs`: 150 ms; `seek`, `seek_paper`: none, the exact solve). Past it `seek_bs`
        keeps its best plan, `seek` charges what its rollout has left in closed form and
        `seek_paper` stops value iteration (`GlobalPolicy.cut_by_deadline`).
    """

    seed: int = 0
    semantic_distance: SemanticDistance | None = None
    oracle_goal: tuple[str, str] | None = None
    mdp: MdpParams = field(default_factory=MdpParams)
    chat: Callable[[list[dict[str, str]]], str] | None = None
    arrival: Arrival = "search"
    should_stop: Callable[[], bool] | None = None
    plan_deadline_ms: float | None = None


class PlannerUnavailable(RuntimeError):
    """The planner cannot run here (e.g. it needs an endpoint or ground truth it lacks)."""


def _timed(fn: Callable[[], tuple[GlobalAction, GlobalPolicy | None]]) -> Plan:
    t0 = time.perf_counter()
    action, policy = fn()
    return Plan(action, policy, (time.perf_counter() - t0) * 1000.0)


PAPER_MDP = MdpParams(continuation="stationary", reveal_model="stationary")
"""The paper's MDP (section V.C): self-looping search, a look at every entry."""


@dataclass
class SeekPlanner:
    """SEEK's semantic-guided global planner: value iteration, receding horizon.

    `use_visited`: tell the solve which rooms were entered this mission (their entry look
    is spent). The paper's stationary MDP has no such memory (`seek_paper` sets False); the
    belief update after each entry is all it knows of the past.
    `plan_deadline_ms`: the solve's time budget (None: none, the exact solve; see
    `mission.mdp.value_iteration`). `should_stop`: the cancel check, polled inside the
    solve; when it stops the solve, `plan` answers at once with `cancel_action` (the mission
    is ending; the executor sees the same flag and stops the robot), as `seek_bs` answers
    with its best plan so far.
    """

    params: MdpParams = field(default_factory=MdpParams)
    name: str = "seek"
    use_visited: bool = True
    should_stop: Callable[[], bool] | None = None
    plan_deadline_ms: float | None = None

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        def solve() -> tuple[GlobalAction, GlobalPolicy | None]:
            visited = state.visited if self.use_visited else frozenset()
            try:
                policy = value_iteration(
                    problem.costs,
                    state.belief,
                    self.params,
                    visited,
                    self.should_stop,
                    self.plan_deadline_ms,
                )
            except PlanningStopped:
                log.info("%s: solve stopped by the cancel check", self.name)
                return cancel_action(problem, state, self.params.p_detect), None
            return policy.actions[state.room], policy

        return _timed(solve)


def cancel_action(problem: PlanningProblem, state: SearchState, p_detect: float) -> GlobalAction:
    """A cheap answer for a solve that was stopped: search the room of the best search
    index (p * p_detect over travel plus search cost) among those not yet searched, here
    included (here when all are); O(n). It only has to be a valid action: the mission is
    being cancelled."""
    b = state.belief
    p = np.asarray(b.p if b.rooms == problem.rooms else [b.prob(r) for r in problem.rooms])
    i = problem.rooms.index(state.room)
    cost = np.asarray(problem.costs.travel[i], dtype=float) + np.asarray(problem.costs.search)
    index = p * p_detect / np.maximum(cost, 1e-9)
    index[[r in state.searched for r in problem.rooms]] = -np.inf
    j = int(np.argmax(index))
    return Search(problem.rooms[j] if np.isfinite(index[j]) else state.room)


def _go(room: str, arrival: Arrival) -> GlobalAction:
    """A baseline's action for the room it chose: move in, or move in and search it."""
    return Move(room) if arrival == "reveal" else Search(room)


def _unvisited(problem: PlanningProblem, state: SearchState) -> list[str]:
    seen = state.visited | {state.room}
    return [r for r in problem.rooms if r not in seen]


def _fallback(problem: PlanningProblem, state: SearchState) -> GlobalAction:
    """Every room visited and nothing found: search the unsearched rooms, nearest first.

    Once every room has been searched too, a new sweep starts at the nearest other room.
    """
    i = problem.rooms.index(state.room)

    def dist(r: str) -> float:
        return float(problem.costs.travel[i, problem.rooms.index(r)])

    if state.room not in state.searched:
        return Search(state.room)
    rest = [r for r in problem.rooms if r not in state.searched and r != state.room]
    if rest:
        return Search(min(rest, key=dist))
    others = [r for r in problem.rooms if r != state.room]
    return Move(min(others, key=dist)) if others else Search(state.room)


@dataclass
class RoomCoveragePlanner:
    """The paper's Room Coverage: the nearest unvisited room by path distance."""

    arrival: Arrival = "search"
    name: str = "room_coverage"

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        def pick() -> tuple[GlobalAction, GlobalPolicy | None]:
            fresh = _unvisited(problem, state)
            if not fresh:
                return _fallback(problem, state), None
            i = problem.rooms.index(state.room)
            best = min(fresh, key=lambda r: float(problem.costs.travel[i, problem.rooms.index(r)]))
            return _go(best, self.arrival), None

        return _timed(pick)


@dataclass
class RandomPlanner:
    """The paper's Random: unvisited rooms in a random order fixed per episode (seeded)."""

    seed: int = 0
    arrival: Arrival = "search"
    name: str = "random"
    _order: list[str] | None = None

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        def pick() -> tuple[GlobalAction, GlobalPolicy | None]:
            if self._order is None:
                self._order = list(problem.rooms)
                _random.Random(self.seed).shuffle(self._order)
            fresh = set(_unvisited(problem, state))
            nxt = next((r for r in self._order if r in fresh), None)
            if nxt is None:
                return _fallback(problem, state), None
            return _go(nxt, self.arrival), None

        return _timed(pick)


@dataclass
class SemanticUtilityPlanner:
    """Chen et al. 2023 adapted to rooms: maximise 1 / (dist_sem * dist) over unvisited rooms."""

    semantic_distance: SemanticDistance
    arrival: Arrival = "search"
    name: str = "semantic_utility"
    eps: float = 1e-6

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        def pick() -> tuple[GlobalAction, GlobalPolicy | None]:
            fresh = set(_unvisited(problem, state))
            if not fresh:
                return _fallback(problem, state), None
            i = problem.rooms.index(state.room)
            best, best_u = None, -1.0
            for j, r in enumerate(problem.rooms):
                if r not in fresh:
                    continue
                d_sem = max(self.semantic_distance(problem.target, problem.labels[j]), self.eps)
                d_geo = max(float(problem.costs.travel[i, j]), self.eps)
                u = 1.0 / (d_sem * d_geo)
                if u > best_u:
                    best, best_u = r, u
            assert best is not None
            return _go(best, self.arrival), None

        return _timed(pick)


@dataclass
class OraclePlanner:
    """Knows the nearest instance (room, node) and moves straight to it."""

    goal: tuple[str, str]
    name: str = "oracle"

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        room, node = self.goal
        return _timed(lambda: (Move(room, goal_node=node), None))


def advance_state(
    state: SearchState,
    action: GlobalAction,
    rooms_entered: list[str],
    p_detect: float,
    seen_in: str | None = None,
    node: str | None = None,
) -> SearchState:
    """The search state after `action`: rooms entered in order, and where the target was seen.

    `rooms_entered` lists the rooms the robot entered while executing the action (in order,
    its final room last); `seen_in` is the room of a confirmed sighting, if any.
    """
    b = state.belief
    visited = set(state.visited) | {state.room}
    room = state.room
    for r in rooms_entered:
        if r not in visited and r != seen_in:
            b = update_entered(b, r)
        visited.add(r)
        room = r
    searched = set(state.searched)
    if isinstance(action, Search) and seen_in != action.room:
        b = update_searched(b, action.room, p_detect)
        searched.add(action.room)
    elif isinstance(action, Search):
        searched.add(action.room)
    if seen_in is not None:
        b = update_seen(b, seen_in)
    return SearchState(
        room=room,
        belief=b,
        visited=frozenset(visited),
        searched=frozenset(searched),
        node=node if node is not None else state.node,
        step=state.step + 1,
    )


def normalize_label(label: str) -> str:
    """Case, spacing and underscores do not change which class a label names."""
    return " ".join(label.replace("_", " ").replace("-", " ").lower().split())


def oracle_goal(
    graph: SceneGraph,
    objects: Sequence[tuple[str, str, Sequence[float]]],
    target: str,
    start_node: str,
) -> tuple[str, str, float] | None:
    """The nearest instance of `target` from `start_node`: (room, location node, path length).

    `objects` are ground-truth (id, label, position) triples; each instance is added to a
    copy of the graph as an object node so the distance is measured on the graph the robot
    moves on. The node returned is the instance's nearest location node (which exists in
    `graph`); the length runs to the object itself. None when the site has no instance.
    """
    want = normalize_label(target)
    best: tuple[str, str, float] | None = None
    g = SceneGraph.from_dict(graph.to_dict())
    nodes = []
    for obj_id, label, pos in objects:
        if normalize_label(label) == want:
            nodes.append(g.add_object(f"gt:{obj_id}", label, pos))
    if not nodes:
        return None
    dist = g.distances_from(start_node)
    for n in nodes:
        d = dist.get(n)
        if d is not None and (best is None or d < best[2]):
            best = (g.room_of_node(n), str(g.graph.nodes[n]["parent"]), float(d))
    return best


def _make_seek(ctx: PlannerContext) -> Planner:
    return SeekPlanner(ctx.mdp, should_stop=ctx.should_stop, plan_deadline_ms=ctx.plan_deadline_ms)


def _make_seek_paper(ctx: PlannerContext) -> Planner:
    return SeekPlanner(
        replace(PAPER_MDP, p_detect=ctx.mdp.p_detect),
        name="seek_paper",
        use_visited=False,
        should_stop=ctx.should_stop,
        plan_deadline_ms=ctx.plan_deadline_ms,
    )


def _make_semantic_utility(ctx: PlannerContext) -> Planner:
    if ctx.semantic_distance is None:
        raise PlannerUnavailable("semantic_utility needs a semantic distance (the text encoder)")
    return SemanticUtilityPlanner(ctx.semantic_distance, ctx.arrival)


def _make_oracle(ctx: PlannerContext) -> Planner:
    if ctx.oracle_goal is None:
        raise PlannerUnavailable("oracle needs the ground-truth nearest instance")
    return OraclePlanner(ctx.oracle_goal)


def _make_llm(ctx: PlannerContext) -> Planner:
    from mission.llm_planner import make_llm_planner  # imports this module: load lazily

    return make_llm_planner(ctx.chat)


def _make_seek_bs(ctx: PlannerContext) -> Planner:
    from mission.belief_search import make_belief_search  # imports this module: load lazily

    return make_belief_search(ctx)


PLANNERS: dict[str, Callable[[PlannerContext], Planner]] = {
    "seek": _make_seek,
    "seek_paper": _make_seek_paper,
    "room_coverage": lambda ctx: RoomCoveragePlanner(ctx.arrival),
    "random": lambda ctx: RandomPlanner(ctx.seed, ctx.arrival),
    "seek_bs": _make_seek_bs,
    "semantic_utility": _make_semantic_utility,
    "oracle": _make_oracle,
    "llm": _make_llm,
}


def make_planner(name: str, ctx: PlannerContext) -> Planner:
    """Build a planner by name; KeyError lists the known names."""
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; known: {', '.join(sorted(PLANNERS))}") from None
    return factory(ctx)
