"""`seek bench run`: global planners on many buildings, SPL in the paper's Table I layout.

Input is a site file or a folder of them, and either an episodes file (Contract 2: one
`{"id", "site", "start_room", "target"}` a line) or sampled episodes: for each site
`samples_per_site` pairs (a target class present in the site, a start room that does not
hold it), drawn with a generator seeded by (`seed`, site name). Each episode runs once per
method in `mission.episode` with the chosen perception model and prior; episodes are split
in chunks over a process pool (every core by default), and every (episode, method) run has
its own seed derived from (`seed`, episode id), so the numbers do not depend on the pool.

Outputs in `out`: `episodes.jsonl` (one line per episode and method, exactly the Contract 2
fields), `summary.json` (per method: runs, successes, SPL mean and std over all, fixed and
movable objects; what was skipped and why) and `summary.md` (Table I layout). Sites that
do not load and episodes whose site, start room or target do not exist are reported (with
their id) and skipped, never fatal.

Priors are evaluated in the parent process into a table `(target, room label) -> (p, q)`
per site and semantic distances likewise, so workers never load torch or the encoder.
With `prior_for_building` (the RSN's `prior_factory`: what `seek bench run --prior rsn`
and `seek bench paper` pass) each site's table comes from the prior for that site's
`building_type` (the importers and generators set it: ProcTHOR home, generated houses
home and offices office); a site without one gets `prior_for_building(None)`, the
RSN's unknown-building mix (`mission.building_type.UNKNOWN_MIX`).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import statistics
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mission.perception import GeometricParams, PerceptionName
from mission.planners import PLANNERS, normalize_label
from mission.site import Site, SiteError
from server.bench.classes import object_category

log = logging.getLogger(__name__)

PriorName = Literal["rsn", "table", "uniform"]
DEFAULT_METHODS = ("seek", "room_coverage", "random", "semantic_utility", "oracle")
METHOD_TITLES = {
    "seek": "SEEK (ours)",
    "semantic_utility": "Semantic Utility",
    "llm": "LLM Planner",
    "room_coverage": "*Room Coverage*",
    "room_visit": "*Room Visit*",
    "random": "*Random*",
    "oracle": "Oracle (reference)",
}
EPISODE_KEYS = ("id", "site", "start_room", "target")


@dataclass(frozen=True)
class Episode:
    """One benchmark episode (Contract 2 input line)."""

    id: str
    site: str
    start_room: str
    target: str

    def to_dict(self) -> dict[str, str]:
        return {
            "id": self.id,
            "site": self.site,
            "start_room": self.start_room,
            "target": self.target,
        }


@dataclass(frozen=True)
class Problem:
    """Something skipped: a site file that does not load, or an episode that cannot run."""

    kind: Literal["site", "episode", "method"]
    id: str
    message: str

    def to_dict(self) -> dict[str, str]:
        return {"kind": self.kind, "id": self.id, "message": self.message}


@dataclass
class BenchConfig:
    """A bench run's settings (the CLI's options)."""

    methods: tuple[str, ...] = DEFAULT_METHODS
    perception: PerceptionName = "reveal-on-entry"
    prior: str = "table"
    samples_per_site: int = 10
    seed: int = 0
    workers: int | None = None
    geometric: GeometricParams = field(default_factory=GeometricParams)
    chunk_size: int = 25
    executor: Literal["process", "ray"] = "process"
    ray_address: str | None = None


# ---- loading ---------------------------------------------------------------------------


def site_files(path: Path) -> list[Path]:
    """The site files a `--sites` PATH names: the file itself, or a folder's *.json sorted."""
    if path.is_file():
        return [path]
    if path.is_dir():
        return sorted(p for p in path.iterdir() if p.suffix == ".json" and p.is_file())
    raise FileNotFoundError(f"--sites {path}: no such file or folder")


