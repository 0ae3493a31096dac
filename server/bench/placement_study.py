"""Appendix B of the paper: the target in unexpected places (`seek bench placement`).

One coffee mug is placed in each of 18 rooms of the demo office in turn (every room but the
corridors; the site's own mugs are removed), and the robot looks for it from three start
rooms with SEEK and with Room Coverage on the room-level episode simulator. For each
placement we report the SPL (mean and std over starts and seeds) against the RSN's prior
P(y_G) of that room: the paper's Fig. 9 (left). For the least expected placement, SEEK's
global action sequence and the belief after every step are written out: the paper's
Fig. 10 (rooms are numbered 1..n in site order, "(S)" marks a search).

The mug sits at a fixed spot of each room: the free-area point nearest 30 % of the way from
the room's centroid to its first corner, on a desk-height z of 0.75 m, so every placement is
reachable and none sits on the anchor node itself.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mission.belief import PriorFn, prior_belief
from mission.episode import EpisodeResult, EpisodeWorld, run_episode
from mission.perception import make_perception
from mission.planners import PlannerContext, PlanningProblem, make_planner
from mission.site import Site, SiteObject, site_from_dict

TARGET = "coffee mug"
DEFAULT_STARTS = ("r-reception", "r-open-office", "r-lab")


@dataclass(frozen=True)
class PlacementParams:
    """What to run: rooms excluded from placement, start rooms, methods and seeds."""

    target: str = TARGET
    starts: tuple[str, ...] = DEFAULT_STARTS
    methods: tuple[str, ...] = ("seek", "room_coverage")
    seeds: int = 2
    perception: str = "geometric"
    exclude_label_words: tuple[str, ...] = ("corridor",)


@dataclass
class PlacementRow:
    room: str
    number: int
    label: str
    p_prior: float
    spl: dict[str, list[float]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "room": self.room,
            "number": self.number,
            "label": self.label,
            "p_prior": self.p_prior,
            "spl": {
                m: {"mean": statistics.mean(v), "std": statistics.pstdev(v), "n": len(v)}
                for m, v in self.spl.items()
            },
        }


def mug_spot(site: Site, room_id: str) -> tuple[float, float, float]:
    """A fixed, reachable spot in the room for the placed object (see module docstring)."""
    from shapely.geometry import Point

    room = site.room(room_id)
    fp = room.footprint()
    c = fp.centroid
    corner = fp.exterior.coords[0]
    x = c.x + 0.3 * (corner[0] - c.x)
    y = c.y + 0.3 * (corner[1] - c.y)
    inner = fp.buffer(-0.3)
    if inner.is_empty:
        inner = fp
    if not inner.contains(Point(x, y)):
        from shapely.ops import nearest_points

        p = nearest_points(inner, Point(x, y))[0]
        x, y = p.x, p.y
    z = site.floor_of(room).elevation + 0.75
    return (float(x), float(y), float(z))


def with_single_object(site: Site, target: str, room_id: str) -> Site:
    """The site with every instance of `target` removed and one placed in `room_id`."""
    d = site.to_dict()
    want = target.lower()
    d["objects"] = [o for o in d.get("objects", []) if o["label"].lower() != want]
    d["objects"].append(
        SiteObject(
            id="placed-1",
            label=target,
            room=room_id,
            position=mug_spot(site, room_id),
            size=(0.1, 0.1, 0.12),
        ).model_dump(mode="json")
    )
    return site_from_dict(d)


def placement_rooms(site: Site, p: PlacementParams) -> list[str]:
    return [
        r.id for r in site.rooms if not any(w in r.label.lower() for w in p.exclude_label_words)
    ]


def run_placement_study(
    site: Site,
    prior_fn: PriorFn,
    p: PlacementParams = PlacementParams(),
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run every placement x start x seed x method; returns rows and the Fig. 10 trace."""
    rooms = placement_rooms(site, p)
    numbers = {r.id: i + 1 for i, r in enumerate(site.rooms)}
    base_world = EpisodeWorld(site)
    problem = PlanningProblem.from_graph(base_world.graph, p.target)
    prior = prior_belief(p.target, problem.rooms, problem.labels, prior_fn)
    perception = make_perception(p.perception)
    rows: list[PlacementRow] = []
    total = len(rooms) * len(p.starts) * p.seeds * len(p.methods)
    done = 0
    traces: dict[str, EpisodeResult] = {}
    for room in rooms:
        placed = with_single_object(site, p.target, room)
        world = EpisodeWorld(placed, base_world.graph)
        row = PlacementRow(room, numbers[room], site.room(room).label, prior.prob(room))
        for method in p.methods:
            row.spl[method] = []
            for start in p.starts:
                for seed in range(p.seeds):
                    ctx = PlannerContext(
                        seed=seed,
                        oracle_goal=world.oracle_goal(p.target, start),
                        arrival="reveal" if p.perception == "reveal-on-entry" else "search",
                    )
                    res = run_episode(
                        world,
                        start,
                        p.target,
                        make_planner(method, ctx),
                        prior_fn,
                        perception,
                        seed=seed,
                        keep_trace=method == "seek" and start == p.starts[0] and seed == 0,
                    )
                    row.spl[method].append(res.spl)
                    if res.steps:
                        traces[room] = res
                    done += 1
                    if progress:
                        progress(done, total)
        rows.append(row)
    least = min(rows, key=lambda r: r.p_prior)
    trace = traces.get(least.room)
    sequence = []
    beliefs = []
    if trace is not None:
        for step in trace.steps:
            a = step.action
            n = numbers[str(a["room"])]
            sequence.append(f"{n}(S)" if a["kind"] == "search" else str(n))
            beliefs.append(step.belief)
    return {
        "target": p.target,
        "starts": list(p.starts),
        "methods": list(p.methods),
        "perception": p.perception,
        "seeds": p.seeds,
        "rows": [r.to_dict() for r in sorted(rows, key=lambda r: -r.p_prior)],
        "least_expected": {
            "room": least.room,
            "number": least.number,
            "label": least.label,
            "p_prior": least.p_prior,
            "start": p.starts[0],
            "sequence": sequence,
            "steps": len(sequence),
            "beliefs": beliefs,
            "spl": trace.spl if trace else None,
        },
        "room_numbers": numbers,
        "prior": prior.as_dict(),
    }


