"""Room MDP: value iteration reaches the Bellman fixed point and plans non-myopically."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.actions import Move, Search
from mission.belief import RoomBelief
from mission.mdp import MdpParams, rollout_after_search, value_iteration
from mission.scene_graph import RoomCosts


def line_costs(xs: list[float], search: list[float]) -> RoomCosts:
    rooms = tuple(f"r{i}" for i in range(len(xs)))
    x = np.asarray(xs)
    return RoomCosts(rooms, np.abs(x[:, None] - x[None, :]), np.asarray(search, dtype=float))


def belief(costs: RoomCosts, p: list[float], v: list[float] | None = None) -> RoomBelief:
    return RoomBelief("t", costs.rooms, tuple(p), tuple(v or [0.0] * len(p)))


def bellman_residual(costs: RoomCosts, b: RoomBelief, J: np.ndarray, prm: MdpParams) -> float:
    """Distance of J from the fixed point the policy claims, written out by brute force.

    Search branch js: s / q_s (stationary self-loop) or s + (1 - q_s) R (rollout).
    stationary reveals: J = min(js_i, c_ij + (1 - q_m(j)) J_j), the paper's MDP.
    first-entry: J0 = min over rooms of travel + js, and J = min(js_i, c_ij + (1 - q_m(j)) J0_j).
    """
    p = np.clip(np.asarray(b.p), prm.p_floor, 1)
    qs = p * prm.p_detect
    qm = p * np.asarray(b.p_visible)
    n = len(costs.rooms)
    out = np.empty(n)
    if prm.continuation == "rollout":
        after = rollout_after_search(
            costs.travel, costs.search, qs, q_min=prm.p_floor * prm.p_detect * (1 + 1e-9)
        )
        js = costs.search + (1 - qs) * after
    else:
        js = costs.search / qs
    if prm.reveal_model == "stationary" and prm.continuation == "stationary":
        for i in range(n):
            # Search self-loop written out: J = s + (1 - q) J  <=>  J = s / q
            cand = [costs.search[i] + (1 - qs[i]) * J[i]]
            cand += [costs.travel[i, j] + (1 - qm[j]) * J[j] for j in range(n) if j != i]
            out[i] = min(cand)
        return float(np.max(np.abs(out - J)))
    if prm.reveal_model == "stationary":
        for i in range(n):
            cand = [js[i]] + [costs.travel[i, j] + (1 - qm[j]) * J[j] for j in range(n) if j != i]
            out[i] = min(cand)
        return float(np.max(np.abs(out - J)))
    j0 = np.array([min(costs.travel[i, j] + js[j] for j in range(n)) for i in range(n)])
    for i in range(n):
        cand = [js[i]]
        cand += [costs.travel[i, j] + (1 - qm[j]) * j0[j] for j in range(n) if j != i]
        out[i] = min(cand)
    return float(np.max(np.abs(out - J)))


def test_single_room_searches() -> None:
    c = line_costs([0.0], [10.0])
    pol = value_iteration(c, belief(c, [0.5]), MdpParams(continuation="stationary"))
    assert pol.actions["r0"] == Search("r0")
    assert pol.values["r0"] == pytest.approx(10.0 / (0.5 * 0.9))
    # rollout: one search, then (nothing else to search) one more coverage of the building
    pol = value_iteration(c, belief(c, [0.5]))
    assert pol.values["r0"] == pytest.approx(10.0 + 0.55 * 10.0)


def test_two_rooms_by_hand() -> None:
    # r0 nearly empty, r1 likely, 5 m apart, searching costs 4 m each.
    c = line_costs([0.0, 5.0], [4.0, 4.0])
    prm = MdpParams(p_detect=1.0, continuation="stationary")
    pol = value_iteration(c, belief(c, [0.0, 0.8]), prm)
    assert pol.actions["r0"] == Move("r1")
    assert pol.actions["r1"] == Search("r1")
    assert pol.values["r1"] == pytest.approx(4.0 / 0.8)
    assert pol.values["r0"] == pytest.approx(5.0 + 4.0 / 0.8)


def test_actions_are_the_bellman_argmin() -> None:
    """Each room's action is the cheaper of Search(i) and the best Move(j), and J(i) is its
    value: the policy and the cost-to-go satisfy the paper's Bellman equation."""
    c = line_costs([0, 3, 7, 12], [2, 2, 2, 2])
    p = [0.1, 0.2, 0.3, 0.4]
    b = belief(c, p)
    prm = MdpParams(continuation="stationary", reveal_model="stationary")
    pol = value_iteration(c, b, prm)
    v = b.p_visible
    for i, room in enumerate(c.rooms):
        q = pol.q_values[room]
        assert q["search"] == pytest.approx(c.search[i] / (p[i] * prm.p_detect))
        moves = {
            c.rooms[j]: c.travel[i, j] + (1 - p[j] * v[j]) * pol.values[c.rooms[j]]
            for j in range(len(c.rooms))
            if j != i
        }
        assert q["move"] == pytest.approx(min(moves.values()), rel=1e-6)
        assert pol.values[room] == pytest.approx(min(q["search"], q["move"]), rel=1e-6)
        a = pol.actions[room]
        if q["search"] <= q["move"]:
            assert a == Search(room)
        else:
            assert a == Move(min(moves, key=lambda r: moves[r]))