def load_sites(paths: Iterable[Path]) -> tuple[dict[str, tuple[Path, Site]], list[Problem]]:
    """Load every site; invalid files are reported, not fatal. Keyed by name and file stem."""
    from storage.files import load_site

    sites: dict[str, tuple[Path, Site]] = {}
    problems: list[Problem] = []
    for p in paths:
        try:
            site = load_site(p)
        except SiteError as exc:
            problems.append(Problem("site", str(p), str(exc)))
            continue
        except OSError as exc:
            problems.append(Problem("site", str(p), f"cannot read: {exc}"))
            continue
        if not site.objects:
            problems.append(Problem("site", str(p), "has no ground-truth objects to search for"))
            continue
        key = p.stem
        if key in sites:
            problems.append(Problem("site", str(p), f"a site named {key!r} is already loaded"))
            continue
        sites[key] = (p, site)
    return sites, problems


def resolve_episode_site(name: str, sites: dict[str, tuple[Path, Site]]) -> str | None:
    """The key of the site an episode names, by file stem or by the site's own `name`."""
    if name in sites:
        return name
    for key, (_, s) in sites.items():
        if s.name == name:
            return key
    return None


def read_episodes(path: Path) -> tuple[list[Episode], list[Problem]]:
    """Parse an episodes file; malformed lines are reported with their line number."""
    episodes: list[Episode] = []
    problems: list[Problem] = []
    seen: set[str] = set()
    text = path.read_text(encoding="utf-8")
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            d = json.loads(line)
        except json.JSONDecodeError as exc:
            problems.append(Problem("episode", f"{path.name}:{n}", f"not valid JSON: {exc}"))
            continue
        if not isinstance(d, dict):
            problems.append(Problem("episode", f"{path.name}:{n}", "a line must be a JSON object"))
            continue
        missing = [k for k in EPISODE_KEYS if not isinstance(d.get(k), str) or not d.get(k)]
        eid = str(d.get("id", f"{path.name}:{n}"))
        if missing:
            problems.append(
                Problem("episode", eid, f"line {n}: missing or non-string {', '.join(missing)}")
            )
            continue
        if eid in seen:
            problems.append(Problem("episode", eid, f"line {n}: duplicate episode id"))
            continue
        seen.add(eid)
        episodes.append(Episode(d["id"], d["site"], d["start_room"], d["target"]))
    return episodes, problems


def _rng_for(seed: int, *keys: str) -> np.random.Generator:
    h = hashlib.sha256("\x1f".join([str(seed), *keys]).encode()).digest()
    return np.random.default_rng(int.from_bytes(h[:8], "little"))


def episode_seed(seed: int, episode_id: str) -> int:
    """The seed of every method's run of one episode (common random numbers)."""
    h = hashlib.sha256(f"{seed}\x1f{episode_id}".encode()).digest()
    return int.from_bytes(h[:4], "little")


def sample_episodes(key: str, site: Site, n: int, seed: int) -> list[Episode]:
    """`n` seeded episodes on one site: a present target class, a start room without it."""
    rng = _rng_for(seed, key)
    by_class: dict[str, set[str]] = {}
    for o in site.objects:
        by_class.setdefault(normalize_label(o.label), set()).add(o.room)
    classes = sorted(c for c, rooms in by_class.items() if len(rooms) < len(site.rooms))
    out: list[Episode] = []
    if not classes:
        return out
    for k in range(n):
        target = classes[int(rng.integers(len(classes)))]
        starts = [r.id for r in site.rooms if r.id not in by_class[target]]
        start = starts[int(rng.integers(len(starts)))]
        out.append(Episode(f"{key}-{k:03d}", key, start, target))
    return out


