"""Statistics a reviewer can trust: bootstrap intervals and paired differences.

Every method of a bench runs on the same episodes (same sites, start rooms, targets and
per-episode seeds), so methods are compared by their per-episode differences (a paired
comparison), which removes the spread that comes from how hard each episode is.

- `mean_ci`: mean and percentile-bootstrap 95 % interval of a sample (resampling episodes).
- `paired`: the mean of `a - b` over the episodes both ran, its bootstrap 95 % interval, and
  how many episodes each side won; `verdict` says "ahead" / "behind" only when the interval
  excludes zero, else "level".

Episodes are keyed by (seed, episode id), so several evaluation seeds pool into one sample.
The bootstrap is seeded, so a report regenerates identically.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

N_BOOT = 4000
Verdict = Literal["ahead", "behind", "level"]


@dataclass(frozen=True)
class Interval:
    """A mean with its 95 % interval over `n` values."""

    n: int
    mean: float
    lo: float
    hi: float

    def to_dict(self) -> dict[str, float | int]:
        return {"n": self.n, "mean": self.mean, "lo": self.lo, "hi": self.hi}

    def fmt(self, digits: int = 2) -> str:
        return f"{self.mean:.{digits}f} [{self.lo:.{digits}f}, {self.hi:.{digits}f}]"


def mean_ci(xs: Sequence[float], seed: int = 0, n_boot: int = N_BOOT) -> Interval:
    """Mean and percentile-bootstrap 95 % interval; a single value has a zero-width one."""
    a = np.asarray(xs, dtype=float)
    if a.size == 0:
        raise ValueError("no values")
    m = float(a.mean())
    if a.size == 1:
        return Interval(1, m, m, m)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(n_boot, a.size))
    means = a[idx].mean(axis=1)
    lo, hi = np.quantile(means, [0.025, 0.975])
    return Interval(int(a.size), m, float(min(lo, m)), float(max(hi, m)))


@dataclass(frozen=True)
class Paired:
    """`a - b` over the shared episodes."""

    a: str
    b: str
    diff: Interval
    wins: int
    losses: int
    ties: int

    @property
    def verdict(self) -> Verdict:
        if self.diff.lo > 0:
            return "ahead"
        if self.diff.hi < 0:
            return "behind"
        return "level"

    def to_dict(self) -> dict[str, Any]:
        return {
            "a": self.a,
            "b": self.b,
            "diff": self.diff.to_dict(),
            "wins": self.wins,
            "losses": self.losses,
            "ties": self.ties,
            "verdict": self.verdict,
        }


def by_episode(
    rows: Iterable[Mapping[str, Any]], metric: str = "spl"
) -> dict[str, dict[tuple[Any, str], float]]:
    """method -> (seed, episode id) -> metric."""
    out: dict[str, dict[tuple[Any, str], float]] = {}
    for r in rows:
        out.setdefault(str(r["method"]), {})[(r.get("seed", 0), str(r["id"]))] = float(r[metric])
    return out


def paired(
    table: Mapping[str, Mapping[tuple[Any, str], float]],
    a: str,
    b: str,
    seed: int = 0,
    tol: float = 1e-9,
) -> Paired | None:
    """Paired difference of methods `a` and `b`; None when they share no episode."""
    xa, xb = table.get(a, {}), table.get(b, {})
    keys = sorted(set(xa) & set(xb), key=lambda k: (str(k[0]), k[1]))
    if not keys:
        return None
    d = np.array([xa[k] - xb[k] for k in keys])
    return Paired(
        a,
        b,
        mean_ci(d.tolist(), seed=seed),
        wins=int((d > tol).sum()),
        losses=int((d < -tol).sum()),
        ties=int((np.abs(d) <= tol).sum()),
    )


__all__ = ["Interval", "Paired", "Verdict", "by_episode", "mean_ci", "paired"]
