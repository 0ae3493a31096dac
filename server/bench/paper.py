"""Every table and figure of the paper's evaluation, on our system: `seek bench paper`.

One command runs, seeded and with a progress report:

- Table I: SPL mean (std) per method, fixed vs movable objects, `episodes` episodes per
  method per building set, on (a) the demo office, (b) the ProcTHOR houses of
  `shared/data/procthor_houses` (imported), (c) generated houses and (d) generated offices,
  once with `reveal-on-entry` perception (the paper's Habitat study) and once `geometric`.
  SEEK uses the RSN prior, as deployed. The LLM planner gets a row saying "not run: no
  endpoint" when none is configured. Oracle and our `room_visit` are reference rows.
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
    "seek": "SEEK (ours)",
    "semantic_utility": "Semantic Utility",
    "llm": "LLM Planner",
    "room_coverage": "Room Coverage",
    "random": "Random",
    "room_visit": "Room Visit (extra)",
    "oracle": "Oracle (reference)",
}
TABLE1_METHODS = (
    "seek",
    "semantic_utility",
    "llm",
    "room_coverage",
    "random",
    "room_visit",
    "oracle",
)
SETS = ("demo-office", "procthor", "generated-houses", "generated-offices")
PARTS = ("table1", "placement", "rsn", "memory", "sim")


@dataclass(frozen=True)
class PaperParams:
    """Sizes and seeds of the whole reproduction (defaults: the paper's sizes)."""

    episodes: int = 50
    generated: int = 50
    seed: int = 0
    perceptions: tuple[str, ...] = ("reveal-on-entry", "geometric")
    sets: tuple[str, ...] = SETS
    parts: tuple[str, ...] = PARTS
    placement_seeds: int = 2
    placement_starts: tuple[str, ...] = ("r-reception", "r-open-office", "r-lab")
    memory_runs: int = 12
    sim_starts: int = 7
    sim_seeds: int = 3
    procthor_dir: Path = field(
        default_factory=lambda: (
            Path(__file__).resolve().parents[2].parent / "shared" / "data" / "procthor_houses"
        )
    )

    @classmethod
    def quick(cls, **kw: Any) -> PaperParams:
        """A reduced run (minutes, not hours) with the same code paths, for CI."""
        base = cls(
            episodes=6,
            generated=3,
            placement_seeds=1,
            placement_starts=("r-reception",),
            memory_runs=3,
            sim_starts=1,
            sim_seeds=1,
        )
        return replace(base, **kw)


Progress = Callable[[str], None]


def building_sets(p: PaperParams) -> dict[str, dict[str, tuple[Path, Site]]]:
    """The building sets of Table I, keyed like `server.bench.runner.load_sites` returns."""
    from mission.generate import generate_sites
    from storage.files import load_site_named, resolve_site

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
            sites = generate_sites(p.generated, seed=p.seed, kind=kind)  # type: ignore[arg-type]
            out[name] = {s.name: (Path(f"{s.name}.json"), s) for s in sites}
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


def run_table1(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from mission.planners import PLANNERS
    from server.bench.runner import BenchConfig, run_bench, write_outputs

    sets = building_sets(p)
    methods = tuple(m for m in TABLE1_METHODS if m in PLANNERS and (m != "llm" or llm_available()))
    result: dict[str, Any] = {"methods": list(methods), "tables": {}}
    for perception in p.perceptions:
        for set_name, sites in sets.items():
            eps = _episodes_for(sites, p.episodes, p.seed)
            progress(f"Table I: {set_name}, {perception}, {len(eps)} episodes")
            config = BenchConfig(
                methods=methods,
                perception=perception,  # type: ignore[arg-type]
                prior="rsn",
                seed=p.seed,
            )
            res = run_bench(sites, eps, config, rsn.prior_fn, rsn.semantic_distance)
            folder = out / "table1" / perception / set_name
            write_outputs(res, folder, [e for _, e in eps])
            result["tables"].setdefault(perception, {})[set_name] = {
                "sites": len(sites),
                "episodes": len(eps),
                "summary": res.summary,
            }
    return result


def run_placement(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from server.bench.placement_study import PlacementParams, run_placement_study, write_outputs
    from storage.files import load_site_named

    progress("Appendix B: placements")
    report = run_placement_study(
        load_site_named("demo"),
        rsn.prior_fn,
        PlacementParams(seeds=p.placement_seeds, starts=p.placement_starts),
    )
    write_outputs(report, out / "placement")
    return report


def run_rsn_table(p: PaperParams, out: Path, progress: Progress) -> dict[str, Any]:
    from server.bench.rsn_eval import appendix_c

    progress("Appendix C: RSN evaluation")
    res = appendix_c(seed=p.seed)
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
                rsn.prior_fn,
                MemoryStudyParams(runs=p.memory_runs, memory=memory, seed=p.seed),
            )
        )
    write_outputs(results[0], results[1], folder)
    return {"memory": results[0].to_dict(), "no_memory": results[1].to_dict()}


def run_sim(p: PaperParams, out: Path, rsn: Any, progress: Progress) -> dict[str, Any]:
    from server.bench.sim_study import DEFAULT_START_ROOMS, run_study, write_outputs
    from storage.files import load_site_named

    progress("Gazebo-style study on the pybullet sim")
    runs = run_study(
        load_site_named("demo"),
        rsn.prior_fn,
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
    report: dict[str, Any] = {"params": _params_dict(p), "parts": {}, "timings_s": {}}
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "table1": lambda: run_table1(p, out, rsn, say),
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


def _params_dict(p: PaperParams) -> dict[str, Any]:
    d = {k: getattr(p, k) for k in p.__dataclass_fields__}
    d["procthor_dir"] = str(p.procthor_dir)
    return d