def check_episodes(
    episodes: Sequence[Episode], sites: dict[str, tuple[Path, Site]]
) -> tuple[list[tuple[str, Episode]], list[Problem]]:
    """Pair each episode with its site key; report unknown sites, start rooms, targets."""
    ok: list[tuple[str, Episode]] = []
    problems: list[Problem] = []
    for e in episodes:
        key = resolve_episode_site(e.site, sites)
        if key is None:
            problems.append(Problem("episode", e.id, f"unknown site {e.site!r}"))
            continue
        site = sites[key][1]
        if e.start_room not in {r.id for r in site.rooms}:
            problems.append(
                Problem("episode", e.id, f"start room {e.start_room!r} is not in site {e.site!r}")
            )
            continue
        want = normalize_label(e.target)
        if not any(normalize_label(o.label) == want for o in site.objects):
            problems.append(
                Problem("episode", e.id, f"target {e.target!r} does not exist in site {e.site!r}")
            )
            continue
        ok.append((key, e))
    return ok, problems


# ---- priors ----------------------------------------------------------------------------

PriorTable = dict[tuple[str, str], tuple[float, float]]
PriorFn = Callable[[str, str], tuple[float, float]]
# building type (free text; None = unknown) -> the prior for a building of that type
PriorForBuilding = Callable[[str | None], PriorFn]


def build_prior_table(
    prior_fn: Callable[[str, str], tuple[float, float]],
    pairs: Iterable[tuple[str, str]],
) -> PriorTable:
    return {(t, lab): tuple(map(float, prior_fn(t, lab))) for t, lab in set(pairs)}  # type: ignore[misc]


def make_prior_fn(
    name: PriorName, perception: PerceptionName, rsn: Any = None
) -> Callable[[str, str], tuple[float, float]]:
    """The prior by name. Under reveal-on-entry the true p_visible is 1, and the table and
    uniform priors use it; the RSN keeps its own learned p_visible."""
    from mission.generate import table_prior

    q = 1.0 if perception == "reveal-on-entry" else None
    if name == "table":
        return table_prior(p_visible=q)
    if name == "uniform":
        return lambda obj, room: (0.5, 1.0 if q is not None else 0.5)
    if name == "rsn":
        if rsn is None:
            raise ValueError("the rsn prior needs a loaded RSN")
        return rsn.prior_fn  # type: ignore[no-any-return]
    raise ValueError(f"unknown prior {name!r}; known: rsn, table, uniform")


def make_prior_for_building(name: PriorName, rsn: Any = None) -> PriorForBuilding | None:
    """For the `rsn` prior, the RSN's prior per building type (`prior_factory`); None for
    the table and uniform priors, which do not depend on the building type."""
    if name != "rsn":
        return None
    if rsn is None:
        raise ValueError("the rsn prior needs a loaded RSN")
    factory = getattr(rsn, "prior_factory", None)
    return factory if callable(factory) else None


def site_building_types(sites: Iterable[Site]) -> dict[str, int]:
    """How many sites of each building type (normalised; "unknown" when absent)."""
    out: dict[str, int] = {}
    for site in sites:
        kind = str(site.building_kind())
        out[kind] = out.get(kind, 0) + 1
    return dict(sorted(out.items()))


# ---- workers ---------------------------------------------------------------------------

_WORLDS: dict[str, Any] = {}


def _world(key: str, site_json: str) -> Any:
    from mission.episode import EpisodeWorld
    from mission.site import parse_site_text

    w = _WORLDS.get(key)
    if w is None:
        w = EpisodeWorld(parse_site_text(site_json))
        _WORLDS[key] = w
    return w


@dataclass(frozen=True)
class Chunk:
    site_key: str
    site_json: str
    episodes: tuple[Episode, ...]
    methods: tuple[str, ...]
    perception: str
    geometric: GeometricParams
    prior: PriorTable
    semantic: dict[tuple[str, str], float] | None
    seed: int


