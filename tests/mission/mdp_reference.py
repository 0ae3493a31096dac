"""Frozen copy of mission/mdp.py before the cleanup of issue 15 (the reference its test
compares policies against; not imported by the product).

Original docstring:
The semantic-guided global planner's MDP and its value iteration (paper, IV.C and V.C).

States are the rooms V2 plus an absorbing goal state X^G ("target found"). From room i
the actions are Move(j) for every other room j and Search(i), so |U| = 2|V2| (less the
move to itself). Costs come from the DSG look-up table (`RoomCosts`): Move(j) costs the
travel distance from i's anchor to j's anchor, Search(i) the length of i's coverage tour.
Transitions to the goal come from the room belief P(y_G):

- Search(i) reaches the goal with q_s(i) = p_i * p_detect, else the robot stays in i;
- Move(j) reaches the goal on entry with q_m(j) = p_j * p_visible_j when j has not been
  visited yet in this mission, else the robot is in j. The RSN's p_visible is "how easy it
  is to find y_G when entering a room for the first time" (paper, V.B), so a room already
  entered reveals nothing more on re-entry (q_m = 0).

The paper's MDP is stationary: it cannot remember which rooms a plan has already entered.
Taken literally (`reveal_model="stationary"`), every re-entry of a room is a fresh look, and
value iteration finds "bounce between two doorways" policies (kitchen -> hall -> kitchen ...)
that collect the same entry look again and again. Our default, `reveal_model="first-entry"`,
keeps each look to one use: value iteration solves the MDP without entry reveals (only
searches find the target; J0), and the policy then takes one Bellman backup that credits
the entry look of the room a move goes to:
    J(i) = min( s_i / q_s(i),  min_j c_ij + (1 - q_m(j)) J0(j) ).
Because the robot replans after every global action (receding horizon), the next room's
entry look is credited at the next step, so every unvisited room's look is still used once.

Choices where the paper is silent (each a field of `MdpParams`):

- `move_reveals=True`: entering a room can reveal the target (the RSN's "probability of
  finding it without searching the room" is exactly this); with False only searches can.
- `discount=1.0`: costs are metres, so the cost-to-go is an undiscounted expected distance
  (a stochastic shortest path problem). It is well posed because every cost is positive and
  `p_floor` keeps a proper policy available; a discount below 1 is allowed.
- `p_floor=1e-3`: no room's probability is taken below this, so an all-zero belief (an
  object the RSN thinks exists nowhere) still yields a finite, coverage-like policy.
- The belief is held fixed inside one solve (the MDP is stationary, as in the paper); the
  receding horizon re-solves it after every global action with the updated belief, which
  is what stops the robot searching the same room again.

The search branch. Taken literally (`continuation="stationary"`), a failed Search(i) leaves
the robot in i with the same belief, so repeating it until success costs s_i / q_s(i): every
room is, in the model, certain to hold the target eventually. A 9 m office at p = 0.33 then
looks like a sure 30 m and beats a likely room with a longer tour; on our demo office this
sent the robot through every small office before the reception (fire extinguisher SPL 0.09
with the RSN prior, 0.24 with the RSN's own training table, against 0.40 / 0.61 with the
default below; `seek bench run` on the demo office reproduces this). Our default,
`continuation="rollout"`, counts each room's probability once: a failed Search(i) hands over
to a base policy whose expected cost R_i (`rollout_after_search`: search every other room
once in the order of the classic search index q / (travel + search), Blackwell's rule with
travel) is computed exactly for the current belief, so
    Search(i) = s_i + (1 - q_s(i)) R_i,
and value iteration propagates the moves:  J(i) = min( Search(i),  min_j c_ij + stay_j J(j) ),
with stay_j = 1 - q_m(j) ("stationary" reveals) or 1 ("first-entry", before the final
backup). The paper-literal solve is `MdpParams(continuation="stationary",
reveal_model="stationary")`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from mission.actions import GlobalAction, Move, Search
from mission.belief import RoomBelief
from mission.scene_graph import RoomCosts


@dataclass(frozen=True)
class MdpParams:
    """Knobs of the global MDP; defaults are the paper's formulation with our choices."""

    p_detect: float = 0.9
    move_reveals: bool = True
    discount: float = 1.0
    p_floor: float = 1e-3
    tolerance: float = 1e-6
    reveal_model: Literal["first-entry", "stationary"] = "first-entry"
    continuation: Literal["rollout", "stationary"] = "rollout"
    max_iterations: int = 10_000
    max_policy_iterations: int = 20
    polish_after: int = 200

    def __post_init__(self) -> None:
        if not 0.0 < self.p_detect <= 1.0:
            raise ValueError(f"p_detect must be in (0, 1], got {self.p_detect}")
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1], got {self.discount}")
        if self.reveal_model not in ("first-entry", "stationary"):
            raise ValueError(
                f"reveal_model must be first-entry or stationary, got {self.reveal_model!r}"
            )
        if self.continuation not in ("rollout", "stationary"):
            raise ValueError(
                f"continuation must be rollout or stationary, got {self.continuation!r}"
            )
        if not 0.0 < self.p_floor < 1.0:
            raise ValueError(f"p_floor must be in (0, 1), got {self.p_floor}")


