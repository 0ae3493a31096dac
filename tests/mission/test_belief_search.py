"""`seek_bs`: the objective, its exact DP, the O(1) Or-opt moves, the planner and its stop."""

from __future__ import annotations

import itertools
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.actions import Move, Search
from mission.belief import RoomBelief, prior_belief
from mission.belief_search import (
    KIND_ENTER,
    KIND_SEARCH,
    BeliefSearchParams,
    BeliefSearchPlanner,
    Looks,
    _apply,
    _arrays,
    _best_move,
    build_looks,
    exact_order,
    expected_cost,
    greedy_order,
    improve,
)
from mission.planners import (
    PLANNERS,
    PlannerContext,
    PlanningProblem,
    SearchState,
    advance_state,
    make_planner,
)
from mission.scene_graph import RoomCosts, SceneGraph
from mission.site import Site


def _problem(n: int, rng: np.random.Generator) -> PlanningProblem:
    pts = rng.uniform(0.0, 30.0, (n, 2))
    travel = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    rooms = tuple(f"r{i}" for i in range(n))
    costs = RoomCosts(rooms, travel, rng.uniform(2.0, 12.0, n))
    return PlanningProblem("mug", rooms, ("office",) * n, costs)


def _state(problem: PlanningProblem, rng: np.random.Generator, n_visited: int) -> SearchState:
    n = len(problem.rooms)
    b = RoomBelief(
        "mug",
        problem.rooms,
        tuple(float(x) for x in rng.uniform(0.0, 0.9, n)),
        tuple(float(x) for x in rng.uniform(0.1, 1.0, n)),
    )
    visited = frozenset(problem.rooms[:n_visited])
    searched = frozenset(problem.rooms[: n_visited // 2])
    return SearchState(room=problem.rooms[0], belief=b, visited=visited, searched=searched)


def _valid(order: np.ndarray | tuple[int, ...], looks: Looks) -> bool:
    pos = {int(k): i for i, k in enumerate(order)}
    for k in order:
        part = int(looks.partner[k])
        if looks.kind[k] == KIND_SEARCH and part >= 0 and pos[part] > pos[int(k)]:
            return False
    return sorted(pos) == list(range(len(looks)))


def _instance(seed: int, n: int, n_visited: int) -> tuple[Looks, np.ndarray, PlanningProblem]:
    rng = np.random.default_rng(seed)
    prob = _problem(n, rng)
    state = _state(prob, rng, min(n_visited, n))
    looks = build_looks(prob, state, BeliefSearchParams())
    return looks, np.asarray(prob.costs.travel), prob


def test_looks_of_a_room_follow_its_history() -> None:
    looks, _, prob = _instance(0, 5, 3)
    # r0..r2 visited (one search each), r3 and r4 unvisited (enter + search)
    assert list(looks.kind) == [KIND_SEARCH] * 3 + [KIND_ENTER, KIND_SEARCH] * 2
    assert list(looks.partner[:3]) == [-1, -1, -1]
    assert looks.partner[3] == 4 and looks.partner[4] == 3
    # the enter and search misses multiply to the room's miss after both looks
    rng = np.random.default_rng(0)
    _problem(5, rng)
    b = _state(prob, rng, 3).belief
    p, v = b.p[3], b.p_visible[3]
    assert looks.miss[3] * looks.miss[4] == pytest.approx(1 - p + p * (1 - v) * (1 - 0.9))
    assert 0.0 < looks.z < 1.0


def test_expected_cost_matches_a_monte_carlo_of_the_model() -> None:
    """Rooms hold the target independently (belief p), each look detects it with its
    detection probability; given that it exists, the mean distance walked until the first
    sighting (the whole plan when nothing is seen) is F."""
    looks, travel, _ = _instance(3, 4, 1)
    rng = np.random.default_rng(3)
    prob = _problem(4, rng)
    state = _state(prob, rng, 1)
    p = np.clip(np.asarray(state.belief.p), 1e-3, 1.0)
    v = np.asarray(state.belief.p_visible)
    order = greedy_order(looks, 0, travel)
    f = expected_cost(order, looks, 0, travel)
    sim = np.random.default_rng(0)
    costs = []
    for _ in range(40_000):
        holds = sim.random(4) < p
        if not holds.any():
            continue  # conditioned on existence
        cost, prev = 0.0, 0
        for k in order:
            r = int(looks.room[k])
            cost += travel[prev, r] + looks.own[k]
            prev = r
            d = v[r] if looks.kind[k] == KIND_ENTER else 0.9
            if holds[r] and sim.random() < d:
                break
        costs.append(cost)
    mean = float(np.mean(costs))
    se = float(np.std(costs)) / np.sqrt(len(costs))
    assert abs(f - mean) < 4 * se


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 5), n_visited=st.integers(0, 5))
def test_or_opt_deltas_equal_recomputed_costs(seed: int, n: int, n_visited: int) -> None:
    looks, travel, _ = _instance(seed, n, n_visited)
    order = greedy_order(looks, 0, travel)
    assert _valid(order, looks)
    f0 = expected_cost(order, looks, 0, travel)
    A = _arrays(order, looks, 0, travel)
    L = len(looks)
    for max_m in (1, 2, 3):
        brute = 0.0
        for m in range(1, max_m + 1):
            for a in range(L - m + 1):
                for j in range(-1, L):
                    if a - 1 <= j <= a + m - 1:
                        continue
                    new = _apply(order, a, m, j)
                    if _valid(new, looks):
                        brute = min(brute, (expected_cost(new, looks, 0, travel) - f0))
        d, a, m, j = _best_move(A, looks.z, travel, max_m, np.arange(L), np.arange(-1, L))
        assert min(d, 0.0) / (1.0 - looks.z) == pytest.approx(brute, abs=1e-8 * max(1.0, f0))
        if d < 0:
            new = _apply(order, a, m, j)
            assert _valid(new, looks)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 4), n_visited=st.integers(0, 4))
