"""Planners behind one interface: SEEK, the paper's SEEK, the paper's baselines, Oracle."""

from __future__ import annotations

import pytest

from mission.actions import Move, Search
from mission.belief import prior_belief
from mission.planners import (
    PLANNERS,
    PlannerContext,
    PlannerUnavailable,
    PlanningProblem,
    SearchState,
    advance_state,
    make_planner,
    oracle_goal,
)
from mission.scene_graph import SceneGraph
from mission.site import Site

TABLE = {
    "fire extinguisher": {
        "kitchen": (0.9, 0.8),
        "Corridor 2.01": (0.02, 0.8),
        "office": (0.05, 0.5),
    },
}


@pytest.fixture
def setup(three_room_site: Site) -> tuple[SceneGraph, PlanningProblem, SearchState]:
    g = SceneGraph.from_site(three_room_site)
    prob = PlanningProblem.from_graph(g, "fire extinguisher")
    b = prior_belief(prob.target, prob.rooms, prob.labels, lambda o, r: TABLE[o][r])
    return g, prob, SearchState(room="r-office", belief=b, visited=frozenset({"r-office"}))


def test_registry_names() -> None:
    assert {"seek", "seek_paper", "room_coverage", "random", "semantic_utility", "oracle"} <= set(
        PLANNERS
    )
    assert "room_visit" not in PLANNERS  # it became the paper's Room Coverage
    with pytest.raises(KeyError, match="known"):
        make_planner("nope", PlannerContext())


def test_seek_heads_for_the_kitchen(setup) -> None:
    g, prob, state = setup
    plan = make_planner("seek", PlannerContext()).plan(prob, state)
    assert plan.policy is not None
    assert plan.policy.route("r-office")[-1] == "r-kitchen"
    # straight for the kitchen (p = 0.9): a stop in the hall (p = 0.02) only adds its look
    assert plan.action == Move("r-kitchen")
    assert plan.policy.actions["r-kitchen"] == Search("r-kitchen")


@pytest.mark.parametrize(
    ("arrival", "kind"), [("reveal", Move), ("search", Search)], ids=["reveal", "search"]
)
def test_room_coverage_goes_to_nearest_unvisited(setup, arrival: str, kind: type) -> None:
    """The paper's Room Coverage: the nearest unvisited room; arrival set by perception."""
    _, prob, state = setup
    p = make_planner("room_coverage", PlannerContext(arrival=arrival))  # type: ignore[arg-type]
    # the start room counts as visited: no tour of it under either perception
    assert p.plan(prob, state).action == kind("r-hall")
    # rooms passed through count as visited: from the office via the hall to the kitchen
    s2 = advance_state(state, kind("r-kitchen"), ["r-hall", "r-kitchen"], p_detect=0.9)
    back = SearchState("r-hall", s2.belief, visited=s2.visited, searched=s2.searched)
    if arrival == "reveal":
        # all three entered and nothing found: search the unsearched rooms, nearest first
        assert p.plan(prob, back).action == Search("r-hall")
    else:
        assert s2.searched == {"r-kitchen"}
        assert p.plan(prob, back).action == Search("r-hall")
        done = SearchState("r-hall", s2.belief, visited=s2.visited, searched=frozenset(prob.rooms))
        assert p.plan(prob, done).action == Move("r-office")  # new sweep: the nearer room


def test_room_coverage_never_tours_under_reveal(three_room_site: Site) -> None:
    """Under reveal-on-entry a baseline never walks a coverage tour while rooms are unvisited."""
    from mission.episode import EpisodeWorld, planner_context, run_episode
    from mission.perception import RevealOnEntry

    w = EpisodeWorld(three_room_site)
    ctx = planner_context(w, "r-office", "fire extinguisher", 0, perception="reveal-on-entry")
    res = run_episode(
        w,
        "r-office",
        "fire extinguisher",
        make_planner("room_coverage", ctx),
        lambda o, r: (0.5, 1.0),
        RevealOnEntry(),
    )
    assert res.success
    assert all(s.action["kind"] == "move" for s in res.steps)
    assert res.spl == pytest.approx(1.0)  # nearest-room order is the shortest path here


def test_random_is_seeded(setup) -> None:
    _, prob, state = setup
    s = SearchState("r-hall", state.belief, visited=frozenset({"r-hall"}))
    picks = {
        seed: make_planner("random", PlannerContext(seed=seed)).plan(prob, s).action
        for seed in range(20)
    }
    again = {
        seed: make_planner("random", PlannerContext(seed=seed)).plan(prob, s).action
        for seed in range(20)
    }
    assert picks == again
    # both unvisited rooms are picked first by some seed; the visited hall by none
    assert set(picks.values()) == {Search("r-kitchen"), Search("r-office")}