def run_chunk(chunk: Chunk) -> list[dict[str, Any] | Problem]:
    """Run every method on every episode of a chunk (in a worker process)."""
    from mission.episode import EpisodeError, planner_context, run_episode
    from mission.perception import make_perception
    from mission.planners import PlannerUnavailable, make_planner

    world = _world(chunk.site_key, chunk.site_json)
    perception = make_perception(chunk.perception, chunk.geometric)
    prior_table = chunk.prior

    def prior_fn(obj: str, room_label: str) -> tuple[float, float]:
        return prior_table[(obj, room_label)]

    sem = chunk.semantic
    sem_fn = (lambda a, b: sem[(a, b)]) if sem is not None else None
    chat = None
    if "llm" in chunk.methods:
        # built here, in the worker: the endpoint comes from SEEK_LLM_URL / _MODEL / _API_KEY
        from server.llm import LlmError, default_chat

        try:
            chat = default_chat()
        except LlmError as exc:
            return [Problem("method", "llm", f"unavailable: {exc}")]
    out: list[dict[str, Any] | Problem] = []
    for e in chunk.episodes:
        target = normalize_label(e.target)
        s = episode_seed(chunk.seed, e.id)
        for m in chunk.methods:
            try:
                ctx = planner_context(world, e.start_room, target, s, sem_fn, chunk.perception)
                if m == "llm":
                    ctx = replace(ctx, chat=chat)
                planner = make_planner(m, ctx)
                res = run_episode(
                    world,
                    e.start_room,
                    target,
                    planner,
                    prior_fn,
                    perception,
                    seed=s,
                    keep_trace=False,
                )
            except (EpisodeError, PlannerUnavailable, KeyError, RuntimeError) as exc:
                # RuntimeError: the LLM planner's endpoint failing or answering nonsense
                out.append(Problem("episode", e.id, f"{m}: {exc}"))
                continue
            out.append(
                {
                    "id": e.id,
                    "site": e.site,
                    "method": m,
                    "target": e.target,
                    "start_room": e.start_room,
                    "success": res.success,
                    "path_length": round(res.path_length, 4),
                    "shortest_path_length": round(res.shortest_path_length, 4),
                    "spl": round(res.spl, 6),
                    "rooms_visited": res.rooms_visited,
                    "moves": res.moves,
                    "plan_ms": round(res.plan_ms, 3),
                }
            )
    return out


# ---- the run ---------------------------------------------------------------------------


@dataclass
class BenchResult:
    rows: list[dict[str, Any]]
    problems: list[Problem]
    summary: dict[str, Any]


