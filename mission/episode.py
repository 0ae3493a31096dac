"""Room-level episode simulator: runs a global planner over a site's DSG with ground truth.

One episode: a site with ground-truth `objects`, a start room, a target class and a
planner. The robot starts at the start room's anchor node. It asks the planner for a global
action, executes it on the location layer and feeds the outcome back (receding horizon):

- `Move(room, goal_node)` walks the DSG shortest path from the current node to `goal_node`,
  or else to the room's anchor; a Move to an explicit goal node (the Oracle's) is not
  diverted by sightings on the way: it goes on until it sees an instance attached to its
  goal node (on arrival it looks all around);
- `Search(room)` walks the room's coverage tour (`SceneGraph.search_tour`), first going to
  the room if the robot is not in it.

Perception (`mission.perception`) is checked at every node the robot passes, against the
objects of the room that node belongs to. As soon as an instance of the target class is
seen, the robot goes by the shortest path to the nearest instance found and stops
`success_radius` (1.0 m) short of it: success. A false positive (a look-alike reported as
the target) also draws the robot to it; it is rejected there (the belief of its room gets a
missed search) and the search goes on. After each global action the belief is updated by
`mission.planners.advance_state` (entered without seeing, searched without seeing, seen)
and the planner replans. The episode ends `exhausted` as soon as every reachable room has
been searched (or, under a perception that reveals a room on entry, entered) without a
sighting, and fails when the global-action budget or the distance budget runs out.

The target may be a `mission.vocabulary.TargetResolution`: the prior is built for its
`prior_class` and a ground-truth object is an instance when its label is one of the
resolution's `matches` (the site's labels of the target's class), not by string equality
with what was typed.

Path lengths: the robot's path p is the length walked, plus the final approach (graph
distance to the object node less `success_radius`, at least 0). Perception is checked at
nodes, but what is seen at a node is taken as seen while walking the edge into it (the
door crossing reveals a room), so the robot may stop anywhere on that edge: the approach
is measured from whichever end of the edge gives the shorter total. The reference l is the same
quantity from the start to the nearest instance over the same graph, so an Oracle walking
straight to the nearest instance scores SPL exactly 1.

Everything is pure: `EpisodeWorld` holds the prebuilt DSG with the ground-truth objects as
object nodes and is reused across episodes on the same site.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from mission.actions import GlobalAction, Move, Search
from mission.belief import PriorFn, prior_belief, update_false_alarm
from mission.metrics import spl
from mission.perception import GroundTruthObject, Perception, Sighting
from mission.planners import (
    Planner,
    PlannerContext,
    PlanningProblem,
    SearchState,
    advance_state,
    normalize_label,
)
from mission.progress import exhausted, reachable_rooms
from mission.scene_graph import SceneGraph
from mission.site import Site
from mission.vocabulary import TargetResolution, canonical

EndReason = Literal["found", "exhausted", "action budget", "distance budget", "stuck"]


@dataclass(frozen=True)
class EpisodeParams:
    """Episode rules.

    success_radius: the robot stops this close to the target instance (the paper's epsilon).
    max_actions: global-action budget; None = 4 x rooms + 20 (every room moved to and
        searched twice over).
    distance_budget_factor: the distance budget is this times (every room's search tour +
        rooms x the longest anchor-to-anchor trip), a generous bound on a full coverage.
    p_detect: the planner's belief update after a search without a sighting.
    """

    success_radius: float = 1.0
    max_actions: int | None = None
    distance_budget_factor: float = 3.0
    p_detect: float = 0.9


@dataclass(frozen=True)
class StepTrace:
    """One global step: the action, where the robot went, what it believed afterwards."""

    action: dict[str, object]
    nodes: list[str]
    rooms_entered: list[str]
    distance: float
    plan_ms: float
    belief: dict[str, float]
    sightings: list[str]


@dataclass(frozen=True)
class EpisodeResult:
    """The outcome of one episode, with its full trace."""

    success: bool
    reason: EndReason
    path_length: float
    shortest_path_length: float
    spl: float
    rooms_visited: list[str]
    moves: int
    plan_ms: float
    found_object: str | None
    path: list[str]
    steps: list[StepTrace] = field(default_factory=list)


class EpisodeWorld:
    """A site's DSG with every ground-truth object added as an object node (reusable)."""

    def __init__(self, site: Site, graph: SceneGraph | None = None) -> None:
        self.site = site
        self.graph = graph if graph is not None else SceneGraph.from_site(site)
        self.objects: list[GroundTruthObject] = []
        self.object_node: dict[str, str] = {}
        self.by_room: dict[str, list[GroundTruthObject]] = {r: [] for r in self.graph.room_ids()}
        for o in site.objects:
            gt = GroundTruthObject(o.id, normalize_label(o.label), o.room, o.position, o.size)
            self.objects.append(gt)
            # attach at floor height of the site's room: `SceneGraph.room_of` picks the floor
            # by nearest elevation, which would put a ceiling object on the floor above
            floor_z = site.floor_of(site.room(o.room)).elevation
            p_floor = (o.position[0], o.position[1], floor_z)
            self.object_node[o.id] = self.graph.add_object(f"gt:{o.id}", o.label, p_floor)
            # the object belongs to the room the site says; perception is per room
            self.by_room.setdefault(o.room, []).append(gt)
        self._room_of = {o.id: o.room for o in self.objects}
        self._problem_cache: dict[str, PlanningProblem] = {}
        nav = self.graph._nav
        locs = [n for n in nav.nodes if self.graph.layer(n) == "location"]
        self._locs = locs
        self._loc_index = {n: i for i, n in enumerate(locs)}
        rows, cols, vals = [], [], []
        for u, v, d in nav.edges(data=True):
            if u in self._loc_index and v in self._loc_index:
                rows.append(self._loc_index[u])
                cols.append(self._loc_index[v])
                vals.append(max(float(d["weight"]), 1e-12))
        self._csr = csr_matrix((vals, (rows, cols)), shape=(len(locs), len(locs)))
        self._dist_cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        costs = self.graph.room_costs()
        self.coverage_bound = float(costs.search.sum() + len(costs.rooms) * costs.travel.max())

    def problem(self, target: str) -> PlanningProblem:
        if target not in self._problem_cache:
            self._problem_cache[target] = PlanningProblem.from_graph(self.graph, target)
        return self._problem_cache[target]

    def instances(self, target: str | TargetResolution) -> list[GroundTruthObject]:
        """Ground-truth instances of the target: by its class's labels, else its name."""
        if isinstance(target, TargetResolution):
            keys = target.match_keys
            return [o for o in self.objects if canonical(o.label) in keys]
        want = normalize_label(target)
        return [o for o in self.objects if o.label == want]

    def room_of_object(self, object_id: str) -> str:
        """The room the site puts a ground-truth object in."""
        return self._room_of[object_id]

    def labels(self) -> set[str]:
        return {o.label for o in self.objects}

    def nearest_instance(
        self, target: str | TargetResolution, start_node: str
    ) -> tuple[GroundTruthObject, float] | None:
        """The instance nearest `start_node` over the graph, and its graph distance."""
        cands = self.instances(target)
        if not cands:
            return None
        dist = self._loc_distances(start_node)
        best: tuple[GroundTruthObject, float] | None = None
        for o in cands:
            node = self.object_node[o.id]
            attrs = self.graph.graph.nodes[node]
            d = float(dist[self._loc_index[attrs["parent"]]]) + float(attrs.get("offset", 0.0))
            if np.isfinite(d) and (best is None or d < best[1]):
                best = (o, d)
        return best

    def _dijkstra(self, source: str) -> tuple[np.ndarray, np.ndarray]:
        """Distances and predecessors from a location node over the location layer (cached)."""
        hit = self._dist_cache.get(source)
        if hit is None:
            dist, pred = dijkstra(
                self._csr,
                directed=False,
                indices=self._loc_index[source],
                return_predecessors=True,
            )
            if len(self._dist_cache) > 512:
                self._dist_cache.clear()
            hit = (dist, pred)
            self._dist_cache[source] = hit
        return hit

    def _loc_distances(self, source: str) -> np.ndarray:
        return self._dijkstra(source)[0]

    def path(self, a: str, b: str) -> list[str]:
        """A shortest path between two location nodes (same lengths as `SceneGraph`)."""
        if a == b:
            return [a]
        dist, pred = self._dijkstra(a)
        j = self._loc_index[b]
        if not np.isfinite(dist[j]):
            raise EpisodeError(f"no path from {a} to {b}")
        out = [b]
        while j != self._loc_index[a]:
            j = int(pred[j])
            out.append(self._locs[j])
        out.reverse()
        return out

    def path_to_object(self, a: str, object_id: str) -> tuple[list[str], float]:
        """Shortest path from a location node to an object node, and its length."""
        node = self.object_node[object_id]
        attrs = self.graph.graph.nodes[node]
        parent = str(attrs["parent"])
        d = float(self._loc_distances(a)[self._loc_index[parent]]) + float(attrs.get("offset", 0.0))
        return ([*self.path(a, parent), node], d)

    def distance_to_object(self, a: str, object_id: str) -> float:
        node = self.object_node[object_id]
        attrs = self.graph.graph.nodes[node]
        idx = self._loc_index[str(attrs["parent"])]
        return float(self._loc_distances(a)[idx]) + float(attrs.get("offset", 0.0))

    def oracle_goal(
        self, target: str | TargetResolution, start_room: str
    ) -> tuple[str, str] | None:
        """(room, location node) of the nearest instance from the start room's anchor."""
        near = self.nearest_instance(target, self.graph.anchor(start_room))
        if near is None:
            return None
        node = self.object_node[near[0].id]
        return (self.graph.room_of_node(node), str(self.graph.graph.nodes[node]["parent"]))


class EpisodeError(ValueError):
    """The episode cannot run: unknown start room, or no instance of the target."""


def run_episode(
    world: EpisodeWorld,
    start_room: str,
    target: str,
    planner: Planner,
    prior_fn: PriorFn,
    perception: Perception,
    params: EpisodeParams = EpisodeParams(),
    seed: int = 0,
    keep_trace: bool = True,
    resolution: TargetResolution | None = None,
) -> EpisodeResult:
    """Run one episode; raises `EpisodeError` for an unknown start room or absent target.

    `resolution` (default: `target` is its own class) says which labels are the target."""
    g = world.graph
    if start_room not in world.by_room:
        raise EpisodeError(f"unknown start room {start_room!r}")
    res = resolution or TargetResolution.literal(target)
    # perception compares reported labels with `want`: instances of the class are
    # presented to it under that one name, whatever the site calls them
    want = normalize_label(res.cls)
    match_keys = res.match_keys
    start_node = g.anchor(start_room)
    nearest = world.nearest_instance(res, start_node)
    if nearest is None:
        raise EpisodeError(f"the site has no instance of target {target!r}")
    r = params.success_radius
    shortest = max(0.0, nearest[1] - r)

    rng = np.random.default_rng(seed)
    prior_target = normalize_label(res.prior_class)
    problem = world.problem(prior_target)
    belief = prior_belief(prior_target, problem.rooms, problem.labels, prior_fn)
    reveal_on_entry = getattr(perception, "name", "") == "reveal-on-entry"
    reachable = reachable_rooms(world.graph.room_costs(), start_room)
    state = SearchState(room=start_room, belief=belief, node=start_node)
    max_actions = params.max_actions or 4 * len(problem.rooms) + 20
    max_distance = params.distance_budget_factor * world.coverage_bound

    walked = 0.0
    node = start_node
    room = start_room
    path = [start_node]
    rooms_visited = [start_room]
    rejected: set[str] = set()
    found: list[str] = []
    steps: list[StepTrace] = []
    plan_total = 0.0
    moves = 0
    reason: EndReason = "found"
    idle_steps = 0
    relevant_labels = {want} | {
        b for a, b in getattr(getattr(perception, "params", None), "confusable", ()) if a == want
    }

    def as_target(o: GroundTruthObject) -> GroundTruthObject:
        if canonical(o.label) in match_keys and o.label != want:
            return GroundTruthObject(o.id, want, o.room, o.position, o.size)
        return o

    def look(at: str, heading: np.ndarray | None, searching: bool) -> list[Sighting]:
        objs = [
            o
            for o in map(as_target, world.by_room.get(g.room_of_node(at), ()))
            if o.label in relevant_labels and o.id not in rejected
        ]
        if not objs:
            return []
        return [
            s
            for s in perception.look(g.position(at), heading, searching, want, objs, rng)
            if s.reported_label == want
        ]

    def nearest_found(at: str, ids: list[str]) -> tuple[str, list[str], float]:
        oid = min(ids, key=lambda i: world.distance_to_object(at, i))
        p, d = world.path_to_object(at, oid)
        return (oid, p, d)

    sightings = look(node, None, False)
    edge_back: tuple[str, float] | None = None  # the edge walked just before the sighting
    while True:
        if sightings:
            true = [s.object_id for s in sightings if not s.false_positive]
            fakes = [s.object_id for s in sightings if s.false_positive]
            if true:
                oid, approach, d = nearest_found(node, true)
                approach_len = max(0.0, d - r)
                if edge_back is not None:
                    # seen while walking the edge into `node`: the robot may stop anywhere on it
                    prev, w = edge_back
                    oid_b, approach_b, d_b = nearest_found(prev, true)
                    if max(0.0, d_b - r) < w + approach_len:
                        oid, approach, approach_len = oid_b, approach_b, max(0.0, d_b - r)
                        walked -= w
                        path.pop()
                for n in approach[1:]:
                    if g.layer(n) == "location":
                        rr = g.room_of_node(n)
                        if rr != room:
                            rooms_visited.append(rr)
                            room = rr
                        path.append(n)
                walked += approach_len
                found.append(oid)
                state = advance_state(
                    state, Move(room), [], params.p_detect, seen_in=world.room_of_object(oid)
                )
                break
            # a false positive: go and look, reject it, search on
            oid, approach, d = nearest_found(node, fakes)
            seg_nodes = [n for n in approach[1:] if g.layer(n) == "location"]
            for n in seg_nodes:
                rr = g.room_of_node(n)
                if rr != room:
                    rooms_visited.append(rr)
                    room = rr
                path.append(n)
            # the robot walks to the candidate's location node and inspects it from there
            walked += g.path_length([node, *seg_nodes])
            if seg_nodes:
                node = seg_nodes[-1]
            rejected.update(fakes)
            fp_room = world.room_of_object(oid)
            state = SearchState(
                room=room,
                belief=update_false_alarm(state.belief, fp_room, params.p_detect),
                visited=state.visited | {room},
                searched=state.searched,
                node=node,
                step=state.step,
            )
            sightings = []
            edge_back = None
            continue
        done = state.searched | state.visited if reveal_on_entry else state.searched
        if exhausted(reachable, done | ({state.room} if reveal_on_entry else set())):
            reason = "exhausted"
            break
        if moves >= max_actions:
            reason = "action budget"
            break
        if walked >= max_distance:
            reason = "distance budget"
            break
        plan = planner.plan(problem, state)
        plan_total += plan.plan_ms
        moves += 1
        action = plan.action
        seq = _action_nodes(world, action, node)
        entered: list[str] = []
        step_nodes: list[str] = []
        dist0 = walked
        searching = isinstance(action, Search)
        # A Move to an explicit goal node (the Oracle's) is walked to the end: the planner
        # chose where to look; on arrival the robot looks all around.
        committed = isinstance(action, Move) and action.goal_node is not None
        goal = action.goal_node if isinstance(action, Move) else None

        def at_goal(x: Sighting, goal: str | None = goal) -> bool:
            n = world.object_node.get(x.object_id)
            return not x.false_positive and n is not None and g.graph.nodes[n]["parent"] == goal

        sightings = []
        edge_back = None
        for nxt in seq[1:]:
            w_edge = float(g._nav.edges[node, nxt]["weight"])
            edge_back = (node, w_edge)
            walked += w_edge
            heading = g.position(nxt) - g.position(node)
            node = nxt
            path.append(nxt)
            step_nodes.append(nxt)
            rr = g.room_of_node(nxt)
            if rr != room:
                room = rr
                entered.append(rr)
                rooms_visited.append(rr)
            in_target_room = searching and rr == action.room
            seen_here = look(nxt, heading, in_target_room)
            if committed:
                sightings += [x for x in seen_here if x not in sightings]
                if any(at_goal(x) for x in sightings):
                    break
            elif seen_here:
                sightings = seen_here
                break
        if committed and not any(at_goal(x) for x in sightings):
            sightings += [x for x in look(node, None, True) if x not in sightings]
            edge_back = None
        if not sightings:
            edge_back = None
        if searching and not step_nodes and not sightings:
            # a one-node room: the search is a look all around from where the robot stands
            sightings = look(node, None, True)
        seen_true = [s for s in sightings if not s.false_positive]
        seen_in = world.room_of_object(seen_true[0].object_id) if seen_true else None
        completed = not sightings
        eff_action: GlobalAction = action
        if isinstance(action, Search) and not completed:
            eff_action = Move(room)  # an interrupted search is not a completed search
        state = advance_state(
            state,
            eff_action,
            entered,
            params.p_detect,
            seen_in=seen_in,
            node=node,
        )
        if keep_trace:
            steps.append(
                StepTrace(
                    action=action.to_dict(),
                    nodes=step_nodes,
                    rooms_entered=entered,
                    distance=walked - dist0,
                    plan_ms=plan.plan_ms,
                    belief=state.belief.as_dict(),
                    sightings=[s.object_id for s in sightings],
                )
            )
        if walked - dist0 <= 1e-12 and not sightings:
            idle_steps += 1
            if idle_steps >= 3:
                reason = "stuck"
                break
        else:
            idle_steps = 0

    success = reason == "found"
    taken = walked
    if success and abs(taken - shortest) <= 1e-6 * max(1.0, shortest):
        taken = shortest
    return EpisodeResult(
        success=success,
        reason=reason,
        path_length=taken,
        shortest_path_length=shortest,
        spl=spl(success, shortest, taken),
        rooms_visited=rooms_visited,
        moves=moves,
        plan_ms=plan_total,
        found_object=found[0] if found else None,
        path=path,
        steps=steps,
    )


def _action_nodes(world: EpisodeWorld, action: GlobalAction, node: str) -> list[str]:
    """The node sequence an action walks, starting at the current node."""
    g = world.graph
    if isinstance(action, Move):
        goal = action.goal_node or g.anchor(action.room)
        return world.path(node, goal)
    room = action.room
    if g.room_of_node(node) != room:
        to_room = world.path(node, g.anchor(room))
        return to_room + g.search_tour(room)[1:]
    return g.search_tour(room, start=None if node == g.anchor(room) else node)


PlannerFactory = Callable[[PlannerContext], Planner]


def planner_context(
    world: EpisodeWorld,
    start_room: str,
    target: str | TargetResolution,
    seed: int,
    semantic_distance: Callable[[str, str], float] | None = None,
    perception: str = "geometric",
) -> PlannerContext:
    """The context a planner factory gets for one episode (Oracle's goal from ground truth).

    Under reveal-on-entry perception a baseline's arrival in a room is a reveal (no tour);
    under any other it searches the room it chose (`PlannerContext.arrival`).
    """
    return PlannerContext(
        seed=seed,
        semantic_distance=semantic_distance,
        oracle_goal=world.oracle_goal(
            target if isinstance(target, TargetResolution) else normalize_label(target),
            start_room,
        ),
        arrival="reveal" if perception == "reveal-on-entry" else "search",
    )


__all__ = [
    "EpisodeError",
    "EpisodeParams",
    "EpisodeResult",
    "EpisodeWorld",
    "StepTrace",
    "planner_context",
    "run_episode",
]