def test_semantic_utility_uses_distance(setup) -> None:
    _, prob, state = setup
    s = SearchState("r-hall", state.belief, visited=frozenset({"r-hall"}))

    def sem(obj: str, room: str) -> float:
        return {"kitchen": 0.1, "office": 0.9, "Corridor 2.01": 0.5}[room]

    def far_kitchen(obj: str, room: str) -> float:
        return {"kitchen": 0.9, "office": 0.1, "Corridor 2.01": 0.5}[room]

    p = make_planner("semantic_utility", PlannerContext(semantic_distance=sem, arrival="reveal"))
    assert p.plan(prob, s).action == Move("r-kitchen")
    q = make_planner("semantic_utility", PlannerContext(semantic_distance=far_kitchen))
    assert q.plan(prob, s).action == Search("r-office")
    with pytest.raises(PlannerUnavailable):
        make_planner("semantic_utility", PlannerContext())


def test_oracle_goes_to_nearest_instance(three_room_site: Site, setup) -> None:
    g, prob, state = setup
    objs = [(o.id, o.label, o.position) for o in three_room_site.objects]
    found = oracle_goal(g, objs, "Fire_Extinguisher", g.anchor("r-office"))
    assert found is not None
    room, node, dist = found
    assert room == "r-kitchen" and node in g.locations("r-kitchen")
    assert dist >= g.distance(g.anchor("r-office"), node)
    assert oracle_goal(g, objs, "toaster", g.anchor("r-office")) is None
    p = make_planner("oracle", PlannerContext(oracle_goal=(room, node)))
    assert p.plan(prob, state).action == Move("r-kitchen", goal_node=node)


def test_advance_state_first_entry_only(setup) -> None:
    _, prob, state = setup
    s1 = advance_state(state, Move("r-kitchen"), ["r-hall", "r-kitchen"], p_detect=0.9)
    assert s1.room == "r-kitchen" and s1.step == 1
    assert s1.belief.prob("r-hall") < state.belief.prob("r-hall")
    assert s1.belief.prob("r-kitchen") < state.belief.prob("r-kitchen")
    s2 = advance_state(s1, Move("r-hall"), ["r-hall"], p_detect=0.9)
    assert s2.belief.prob("r-hall") == s1.belief.prob("r-hall")  # re-entry adds nothing
    s3 = advance_state(s2, Search("r-hall"), [], p_detect=0.9)
    assert s3.belief.prob("r-hall") < s2.belief.prob("r-hall")
    assert "r-hall" in s3.searched
    s4 = advance_state(s3, Move("r-kitchen"), ["r-kitchen"], p_detect=0.9, seen_in="r-kitchen")
    assert s4.belief.prob("r-kitchen") == 1.0


def test_receding_horizon_finds_the_kitchen(setup) -> None:
    """SEEK replanning after each action with a perfect detector ends in the kitchen."""
    g, prob, state = setup
    planner = make_planner("seek", PlannerContext())
    s = state
    for _ in range(10):
        a = planner.plan(prob, s).action
        if isinstance(a, Search) and a.room == "r-kitchen":
            break
        entered = (
            []
            if isinstance(a, Search)
            else [r for r in ("r-hall", "r-kitchen", "r-office") if r == a.room]
        )
        s = advance_state(s, a, entered, p_detect=0.9)
    else:
        pytest.fail("SEEK never searched the kitchen")


def _paper_bellman(prob: PlanningProblem, belief, p_detect: float) -> dict[str, float]:
    """The paper's MDP solved independently: plain synchronous value iteration."""
    import numpy as np

    n = len(prob.rooms)
    p = np.clip(np.array(belief.p), 1e-3, 1.0)
    v = np.array(belief.p_visible)
    q_s = p * p_detect
    s_cost = np.maximum(prob.costs.search, 1e-6)
    J = np.zeros(n)
    for _ in range(100_000):
        new = np.empty(n)
        for i in range(n):
            best = s_cost[i] + (1 - q_s[i]) * J[i]
            for j in range(n):
                if j != i:
                    best = min(best, prob.costs.travel[i, j] + (1 - p[j] * v[j]) * J[j])
            new[i] = best
        if np.max(np.abs(new - J)) < 1e-10:
            break
        J = new
    return dict(zip(prob.rooms, J.tolist(), strict=True))


def test_seek_paper_is_the_papers_mdp(setup) -> None:
    """seek_paper's cost-to-go is the fixed point of the paper's Bellman equation."""
    _, prob, state = setup
    plan = make_planner("seek_paper", PlannerContext()).plan(prob, state)
    assert plan.policy is not None
    want = _paper_bellman(prob, state.belief, 0.9)
    for r in prob.rooms:
        assert plan.policy.values[r] == pytest.approx(want[r], rel=1e-4)
    # the stationary model: searching the kitchen self-loops at q = 0.81
    assert plan.policy.actions["r-kitchen"] == Search("r-kitchen")
    # no memory of visited rooms: same policy whatever `visited` says
    s2 = SearchState("r-office", state.belief, visited=frozenset(prob.rooms))
    again = make_planner("seek_paper", PlannerContext()).plan(prob, s2)
    assert again.policy is not None and again.policy.values == plan.policy.values