def run_bench(
    sites: dict[str, tuple[Path, Site]],
    episodes: Sequence[tuple[str, Episode]],
    config: BenchConfig,
    prior_fn: Callable[[str, str], tuple[float, float]],
    semantic_distance: Callable[[str, str], float] | None = None,
    progress: Callable[[int, int], None] | None = None,
    problems: Sequence[Problem] = (),
    prior_for_building: PriorForBuilding | None = None,
) -> BenchResult:
    """Run all episodes x methods; `progress(done, total)` after each chunk.

    `prior_fn` serves every site unless `prior_for_building` is given: then each site's
    prior is `prior_for_building(site.building_type)` (None for a site without one)."""
    all_problems = list(problems)
    methods = tuple(config.methods)
    for m in methods:
        if m not in PLANNERS:
            raise ValueError(f"unknown method {m!r}; known: {', '.join(sorted(PLANNERS))}")
    if "semantic_utility" in methods and semantic_distance is None:
        all_problems.append(
            Problem("method", "semantic_utility", "skipped: no semantic distance (text encoder)")
        )
        methods = tuple(m for m in methods if m != "semantic_utility")
    pairs: set[tuple[str, str]] = set()
    site_pairs: dict[str, set[tuple[str, str]]] = {}
    for key, e in episodes:
        for r in sites[key][1].rooms:
            pair = (normalize_label(e.target), r.label)
            pairs.add(pair)
            site_pairs.setdefault(key, set()).add(pair)
    if prior_for_building is None:
        table = build_prior_table(prior_fn, pairs)
        site_prior = {key: {k: table[k] for k in ps} for key, ps in site_pairs.items()}
    else:
        fns: dict[str | None, PriorFn] = {}
        site_prior = {}
        for key, ps in site_pairs.items():
            bt = sites[key][1].building_type
            if bt not in fns:
                fns[bt] = prior_for_building(bt)
            site_prior[key] = build_prior_table(fns[bt], ps)
    sem = (
        {(t, lab): float(semantic_distance(t, lab)) for t, lab in pairs}
        if semantic_distance is not None and "semantic_utility" in methods
        else None
    )
    by_site: dict[str, list[Episode]] = {}
    for key, e in episodes:
        by_site.setdefault(key, []).append(e)
    workers = config.workers or os.cpu_count() or 1
    # big chunks keep a site on few workers (each builds its DSG once), small enough to
    # spread the work: about four chunks per worker
    size = max(config.chunk_size, math.ceil(len(episodes) / (4 * workers)))
    chunks: list[Chunk] = []
    for key, eps in by_site.items():
        site_json = sites[key][1].to_json(indent=None)
        sub_prior = site_prior[key]
        for i in range(0, len(eps), size):
            chunks.append(
                Chunk(
                    key,
                    site_json,
                    tuple(eps[i : i + size]),
                    methods,
                    config.perception,
                    config.geometric,
                    sub_prior,
                    None if sem is None else {k: v for k, v in sem.items() if k in sub_prior},
                    config.seed,
                )
            )
    total = len(episodes)
    results: dict[int, list[dict[str, Any] | Problem]] = {}
    done = 0
    if config.executor == "ray":
        from server.bench.ray_executor import run_chunks_on_ray

        def chunk_done(i: int) -> None:
            nonlocal done
            done += len(chunks[i].episodes)
            if progress:
                progress(done, total)

        results = run_chunks_on_ray(
            chunks, run_chunk, config.ray_address, config.workers, progress=chunk_done
        )
    elif workers <= 1 or len(chunks) <= 1:
        for i, c in enumerate(chunks):
            results[i] = run_chunk(c)
            done += len(c.episodes)
            if progress:
                progress(done, total)
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(chunks))) as pool:
            futs = {pool.submit(run_chunk, c): i for i, c in enumerate(chunks)}
            for f in as_completed(futs):
                i = futs[f]
                results[i] = f.result()
                done += len(chunks[i].episodes)
                if progress:
                    progress(done, total)
    rows: list[dict[str, Any]] = []
    for i in range(len(chunks)):
        for item in results[i]:
            if isinstance(item, Problem):
                all_problems.append(item)
            else:
                rows.append(item)
    summary = summarize(rows, methods, config, all_problems, n_sites=len(by_site))
    summary["prior_building_types"] = (
        site_building_types(sites[k][1] for k in by_site)
        if prior_for_building is not None
        else "one prior for every site"
    )
    return BenchResult(rows, all_problems, summary)


def _stats(xs: Sequence[float]) -> dict[str, float | int | None]:
    if not xs:
        return {"n": 0, "mean": None, "std": None}
    return {
        "n": len(xs),
        "mean": statistics.fmean(xs),
        "std": statistics.pstdev(xs) if len(xs) > 1 else 0.0,
    }


def summarize(
    rows: Sequence[dict[str, Any]],
    methods: Sequence[str],
    config: BenchConfig,
    problems: Sequence[Problem],
    n_sites: int,
) -> dict[str, Any]:
    """Per-method SPL mean/std overall and for fixed and movable objects."""
    per: dict[str, Any] = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        fixed = [r["spl"] for r in mine if object_category(r["target"]) == "fixed"]
        movable = [r["spl"] for r in mine if object_category(r["target"]) == "movable"]
        per[m] = {
            "runs": len(mine),
            "successes": sum(1 for r in mine if r["success"]),
            "spl": _stats([r["spl"] for r in mine]),
            "spl_fixed": _stats(fixed),
            "spl_movable": _stats(movable),
            "path_length_mean": statistics.fmean([r["path_length"] for r in mine])
            if mine
            else None,
            "plan_ms_mean": statistics.fmean([r["plan_ms"] for r in mine]) if mine else None,
        }
    return {
        "methods": per,
        "perception": config.perception,
        "prior": config.prior,
        "seed": config.seed,
        "sites": n_sites,
        "episodes": len({r["id"] for r in rows}),
        "problems": [p.to_dict() for p in problems],
    }


