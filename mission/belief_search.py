"""Belief-space search planner `seek_bs`: the expected cost of the whole remaining search.

The planner looks at the naive-Bayes room belief (`mission.belief`: every room an
independent Bernoulli "holds at least one instance", so several rooms may hold one) and
plans the whole rest of the search as an ordered list of *looks*:

- `E(r)`, entering room r (not entered yet this mission): costs the travel to r's anchor
  and misses with probability f = 1 - p_r * p_visible_r;
- `S(r)`, searching room r (its coverage tour, `RoomCosts.search`): costs the travel to r
  plus the tour and misses with f = 1 - p'_r * p_detect, p'_r the belief of r after the
  looks before it (for an unvisited room S(r) comes after E(r): a precedence constraint).

Every room has its looks in the list (one search of each room; rooms already searched get
one more search), so every plan covers the building. Because rooms are independent, the
probability that the search is still going before the k-th look is the product P_k of the
miss factors before it, and given that the target exists (the benchmark's and the
operator's premise; `condition_on_existence`) it is (P_k - Z) / (1 - Z), Z = prod_r (1 -
p_r) the belief's probability that no room holds it. The objective is the expected
distance walked until the first sighting,

    F(order) = sum_k  c_k (P_k - Z) / (1 - Z),    c_k = travel(prev_k, room_k) + own_k,

plus the unfound mass after the last look times one more coverage of the building (a
constant for a given belief: it does not change which order is best). This is the classic
"search with switching costs" problem; it is expected distance rather than expected SPL
because the paper's objective (Problem 1) is distance, because it is additive (so it admits
an exact DP and O(1) move evaluations), and because SPL divides by the distance to the
nearest instance, which depends on where the instances are, the unknown itself.

Solving (`BeliefSearchPlanner.plan`, replanned after every global action):

1. construction: greedy by the search index q / c (probability of finding over the cost of
   getting there and looking, Blackwell's rule with travel), O(n^2);
2. exact: with at most `exact_items` looks left, a DP over subsets of looks (Held-Karp
   with the survival weight; the survival of a subset does not depend on its order);
3. otherwise anytime improvement: Or-opt moves (relocate a run of 1..`max_segment`
   consecutive looks, forwards or backwards) evaluated in O(1) each from prefix sums and
   vectorised over all insertion points; best move first, until no move improves, the
   deadline `plan_deadline_ms` passes, or `should_stop()` says the mission was cancelled.
   On large buildings only moves that touch the first `head` looks are searched (the
   survival weight makes the head of the plan what decides the next action);
4. the plan of the previous step, less the look just made, is a second starting point
   (warm start), so improvement carries over from one replan to the next.

The next action is the first look: S(here) -> Search(here); E(r) -> Move(r) (enter and
replan with what entering showed); S(r) elsewhere -> Search(r).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from mission.actions import GlobalAction, Move, Search
from mission.planners import Plan, PlannerContext, PlanningProblem, SearchState

KIND_ENTER = 0
KIND_SEARCH = 1
_NEG = -np.inf


@dataclass(frozen=True)
class BeliefSearchParams:
    """Knobs of `seek_bs` (chosen on the generated `dev` buildings only, see docs/planner.md).

    p_detect: the probability a search of the room holding the target finds it (the
        belief update's p_detect, 0.9 as in `MdpParams`).
    plan_deadline_ms: the anytime improvement stops after this long (the construction and
        the first action are always produced).
    exact_items: at most this many looks left: exact DP over subsets (2^k k^2 work).
    head: on plans longer than `full_window` looks, Or-opt moves are only tried where they
        change the first `head` positions.
    full_window: plans up to this many looks are improved with every Or-opt move.
    max_segment: Or-opt moves runs of 1..max_segment consecutive looks.
    max_moves: at most this many improving Or-opt moves per replan. 0 on the dev
        buildings: optimising the belief's model harder did not raise SPL there (with the
        RSN prior it lowered it; docs/planner.md has the table), so by default the plan is
        the index construction, the warm start and, near the end, the exact DP.
    condition_on_existence: weigh every look by the probability that the search is still
        going *given that the target exists* (True) or unconditionally (False).
    p_floor: no room's probability is taken below this (an all-zero belief still yields a
        coverage-like order), as `MdpParams.p_floor`.
    warm_start: also start from the previous step's plan.
    visible_trust: the planner counts an entry look as detecting with p_visible times this
        (1 = the belief's own p_visible; the belief update is not changed).
    start_look: at the first plan of a mission (the robot's room not yet in `visited`) the
        robot has already looked around where it stands without seeing the target; count
        that as its room's entry look (the belief update only counts rooms entered).
    """

    p_detect: float = 0.9
    plan_deadline_ms: float = 150.0
    exact_items: int = 9
    head: int = 24
    full_window: int = 64
    max_segment: int = 3
    max_moves: int = 0
    condition_on_existence: bool = True
    p_floor: float = 1e-3
    warm_start: bool = True
    visible_trust: float = 1.0
    start_look: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.p_detect <= 1.0:
            raise ValueError(f"p_detect must be in (0, 1], got {self.p_detect}")
        if not (math.isfinite(self.plan_deadline_ms) and self.plan_deadline_ms > 0):
            raise ValueError(f"plan_deadline_ms must be positive, got {self.plan_deadline_ms}")
        if not 0 <= self.exact_items <= 14:
            raise ValueError(f"exact_items must be in 0..14, got {self.exact_items}")
        if self.head < 1 or self.full_window < 1 or self.max_segment < 1:
            raise ValueError("head, full_window and max_segment must be >= 1")
        if not 0.0 < self.p_floor < 1.0:
            raise ValueError(f"p_floor must be in (0, 1), got {self.p_floor}")
        if not 0.0 <= self.visible_trust <= 1.0:
            raise ValueError(f"visible_trust must be in [0, 1], got {self.visible_trust}")


@dataclass(frozen=True)
class Looks:
    """The looks left in the search: room index, own cost, miss factor, kind, partner.

    `partner[k]` is the other look of the same room (E's S, S's E) or -1.
    """

    room: np.ndarray
    own: np.ndarray
    miss: np.ndarray
    kind: np.ndarray
    partner: np.ndarray
    z: float  # P(no room holds the target) under the belief (0 when not conditioning)

    def __len__(self) -> int:
        return int(self.room.shape[0])


def build_looks(problem: PlanningProblem, state: SearchState, params: BeliefSearchParams) -> Looks:
    """Every look the rest of the search may make, from the current belief and history."""
    rooms = problem.costs.rooms
    b = state.belief
    if tuple(b.rooms) == tuple(rooms):
        p = np.asarray(b.p, dtype=float)
        v = np.asarray(b.p_visible, dtype=float)
    else:
        order = [b.index(r) for r in rooms]
        p = np.array([b.p[i] for i in order], dtype=float)
        v = np.array([b.p_visible[i] for i in order], dtype=float)
    p = np.clip(p, params.p_floor, 1.0)
    v = v * params.visible_trust
    d = params.p_detect
    search = np.maximum(np.asarray(problem.costs.search, dtype=float), 0.0)
    here = rooms.index(state.room)
    if params.start_look and state.room not in state.visited:
        f_here = 1.0 - p[here] * v[here]
        p[here] = p[here] * (1.0 - v[here]) / f_here if f_here > 0 else 0.0
        p[here] = max(float(p[here]), params.p_floor)
    seen = state.visited | {state.room}
    fresh = np.fromiter((r not in seen for r in rooms), dtype=bool, count=len(rooms))
    # per room, in room order: [E, S] for a room not entered yet, else [S] (one more search)
    count = 1 + fresh.astype(np.int64)
    first = np.concatenate(([0], np.cumsum(count)[:-1]))
    n_looks = int(count.sum())
    room_a = np.repeat(np.arange(len(rooms)), count)
    is_e = np.zeros(n_looks, dtype=bool)
    is_e[first[fresh]] = True
    kind = np.where(is_e, KIND_ENTER, KIND_SEARCH).astype(np.int64)
    own = np.where(is_e, 0.0, search[room_a])
    f_enter = 1.0 - p * v
    with np.errstate(divide="ignore", invalid="ignore"):
        p_after = np.where(f_enter > 0, p * (1.0 - v) / f_enter, 0.0)
    p_s = np.where(fresh, p_after, p)
    miss = np.where(is_e, f_enter[room_a], 1.0 - p_s[room_a] * d)
    partner = np.full(n_looks, -1, dtype=np.int64)
    e_pos = first[fresh]
    partner[e_pos] = e_pos + 1
    partner[e_pos + 1] = e_pos
    z = float(np.prod(1.0 - p)) if params.condition_on_existence else 0.0
    if z >= 1.0 - 1e-12:
        z = 0.0
    return Looks(
        room=room_a.astype(np.int64),
        own=own.astype(float),
        miss=np.clip(miss.astype(float), 1e-9, 1.0),
        kind=kind,
        partner=partner,
        z=z,
    )


def expected_cost(order: np.ndarray, looks: Looks, start: int, travel: np.ndarray) -> float:
    """F(order): expected distance to the first sighting (without the constant tail)."""
    if order.size == 0:
        return 0.0
    r = looks.room[order]
    prev = np.concatenate(([start], r[:-1]))
    c = travel[prev, r] + looks.own[order]
    surv = np.concatenate(([1.0], np.cumprod(looks.miss[order])[:-1]))
    return float(np.sum(c * (surv - looks.z)) / (1.0 - looks.z))


def greedy_order(
    looks: Looks,
    start: int,
    travel: np.ndarray,
    should_stop: Callable[[], bool] | None = None,
    deadline: float | None = None,
) -> np.ndarray:
    """Looks in the order of the search index q / c from wherever the robot is (O(n^2)).

    Ties (looks with nothing to find) go nearest first. If `should_stop` fires or the
    deadline passes, the rest is appended in the order of q / own cost (no travel), so an
    order is always returned.
    """
    n = len(looks)
    rooms, own, partner = looks.room, looks.own, looks.partner
    # q of the looks still available, -1 for those done or waiting for their E look
    q_av = 1.0 - looks.miss + 1e-12
    waiting = (looks.kind == KIND_SEARCH) & (partner >= 0)
    q_av = np.where(waiting, -1.0, q_av)
    q_all = 1.0 - looks.miss + 1e-12
    order = np.empty(n, dtype=np.int64)
    cur = start
    for k in range(n):
        if k % 32 == 31 and (
            (should_stop is not None and should_stop())
            or (deadline is not None and time.perf_counter() >= deadline)
        ):
            rest = np.flatnonzero(q_av > -0.5)
            rest = np.concatenate((rest, np.flatnonzero(waiting & (q_av < -0.5))))
            rest = rest[~np.isin(rest, order[:k])]
            idx = q_all[rest] / np.maximum(own[rest], 1.0)
            rest = rest[np.argsort(-idx, kind="stable")]
            order[k:] = _fix_precedence(rest, looks)
            return order
        j = int(np.argmax(q_av / np.maximum(travel[cur][rooms] + own, 1e-6)))
        order[k] = j
        q_av[j] = -1.0
        if looks.kind[j] == KIND_ENTER:
            q_av[partner[j]] = q_all[partner[j]]
        cur = int(rooms[j])
    return order


def order_mask_left(done: np.ndarray, n: int) -> np.ndarray:
    left = np.ones(n, dtype=bool)
    left[done] = False
    return left


def _precedence_ok(seq: np.ndarray, looks: Looks) -> bool:
    """Every S look with an E look comes after it."""
    pos = np.empty(seq.size, dtype=np.int64)
    pos[seq] = np.arange(seq.size)
    dep = (looks.kind == KIND_SEARCH) & (looks.partner >= 0)
    return bool(np.all(pos[dep] > pos[looks.partner[dep]]))


def _fix_precedence(seq: np.ndarray, looks: Looks) -> np.ndarray:
    """Move every S look whose E look comes later to just after that E look."""
    out: list[int] = []
    pending: dict[int, int] = {}
    placed: set[int] = set()
    for j in (int(x) for x in seq):
        pj = int(looks.partner[j])
        if looks.kind[j] == KIND_SEARCH and pj >= 0 and pj not in placed:
            pending[pj] = j
            continue
        out.append(j)
        placed.add(j)
        if j in pending:
            s = pending.pop(j)
            out.append(s)
            placed.add(s)
    out += list(pending.values())
    return np.asarray(out, dtype=np.int64)


def exact_order(looks: Looks, start: int, travel: np.ndarray) -> tuple[np.ndarray, float]:
    """The optimal order of at most ~12 looks: DP over subsets (Held-Karp with survival).

    V[S, last] = min over the next look j of c(last, j) w(S) + V[S + j, j], where w(S) is
    the conditional probability that the search is still going after the looks in S (it
    depends on S only). S looks need their E look in S first.
    """
    n = len(looks)
    if n == 0:
        return np.empty(0, dtype=np.int64), 0.0
    full = (1 << n) - 1
    masks = np.arange(1 << n, dtype=np.int64)
    bits = ((masks[:, None] >> np.arange(n)[None, :]) & 1).astype(bool)  # (2^n, n)
    log_miss = np.log(looks.miss)
    surv = np.exp(bits.astype(float) @ log_miss)
    w = (surv - looks.z) / (1.0 - looks.z)
    rooms = looks.room
    cost = travel[rooms[:, None], rooms[None, :]] + looks.own[None, :]  # (last, next)
    cost0 = travel[start, rooms] + looks.own
    # allowed[mask, j]: j not in mask and (j is no S with its E outside the mask)
    need = np.where((looks.kind == KIND_SEARCH) & (looks.partner >= 0), looks.partner, -1)
    allowed = ~bits
    for j in range(n):
        if need[j] >= 0:
            allowed[:, j] &= bits[:, need[j]]
    popcount = bits.sum(axis=1)
    V = np.full((1 << n, n), np.inf)
    nxt = np.full((1 << n, n), -1, dtype=np.int64)
    V[full, :] = 0.0
    for pc in range(n - 1, 0, -1):
        ms = masks[popcount == pc]
        best = np.full((ms.size, n), np.inf)
        arg = np.full((ms.size, n), -1, dtype=np.int64)
        for j in range(n):
            ok = allowed[ms, j]
            if not ok.any():
                continue
            cand = cost[:, j][None, :] * w[ms][:, None] + V[ms | (1 << j), j][:, None]
            cand = np.where(ok[:, None], cand, np.inf)
            better = cand < best
            best = np.where(better, cand, best)
            arg = np.where(better, j, arg)
        # `last` must be in the mask
        best = np.where(bits[ms], best, np.inf)
        V[ms] = best
        nxt[ms] = arg
    first = np.where(allowed[0], cost0 * w[0] + V[1 << np.arange(n), np.arange(n)], np.inf)
    j = int(np.argmin(first))
    value = float(first[j])
    order = [j]
    mask = 1 << j
    while mask != full:
        j = int(nxt[mask, j])
        order.append(j)
        mask |= 1 << j
    return np.asarray(order, dtype=np.int64), value


@dataclass
class _Arrays:
    """Per-position arrays of an order (recomputed after each applied move)."""

    r: np.ndarray  # room at position k
    rp: np.ndarray  # room before position k (start for k = 0), length L + 1 (rp[L] unused)
    c: np.ndarray  # cost of position k
    log_p: np.ndarray  # log survival before position k, length L + 1
    p: np.ndarray
    cp: np.ndarray  # prefix sums of c * p, length L + 1
    pp: np.ndarray  # partner's position (or -1)
    kind: np.ndarray


def _arrays(order: np.ndarray, looks: Looks, start: int, travel: np.ndarray) -> _Arrays:
    r = looks.room[order]
    rp = np.concatenate(([start], r))
    c = travel[rp[:-1], r] + looks.own[order]
    log_p = np.concatenate(([0.0], np.cumsum(np.log(looks.miss[order]))))
    p = np.exp(log_p)
    cp = np.concatenate(([0.0], np.cumsum(c * p[:-1])))
    pos = np.empty(order.size, dtype=np.int64)
    pos[order] = np.arange(order.size)
    part = looks.partner[order]
    pp = np.where(part >= 0, pos[np.maximum(part, 0)], -1)
    return _Arrays(r, rp, c, log_p, p, cp, pp, looks.kind[order])


def _best_move(
    A: _Arrays,
    z: float,
    travel: np.ndarray,
    max_m: int,
    a_idx: np.ndarray,
    j_idx: np.ndarray,
) -> tuple[float, int, int, int]:
    """Best relocation of a run [a, a+m-1] (a in a_idx, m in 1..max_m) to just after
    position j (j in j_idx, -1 = the front): (delta of F * (1 - z), a, m, j); the delta is
    >= 0 when no move improves.

    With P the survival before a position, CP the prefix sums of c P, G the run's miss
    product and the travel changes d_a, d_b1, d_j1 at the three joints, moving the run
    forward (j > b) changes F (1 - z) by
        (1/G - 1)(CP[j+1] - CP[b+1]) + R (P[j+1]/G - P[a]) + d_b1 (P[a] - z)
        + d_a (P[j+1]/G - z) + d_j1 (P[j+1] - z),
    and backward (j < a - 1) by
        (G - 1)(CP[a] - CP[j+1]) + R (P[j+1] - P[a]) + d_a (P[j+1] - z)
        + d_j1 (G P[j+1] - z) + d_b1 (P[b+1] - z),
    R = sum over the run of c P / P[a]: O(1) per move, vectorised over (a, m) x j.
    """
    L = A.r.size
    if L < 2 or a_idx.size == 0 or j_idx.size == 0:
        return 0.0, -1, 1, -1
    ms = np.repeat(np.arange(1, max_m + 1), a_idx.size)
    a_all = np.tile(a_idx, max_m)
    keep = a_all + ms <= L
    a_all, ms = a_all[keep], ms[keep]
    r, P, logP, cp = A.r, A.p, A.log_p, A.cp
    # per run (rows)
    b = a_all + ms - 1
    ra = r[a_all]
    ra_prev = A.rp[a_all]
    rb = r[b]
    has_b1 = b + 1 < L
    r_b1 = r[np.minimum(b + 1, L - 1)]
    d_b1 = np.where(has_b1, travel[ra_prev, r_b1] - travel[rb, r_b1], 0.0)
    Pa = P[a_all]
    Pb1 = P[b + 1]
    log_g = logP[b + 1] - logP[a_all]
    G = np.exp(log_g)
    inv_g = np.exp(-log_g)
    R = np.zeros(a_all.size)
    lim_f = np.full(a_all.size, L, dtype=np.int64)
    lim_b = np.full(a_all.size, -1, dtype=np.int64)
    for i in range(max_m):
        inside = i < ms
        k = np.minimum(a_all + i, L - 1)
        R += np.where(inside, A.c[k] * np.exp(logP[k] - logP[a_all]), 0.0)
        # precedence: an E look may not pass its S; an S look may not pass before its E
        pk = A.pp[k]
        out_f = inside & (A.kind[k] == KIND_ENTER) & (pk > b)
        lim_f = np.where(out_f, np.minimum(lim_f, pk), lim_f)
        out_b = inside & (A.kind[k] == KIND_SEARCH) & (pk >= 0) & (pk < a_all)
        lim_b = np.where(out_b, np.maximum(lim_b, pk), lim_b)
    t_a_old = travel[ra_prev, ra]
    # per insertion point (columns)
    rj = np.where(j_idx >= 0, r[np.maximum(j_idx, 0)], A.rp[0])
    has_j1 = (j_idx + 1 < L).astype(float)
    r_j1 = r[np.minimum(j_idx + 1, L - 1)]
    Pj1 = P[j_idx + 1]
    CPj1 = cp[j_idx + 1]
    t_j_j1 = travel[rj, r_j1]
    # joints (rows x columns)
    d_a = travel[rj[None, :], ra[:, None]] - t_a_old[:, None]
    d_j1 = (travel[rb[:, None], r_j1[None, :]] - t_j_j1[None, :]) * has_j1[None, :]
    pj1_g = inv_g[:, None] * Pj1[None, :]
    d_fwd = (
        (inv_g - 1.0)[:, None] * (CPj1[None, :] - cp[b + 1][:, None])
        + R[:, None] * (pj1_g - Pa[:, None])
        + (d_b1 * (Pa - z))[:, None]
        + d_a * (pj1_g - z)
        + d_j1 * (Pj1 - z)[None, :]
    )
    d_bwd = (
        (G - 1.0)[:, None] * (cp[a_all][:, None] - CPj1[None, :])
        + R[:, None] * (Pj1[None, :] - Pa[:, None])
        + d_a * (Pj1 - z)[None, :]
        + d_j1 * (G[:, None] * Pj1[None, :] - z)
        + (d_b1 * (Pb1 - z))[:, None]
    )
    jj = j_idx[None, :]
    fwd = (jj > b[:, None]) & (jj < lim_f[:, None])
    bwd = (jj < a_all[:, None] - 1) & (jj >= lim_b[:, None])
    delta = np.where(fwd, d_fwd, np.where(bwd, d_bwd, np.inf))
    flat = int(np.argmin(delta))
    ia, ij = divmod(flat, j_idx.size)
    return float(delta[ia, ij]), int(a_all[ia]), int(ms[ia]), int(j_idx[ij])


def _apply(order: np.ndarray, a: int, m: int, j: int) -> np.ndarray:
    seg = order[a : a + m]
    rest = np.concatenate((order[:a], order[a + m :]))
    # j indexes the old order; in `rest` the insertion point is after old j
    at = j + 1 if j < a else j + 1 - m
    return np.concatenate((rest[:at], seg, rest[at:]))


def improve(
    order: np.ndarray,
    looks: Looks,
    start: int,
    travel: np.ndarray,
    params: BeliefSearchParams,
    deadline: float,
    should_stop: Callable[[], bool] | None = None,
) -> tuple[np.ndarray, int]:
    """Or-opt descent (best move first) until a local optimum, the deadline or a stop."""
    L = order.size
    moves = 0
    if L < 2:
        return order, 0
    everything = L <= params.full_window
    all_pos = np.arange(L)
    all_j = np.arange(-1, L)
    head_pos = np.arange(min(params.head, L))
    head_j = np.arange(-1, min(params.head, L))
    while moves < params.max_moves:
        if time.perf_counter() >= deadline or (should_stop is not None and should_stop()):
            break
        A = _arrays(order, looks, start, travel)
        scale = max(float(A.cp[-1]), 1e-9)
        if everything:
            cands = [_best_move(A, looks.z, travel, params.max_segment, all_pos, all_j)]
        else:
            # runs into the head from anywhere, and runs of the head to anywhere
            cands = [
                _best_move(A, looks.z, travel, params.max_segment, all_pos, head_j),
                _best_move(A, looks.z, travel, params.max_segment, head_pos, all_j),
            ]
        best = min(cands)
        if best[0] >= -1e-10 * scale:
            break
        order = _apply(order, best[1], best[2], best[3])
        moves += 1
    return order, moves


@dataclass
class BeliefSearchPlanner:
    """`seek_bs`: plan the whole remaining search over the belief, act on its first look."""

    params: BeliefSearchParams = field(default_factory=BeliefSearchParams)
    should_stop: Callable[[], bool] | None = None
    name: str = "seek_bs"
    _last: np.ndarray | None = None  # previous plan's looks as room * 2 + kind
    last_info: dict[str, float] = field(default_factory=dict)

    def plan(self, problem: PlanningProblem, state: SearchState) -> Plan:
        t0 = time.perf_counter()
        action, info = self._solve(problem, state, t0)
        info["plan_ms"] = (time.perf_counter() - t0) * 1000.0
        self.last_info = info
        return Plan(action, None, info["plan_ms"])

    def _solve(
        self, problem: PlanningProblem, state: SearchState, t0: float
    ) -> tuple[GlobalAction, dict[str, float]]:
        p = self.params
        rooms = problem.costs.rooms
        here = rooms.index(state.room)
        travel = np.asarray(problem.costs.travel, dtype=float)
        if not np.all(np.isfinite(travel)):
            big = float(np.nanmax(np.where(np.isfinite(travel), travel, np.nan)))
            travel = np.where(np.isfinite(travel), travel, 10.0 * big + 1.0)
        looks = build_looks(problem, state, p)
        deadline = t0 + p.plan_deadline_ms / 1000.0
        stop = self.should_stop
        info: dict[str, float] = {"looks": float(len(looks)), "moves": 0.0, "exact": 0.0}
        if len(looks) <= p.exact_items:
            order, _ = exact_order(looks, here, travel)
            info["exact"] = 1.0
        else:
            order = greedy_order(looks, here, travel, stop, deadline)
            cost = expected_cost(order, looks, here, travel)
            warm = self._warm(looks) if p.warm_start else None
            if warm is not None:
                wc = expected_cost(warm, looks, here, travel)
                if wc < cost:
                    order, cost = warm, wc
            order, moves = improve(order, looks, here, travel, p, deadline, stop)
            info["moves"] = float(moves)
        info["expected_cost"] = expected_cost(order, looks, here, travel)
        self._last = looks.room[order] * 2 + looks.kind[order]
        first = int(order[0])
        r = rooms[int(looks.room[first])]
        if looks.kind[first] == KIND_ENTER:
            return Move(r), info
        return Search(r), info

    def _warm(self, looks: Looks) -> np.ndarray | None:
        """The previous plan's looks that are still to be made, in the same order."""
        if self._last is None or self._last.size == 0:
            return None
        n = len(looks)
        ids = np.full(2 * (int(looks.room.max()) + 1 if n else 1), -1, dtype=np.int64)
        ids[looks.room * 2 + looks.kind] = np.arange(n)
        old = self._last[self._last < ids.size]
        seq = ids[old]
        seq = seq[seq >= 0]
        if seq.size == 0:
            return None
        # looks the old plan did not have (e.g. a second search) go last, index order
        left = np.ones(n, dtype=bool)
        left[seq] = False
        rest = np.flatnonzero(left)
        rest = rest[np.argsort(-(1.0 - looks.miss[rest]) / (looks.own[rest] + 1.0), kind="stable")]
        warm = np.concatenate((seq, rest))
        return warm if _precedence_ok(warm, looks) else _fix_precedence(warm, looks)


def make_belief_search(ctx: PlannerContext) -> BeliefSearchPlanner:
    """`seek_bs` for one episode or mission: p_detect from the MDP parameters, the
    context's deadline and cancel check."""
    params = BeliefSearchParams(p_detect=ctx.mdp.p_detect)
    if ctx.plan_deadline_ms is not None:
        params = replace(params, plan_deadline_ms=ctx.plan_deadline_ms)
    return BeliefSearchPlanner(params, should_stop=ctx.should_stop)


__all__ = [
    "make_belief_search",
    "BeliefSearchParams",
    "BeliefSearchPlanner",
    "Looks",
    "build_looks",
    "exact_order",
    "expected_cost",
    "greedy_order",
    "improve",
]
