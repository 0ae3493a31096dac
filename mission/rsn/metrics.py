"""Scores of a prior against reference data: AUC, Spearman rank correlation, Brier score.

Pure numpy. Ties are handled the standard way (mid-ranks), so a constant prediction gets
AUC 0.5 and rank correlation 0 (reported as nan when one side is constant).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def rankdata(x: Sequence[float] | np.ndarray) -> np.ndarray:
    """Ranks 1..n with ties given the mean of their ranks."""
    a = np.asarray(x, dtype=np.float64)
    order = np.argsort(a, kind="mergesort")
    ranks = np.empty(len(a), dtype=np.float64)
    sa = a[order]
    i = 0
    while i < len(a):
        j = i
        while j + 1 < len(a) and sa[j + 1] == sa[i]:
            j += 1
        ranks[order[i : j + 1]] = (i + j) / 2.0 + 1.0
        i = j + 1
    return ranks


def auc(scores: Sequence[float] | np.ndarray, positive: Sequence[bool] | np.ndarray) -> float:
    """Area under the ROC curve: P(score of a random positive > a random negative), ties
    counting one half. nan when there is no positive or no negative."""
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(positive, dtype=bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    r = rankdata(s)
    return float((r[y].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def spearman(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray) -> float:
    """Spearman's rank correlation (Pearson correlation of the mid-ranks)."""
    rx, ry = rankdata(x), rankdata(y)
    if len(rx) < 2 or rx.std() == 0 or ry.std() == 0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def brier(p: Sequence[float] | np.ndarray, outcome: Sequence[float] | np.ndarray) -> float:
    """Mean squared difference between predicted probabilities and 0/1 outcomes."""
    a, b = np.asarray(p, dtype=np.float64), np.asarray(outcome, dtype=np.float64)
    return float(np.mean((a - b) ** 2))


def expected_brier(p: np.ndarray, p_true: np.ndarray) -> float:
    """The Brier score expected when each outcome is drawn with probability `p_true`:
    E[(p - Y)^2] = (p - p_true)^2 + p_true (1 - p_true), averaged."""
    a, t = np.asarray(p, dtype=np.float64), np.asarray(p_true, dtype=np.float64)
    return float(np.mean((a - t) ** 2 + t * (1.0 - t)))
