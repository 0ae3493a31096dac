"""The `dev`-set study behind every default of `seek_bs` (docs/planner.md).

    python -m server.bench.belief_search_dev --sites 30 --per-site 5 \
        --variants '{"m0": {"max_moves": 0}, "m4": {"max_moves": 4}}'

Runs `seek`, `seek_paper` and each `seek_bs` variant (`BeliefSearchParams` fields) on the
same episodes of the generated development buildings (`generate_sites(n, seed=90001)`, the
`dev` set; never an evaluation seed), under both perception models and the RSN, table and
uniform priors, and prints per configuration the mean SPL of each method and its paired
difference against `seek` with a normal 95 % interval. Episodes are sampled with seed
90002. This is a development tool: its numbers choose parameters; RESULTS.md reports the
evaluation sets.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

DEV_SEED = 90_001
DEV_EPISODE_SEED = 90_002


def _paper_planner() -> Any:
    from mission.planners import PLANNERS, PlannerContext

    return PLANNERS["seek_paper"](PlannerContext())


def run_study(
    n_sites: int,
    per_site: int,
    variants: dict[str, dict[str, Any]],
    priors: tuple[str, ...] = ("rsn", "table", "uniform"),
    perceptions: tuple[str, ...] = ("reveal-on-entry", "geometric"),
    out: Callable[[str], None] = log.info,
) -> dict[str, dict[str, list[float]]]:
    """SPL per (perception, prior) and method over the same dev episodes."""
    from mission.belief_search import BeliefSearchParams, BeliefSearchPlanner
    from mission.episode import EpisodeWorld, run_episode
    from mission.generate import generate_sites
    from mission.perception import make_perception
    from mission.planners import PLANNERS, SeekPlanner
    from server.bench.runner import episode_seed, make_prior_fn, sample_episodes

    factories: dict[str, Callable[[], Any]] = {"seek": SeekPlanner}
    if "seek_paper" in PLANNERS:
        factories["seek_paper"] = _paper_planner
    for name, kw in variants.items():
        factories[name] = lambda kw=kw: BeliefSearchPlanner(BeliefSearchParams(**kw))
    rsn = None
    if "rsn" in priors:
        from storage.rsn_store import load_rsn

        rsn = load_rsn()
    sites = generate_sites(n_sites, seed=DEV_SEED, kind="mixed")
    worlds = [(s, EpisodeWorld(s)) for s in sites]
    results: dict[str, dict[str, list[float]]] = {}
    for perc in perceptions:
        perception = make_perception(perc)
        for prior in priors:
            prior_fn = make_prior_fn(prior, perc, rsn)  # type: ignore[arg-type]
            cache: dict[tuple[str, str], tuple[float, float]] = {}

            def cached(o: str, r: str, f: Any = prior_fn, c: Any = cache) -> tuple[float, float]:
                if (o, r) not in c:
                    c[(o, r)] = f(o, r)
                return c[(o, r)]  # type: ignore[no-any-return]

            spl: dict[str, list[float]] = {m: [] for m in factories}
            for site, world in worlds:
                for e in sample_episodes(site.name, site, per_site, DEV_EPISODE_SEED):
                    seed = episode_seed(DEV_EPISODE_SEED, e.id)
                    for m, make in factories.items():
                        r = run_episode(
                            world,
                            e.start_room,
                            e.target,
                            make(),
                            cached,
                            perception,
                            seed=seed,
                            keep_trace=False,
                        )
                        spl[m].append(r.spl)
            key = f"{perc} / {prior}"
            results[key] = spl
            base = np.asarray(spl["seek"])
            line = f"{key:28s} n={base.size}"
            for m, xs in spl.items():
                d = np.asarray(xs) - base
                ci = 1.96 * float(d.std(ddof=1)) / math.sqrt(d.size) if d.size > 1 else 0.0
                line += f" | {m} {np.mean(xs):.3f} ({d.mean():+.3f} +- {ci:.3f})"
            out(line)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, default=30)
    ap.add_argument("--per-site", type=int, default=5)
    ap.add_argument("--variants", default='{"seek_bs": {}}')
    ap.add_argument("--priors", default="rsn,table,uniform")
    ap.add_argument("--perceptions", default="reveal-on-entry,geometric")
    a = ap.parse_args(argv)
    run_study(
        a.sites,
        a.per_site,
        json.loads(a.variants),
        tuple(a.priors.split(",")),
        tuple(a.perceptions.split(",")),
        out=print,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
