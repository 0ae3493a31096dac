"""The MDP cleanup (issue 15) changes speed only: same policies, values and rollouts as the
frozen pre-cleanup implementation (`tests/mission/mdp_reference.py`) on many random beliefs,
generated buildings and hand-made (non-metric) cost tables."""

from __future__ import annotations

import numpy as np
import pytest

from mission.belief import RoomBelief
from mission.generate import GeneratorParams, generate_site
from mission.mdp import MdpParams, rollout_after_search, value_iteration
from mission.scene_graph import RoomCosts, SceneGraph
from tests.mission import mdp_reference as ref

PARAMS = {
    "seek": MdpParams(),
    "seek_paper": MdpParams(continuation="stationary", reveal_model="stationary"),
    "rollout+stationary": MdpParams(reveal_model="stationary"),
    "stationary+first-entry": MdpParams(continuation="stationary"),
    "no reveals, discounted": MdpParams(move_reveals=False, discount=0.95),
}


def _random_belief(rooms: tuple[str, ...], rng: np.random.Generator) -> RoomBelief:
    n = len(rooms)
    p = rng.uniform(0.0, 0.9, n)
    p[rng.random(n) < 0.2] = 0.0  # rooms the prior rules out
    v = rng.uniform(0.0, 1.0, n)
    return RoomBelief("t", rooms, tuple(map(float, p)), tuple(map(float, v)))


def _same(costs: RoomCosts, b: RoomBelief, visited: frozenset[str], prm: MdpParams) -> None:
    new = value_iteration(costs, b, prm, visited)
    old = ref.value_iteration(costs, b, ref.MdpParams(**prm.__dict__), visited)
    assert new.actions == old.actions
    assert new.values == old.values
    assert new.q_values == old.q_values
    assert new.iterations == old.iterations
    assert new.residual == old.residual


@pytest.fixture(scope="module")
def site_costs() -> list[RoomCosts]:
    out = []
    for seed, kind, n in [
        (11, "office", 21),
        (12, "house", 9),
        (13, "office", 45),
        (14, "house", 30),
    ]:
        site = generate_site(GeneratorParams(kind=kind, n_rooms=n, seed=seed))  # type: ignore[arg-type]
        out.append(SceneGraph.from_site(site).room_costs())
    return out


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_same_policy_on_generated_buildings(name: str, site_costs: list[RoomCosts]) -> None:
    rng = np.random.default_rng(1)
    for costs in site_costs:
        for _ in range(8):
            b = _random_belief(costs.rooms, rng)
            k = int(rng.integers(0, len(costs.rooms)))
            visited = frozenset(rng.choice(costs.rooms, size=k, replace=False).tolist())
            _same(costs, b, visited, PARAMS[name])


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_same_policy_on_random_tables(name: str) -> None:
    """Random tables, metric (points in the plane, rounded for ties) and not (random
    matrices, where the closed form's confirming sweep must hand over to value iteration)."""
    rng = np.random.default_rng(2)
    for trial in range(40):
        n = int(rng.integers(1, 25))
        if trial % 2:
            pts = rng.uniform(0.0, 40.0, (n, 2))
            travel = np.round(np.linalg.norm(pts[:, None] - pts[None], axis=2))
        else:
            travel = rng.uniform(1.0, 30.0, (n, n))
            travel = (travel + travel.T) / 2
            np.fill_diagonal(travel, 0.0)
        if trial % 7 == 0 and n > 2:
            travel[0, 1] = travel[1, 0] = np.inf  # a pair without a path
        rooms = tuple(f"r{i}" for i in range(n))
        costs = RoomCosts(rooms, travel, np.round(rng.uniform(0.5, 12.0, n)))
        _same(costs, _random_belief(rooms, rng), frozenset(rooms[: n // 3]), PARAMS[name])


def test_rollout_is_the_plain_scan_exactly() -> None:
    rng = np.random.default_rng(3)
    for trial in range(200):
        n = int(rng.integers(1, 60))
        pts = rng.uniform(0.0, 30.0, (n, 2))
        travel = np.linalg.norm(pts[:, None] - pts[None], axis=2)
        if trial % 3 == 0:
            travel = np.round(travel)  # ties in the index
        search = np.round(rng.uniform(1.0, 10.0, n)) if trial % 2 else rng.uniform(1.0, 10.0, n)
        q = np.clip(rng.uniform(0.0, 0.9, n), 9e-4, 1.0)
        q[rng.random(n) < 0.3] = 9e-4
        q_min = 9e-4 * (1 + 1e-9)
        top_k = int(rng.integers(1, 8))
        got = rollout_after_search(travel, search, q, q_min, top_k=top_k)
        np.testing.assert_array_equal(got, ref.rollout_after_search(travel, search, q, q_min))