def test_non_myopic_prefers_cluster_over_single_best() -> None:
    """Two medium rooms close together beat one slightly better room far the other way."""
    c = line_costs([0.0, -20.0, 4.0, 6.0], [3.0, 3.0, 3.0, 3.0])
    b = belief(c, [0.0, 0.5, 0.45, 0.45])
    pol = value_iteration(c, b, MdpParams(p_detect=1.0))
    assert pol.actions["r0"] == Move("r2")
    assert value_iteration(c, b, MdpParams(p_detect=1.0, continuation="stationary")).actions[
        "r0"
    ] == Move("r2")


def test_first_entry_does_not_bounce_between_doorways() -> None:
    """The literal stationary MDP values re-entering a room as a fresh look; ours does not."""
    c = line_costs([0.0, 2.0], [40.0, 40.0])
    b = belief(c, [0.6, 0.6], [0.9, 0.9])
    literal = value_iteration(c, b, MdpParams(reveal_model="stationary"))
    assert literal.actions == {"r0": Move("r1"), "r1": Move("r0")}  # the bounce
    ours = value_iteration(c, b)
    assert ours.actions["r0"] == Move("r1")  # r1's entry look is worth the walk once
    assert ours.values["r0"] > literal.values["r0"]  # no free repeated looks


def test_visited_rooms_reveal_nothing_more() -> None:
    c = line_costs([0.0, 1.0], [30.0, 30.0])
    b = belief(c, [0.6, 0.6], [0.9, 0.9])
    fresh = value_iteration(c, b)
    assert fresh.actions["r0"] == Move("r1")  # entering r1 is a cheap look
    seen = value_iteration(c, b, visited={"r0", "r1"})
    assert seen.actions["r0"] == Search("r0")


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 8),
    data=st.data(),
)
def test_converges_to_bellman_fixed_point(n: int, data: st.DataObject) -> None:
    # Distinct rooms are apart (anchors differ), so every move costs something.
    gaps = data.draw(st.lists(st.floats(0.5, 15), min_size=n, max_size=n))
    xs = list(np.cumsum(gaps) - 30.0)
    search = data.draw(st.lists(st.floats(0.5, 40), min_size=n, max_size=n))
    p = data.draw(st.lists(st.floats(0, 1), min_size=n, max_size=n))
    v = data.draw(st.lists(st.floats(0, 1), min_size=n, max_size=n))
    c = line_costs(xs, search)
    b = belief(c, p, v)
    prm = MdpParams(
        reveal_model=data.draw(st.sampled_from(["first-entry", "stationary"])),
        continuation=data.draw(st.sampled_from(["rollout", "stationary"])),
    )
    pol = value_iteration(c, b, prm)
    J = np.array([pol.values[r] for r in c.rooms])
    assert np.all(np.isfinite(J)) and np.all(J > 0)
    assert bellman_residual(c, b, J, prm) <= 1e-4 * max(1.0, float(J.max()))


def test_params_validated() -> None:
    with pytest.raises(ValueError, match="p_detect"):
        MdpParams(p_detect=0.0)
    with pytest.raises(ValueError, match="discount"):
        MdpParams(discount=1.5)


def test_route_follows_moves_until_search() -> None:
    c = line_costs([0.0, 5.0, 10.0], [4.0, 4.0, 4.0])
    pol = value_iteration(c, belief(c, [0.0, 0.0, 0.9]), MdpParams(p_detect=1.0))
    assert pol.route("r0")[-1] == "r2"


def _greedy_index_cost(
    travel: np.ndarray, s: np.ndarray, q: np.ndarray, start: int, q_min: float = 0.0
) -> float:
    """The base policy of `rollout_after_search`, written out plainly."""
    n = len(s)
    done = {start} | {k for k in range(n) if q[k] <= q_min}
    cur, alive, cost = start, 1.0, 0.0
    while len(done) < n:
        j = max(
            (k for k in range(n) if k not in done), key=lambda k: q[k] / (travel[cur, k] + s[k])
        )
        cost += alive * (travel[cur, j] + s[j])
        alive *= 1 - q[j]
        done.add(j)
        cur = j
    return cost + alive * (s.sum() + travel.max())


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 7), data=st.data())
def test_rollout_matches_the_plain_greedy_search(n: int, data: st.DataObject) -> None:
    gaps = data.draw(st.lists(st.floats(0.5, 15), min_size=n, max_size=n))
    c = line_costs(
        list(np.cumsum(gaps)), data.draw(st.lists(st.floats(0.5, 40), min_size=n, max_size=n))
    )
    q = np.array(data.draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n)))
    q_min = data.draw(st.sampled_from([0.0, 0.2]))
    got = rollout_after_search(c.travel, c.search, q, q_min)
    for i in range(n):
        assert got[i] == pytest.approx(_greedy_index_cost(c.travel, c.search, q, i, q_min))


def test_rollout_does_not_count_a_room_twice() -> None:
    """The paper-literal search self-loop makes a cheap unlikely room a sure thing (s / q);
    the rollout continuation counts each room's probability once and goes for the likely,
    bigger room next door."""
    # r0: start, empty. r1: small (4 m tour), p = 0.3. r2: big (40 m tour), p = 0.95.
    c = line_costs([0.0, 3.0, 5.0], [4.0, 4.0, 40.0])
    b = belief(c, [0.0, 0.3, 0.95])
    literal = value_iteration(c, b, MdpParams(continuation="stationary"))
    assert literal.values["r1"] == pytest.approx(4.0 / (0.3 * 0.9))  # "search r1 forever"
    ours = value_iteration(c, b)
    # One search of r1 leaves 73 % of the time, after which r2 still has to be searched.
    assert ours.q_values["r1"]["search"] > literal.q_values["r1"]["search"]