def _cell(s: dict[str, Any]) -> str:
    if not s["n"]:
        return "n/a"
    return f"{s['mean']:.2f} ({s['std']:.2f})"


def summary_markdown(summary: dict[str, Any]) -> str:
    """The paper's Table I layout: SPL mean (std) per method, fixed and movable objects."""
    lines = [
        f"Global planning results: SPL mean (std), {summary['episodes']} episodes on "
        f"{summary['sites']} sites, perception {summary['perception']}, prior "
        f"{summary['prior']}, seed {summary['seed']}.",
        "",
        "| Method | Fixed objects | Movable objects | All | Success |",
        "|---|---|---|---|---|",
    ]
    best_fixed = max(
        (
            v["spl_fixed"]["mean"]
            for k, v in summary["methods"].items()
            if k != "oracle" and v["spl_fixed"]["n"]
        ),
        default=None,
    )
    best_mov = max(
        (
            v["spl_movable"]["mean"]
            for k, v in summary["methods"].items()
            if k != "oracle" and v["spl_movable"]["n"]
        ),
        default=None,
    )
    for m, v in summary["methods"].items():
        f, mv = _cell(v["spl_fixed"]), _cell(v["spl_movable"])
        if m != "oracle" and best_fixed is not None and v["spl_fixed"]["mean"] == best_fixed:
            f = f"**{f}**"
        if m != "oracle" and best_mov is not None and v["spl_movable"]["mean"] == best_mov:
            mv = f"**{mv}**"
        succ = f"{v['successes']}/{v['runs']}"
        lines.append(f"| {METHOD_TITLES.get(m, m)} | {f} | {mv} | {_cell(v['spl'])} | {succ} |")
    lines.append("")
    lines.append(
        "Fixed vs movable follows `server/bench/classes.py` (FIXED_CLASSES); classes not "
        "listed count as movable. Bold: best non-oracle method per column."
    )
    if summary["problems"]:
        lines.append("")
        lines.append(f"Skipped ({len(summary['problems'])}):")
        for p in summary["problems"][:50]:
            lines.append(f"- {p['kind']} `{p['id']}`: {p['message']}")
    return "\n".join(lines) + "\n"


def write_outputs(result: BenchResult, out: Path, episodes: Sequence[Episode] = ()) -> list[Path]:
    """Write episodes.jsonl, summary.json, summary.md (and the episodes run, for replay)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    p = out / "episodes.jsonl"
    tmp = p.with_suffix(".jsonl.tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in result.rows), encoding="utf-8")
    tmp.replace(p)
    paths.append(p)
    p = out / "summary.json"
    p.write_text(json.dumps(result.summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    paths.append(p)
    p = out / "summary.md"
    p.write_text(summary_markdown(result.summary), encoding="utf-8")
    paths.append(p)
    if episodes:
        p = out / "episodes_input.jsonl"
        p.write_text("".join(json.dumps(e.to_dict()) + "\n" for e in episodes), encoding="utf-8")
        paths.append(p)
    return paths


__all__ = [
    "BenchConfig",
    "BenchResult",
    "Episode",
    "Problem",
    "check_episodes",
    "load_sites",
    "make_prior_fn",
    "make_prior_for_building",
    "read_episodes",
    "run_bench",
    "sample_episodes",
    "site_files",
    "summarize",
    "summary_markdown",
    "write_outputs",
]
