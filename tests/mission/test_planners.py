"""Planners behind one interface: SEEK, Room Coverage, Random, Semantic Utility, Oracle."""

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
    assert {"seek", "room_coverage", "random", "semantic_utility", "oracle"} <= set(PLANNERS)
    with pytest.raises(KeyError, match="known"):
        make_planner("nope", PlannerContext())


def test_seek_heads_for_the_kitchen(setup) -> None:
    g, prob, state = setup
    plan = make_planner("seek", PlannerContext()).plan(prob, state)
    assert plan.policy is not None
    assert plan.policy.route("r-office")[-1] == "r-kitchen"
    assert isinstance(plan.action, Move) and plan.action.room in {"r-hall", "r-kitchen"}
    assert plan.plan_ms >= 0


def test_room_coverage_searches_then_nearest(setup) -> None:
    _, prob, state = setup
    p = make_planner("room_coverage", PlannerContext())
    assert p.plan(prob, state).action == Search("r-office")
    s2 = SearchState("r-office", state.belief, searched=frozenset({"r-office"}))
    assert p.plan(prob, s2).action == Move("r-hall")


def test_random_is_seeded(setup) -> None:
    _, prob, state = setup
    s = SearchState("r-office", state.belief, searched=frozenset({"r-office"}))
    picks = {
        seed: make_planner("random", PlannerContext(seed=seed)).plan(prob, s).action
        for seed in range(20)
    }
    again = {
        seed: make_planner("random", PlannerContext(seed=seed)).plan(prob, s).action
        for seed in range(20)
    }
    assert picks == again
    assert len(set(picks.values())) == 2  # both other rooms get picked first by some seed


def test_semantic_utility_uses_distance(setup) -> None:
    _, prob, state = setup
    s = SearchState("r-hall", state.belief, searched=frozenset({"r-hall"}))

    def sem(obj: str, room: str) -> float:
        return {"kitchen": 0.1, "office": 0.9, "Corridor 2.01": 0.5}[room]

    p = make_planner("semantic_utility", PlannerContext(semantic_distance=sem))
    assert p.plan(prob, s).action == Move("r-kitchen")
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


def test_room_visit_enters_before_searching(setup) -> None:
    _, prob, state = setup
    p = make_planner("room_visit", PlannerContext())
    assert p.plan(prob, state).action == Move("r-hall")
    everywhere = SearchState("r-hall", state.belief, visited=frozenset(prob.rooms))
    assert p.plan(prob, everywhere).action == Search("r-hall")
