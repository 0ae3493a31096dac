"""How planning cost grows with the building: `seek bench perf`.

For generated offices of 10, 20, 50, 100, 200, 500 and 1,000 rooms (`mission.generate`,
several floors above 60 rooms), each step is timed over repeated runs on one core and
reported as median and p95 in milliseconds:

- `dsg_build`: `SceneGraph.from_site` (location sampling, edges, connections);
- `cost_table`: `SceneGraph.room_costs` (all-pairs anchor travel + coverage tours);
- `value_iteration`: `mission.mdp.value_iteration` for a fresh belief;
- `rsn_predict`: one RSN prediction of a new object over every room label (when the RSN
  loads here; the label mapping is warm, as it is cached per site in production);
- `replan`: one receding-horizon step (`advance_state` + SEEK's `plan`);
- `replan_seek`, `replan_seek_paper`, `replan_seek_bs`: one replan of that planner along a
  mission: the planner is built once, then asked `mission_replans` times, each time from
  the state its previous action led to (every look a miss), so a planner that reuses its
  previous plan (`seek_bs`) is timed as it runs in a mission; a sample is one `plan` call;
- `cold_seek_bs`: `seek_bs`'s first plan of a mission (a fresh planner, nothing to reuse);
- `cancel_seek_bs`, `cancel_seek`, `cancel_seek_paper`: how long that planner's solve
  takes to return after its `should_stop` flag (`PlannerContext.should_stop`, which a
  mission's cancel sets) is set from another thread 2 ms into the solve (`seek_bs`'s
  deadline lifted; `seek` and `seek_paper` have none by default); wall clock, so a loaded
  machine inflates it;
- `mission`: one whole room-level SEEK episode (`mission.episode.run_episode`,
  reveal-on-entry) from the first room to the nearest fire extinguisher.

A least-squares line through log(time) against log(rooms) gives each step's growth
exponent. Results are a JSON-able dict; `write_report` adds a markdown table and a log-log
PNG.
"""

from __future__ import annotations

import logging
import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mission.belief import RoomBelief
from mission.generate import GeneratorParams, generate_site, table_prior
from mission.mdp import MdpParams, value_iteration
from mission.planners import (
    PLANNERS,
    PlannerContext,
    PlanningProblem,
    SearchState,
    SeekPlanner,
    advance_state,
    make_planner,
)
from mission.scene_graph import SceneGraph
from mission.site import Site

log = logging.getLogger(__name__)

DEFAULT_SIZES = (10, 20, 50, 100, 200, 500, 1000)
STEPS = (
    "dsg_build",
    "cost_table",
    "value_iteration",
    "rsn_predict",
    "replan",
    "replan_seek",
    "replan_seek_paper",
    "replan_seek_bs",
    "cold_seek_bs",
    "cancel_seek_bs",
    "cancel_seek",
    "cancel_seek_paper",
    "mission",
)
PLANNER_STEPS = {
    "replan_seek": "seek",
    "replan_seek_paper": "seek_paper",
    "replan_seek_bs": "seek_bs",
}
CANCEL_STEPS = {
    "cancel_seek_bs": "seek_bs",
    "cancel_seek": "seek",
    "cancel_seek_paper": "seek_paper",
}


@dataclass(frozen=True)
class PerfParams:
    """What to measure. `repeats` is per step; slow steps on big sites use `min_repeats`."""

    sizes: tuple[int, ...] = DEFAULT_SIZES
    repeats: int = 20
    min_repeats: int = 3
    budget_s: float = 4.0
    seed: int = 0
    target: str = "fire extinguisher"
    steps: tuple[str, ...] = STEPS
    mission_replans: int = 10


@dataclass
class StepTiming:
    samples_ms: list[float] = field(default_factory=list)

    def summary(self) -> dict[str, float]:
        xs = sorted(self.samples_ms)
        if not xs:
            return {"median_ms": math.nan, "p95_ms": math.nan, "n": 0}
        p95 = xs[min(len(xs) - 1, int(math.ceil(0.95 * len(xs))) - 1)]
        return {"median_ms": statistics.median(xs), "p95_ms": p95, "n": len(xs)}


def site_of_size(n_rooms: int, seed: int) -> Site:
    """A generated office with `n_rooms` rooms (at most 60 per floor)."""
    floors = max(1, math.ceil(n_rooms / 60))
    return generate_site(GeneratorParams(kind="office", n_rooms=n_rooms, floors=floors, seed=seed))


def _time(fn: Callable[[], Any], p: PerfParams) -> StepTiming:
    out = StepTiming()
    t_start = time.perf_counter()
    for i in range(p.repeats):
        t0 = time.perf_counter()
        fn()
        out.samples_ms.append((time.perf_counter() - t0) * 1000.0)
        if i + 1 >= p.min_repeats and time.perf_counter() - t_start > p.budget_s:
            break
    return out


def _random_belief(problem: PlanningProblem, rng: np.random.Generator) -> RoomBelief:
    n = len(problem.rooms)
    return RoomBelief(
        problem.target,
        problem.rooms,
        tuple(float(x) for x in rng.uniform(0.0, 0.6, n)),
        tuple(float(x) for x in rng.uniform(0.1, 0.9, n)),
    )