@dataclass(frozen=True)
class GlobalPolicy:
    """pi^g: the action for every room, its cost-to-go J, and how the solve went."""

    actions: dict[str, GlobalAction]
    values: dict[str, float]
    iterations: int
    residual: float
    solve_ms: float = 0.0
    q_values: dict[str, dict[str, float]] = field(default_factory=dict)

    def route(self, start: str, max_len: int | None = None) -> list[str]:
        """Rooms the policy visits from `start` if nothing is found, up to its first search.

        The policy of a room other than the robot's is solved for the current `visited`
        set, so it can point back at a room already on the route (the stationary MDP cannot
        remember that the route passed there); the route stops before such a repeat.
        """
        route = [start]
        seen = {start}
        cur = start
        limit = max_len or len(self.actions) + 1
        while len(route) <= limit:
            a = self.actions[cur]
            if isinstance(a, Search) or a.room in seen:
                break
            cur = a.room
            route.append(cur)
            seen.add(cur)
        return route


def value_iteration(
    costs: RoomCosts,
    belief: RoomBelief,
    params: MdpParams = MdpParams(),
    visited: frozenset[str] | set[str] = frozenset(),
) -> GlobalPolicy:
    """Solve the room MDP for the current belief; returns the greedy policy and J.

    `visited` are the rooms already entered this mission (no reveal on re-entry).
    """
    t0 = time.perf_counter()
    if tuple(belief.rooms) != tuple(costs.rooms):
        order = [belief.index(r) for r in costs.rooms]
        p = np.array([belief.p[i] for i in order])
        v = np.array([belief.p_visible[i] for i in order])
    else:
        p = np.asarray(belief.p, dtype=float)
        v = np.asarray(belief.p_visible, dtype=float)
    n = len(costs.rooms)
    p = np.clip(p, params.p_floor, 1.0)
    q_s = np.clip(p * params.p_detect, params.p_floor * params.p_detect, 1.0)
    q_m = p * v if params.move_reveals else np.zeros(n)
    if visited:
        q_m = np.where([r in visited for r in costs.rooms], 0.0, q_m)
    gamma = params.discount
    search_cost = np.maximum(costs.search, 1e-6)
    if params.continuation == "rollout":
        # One search, then the base policy's expected cost elsewhere (see module docstring).
        j_search = search_cost + gamma * (1.0 - q_s) * rollout_after_search(
            np.asarray(costs.travel, dtype=float),
            search_cost,
            q_s,
            q_min=params.p_floor * params.p_detect * (1.0 + 1e-9),
        )
    else:
        # Search branch, closed form of the self-loop (see module docstring).
        j_search = search_cost / (1.0 - gamma * (1.0 - q_s))
    travel = np.array(costs.travel, dtype=float)
    np.fill_diagonal(travel, np.inf)
    travel[~np.isfinite(travel)] = np.inf
    stay_reveal = gamma * (1.0 - q_m)
    # "first-entry": iterate the MDP without entry reveals, then credit one (see docstring).
    stay = stay_reveal if params.reveal_model == "stationary" else np.full(n, gamma)
    J = j_search.copy()
    residual = math.inf
    it = 0
    for it in range(1, params.max_iterations + 1):  # noqa: B007
        move_q = travel + (stay * J)[None, :]
        J_new = np.minimum(j_search, move_q.min(axis=1))
        residual = float(np.max(np.abs(J_new - J)))
        J = J_new
        if residual <= params.tolerance * max(1.0, float(np.max(J))):
            break
    # Polish with exact policy evaluation + improvement (policy iteration) when value
    # iteration was slow (> polish_after sweeps): it crawls when cheap moves form loops with
    # tiny goal probability, and a small residual then does not mean J is near the fixed
    # point. Typical sites converge in well under a hundred sweeps and skip this.
    for _ in range(params.max_policy_iterations if it >= params.polish_after else 0):
        move_q = travel + (stay * J)[None, :]
        best = move_q.argmin(axis=1)
        use_search = j_search <= move_q[np.arange(n), best]
        J_pi = _evaluate(j_search, travel, stay, best, use_search)
        if J_pi is None:
            break
        J = np.minimum(J, J_pi) if np.all(J_pi >= 0) else J
        move_q = travel + (stay * J)[None, :]
        best2 = move_q.argmin(axis=1)
        use2 = j_search <= move_q[np.arange(n), best2]
        if np.array_equal(use2, use_search) and np.array_equal(best2[~use2], best[~use_search]):
            break
    move_q = travel + (stay * J)[None, :]
    residual = float(np.max(np.abs(np.minimum(j_search, move_q.min(axis=1)) - J)))
    if params.reveal_model == "first-entry" and params.move_reveals:
        move_q = travel + (stay_reveal * J)[None, :]
        J = np.minimum(j_search, move_q.min(axis=1))
    best_move = move_q.argmin(axis=1)
    actions: dict[str, GlobalAction] = {}
    values: dict[str, float] = {}
    q_values: dict[str, dict[str, float]] = {}
    for i, room in enumerate(costs.rooms):
        mv = float(move_q[i, best_move[i]]) if n > 1 else math.inf
        if j_search[i] <= mv:
            actions[room] = Search(room)
        else:
            actions[room] = Move(costs.rooms[int(best_move[i])])
        values[room] = float(J[i])
        q_values[room] = {"search": float(j_search[i]), "move": mv}
    return GlobalPolicy(
        actions=actions,
        values=values,
        iterations=it,
        residual=residual,
        solve_ms=(time.perf_counter() - t0) * 1000.0,
        q_values=q_values,
    )


