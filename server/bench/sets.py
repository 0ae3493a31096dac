"""Building sets: development buildings apart from evaluation buildings.

Every parameter of a planner or of the bench is chosen on the `dev` set only: generated
buildings (half offices, half houses) from `DEV_SEED`, whose per-building seeds are disjoint
from those of every evaluation seed (a test checks it). The evaluation sets are for
reporting only: the demo office, the ProcTHOR houses of `shared/data`, and generated houses
and offices from the seeds in `EVAL_SEEDS` (Table I runs each of them).
"""

from __future__ import annotations

from pathlib import Path

from mission.generate import generate_sites
from mission.site import Site

DEV_SEED = 90_001
"""Seed of the development buildings (never an evaluation seed)."""

EVAL_SEEDS = (0, 1, 2)
"""Seeds of Table I: each seeds its generated buildings and its episode sampling."""

DEV_EPISODE_SEED = 90_002
"""Seed of episode sampling on the dev set, when a study samples its own."""


def dev_sites(count: int = 40) -> dict[str, tuple[Path, Site]]:
    """`count` development buildings, keyed like `runner.load_sites` returns."""
    if count < 1:
        raise ValueError("the dev set needs at least one building")
    sites = generate_sites(count, seed=DEV_SEED, kind="mixed")
    return {s.name: (Path(f"{s.name}.json"), s) for s in sites}


def generated_eval_sites(count: int, seed: int, kind: str) -> dict[str, tuple[Path, Site]]:
    """Generated evaluation buildings of one kind for one evaluation seed."""
    if seed == DEV_SEED:
        raise ValueError(f"seed {seed} is the dev seed; evaluation must use other seeds")
    sites = generate_sites(count, seed=seed, kind=kind)  # type: ignore[arg-type]
    return {s.name: (Path(f"{s.name}.json"), s) for s in sites}


__all__ = ["DEV_EPISODE_SEED", "DEV_SEED", "EVAL_SEEDS", "dev_sites", "generated_eval_sites"]
