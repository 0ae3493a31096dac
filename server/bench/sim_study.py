"""The paper's Gazebo study (section VI-B) on our pybullet simulator: SEEK vs an SB2G-like baseline.

Both methods drive the same simulated robot with the same local finite-state controller
(navigate / active semantic search / inspect) and the same semantic camera; they differ
only in the global policy:

- `seek`: the semantic-guided MDP planner on the room prior (RSN by default);
- `sb2g`: geometric coverage (the `room_coverage` planner: search the current room, then
  the nearest unsearched one) until a detection, then the same active search. This is the
  SB2G baseline of the paper as far as its global behaviour goes; its variation between
  runs here comes only from the camera noise.

The study runs every method from every start room with several seeds (camera noise) and
writes `runs.jsonl` (one line per run), `summary.json`, `summary.md`, `spl_boxplot.png` (SPL
per start room and method) and `distance_over_time.png` (every run against mission time:
distance travelled, and straight-line distance to the nearest true instance).
"""

from __future__ import annotations

import json
import logging
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mission.belief import PriorFn
from mission.mdp import MdpParams
from mission.site import Site
from sim.session import SimSettings

log = logging.getLogger(__name__)

METHODS: dict[str, str] = {"seek": "seek", "seek_paper": "seek_paper", "sb2g": "room_coverage"}
"""Study method name -> `mission.planners` planner name."""

DEFAULT_START_ROOMS = (
    "r-corridor-101",
    "r-meeting-102",
    "r-office-104",
    "r-server",
    "r-open-office",
    "r-office-116",
    "r-lab",
)


@dataclass(frozen=True)
class StudyRun:
    """One mission of the study."""

    method: str
    start_room: str
    seed: int
    success: bool
    spl: float
    path_length: float
    shortest_path_length: float
    mission_time_s: float
    wall_time_s: float
    steps: int
    rooms_visited: list[str]
    reason: str
    distance_over_time: list[tuple[float, float]]
    distance_to_target: list[tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "start_room": self.start_room,
            "seed": self.seed,
            "success": self.success,
            "spl": self.spl,
            "path_length": self.path_length,
            "shortest_path_length": self.shortest_path_length,
            "mission_time_s": self.mission_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.mission_time_s / self.wall_time_s
            if self.wall_time_s > 0
            else None,
            "steps": self.steps,
            "rooms_visited": self.rooms_visited,
            "reason": self.reason,
        }


def run_study(
    site: Site,
    prior_fn: PriorFn,
    *,
    target: str = "fire extinguisher",
    start_rooms: Sequence[str] = DEFAULT_START_ROOMS,
    seeds: Sequence[int] = (0, 1, 2),
    methods: Sequence[str] = ("seek", "sb2g"),
    mdp: MdpParams | None = None,
    settings: SimSettings | None = None,
    on_run: Callable[[StudyRun], None] | None = None,
) -> list[StudyRun]:
    """Every method from every start room with every seed; returns the runs in order.

    `mdp` sets SEEK's MDP parameters (default `MdpParams()`), `settings` the simulated
    robot, camera, controller and mission parameters (default `SimSettings()`).
    """
    from mission.planners import PlannerContext, normalize_label
    from mission.scene_graph import SceneGraph
    from sim.session import run_sim_mission

    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"unknown study method(s) {unknown}; known: {', '.join(METHODS)}")
    rooms = {r.id for r in site.rooms}
    missing = [r for r in start_rooms if r not in rooms]
    if missing:
        raise ValueError(f"unknown start room(s) {missing}")
    graph = SceneGraph.from_site(site)
    want = normalize_label(target)
    instances = [o.position[:2] for o in site.objects if normalize_label(o.label) == want]
    runs: list[StudyRun] = []
    for room in start_rooms:
        for method in methods:
            for seed in seeds:
                tr = run_sim_mission(
                    site,
                    target,
                    prior_fn,
                    start_room=room,
                    method=METHODS[method],
                    seed=seed,
                    graph=graph,
                    planner_context=PlannerContext(seed=seed, mdp=mdp or MdpParams()),
                    settings=settings,
                )
                r = tr.result
                assert r is not None
                run = StudyRun(
                    method=method,
                    start_room=room,
                    seed=seed,
                    success=r.success,
                    spl=float(r.spl or 0.0),
                    path_length=r.path_length,
                    shortest_path_length=float(r.shortest_path_length or 0.0),
                    mission_time_s=r.mission_time_s,
                    wall_time_s=r.wall_time_s,
                    steps=r.steps,
                    rooms_visited=r.rooms_visited,
                    reason=r.reason,
                    distance_over_time=tr.distance_over_time(),
                    distance_to_target=_distance_to_target(tr.poses, instances),
                )
                runs.append(run)
                if on_run is not None:
                    on_run(run)
    return runs


