"""Frozen copy of `mission.mdp.rollout_after_search` as it was on main before the lockstep
rollout with shared state (issue 15, item 4): the ranked scan with `top_k`. A test
reference only (tests/mission/test_mdp_rollout.py); not imported by the product."""

from __future__ import annotations

import numpy as np


def rollout_after_search(
    travel: np.ndarray,
    search: np.ndarray,
    q_s: np.ndarray,
    q_min: float = 0.0,
    top_k: int = 24,
) -> np.ndarray:
    """For each room i: expected cost to find the target after a failed search of i.

    The base policy searches every other room once, in the order of the classic search
    index (success probability over the cost to get there and search it, Blackwell's rule
    with travel), from room i; each room's success probability counts once, so the value
    respects that a room holds the target only with probability p. Rooms whose success
    probability is at most `q_min` (the floor: nothing is expected there) are left out.
    Mass still unfound after every room is charged one more full coverage of the building.

    Vectorised over all start rooms. The index of going from room c to room j does not
    depend on the start room, so every row of it is ranked once (ties by room order, as
    argmax breaks them); each step then takes, for every start, the first of its current
    room's `top_k` best rooms not done yet, and only a start whose `top_k` are all done
    scans the whole row. Exactly the same picks as the plain scan (a test keeps the
    plain version), in O(n^2 log n + n^2 top_k) instead of O(n^3).
    """
    n = search.shape[0]
    T = np.where(np.isfinite(travel), travel, np.nan)
    big = float(np.nanmax(T)) if n and np.isfinite(np.nanmax(T)) else 0.0
    T = np.nan_to_num(T, nan=10.0 * big + 1.0)
    eligible = q_s > q_min
    step_all = T + search[None, :]  # cost of going from room c to room j and searching it
    index = q_s[None, :] / np.maximum(step_all, 1e-9)
    index[:, ~eligible] = -np.inf
    k = max(1, min(top_k, n))
    ranked = np.argsort(-index, axis=1, kind="stable")
    done = np.eye(n, dtype=bool) | ~eligible[None, :]
    remaining = int(eligible.sum()) - eligible.astype(np.int64)  # per start room
    cur = np.arange(n)
    alive = np.ones(n)  # probability mass not found yet, per start room
    cost = np.zeros(n)
    rows = np.arange(n)
    for _ in range(n - 1):
        active = remaining > 0
        if not active.any():
            break
        cand = ranked[cur, :k]
        free = ~done[rows[:, None], cand]
        j = cand[rows, free.argmax(axis=1)]
        scan = active & ~free.any(axis=1)
        lo = k
        while scan.any() and lo < n:
            # the next block of each such start's ranking
            r = rows[scan]
            width = min(n - lo, lo)  # blocks double: k, k, 2k, 4k, ...
            cand = ranked[cur[r], lo : lo + width]
            free = ~done[r[:, None], cand]
            got = free.any(axis=1)
            j[r[got]] = cand[np.flatnonzero(got), free[got].argmax(axis=1)]
            scan[r[got]] = False
            lo += width
        cost += np.where(active, alive * step_all[cur, j], 0.0)
        alive = np.where(active, alive * (1.0 - q_s[j]), alive)
        done[rows[active], j[active]] = True
        remaining -= active
        cur = np.where(active, j, cur)
    coverage = float(search.sum()) + big
    return np.asarray(cost + alive * coverage)
