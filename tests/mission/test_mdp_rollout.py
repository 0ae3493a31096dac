"""The search rollout of `seek` (issue 15): the lockstep walks with shared state, dropped
rooms and merged walks make exactly the picks of the plain O(n^3) scan, so `seek` decides
as before; the deadline and the cancel check act.

The references: `tests/mission/mdp_reference.py` (the plain scan and the module before the
issue-15 cleanup) and `tests/mission/mdp_ranked.py` (the ranked scan that was on main
before this rollout replaced it)."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mission import mdp
from mission.actions import Search
from mission.belief import RoomBelief
from mission.generate import GeneratorParams, generate_site
from mission.mdp import MdpParams, rollout_after_search, value_iteration
from mission.planners import PlannerContext, PlanningProblem, SearchState, make_planner
from mission.scene_graph import PlanningStopped, RoomCosts, SceneGraph
from tests.mission import mdp_ranked, mdp_reference

Q_FLOOR = 1e-3 * 0.9
Q_MIN = Q_FLOOR * (1 + 1e-9)


def _table(seed: int, n: int, kind: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A travel table (0: points in the plane, 1: rounded points, ties everywhere, 2: a
    random non-metric matrix with unreachable pairs), search costs and success
    probabilities with some rooms at the floor (left out of the walks)."""
    rng = np.random.default_rng(seed)
    if kind < 2:
        pts = rng.uniform(0.0, 30.0, (n, 2))
        travel = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        if kind == 1:
            travel = np.round(travel / 3.0) * 3.0
    else:
        travel = rng.uniform(1.0, 30.0, (n, n))
        np.fill_diagonal(travel, 0.0)
        if n > 2:
            travel[0, 1] = travel[1, 0] = np.inf
    search = np.round(rng.uniform(1.0, 6.0, n)) if kind == 1 else rng.uniform(1.0, 10.0, n)
    q = np.clip(rng.uniform(0.0, 0.9, n), Q_FLOOR, 1.0)
    q[rng.random(n) < rng.uniform(0.0, 0.6)] = Q_FLOOR
    if kind == 1:
        q = np.round(q * 5) / 5 + Q_FLOOR  # equal probabilities: ties in the index
    return travel, search, q


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.integers(1, 70),
    kind=st.integers(0, 2),
    top_k=st.integers(1, 10),
)
def test_rollout_is_the_plain_scan_bit_for_bit(seed: int, n: int, kind: int, top_k: int) -> None:
    """Both paths: the shared-state walks (forced with `plain_below=0`) and the plain scan
    that small buildings take."""
    travel, search, q = _table(seed, n, kind)
    plain = mdp_reference.rollout_after_search(travel, search, q, Q_MIN)
    shared = rollout_after_search(travel, search, q, Q_MIN, top_k=top_k, plain_below=0)
    np.testing.assert_array_equal(shared, plain)
    np.testing.assert_array_equal(rollout_after_search(travel, search, q, Q_MIN), plain)
    np.testing.assert_array_equal(mdp_ranked.rollout_after_search(travel, search, q, Q_MIN), plain)


def _belief(rooms: tuple[str, ...], rng: np.random.Generator) -> RoomBelief:
    n = len(rooms)
    p = rng.uniform(0.0, 0.9, n)
    p[rng.random(n) < 0.3] = 0.0
    v = rng.uniform(0.0, 1.0, n)
    return RoomBelief("t", rooms, tuple(map(float, p)), tuple(map(float, v)))


@pytest.fixture(scope="module")
def sites() -> list[RoomCosts]:
    """Generated buildings, one of them with several floors (where walks diverge most)."""
    out = []
    for seed, kind, n, floors in [
        (21, "office", 40, 1),
        (22, "house", 12, 1),
        (23, "office", 90, 2),
    ]:
        site = generate_site(GeneratorParams(kind=kind, n_rooms=n, floors=floors, seed=seed))  # type: ignore[arg-type]
        out.append(SceneGraph.from_site(site).room_costs())
    return out


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(seed=st.integers(0, 2**31 - 1), which=st.integers(0, 2), n_visited=st.integers(0, 30))
@pytest.mark.parametrize("path", ["shared", "default"])
def test_seek_decides_as_before_on_generated_buildings(
    sites: list[RoomCosts], seed: int, which: int, n_visited: int, path: str
) -> None:
    """The whole policy (action, J and both Q-values of every room) as before, with the
    shared-state rollout forced and with the plain scan these sizes use by default."""
    if path == "shared":
        mp = pytest.MonkeyPatch()
        mp.setattr(mdp, "PLAIN_BELOW", 0)
    costs = sites[which]
    rng = np.random.default_rng(seed)
    b = _belief(costs.rooms, rng)
    k = min(n_visited, len(costs.rooms))
    visited = frozenset(rng.choice(costs.rooms, size=k, replace=False).tolist())
    new = value_iteration(costs, b, MdpParams(), visited)
    old = mdp_reference.value_iteration(costs, b, mdp_reference.MdpParams(), visited)
    assert new.actions == old.actions
    assert new.values == old.values
    assert new.q_values == old.q_values
    assert not new.cut_by_deadline
    if path == "shared":
        mp.undo()