def markdown(report: dict[str, Any]) -> str:
    methods = report["methods"]
    head = "| # | room | P(y_G) prior | " + " | ".join(f"SPL {m}" for m in methods) + " |"
    lines = [
        f"Target: {report['target']}, one instance per placement; starts "
        f"{', '.join(report['starts'])}; {report['seeds']} seeds; perception "
        f"{report['perception']}.",
        "",
        head,
        "|---|---|---|" + "---|" * len(methods),
    ]
    for r in report["rows"]:
        cells = [f"{r['spl'][m]['mean']:.2f} ({r['spl'][m]['std']:.2f})" for m in methods]
        lines.append(
            f"| {r['number']} | {r['label']} | {r['p_prior']:.2f} | " + " | ".join(cells) + " |"
        )
    le = report["least_expected"]
    lines += [
        "",
        f"Least expected placement: room {le['number']} ({le['label']}, prior "
        f"{le['p_prior']:.2f}); SEEK from {le['start']} takes {le['steps']} global steps "
        f"(SPL {le['spl']:.2f}):"
        if le["spl"] is not None
        else "Least expected placement: -",
        "",
        " -> ".join(le["sequence"]),
        "",
    ]
    return "\n".join(lines)


def _split(rows: Sequence[dict[str, Any]], low: float) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for name, sel in (
        (f"p < {low:.1f}", [r for r in rows if r["p_prior"] < low]),
        (f"p >= {low:.1f}", [r for r in rows if r["p_prior"] >= low]),
    ):
        for m in rows[0]["spl"] if rows else []:
            vals = [r["spl"][m]["mean"] for r in sel]
            out.setdefault(name, {})[m] = statistics.mean(vals) if vals else math.nan
    return out


def write_outputs(report: dict[str, Any], out: Path) -> list[Path]:
    """placement.json, placement.md, fig9_placement_spl.png, fig10_least_expected.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    report = {**report, "by_prior": _split(report["rows"], 0.5)}
    paths = [
        out / "placement.json",
        out / "placement.md",
        out / "fig9_placement_spl.png",
        out / "fig10_least_expected.png",
    ]
    paths[0].write_text(json.dumps(report, indent=2))
    paths[1].write_text(markdown(report))
    rows = sorted(report["rows"], key=lambda r: r["p_prior"])
    xs = np.array([r["p_prior"] for r in rows])
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for m in report["methods"]:
        mu = np.array([r["spl"][m]["mean"] for r in rows])
        sd = np.array([r["spl"][m]["std"] for r in rows])
        ax.plot(xs, mu, marker="o", label=m)
        ax.fill_between(xs, np.clip(mu - sd, 0, 1), np.clip(mu + sd, 0, 1), alpha=0.2)
    ax.set_xlabel("RSN prior P(coffee mug in room) of the placement room")
    ax.set_ylabel("SPL")
    ax.set_ylim(0, 1.05)
    ax.set_title("Appendix B: one mug per placement (Fig. 9)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(paths[2], dpi=120)
    plt.close(fig)

    le = report["least_expected"]
    numbers = report["room_numbers"]
    rooms_by_number = sorted(numbers, key=lambda r: numbers[r])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    if le["beliefs"]:
        mat = np.array(
            [[report["prior"][r] for r in rooms_by_number]]
            + [[b[r] for r in rooms_by_number] for b in le["beliefs"]]
        ).T
        im = ax.imshow(mat, aspect="auto", cmap="viridis", vmin=0, vmax=1, origin="lower")
        fig.colorbar(im, ax=ax, label="P(y_G in room)")
        ax.set_xticks(range(len(le["sequence"]) + 1))
        ax.set_xticklabels(["prior", *le["sequence"]], rotation=60, fontsize=7)
        ax.set_yticks(range(len(rooms_by_number)))
        ax.set_yticklabels([str(numbers[r]) for r in rooms_by_number], fontsize=7)
        ax.plot([0], [numbers[le["room"]] - 1], marker="*", color="red", markersize=14)
        ax.set_xlabel("global action at each planning step (room number, (S) = search)")
        ax.set_ylabel("room number")
    ax.set_title(f"Fig. 10: belief over the steps, mug in room {le['number']} ({le['label']})")
    fig.tight_layout()
    fig.savefig(paths[3], dpi=120)
    plt.close(fig)
    return paths
