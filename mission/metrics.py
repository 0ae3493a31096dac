"""Evaluation metrics: SPL (success weighted by path length) and the Brier score.

SPL is the standard object-goal navigation metric of Anderson et al., "On Evaluation of
Embodied Navigation Agents" (arXiv:1807.06757, 2018), used by Habitat's ObjectNav
challenge (Batra et al. 2020) and by the SEEK paper (RSS 2024, section VI-A):

    SPL = 1/N * sum_i S_i * l_i / max(p_i, l_i)

with S_i in {0, 1} the success of run i, l_i the shortest-path length from the start to the
nearest instance of the target class, and p_i the length of the path the agent actually
took. The Brier score (Brier 1950; the SEEK paper cites Blattenberger & Lad 1985) measures
the accuracy of the RSN's per-room probabilities against the true object locations, as in
the paper's Fig. 7: mean over rooms of (p_room - o_room)^2, lower is better.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def spl(success: bool, shortest: float, taken: float) -> float:
    """SPL of one run: `S * l / max(p, l)` (Anderson et al. 2018).

    `shortest` is l, the shortest-path length from the start to the nearest target instance
    over the graph the robot moves on; `taken` is p, the length of the path actually taken.
    A failed run scores 0. A successful run whose start is already at the goal (l = p = 0)
    scores 1 (the 0/0 of the formula taken as a perfect run, as no path could be shorter).
    Raises `ValueError` for negative or non-finite lengths.
    """
    for name, v in (("shortest", shortest), ("taken", taken)):
        if not math.isfinite(v) or v < 0:
            raise ValueError(f"{name} path length must be a finite number >= 0, got {v!r}")
    if not success:
        return 0.0
    denom = max(taken, shortest)
    if denom == 0.0:
        return 1.0
    return shortest / denom


def mean_spl(runs: Sequence[tuple[bool, float, float]]) -> float:
    """Mean SPL over runs given as (success, shortest, taken); `nan` for no runs."""
    if not runs:
        return math.nan
    return sum(spl(s, short, p) for s, short, p in runs) / len(runs)


def brier_score(predicted: Sequence[float], outcome: Sequence[bool | int]) -> float:
    """Brier score: mean squared difference between probabilities and 0/1 outcomes.

    `predicted[i]` is the predicted probability that room i holds the target, `outcome[i]`
    whether it truly does. 0 is perfect, 1 is the worst possible; a constant 0.5 scores 0.25.
    """
    if len(predicted) != len(outcome):
        raise ValueError(f"predicted has {len(predicted)} values but outcome has {len(outcome)}")
    if not predicted:
        raise ValueError("the Brier score needs at least one prediction")
    total = 0.0
    for p, o in zip(predicted, outcome, strict=True):
        if not math.isfinite(p) or not 0.0 <= p <= 1.0:
            raise ValueError(f"probabilities must lie in [0, 1], got {p!r}")
        if o not in (0, 1, True, False):
            raise ValueError(f"outcomes must be 0/1 or bool, got {o!r}")
        total += (p - float(o)) ** 2
    return total / len(predicted)