def summarize(runs: Sequence[StudyRun]) -> dict[str, Any]:
    """SPL, success rate, path length and real-time factor per method (mean and std)."""
    out: dict[str, Any] = {"methods": {}}
    for method in dict.fromkeys(r.method for r in runs):
        rs = [r for r in runs if r.method == method]
        spls = [r.spl for r in rs]
        rtf = [r.mission_time_s / r.wall_time_s for r in rs if r.wall_time_s > 0]
        per_room: dict[str, Any] = {}
        for room in dict.fromkeys(r.start_room for r in rs):
            vals = [r.spl for r in rs if r.start_room == room]
            dists = [r.path_length for r in rs if r.start_room == room]
            per_room[room] = {
                "spl_mean": statistics.fmean(vals),
                "path_length_mean": statistics.fmean(dists),
                "path_length_std": statistics.pstdev(dists),
            }
        out["methods"][method] = {
            "runs": len(rs),
            "success_rate": sum(r.success for r in rs) / len(rs),
            "spl_mean": statistics.fmean(spls),
            "spl_std": statistics.pstdev(spls),
            "path_length_mean": statistics.fmean(r.path_length for r in rs),
            "mission_time_mean_s": statistics.fmean(r.mission_time_s for r in rs),
            "real_time_factor_mean": statistics.fmean(rtf) if rtf else None,
            "real_time_factor_min": min(rtf) if rtf else None,
            "per_start_room": per_room,
        }
    return out


def summary_markdown(summary: dict[str, Any], target: str) -> str:
    lines = [
        f"# Simulation study: {target}",
        "",
        "| method | runs | success | SPL mean | SPL std | path (m) | real-time factor |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in summary["methods"].items():
        rtf = s["real_time_factor_mean"]
        lines.append(
            f"| {m} | {s['runs']} | {s['success_rate']:.2f} | {s['spl_mean']:.3f} | "
            f"{s['spl_std']:.3f} | {s['path_length_mean']:.1f} | "
            f"{'n/a' if rtf is None else f'{rtf:.0f}x'} |"
        )
    return "\n".join(lines) + "\n"


def plot_spl_box(runs: Sequence[StudyRun], path: Path) -> None:
    """Box plot of SPL per start room, one box per method side by side."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(r.method for r in runs))
    rooms = list(dict.fromkeys(r.start_room for r in runs))
    fig, ax = plt.subplots(figsize=(max(6.0, 1.3 * len(rooms)), 4.0))
    width = 0.8 / max(1, len(methods))
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    for k, m in enumerate(methods):
        data = [[r.spl for r in runs if r.method == m and r.start_room == room] for room in rooms]
        pos = [i + (k - (len(methods) - 1) / 2) * width for i in range(len(rooms))]
        bp = ax.boxplot(
            data,
            positions=pos,
            widths=width * 0.9,
            patch_artist=True,
            medianprops={"color": "black"},
        )
        for patch in bp["boxes"]:
            patch.set_facecolor(colours[k % len(colours)])
            patch.set_alpha(0.6)
        ax.plot([], [], color=colours[k % len(colours)], lw=6, alpha=0.6, label=m.upper())
    ax.set_xticks(range(len(rooms)))
    ax.set_xticklabels([r.removeprefix("r-") for r in rooms], rotation=30, ha="right")
    ax.set_ylabel("SPL")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("start room")
    ax.legend()
    ax.set_title("SPL per start room")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _distance_to_target(
    poses: Sequence[tuple[float, float, float, float, float, str]],
    instances: Sequence[Sequence[float]],
) -> list[tuple[float, float]]:
    """(mission time, straight-line distance to the nearest true instance) per pose."""
    if not instances:
        return []
    return [
        (t, min(math.hypot(x - p[0], y - p[1]) for p in instances))
        for t, x, y, _z, _yaw, _room in poses
    ]


def plot_distance_over_time(runs: Sequence[StudyRun], path: Path) -> None:
    """Two panels against mission time, every run coloured by method: distance travelled,
    and straight-line distance to the nearest true instance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(r.method for r in runs))
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red"]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11.0, 4.0))
    # Later methods first, so the first (SEEK) is drawn on top.
    for k, m in reversed(list(enumerate(methods))):
        first = True
        for r in runs:
            if r.method != m or not r.distance_over_time:
                continue
            kw = {"color": colours[k % len(colours)], "alpha": 0.6, "lw": 1.2, "zorder": 10 - k}
            step = max(1, len(r.distance_over_time) // 400)
            ts = [t for t, _ in r.distance_over_time[::step]]
            ax.plot(
                ts,
                [d for _, d in r.distance_over_time[::step]],
                **kw,
                label=m.upper() if first else None,
            )
            if r.distance_to_target:
                ts2 = [t for t, _ in r.distance_to_target[::step]]
                ax2.plot(ts2, [d for _, d in r.distance_to_target[::step]], **kw)
            first = False
    ax.set_xlabel("mission time (s)")
    ax.set_ylabel("distance travelled (m)")
    ax.set_title("Distance travelled")
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: [m.upper() for m in methods].index(labels[i]))
    ax.legend([handles[i] for i in order], [labels[i] for i in order])
    ax2.set_xlabel("mission time (s)")
    ax2.set_ylabel("distance to nearest target (m)")
    ax2.set_title("Straight-line distance to the nearest target")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write_outputs(runs: Sequence[StudyRun], out: Path, target: str) -> dict[str, Any]:
    """Write runs.jsonl, summary.json/md and the two PNG plots into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "runs.jsonl").open("w") as f:
        for r in runs:
            f.write(json.dumps(r.to_dict()) + "\n")
    summary = summarize(runs)
    summary["target"] = target
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    (out / "summary.md").write_text(summary_markdown(summary, target))
    plot_spl_box(runs, out / "spl_boxplot.png")
    plot_distance_over_time(runs, out / "distance_over_time.png")
    return summary