def test_exact_dp_is_the_optimum_over_every_order(seed: int, n: int, n_visited: int) -> None:
    looks, travel, _ = _instance(seed, n, n_visited)
    L = len(looks)
    best = min(
        expected_cost(np.asarray(o), looks, 0, travel)
        for o in itertools.permutations(range(L))
        if _valid(o, looks)
    )
    order, value = exact_order(looks, 0, travel)
    assert _valid(order, looks)
    assert expected_cost(order, looks, 0, travel) == pytest.approx(best, rel=1e-9, abs=1e-9)
    assert value == pytest.approx(best, rel=1e-9, abs=1e-9)


def test_improvement_never_worsens_and_keeps_precedence() -> None:
    for seed in range(5):
        looks, travel, _ = _instance(seed, 30, 6)
        order = greedy_order(looks, 0, travel)
        f0 = expected_cost(order, looks, 0, travel)
        params = BeliefSearchParams(max_moves=500, full_window=20, head=8)
        better, moves = improve(order, looks, 0, travel, params, time.perf_counter() + 30.0)
        assert _valid(better, looks)
        assert expected_cost(better, looks, 0, travel) <= f0 + 1e-9
        assert moves >= 1  # greedy with travel is not a local optimum on these


def test_planner_goes_for_the_likely_room(three_room_site: Site) -> None:
    table = {"kitchen": (0.9, 0.8), "Corridor 2.01": (0.02, 0.8), "office": (0.05, 0.5)}
    g = SceneGraph.from_site(three_room_site)
    prob = PlanningProblem.from_graph(g, "fire extinguisher")
    b = prior_belief(prob.target, prob.rooms, prob.labels, lambda o, r: table[r])
    state = SearchState(room="r-office", belief=b, visited=frozenset({"r-office"}))
    planner = make_planner("seek_bs", PlannerContext())
    # office -> hall -> kitchen: the plan enters the kitchen (the hall may come first, it
    # is on the way), then searches it (0.9 * 0.2 / (1 - 0.72) = 0.64 left after entering)
    actions = []
    for _ in range(3):
        plan = planner.plan(prob, state)
        assert plan.plan_ms > 0
        actions.append(plan.action)
        if isinstance(plan.action, Search):
            break
        path = {"r-hall": ["r-hall"], "r-kitchen": ["r-hall", "r-kitchen"]}[plan.action.room]
        state = advance_state(state, plan.action, [r for r in path if r != state.room], 0.9)
    assert actions[-1] == Search("r-kitchen")
    assert all(a == Move("r-hall") or a == Move("r-kitchen") for a in actions[:-1])


def test_registered_and_context_is_passed() -> None:
    assert "seek_bs" in PLANNERS
    flag = threading.Event()
    planner = make_planner("seek_bs", PlannerContext(should_stop=flag.is_set, plan_deadline_ms=7.0))
    assert isinstance(planner, BeliefSearchPlanner)
    assert planner.params.plan_deadline_ms == 7.0
    assert planner.should_stop is not None and not planner.should_stop()
    with pytest.raises(ValueError, match="plan_deadline_ms"):
        BeliefSearchParams(plan_deadline_ms=0.0)


def test_small_problems_are_solved_exactly_and_big_ones_anytime() -> None:
    rng = np.random.default_rng(1)
    prob = _problem(4, rng)
    st_small = _state(prob, rng, 4)
    planner = BeliefSearchPlanner()
    planner.plan(prob, st_small)
    assert planner.last_info["exact"] == 1.0
    prob = _problem(300, rng)
    planner = BeliefSearchPlanner(BeliefSearchParams(plan_deadline_ms=5.0, max_moves=10**6))
    t0 = time.perf_counter()
    planner.plan(prob, _state(prob, rng, 0))
    # the deadline bounds the improvement; the construction (~600 looks) always runs
    assert time.perf_counter() - t0 < 2.0
    assert planner.last_info["exact"] == 0.0


def test_a_cancelled_solve_returns_promptly() -> None:
    """The flag is set from another thread while a long solve runs (generous bound)."""
    rng = np.random.default_rng(2)
    prob = _problem(1500, rng)
    state = _state(prob, rng, 0)
    flag = threading.Event()
    params = BeliefSearchParams(plan_deadline_ms=120_000.0, max_moves=10**9, head=200)
    planner = BeliefSearchPlanner(params, should_stop=flag.is_set)
    timer = threading.Timer(0.05, flag.set)
    timer.start()
    t0 = time.perf_counter()
    plan = planner.plan(prob, state)
    elapsed = time.perf_counter() - t0
    timer.join()
    assert isinstance(plan.action, Move | Search)
    assert plan.action.room in prob.rooms
    # without the flag this solve runs for minutes (deadline 120 s, no move limit)
    assert elapsed < 5.0