def _evaluate(
    j_search: np.ndarray,
    travel: np.ndarray,
    stay: np.ndarray,
    best: np.ndarray,
    use_search: np.ndarray,
) -> np.ndarray | None:
    """Exact cost-to-go of a fixed policy; None when it is improper (a loop never ending)."""
    n = j_search.shape[0]
    A = np.eye(n)
    b = np.empty(n)
    for i in range(n):
        if use_search[i]:
            b[i] = j_search[i]
        else:
            a = int(best[i])
            b[i] = travel[i, a]
            A[i, a] -= stay[a]
    if not np.all(np.isfinite(b)):
        return None
    try:
        J = np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(J)) or np.any(J < -1e-9):
        return None
    return np.asarray(J)


def rollout_after_search(
    travel: np.ndarray, search: np.ndarray, q_s: np.ndarray, q_min: float = 0.0
) -> np.ndarray:
    """For each room i: expected cost to find the target after a failed search of i.

    The base policy searches every other room once, in the order of the classic search
    index (success probability over the cost to get there and search it, Blackwell's rule
    with travel), from room i; each room's success probability counts once, so the value
    respects that a room holds the target only with probability p. Rooms whose success
    probability is at most `q_min` (the floor: nothing is expected there) are left out.
    Mass still unfound after every room is charged one more full coverage of the building.
    Vectorised over all start rooms: O(n^3).
    """
    n = search.shape[0]
    T = np.where(np.isfinite(travel), travel, np.nan)
    big = float(np.nanmax(T)) if n and np.isfinite(np.nanmax(T)) else 0.0
    T = np.nan_to_num(T, nan=10.0 * big + 1.0)
    done = np.eye(n, dtype=bool) | (q_s <= q_min)[None, :]
    cur = np.arange(n)
    alive = np.ones(n)  # probability mass not found yet, per start room
    cost = np.zeros(n)
    rows = np.arange(n)
    for _ in range(n - 1):
        active = ~done.all(axis=1)
        if not active.any():
            break
        step = T[cur] + search[None, :]
        index = np.where(done, -np.inf, q_s[None, :] / np.maximum(step, 1e-9))
        j = index.argmax(axis=1)
        cost += np.where(active, alive * step[rows, j], 0.0)
        alive = np.where(active, alive * (1.0 - q_s[j]), alive)
        done[rows[active], j[active]] = True
        cur = np.where(active, j, cur)
    coverage = float(search.sum()) + big
    return np.asarray(cost + alive * coverage)
