"""Every table and figure of the paper's evaluation, on our system: `seek bench paper`.

One command runs, seeded and with a progress report:

- Table I: SPL per method with bootstrap 95 % intervals, fixed vs movable objects,
  `episodes` episodes per method per building set and evaluation seed (`seeds`, at least
  three), on (a) the demo office, (b) the ProcTHOR houses of `shared/data/procthor_houses`
  (imported), (c) generated houses and (d) generated offices (generated anew per seed), once
  with `reveal-on-entry` perception (the paper's Habitat study) and once `geometric`. Both
  SEEK rows run: `seek` (ours) and `seek_paper` (the paper's MDP). Every method uses the
  RSN prior, as deployed, and runs on the same episodes, so each SEEK row is compared with
  each other method by paired differences with 95 % intervals. The LLM planner gets a row
  saying "not run: no endpoint" when none is configured. Oracle is the reference row.
- Development set: `seek`, `seek_paper` and Room Coverage on the `dev` buildings
  (`server.bench.sets`), the only data the planners' choices were made on; reported so the
  choice of the default is visible.
- Appendix B: one coffee mug in each of 18 rooms of the demo office (Fig. 9, Fig. 10).
- Appendix C: the RSN table (held-out MSE per encoder, parameters, mean baseline).
- Fig. 6: 12 consecutive coffee-mug missions with memory (Brier and SPL per run).
- The Gazebo-style study on the pybullet sim (SEEK vs SB2G, fire extinguisher).

Each part writes its files under `out/<part>/`; `paper.json` gathers the numbers and
`results_markdown` turns them into docs/RESULTS.md with the paper's numbers beside ours.
`PaperParams.quick()` is the reduced size CI runs so the pipeline cannot rot.
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from mission.site import Site

log = logging.getLogger(__name__)

PAPER_TABLE1 = {
    "seek": ("0.96 (0.12)", "0.84 (0.23)"),
    "semantic_utility": ("0.74 (0.27)", "0.70 (0.27)"),
    "llm": ("0.84 (0.26)", "0.81 (0.23)"),
    "room_coverage": ("0.77 (0.25)", "0.65 (0.27)"),
    "random": ("0.65 (0.35)", "0.68 (0.32)"),
}
PAPER_APPENDIX_C = [
    ("bge-small", "33 M", 0.051),
    ("CLIP (text encoder)", "65 M", 0.052),
    ("bge-base", "109 M", 0.045),
    ("bert-base-uncased", "110 M", 0.043),
]
METHOD_NAMES = {
    "seek": "SEEK (ours, default)",
    "seek_paper": "SEEK (paper's MDP)",
    "seek_bs": "SEEK belief search",
    "semantic_utility": "Semantic Utility",
    "llm": "LLM Planner",
    "room_coverage": "Room Coverage",
    "random": "Random",
    "oracle": "Oracle (reference)",
}
TABLE1_METHODS = (
    "seek",
    "seek_paper",
    "seek_bs",
    "semantic_utility",
    "llm",
    "room_coverage",
    "random",
    "oracle",
)
SEEK_ROWS = ("seek", "seek_paper")
"""The rows compared (paired) with every other method."""
SETS = ("demo-office", "procthor", "generated-houses", "generated-offices")
PARTS = ("dev", "table1", "belief_search", "placement", "rsn", "memory", "sim")
DEV_METHODS = ("seek", "seek_paper", "seek_bs", "room_coverage")
BS_METHODS = ("seek_bs", "seek_paper", "seek", "room_coverage")
"""The belief-search comparison (issue 15): `seek_bs` paired against each of the others."""
BS_PRIORS = ("rsn", "table", "uniform")


def default_procthor_dir() -> Path:
    """`shared/data/procthor_houses` beside the checkout (or `SEEK_PROCTHOR_DIR`).

    Looked for in the parents of this file, so a git worktree nested deeper finds it too.
    """
    import os

    env = os.environ.get("SEEK_PROCTHOR_DIR")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        cand = parent / "shared" / "data" / "procthor_houses"
        if cand.is_dir():
            return cand
    return here.parents[2].parent / "shared" / "data" / "procthor_houses"


@dataclass(frozen=True)
class PaperParams:
    """Sizes and seeds of the whole reproduction (defaults: the paper's sizes)."""

    episodes: int = 50
    generated: int = 50
    seed: int = 0
    seeds: tuple[int, ...] = (0, 1, 2)
    dev_buildings: int = 40
    # seeds of the belief-search comparison (None: `seeds`); quick runs use one
    belief_search_seeds: tuple[int, ...] | None = None
    perceptions: tuple[str, ...] = ("reveal-on-entry", "geometric")
    sets: tuple[str, ...] = SETS
    parts: tuple[str, ...] = PARTS
    placement_seeds: int = 2
    placement_starts: tuple[str, ...] = ("r-reception", "r-open-office", "r-lab")
    memory_runs: int = 12
    sim_starts: int = 7
    sim_seeds: int = 3
    # Most epochs of the encoder-free RSN row's validation curve (Appendix C).
    rsn_max_epochs: int = 2500
    procthor_dir: Path = field(default_factory=lambda: default_procthor_dir())

    @classmethod
    def quick(cls, **kw: Any) -> PaperParams:
        """A reduced run (minutes, not hours) with the same code paths, for CI."""
        base = cls(
            episodes=6,
            generated=3,
            dev_buildings=4,
            belief_search_seeds=(0,),
            placement_seeds=1,
            placement_starts=("r-reception",),
            memory_runs=3,
            sim_starts=1,
            sim_seeds=1,
            rsn_max_epochs=200,
        )
        return replace(base, **kw)


Progress = Callable[[str], None]


def building_sets(
    p: PaperParams, seed: int | None = None
) -> dict[str, dict[str, tuple[Path, Site]]]:
    """The building sets of Table I for one evaluation seed (`p.seed` when None), keyed like
    `server.bench.runner.load_sites` returns; generated buildings come from that seed."""
    from server.bench.sets import generated_eval_sites
    from storage.files import load_site_named, resolve_site

    seed = p.seed if seed is None else seed

    out: dict[str, dict[str, tuple[Path, Site]]] = {}
    if "demo-office" in p.sets:
        out["demo-office"] = {"demo-office": (resolve_site("demo"), load_site_named("demo"))}
    if "procthor" in p.sets:
        from mission.importers.procthor import site_from_procthor

        houses: dict[str, tuple[Path, Site]] = {}
        files = sorted(p.procthor_dir.glob("house_*.json"))
        if not files:
            log.warning("no ProcTHOR houses under %s; set skipped", p.procthor_dir)
        for f in files:
            try:
                site = site_from_procthor(json.loads(f.read_text()), f.stem)
            except Exception as exc:  # an importer refusal is reported, not fatal
                log.warning("ProcTHOR %s not imported: %s", f, exc)
                continue
            if site.objects:
                houses[f.stem] = (f, site)
        if houses:
            out["procthor"] = houses
    for kind in ("house", "office"):
        name = f"generated-{kind}s"
        if name in p.sets:
            out[name] = generated_eval_sites(p.generated, seed, kind)
    return out


def _episodes_for(sites: dict[str, tuple[Path, Site]], n: int, seed: int) -> list[Any]:
    """`n` seeded episodes spread over the set's sites (round robin)."""
    from server.bench.runner import sample_episodes

    keys = sorted(sites)
    per = max(1, math.ceil(n / max(1, len(keys))))
    pools = {k: sample_episodes(k, sites[k][1], per, seed) for k in keys}
    eps: list[tuple[str, Any]] = []
    i = 0
    while len(eps) < n and any(pools.values()):
        k = keys[i % len(keys)]
        if pools[k]:
            eps.append((k, pools[k].pop(0)))
        i += 1
    return eps


def llm_available() -> bool:
    """An OpenAI-compatible endpoint is configured (SEEK_LLM_URL)."""
    import os

    return bool(os.environ.get("SEEK_LLM_URL"))


def table1_methods(methods: tuple[str, ...] = TABLE1_METHODS) -> tuple[str, ...]:
    """The Table I methods that can run here (registered; llm only with an endpoint)."""
    from mission.planners import PLANNERS

    return tuple(m for m in methods if m in PLANNERS and (m != "llm" or llm_available()))


def compare(
    rows: list[dict[str, Any]],
    methods: tuple[str, ...],
    seed: int,
    against: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Per-method SPL intervals (all, fixed, movable) and paired differences, from rows.

    `against`: the rows paired with every other method (default: both SEEK rows, seek also
    against seek_paper; with `against` given, each of them against every other method)."""
    from server.bench.classes import object_category
    from server.bench.stats import by_episode, mean_ci, paired

    cells: dict[str, Any] = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        if not mine:
            continue
        cell: dict[str, Any] = {"runs": len(mine), "successes": sum(r["success"] for r in mine)}
        for key, sel in (
            ("spl", mine),
            ("spl_fixed", [r for r in mine if object_category(r["target"]) == "fixed"]),
            ("spl_movable", [r for r in mine if object_category(r["target"]) == "movable"]),
        ):
            vals = [float(r["spl"]) for r in sel]
            cell[key] = mean_ci(vals, seed=seed).to_dict() if vals else None
        cells[m] = cell
    table = by_episode(rows)
    pairs: dict[str, dict[str, Any]] = {}
    for a in against or SEEK_ROWS:
        if a not in table:
            continue
        for b in methods:
            if b == a or b == "oracle" or b not in table:
                continue
            if against is None and b in SEEK_ROWS and a != "seek":
                continue
            pr = paired(table, a, b, seed=seed)
            if pr is not None:
                pairs.setdefault(a, {})[b] = pr.to_dict()
    return {"methods": cells, "paired": pairs}


def _run_seeded(
    sets_for_seed: Callable[[int], dict[str, dict[str, tuple[Path, Site]]]],
    seeds: tuple[int, ...],
    episodes: int,
    methods: tuple[str, ...],
    perceptions: tuple[str, ...],
    rsn: Any,
    out: Path,
    progress: Progress,
    label: str,
    prior: str = "rsn",
    against: tuple[str, ...] | None = None,
) -> dict[str, dict[str, Any]]:
    """Run every set x perception x seed; rows tagged with their seed, then compared."""
    from server.bench.runner import (
        BenchConfig,
        make_prior_fn,
        make_prior_for_building,
        run_bench,
        write_outputs,
    )

    tables: dict[str, dict[str, Any]] = {}
    rows: dict[tuple[str, str], list[dict[str, Any]]] = {}
    info: dict[tuple[str, str], dict[str, Any]] = {}
    for seed in seeds:
        sets = sets_for_seed(seed)
        for perception in perceptions:
            for set_name, sites in sets.items():
                eps = _episodes_for(sites, episodes, seed)
                progress(f"{label}: {set_name}, {perception}, seed {seed}, {len(eps)} episodes")
                config = BenchConfig(
                    methods=methods,
                    perception=perception,  # type: ignore[arg-type]
                    prior=prior,  # type: ignore[arg-type]
                    seed=seed,
                )
                prior_fn = make_prior_fn(prior, perception, rsn)  # type: ignore[arg-type]
                res = run_bench(
                    sites,
                    eps,
                    config,
                    prior_fn,
                    rsn.semantic_distance,
                    # each site's building type (generated houses home, offices office,
                    # ProcTHOR home); a site without one: the unknown-building mix
                    prior_for_building=make_prior_for_building(prior, rsn),  # type: ignore[arg-type]
                )
                write_outputs(res, out / perception / set_name / f"seed{seed}", [e for _, e in eps])
                key = (perception, set_name)
                rows.setdefault(key, []).extend({**r, "seed": seed} for r in res.rows)
                i = info.setdefault(key, {"sites": 0, "episodes": 0, "problems": []})
                i["sites"] += len(sites)
                i["episodes"] += len({r["id"] for r in res.rows})
                i["problems"] += res.summary["problems"]
    for (perception, set_name), rs in rows.items():
        entry = {
            **info[(perception, set_name)],
            "seeds": list(seeds),
            **compare(rs, methods, seed=0, against=against),
        }
        tables.setdefault(perception, {})[set_name] = entry
    return tables


def run_table1(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    methods = table1_methods()
    tables = _run_seeded(
        lambda seed: building_sets(p, seed),
        p.seeds,
        p.episodes,
        methods,
        p.perceptions,
        rsn,
        out / "table1",
        progress,
        "Table I",
    )
    return {"methods": list(methods), "seeds": list(p.seeds), "tables": tables}


def run_dev(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    """The planners on the development buildings (where their choices were made)."""
    from server.bench.sets import DEV_EPISODE_SEED, dev_sites

    methods = table1_methods(DEV_METHODS)
    sites = dev_sites(p.dev_buildings)
    seeds = tuple(DEV_EPISODE_SEED + k for k in range(len(p.seeds)))
    tables = _run_seeded(
        lambda seed: {"dev": sites},
        seeds,
        p.episodes,
        methods,
        p.perceptions,
        rsn,
        out / "dev",
        progress,
        "dev set",
    )
    return {"methods": list(methods), "seeds": list(seeds), "tables": tables}


def run_belief_search(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    """`seek_bs` paired against `seek_paper`, `seek` and Room Coverage on the same episodes:
    every evaluation set, both perception models, the RSN, table and uniform priors, over
    the evaluation seeds (issue 15). Its parameters were chosen on the dev buildings."""
    methods = table1_methods(BS_METHODS)
    seeds = p.belief_search_seeds or p.seeds
    if "seek_bs" not in methods:
        return {"methods": list(methods), "seeds": list(seeds), "priors": {}}
    priors: dict[str, Any] = {}
    for prior in BS_PRIORS:
        priors[prior] = _run_seeded(
            lambda seed: building_sets(p, seed),
            seeds,
            p.episodes,
            methods,
            p.perceptions,
            rsn,
            out / "belief_search" / prior,
            progress,
            f"belief search, prior {prior}",
            prior=prior,
            against=("seek_bs",),
        )
    return {
        "methods": list(methods),
        "seeds": list(seeds),
        "episodes": p.episodes,
        "priors": priors,
    }


def _site_prior(rsn: Any, site: Any) -> Any:
    """The RSN prior for the site's building type (the demo office: office)."""
    factory = getattr(rsn, "prior_factory", None)
    return factory(site.building_type) if callable(factory) else rsn.prior_fn


def run_placement(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from server.bench.placement_study import PlacementParams, run_placement_study, write_outputs
    from storage.files import load_site_named

    progress("Appendix B: placements")
    site = load_site_named("demo")
    report = run_placement_study(
        site,
        _site_prior(rsn, site),
        PlacementParams(seeds=p.placement_seeds, starts=p.placement_starts),
    )
    write_outputs(report, out / "placement")
    return report


def run_rsn_table(p: PaperParams, out: Path, progress: Progress) -> dict[str, Any]:
    from server.bench.rsn_eval import appendix_c

    progress("Appendix C: RSN evaluation")
    res = appendix_c(seed=p.seed, max_epochs=p.rsn_max_epochs)
    rows = [
        {
            "name": r.model,
            "params": f"{(r.encoder_params + r.mlp_params) / 1e6:.1f} M",
            "mse": r.mse,
            "mse_rooms": r.mse_rooms,
            "mse_visible": r.mse_visible,
        }
        for r in res["rows"]
    ]
    mapping = [m.as_dict() for m in res["label_mapping"]]
    (out / "rsn").mkdir(parents=True, exist_ok=True)
    doc = {"rows": rows, "label_mapping": mapping, "heldout_objects": res["heldout_objects"]}
    (out / "rsn" / "appendix_c.json").write_text(json.dumps(doc, indent=2))
    return doc


def run_memory(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from server.bench.memory_study import MemoryStudyParams, run_memory_study, write_outputs
    from storage.files import load_site_named
    from storage.repo import Store

    progress("Fig. 6: memory across runs")
    folder = out / "memory"
    folder.mkdir(parents=True, exist_ok=True)
    site = load_site_named("demo")
    results = []
    for memory in (True, False):
        db = folder / f"memory-{'on' if memory else 'off'}.db"
        for suffix in ("", "-wal", "-shm"):
            Path(f"{db}{suffix}").unlink(missing_ok=True)
        store = Store.open(f"sqlite:///{db}")
        results.append(
            run_memory_study(
                site,
                store,
                _site_prior(rsn, site),
                MemoryStudyParams(runs=p.memory_runs, memory=memory, seed=p.seed),
            )
        )
    write_outputs(results[0], results[1], folder)
    return {"memory": results[0].to_dict(), "no_memory": results[1].to_dict()}


def run_sim(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from server.bench.sim_study import DEFAULT_START_ROOMS, run_study, write_outputs
    from storage.files import load_site_named

    progress("Gazebo-style study on the pybullet sim")
    site = load_site_named("demo")
    runs = run_study(
        site,
        _site_prior(rsn, site),
        start_rooms=tuple(DEFAULT_START_ROOMS)[: p.sim_starts],
        seeds=tuple(range(p.sim_seeds)),
    )
    return write_outputs(runs, out / "sim", "fire extinguisher")


def run_paper(p: PaperParams, out: Path, progress: Progress | None = None) -> dict[str, Any]:
    """Run the parts in `p.parts`; returns (and writes) `paper.json`."""
    from storage.rsn_store import load_rsn

    say = progress or (lambda msg: log.info("%s", msg))
    out.mkdir(parents=True, exist_ok=True)
    rsn = load_rsn()
    t0 = time.perf_counter()
    report: dict[str, Any] = {
        "params": _params_dict(p),
        "provenance": provenance(),
        "parts": {},
        "timings_s": {},
    }
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "dev": lambda: run_dev(p, out, rsn, say),
        "table1": lambda: run_table1(p, out, rsn, say),
        "belief_search": lambda: run_belief_search(p, out, rsn, say),
        "placement": lambda: run_placement(p, out, rsn, say),
        "rsn": lambda: run_rsn_table(p, out, say),
        "memory": lambda: run_memory(p, out, rsn, say),
        "sim": lambda: run_sim(p, out, rsn, say),
    }
    for part in p.parts:
        t = time.perf_counter()
        report["parts"][part] = runners[part]()
        report["timings_s"][part] = round(time.perf_counter() - t, 1)
    report["timings_s"]["total"] = round(time.perf_counter() - t0, 1)
    (out / "paper.json").write_text(json.dumps(report, indent=1, default=str))
    return report


def merge_reports(base: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """`base` with the parts of `new` (run later, with `new["params"]`) put in."""
    out = {**base, "parts": {**base["parts"], **new["parts"]}}
    out["timings_s"] = {**base.get("timings_s", {})}
    for k, v in new.get("timings_s", {}).items():
        if k != "total":
            out["timings_s"][k] = v
    out["added"] = [*base.get("added", []), {"parts": list(new["parts"]), "params": new["params"]}]
    return out


def provenance() -> dict[str, Any]:
    """What the numbers were measured with: the git commit and the RSN checkpoint's hash."""
    import hashlib
    import os
    import subprocess

    from storage.rsn_store import shipped_checkpoint

    here = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                timeout=10,
            ).stdout.strip()
        )
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    ckpt = Path(shipped_checkpoint())
    digest = hashlib.sha256(ckpt.read_bytes()).hexdigest()[:12] if ckpt.is_file() else None
    return {
        "commit": commit or None,
        "dirty": dirty,
        "rsn_checkpoint": ckpt.name,
        "rsn_sha256": digest,
        "load_average_1m": round(os.getloadavg()[0], 2),
    }


def _params_dict(p: PaperParams) -> dict[str, Any]:
    d = {k: getattr(p, k) for k in p.__dataclass_fields__}
    d["procthor_dir"] = str(p.procthor_dir)
    d["seeds"] = list(p.seeds)
    return d