def test_walks_share_work_on_a_big_building() -> None:
    """On 150 rooms over three floors the dropped rooms and merged walks are in play (the
    hypothesis tables are mostly small); the values are still the plain scan's."""
    site = generate_site(GeneratorParams(kind="office", n_rooms=150, floors=3, seed=24))
    costs = SceneGraph.from_site(site).room_costs()
    rng = np.random.default_rng(5)
    q = np.clip(rng.uniform(0.0, 0.6, len(costs.rooms)) * 0.9, Q_FLOOR, 1.0)
    travel = np.asarray(costs.travel, dtype=float)
    search = np.maximum(costs.search, 1e-6)
    stats: dict[str, int] = {}
    got, cut = mdp._rollout(travel, search, q, Q_MIN, plain_below=0, stats=stats)
    np.testing.assert_array_equal(got, mdp_reference.rollout_after_search(travel, search, q, Q_MIN))
    assert not cut
    assert stats["dropped"] > 0 and stats["merged"] > 0, stats


def test_a_passed_deadline_charges_the_rest_in_closed_form() -> None:
    """Deadline before the first step: every walk's rooms are charged s_j + d_j in the order
    of q_j / (s_j + d_j) (d_j: travel from j's nearest room), then the coverage."""
    travel = np.array([[0.0, 2.0, 6.0], [2.0, 0.0, 5.0], [6.0, 5.0, 0.0]])
    search = np.array([1.0, 3.0, 2.0])
    q = np.array([0.5, 0.4, 0.2])
    got = rollout_after_search(travel, search, q, 0.0, deadline=time.perf_counter() - 1.0)
    c = {0: 1.0 + 2.0, 1: 3.0 + 2.0, 2: 2.0 + 5.0}  # order by q / c: room 0, 1, 2
    coverage = 6.0 + 6.0
    want0 = c[1] + 0.6 * c[2] + 0.6 * 0.8 * coverage  # walk from 0: rooms 1, 2
    want1 = c[0] + 0.5 * c[2] + 0.5 * 0.8 * coverage
    want2 = c[0] + 0.5 * c[1] + 0.5 * 0.6 * coverage
    np.testing.assert_allclose(got, [want0, want1, want2])
    exact = rollout_after_search(travel, search, q, 0.0)
    assert not np.allclose(got, exact)


def _synthetic(n: int, seed: int) -> tuple[PlanningProblem, SearchState]:
    """A planning problem of n rooms on a grid of floors (no scene graph: the cost table of
    a generated building of this size takes long to build)."""
    rng = np.random.default_rng(seed)
    pts = np.column_stack(
        [rng.uniform(0, 60, n), rng.uniform(0, 40, n), rng.integers(0, n // 60 + 1, n) * 30.0]
    )
    travel = np.abs(pts[:, None] - pts[None]).sum(axis=2)
    rooms = tuple(f"r{i}" for i in range(n))
    costs = RoomCosts(rooms, travel, rng.uniform(2.0, 20.0, n))
    prob = PlanningProblem("t", rooms, tuple("office" for _ in rooms), costs)
    b = RoomBelief(
        "t",
        rooms,
        tuple(map(float, rng.uniform(0, 0.6, n))),
        tuple(map(float, rng.uniform(0.1, 0.9, n))),
    )
    return prob, SearchState(room=rooms[0], belief=b)


def test_seek_honours_its_deadline() -> None:
    prob, state = _synthetic(600, 3)
    planner = make_planner("seek", PlannerContext(plan_deadline_ms=1.0))
    plan = planner.plan(prob, state)
    assert plan.policy is not None and plan.policy.cut_by_deadline
    assert plan.action.room in prob.rooms
    exact = make_planner("seek", PlannerContext()).plan(prob, state)
    assert exact.policy is not None and not exact.policy.cut_by_deadline


def test_a_cancelled_seek_returns_at_once_with_an_action() -> None:
    """should_stop true: `seek` stops its solve at the next check and answers with the
    base policy's first pick (a Search), as `seek_bs` answers with its best so far."""
    prob, state = _synthetic(300, 4)
    with pytest.raises(PlanningStopped):
        value_iteration(prob.costs, state.belief, MdpParams(), should_stop=lambda: True)
    planner = make_planner("seek", PlannerContext(should_stop=lambda: True))
    plan = planner.plan(prob, state)
    assert plan.policy is None
    c = prob.costs
    best = max(
        range(len(prob.rooms)),
        key=lambda j: state.belief.p[j] * 0.9 / (c.travel[0, j] + c.search[j]),
    )
    assert plan.action == Search(prob.rooms[best])
    searched = replace(state, searched=frozenset(prob.rooms) - {prob.rooms[3]})
    assert planner.plan(prob, searched).action == Search(prob.rooms[3])
    everything = replace(state, searched=frozenset(prob.rooms))
    assert planner.plan(prob, everything).action == Search(state.room)


def test_the_cancel_check_is_polled_often_enough_on_a_big_site() -> None:
    """1,500 rooms; the flag turns true at the 40th poll, mid-solve. Every gap between
    two polls, and from the poll that saw the flag to the answer, is under 100 ms of the
    solving thread's CPU time (so other load on the machine does not count; wall-clock
    latency is `seek bench perf`'s `cancel_seek`)."""
    prob, state = _synthetic(1500, 5)
    polls: list[float] = []

    def should_stop() -> bool:
        polls.append(time.thread_time())
        return len(polls) >= 40

    planner = make_planner("seek", PlannerContext(should_stop=should_stop))
    t0 = time.thread_time()
    plan = planner.plan(prob, state)
    t_end = time.thread_time()
    assert len(polls) == 40, "the solve ended before the flag was set"
    gaps = np.diff([t0, *polls, t_end])
    assert gaps.max() < 0.1, gaps.max()
    assert plan.policy is None and plan.action.room in prob.rooms