def measure_size(
    n_rooms: int, p: PerfParams, rsn: Any | None = None
) -> dict[str, dict[str, float]]:
    """Time every step on one generated site of `n_rooms` rooms."""
    site = site_of_size(n_rooms, p.seed)
    rng = np.random.default_rng(p.seed)
    res: dict[str, dict[str, float]] = {}
    if "dsg_build" in p.steps:
        res["dsg_build"] = _time(lambda: SceneGraph.from_site(site), p).summary()
    graph = SceneGraph.from_site(site)
    if "cost_table" in p.steps:

        def costs() -> None:
            graph.clear_cache()
            graph.room_costs()

        res["cost_table"] = _time(costs, p).summary()
    problem = PlanningProblem.from_graph(graph, p.target)
    belief = _random_belief(problem, rng)
    if "value_iteration" in p.steps:
        res["value_iteration"] = _time(
            lambda: value_iteration(problem.costs, belief, MdpParams()), p
        ).summary()
    if "rsn_predict" in p.steps and rsn is not None:
        labels = list(problem.labels)
        rsn.predict("wall-mounted defibrillator", labels)  # warm the label mapping
        # a name never asked before (the RSN caches per name): includes the size
        names = iter(f"inspection object {n_rooms}-{k}" for k in range(10_000))
        res["rsn_predict"] = _time(lambda: rsn.predict(next(names), labels), p).summary()
    if "replan" in p.steps:
        planner = SeekPlanner()
        state = SearchState(room=problem.rooms[0], belief=belief)

        def replan() -> None:
            plan = planner.plan(problem, state)
            advance_state(state, plan.action, [getattr(plan.action, "room", state.room)], 0.9)

        res["replan"] = _time(replan, p).summary()
    for step, method in PLANNER_STEPS.items():
        if step in p.steps and method in PLANNERS:
            res[step] = _time_along_mission(problem, belief, method, p).summary()
    if "cold_seek_bs" in p.steps and "seek_bs" in PLANNERS:
        start = SearchState(room=problem.rooms[0], belief=belief)
        res["cold_seek_bs"] = _time(
            lambda: make_planner("seek_bs", PlannerContext()).plan(problem, start), p
        ).summary()
    for step, method in CANCEL_STEPS.items():
        if step in p.steps and method in PLANNERS:
            res[step] = _time_cancel(problem, belief, method, p).summary()
    if "mission" in p.steps:
        from mission.episode import EpisodeWorld, run_episode
        from mission.perception import make_perception

        world = EpisodeWorld(site, graph)
        prior = table_prior()
        if world.instances(p.target):
            res["mission"] = _time(
                lambda: run_episode(
                    world,
                    problem.rooms[0],
                    p.target,
                    SeekPlanner(),
                    prior,
                    make_perception("reveal-on-entry"),
                    keep_trace=False,
                ),
                p,
            ).summary()
    return res


def _time_along_mission(
    problem: PlanningProblem, belief: RoomBelief, method: str, p: PerfParams
) -> StepTiming:
    """Each sample: one `plan` call at the next state of a mission (new missions as needed)."""
    out = StepTiming()
    t_start = time.perf_counter()
    while len(out.samples_ms) < p.repeats:
        planner = make_planner(method, PlannerContext())
        state = SearchState(room=problem.rooms[0], belief=belief)
        for _ in range(p.mission_replans):
            t0 = time.perf_counter()
            action = planner.plan(problem, state).action
            out.samples_ms.append((time.perf_counter() - t0) * 1000.0)
            entered = [action.room] if action.room != state.room else []
            state = advance_state(state, action, entered, 0.9)
            if len(out.samples_ms) >= p.repeats:
                break
        if len(out.samples_ms) >= p.min_repeats and time.perf_counter() - t_start > p.budget_s:
            break
    return out


def _time_cancel(
    problem: PlanningProblem, belief: RoomBelief, method: str, p: PerfParams
) -> StepTiming:
    """Time from setting `should_stop` (2 ms into a solve of `method`) to the solve returning."""
    import threading

    out = StepTiming()
    state = SearchState(room=problem.rooms[0], belief=belief)
    deadline = 60_000.0 if method == "seek_bs" else None
    for _ in range(max(p.min_repeats, min(p.repeats, 5))):
        flag = threading.Event()
        ctx = PlannerContext(should_stop=flag.is_set, plan_deadline_ms=deadline)
        planner = make_planner(method, ctx)
        set_at: list[float] = []

        def trip(flag: threading.Event = flag, set_at: list[float] = set_at) -> None:
            time.sleep(0.002)
            set_at.append(time.perf_counter())
            flag.set()

        th = threading.Thread(target=trip)
        th.start()
        planner.plan(problem, state)
        t_end = time.perf_counter()
        th.join()
        # a solve that ended before the flag was set returned "at once"
        out.samples_ms.append(max(0.0, (t_end - set_at[0]) * 1000.0))
    return out


