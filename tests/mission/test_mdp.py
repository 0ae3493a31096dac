"""Room MDP: value iteration reaches the Bellman fixed point and plans non-myopically."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.actions import Move, Search
from mission.belief import RoomBelief
from mission.mdp import MdpParams, value_iteration
from mission.scene_graph import RoomCosts


def line_costs(xs: list[float], search: list[float]) -> RoomCosts:
    rooms = tuple(f"r{i}" for i in range(len(xs)))
    x = np.asarray(xs)
    return RoomCosts(rooms, np.abs(x[:, None] - x[None, :]), np.asarray(search, dtype=float))


def belief(costs: RoomCosts, p: list[float], v: list[float] | None = None) -> RoomBelief:
    return RoomBelief("t", costs.rooms, tuple(p), tuple(v or [0.0] * len(p)))


def bellman_residual(costs: RoomCosts, b: RoomBelief, J: np.ndarray, prm: MdpParams) -> float:
    """Distance of J from the fixed point the policy claims, written out by brute force.

    stationary: J = min(search + (1 - q_s) J_i, c_ij + (1 - q_m(j)) J_j), the paper's MDP.
    first-entry: J0 = the same without entry reveals (min over rooms of travel + s / q_s),
    and J = min(s_i / q_s(i), c_ij + (1 - q_m(j)) J0_j).
    """
    p = np.clip(np.asarray(b.p), prm.p_floor, 1)
    qs = p * prm.p_detect
    qm = p * np.asarray(b.p_visible)
    n = len(costs.rooms)
    out = np.empty(n)
    if prm.reveal_model == "stationary":
        for i in range(n):
            # Search self-loop written out: J = s + (1 - q) J  <=>  J = s / q
            cand = [costs.search[i] + (1 - qs[i]) * J[i]]
            cand += [costs.travel[i, j] + (1 - qm[j]) * J[j] for j in range(n) if j != i]
            out[i] = min(cand)
        return float(np.max(np.abs(out - J)))
    j0 = np.array(
        [min(costs.travel[i, j] + costs.search[j] / qs[j] for j in range(n)) for i in range(n)]
    )
    for i in range(n):
        cand = [costs.search[i] / qs[i]]
        cand += [costs.travel[i, j] + (1 - qm[j]) * j0[j] for j in range(n) if j != i]
        out[i] = min(cand)
    return float(np.max(np.abs(out - J)))


def test_single_room_searches() -> None:
    c = line_costs([0.0], [10.0])
    pol = value_iteration(c, belief(c, [0.5]))
    assert pol.actions["r0"] == Search("r0")
    assert pol.values["r0"] == pytest.approx(10.0 / (0.5 * 0.9))


def test_two_rooms_by_hand() -> None:
    # r0 nearly empty, r1 likely, 5 m apart, searching costs 4 m each.
    c = line_costs([0.0, 5.0], [4.0, 4.0])
    prm = MdpParams(p_detect=1.0)
    pol = value_iteration(c, belief(c, [0.0, 0.8]), prm)
    assert pol.actions["r0"] == Move("r1")
    assert pol.actions["r1"] == Search("r1")
    assert pol.values["r1"] == pytest.approx(4.0 / 0.8)
    assert pol.values["r0"] == pytest.approx(5.0 + 4.0 / 0.8)


def test_action_space_is_two_per_room() -> None:
    c = line_costs([0, 3, 7, 12], [2, 2, 2, 2])
    pol = value_iteration(c, belief(c, [0.1, 0.2, 0.3, 0.4]))
    assert set(pol.q_values) == set(c.rooms)
    assert all(set(q) == {"search", "move"} for q in pol.q_values.values())
    for room, a in pol.actions.items():
        assert isinstance(a, Search | Move)
        if isinstance(a, Search):
            assert a.room == room
        else:
            assert a.room != room


def test_non_myopic_prefers_cluster_over_single_best() -> None:
    """Two medium rooms close together beat one slightly better room far the other way."""
    c = line_costs([0.0, -20.0, 4.0, 6.0], [3.0, 3.0, 3.0, 3.0])
    b = belief(c, [0.0, 0.5, 0.45, 0.45])
    pol = value_iteration(c, b, MdpParams(p_detect=1.0))
    assert pol.actions["r0"] == Move("r2")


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
    prm = MdpParams(reveal_model=data.draw(st.sampled_from(["first-entry", "stationary"])))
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