def fit_exponent(sizes: Sequence[int], times_ms: Sequence[float]) -> float:
    """Slope of log(time) against log(rooms): time ~ rooms ** exponent."""
    pts = [(math.log(n), math.log(t)) for n, t in zip(sizes, times_ms, strict=True) if t > 0]
    if len(pts) < 2:
        return math.nan
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def run_perf(
    p: PerfParams = PerfParams(),
    rsn: Any | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Measure every size; returns {"sizes", "results": {size: {step: stats}}, "exponents"}."""
    results: dict[int, dict[str, dict[str, float]]] = {}
    load0 = _load_average()
    for n in p.sizes:
        if progress:
            progress(f"{n} rooms")
        results[n] = measure_size(n, p, rsn)
    exponents: dict[str, float] = {}
    for step in p.steps:
        xs = [n for n in p.sizes if step in results[n]]
        exponents[step] = fit_exponent(xs, [results[n][step]["median_ms"] for n in xs])
    return {
        "sizes": list(p.sizes),
        "results": {str(n): r for n, r in results.items()},
        "exponents": exponents,
        "repeats": p.repeats,
        "seed": p.seed,
        "load": [load0, _load_average()],
        "commit": _commit(),
    }


def _load_average() -> float:
    """The 1-minute load average (the CEO's rule: quote it beside every figure)."""
    import os

    try:
        return float(os.getloadavg()[0])
    except OSError:
        return math.nan


def markdown_table(report: dict[str, Any]) -> str:
    """Steps as rows, sizes as columns: median / p95 in ms, and the fitted exponent."""
    steps = [s for s in STEPS if any(s in r for r in report["results"].values())]
    sizes = report["sizes"]
    head = "| step | " + " | ".join(f"{n} rooms" for n in sizes) + " | exponent |"
    sep = "|---|" + "---|" * (len(sizes) + 1)
    rows = []
    for s in steps:
        cells = []
        for n in sizes:
            r = report["results"][str(n)]
            cells.append(f"{r[s]['median_ms']:.2f} / {r[s]['p95_ms']:.2f}" if s in r else "-")
        # a cancel's latency is a poll interval, not a size law: no exponent
        expo = "-" if s.startswith("cancel_") else f"{report['exponents'][s]:.2f}"
        rows.append(f"| {s} | " + " | ".join(cells) + f" | {expo} |")
    note = "median / p95 in ms"
    if "load" in report:
        note += f"; load average before / after: {report['load'][0]:.2f} / {report['load'][1]:.2f}"
    return "\n".join([head, sep, *rows]) + f"\n\n{note}\n"


DOC_BEGIN = "<!-- perf:begin -->"
DOC_END = "<!-- perf:end -->"


def _commit() -> str:
    """The short git commit of this checkout, '+dirty' when tracked files differ ('' if none)."""
    import subprocess

    here = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return ""
    return commit + ("+dirty" if commit and dirty else "")


def splice_doc(path: Path, report: dict[str, Any], command: str) -> None:
    """Put the report's table between `DOC_BEGIN` and `DOC_END` in `path` (a markdown
    page), with the command that made it, the commit and the load average; the rest of the
    page is kept. The markers must be there (a clear error otherwise)."""
    text = path.read_text()
    if text.count(DOC_BEGIN) != 1 or text.count(DOC_END) != 1:
        raise ValueError(f"{path}: needs one {DOC_BEGIN} and one {DOC_END} line")
    head, rest = text.split(DOC_BEGIN)
    _, tail = rest.split(DOC_END)
    commit = report.get("commit") or _commit()
    block = (
        f"{DOC_BEGIN}\n<!-- generated by `{command}`; do not edit by hand -->\n\n"
        f"{markdown_table(report)}\n"
        f"Measured at commit {commit or 'unknown'}, {report.get('repeats')} repeats per step "
        "(fewer for slow steps on big sites, at least 3), on this project's 2-core machine "
        "shared with other jobs.\n"
        f"{DOC_END}"
    )
    path.write_text(head + block + tail)


def write_report(report: dict[str, Any], out_dir: Path) -> list[Path]:
    """perf.json, perf.md and a log-log plot perf.png in `out_dir`."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "perf.json", out_dir / "perf.md", out_dir / "perf.png"]
    paths[0].write_text(json.dumps(report, indent=2))
    paths[1].write_text(markdown_table(report))
    fig, ax = plt.subplots(figsize=(7, 5))
    for step in STEPS:
        xs = [n for n in report["sizes"] if step in report["results"][str(n)]]
        if not xs:
            continue
        ys = [report["results"][str(n)][step]["median_ms"] for n in xs]
        ax.loglog(xs, ys, marker="o", label=f"{step} (~n^{report['exponents'][step]:.2f})")
    ax.set_xlabel("rooms")
    ax.set_ylabel("median time (ms)")
    ax.set_title("SEEK: cost against building size")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)
    return paths


__all__ = ["PerfParams", "run_perf", "write_report", "markdown_table", "splice_doc"]
