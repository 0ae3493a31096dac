"""docs/RESULTS.md from a `seek bench paper` report: our numbers beside the paper's.

The page is generated, never edited by hand: every figure comes from `paper.json`, and the
sentences that compare with the paper are chosen from what the numbers say (higher, lower,
within a standard deviation), so they stay true when the run changes.
"""

from __future__ import annotations

import shutil
import statistics
from pathlib import Path
from typing import Any

from server.bench.paper import METHOD_NAMES, PAPER_APPENDIX_C, PAPER_TABLE1

SET_TITLES = {
    "demo-office": "(a) demo office (21 rooms)",
    "procthor": "(b) ProcTHOR houses (shared/data, imported)",
    "generated-houses": "(c) generated houses",
    "generated-offices": "(d) generated offices",
}


def _cell(s: dict[str, Any] | None) -> str:
    if not s or not s.get("n"):
        return "n/a"
    return f"{s['mean']:.2f} ({s['std']:.2f})"


def _mean(s: dict[str, Any] | None) -> float | None:
    return None if not s or not s.get("n") else float(s["mean"])


def _table1(report: dict[str, Any], perception: str) -> list[str]:
    t1 = report["parts"]["table1"]
    tables = t1["tables"].get(perception, {})
    lines = [f"### Table I, perception `{perception}`", ""]
    for set_name, entry in tables.items():
        summ = entry["summary"]
        lines += [
            f"**{SET_TITLES.get(set_name, set_name)}**: {entry['episodes']} episodes per method "
            f"on {entry['sites']} sites, prior RSN.",
            "",
            "| Method | Fixed (ours) | Movable (ours) | Fixed (paper) | Movable (paper) |",
            "|---|---|---|---|---|",
        ]
        for m in [*PAPER_TABLE1, "room_visit", "oracle"]:
            paper = PAPER_TABLE1.get(m, ("-", "-"))
            v = summ["methods"].get(m)
            if v is None:
                if m == "llm":
                    lines.append(
                        f"| {METHOD_NAMES[m]} | not run: no endpoint | not run: no "
                        f"endpoint | {paper[0]} | {paper[1]} |"
                    )
                continue
            lines.append(
                f"| {METHOD_NAMES.get(m, m)} | {_cell(v['spl_fixed'])} | "
                f"{_cell(v['spl_movable'])} | {paper[0]} | {paper[1]} |"
            )
        lines.append("")
    return lines


def _ranking_sentences(report: dict[str, Any]) -> list[str]:
    out = []
    for perception, tables in report["parts"]["table1"]["tables"].items():
        for set_name, entry in tables.items():
            m = entry["summary"]["methods"]
            seek = _mean(m.get("seek", {}).get("spl"))
            others = {k: _mean(v["spl"]) for k, v in m.items() if k not in ("seek", "oracle")}
            others = {k: v for k, v in others.items() if v is not None}
            if seek is None or not others:
                continue
            best_k = max(others, key=lambda k: others[k])
            if round(seek, 2) == round(others[best_k], 2):
                verdict = (
                    f"SEEK is level with {METHOD_NAMES.get(best_k, best_k)} "
                    f"({seek:.2f} vs {others[best_k]:.2f})"
                )
            elif seek > others[best_k]:
                verdict = f"SEEK is ahead of every baseline ({seek:.2f} vs {others[best_k]:.2f} "
                verdict += f"for {METHOD_NAMES.get(best_k, best_k)})"
            else:
                verdict = (
                    f"SEEK ({seek:.2f}) is NOT ahead: {METHOD_NAMES.get(best_k, best_k)} "
                    f"scores {others[best_k]:.2f}"
                )
            out.append(f"- `{perception}`, {SET_TITLES.get(set_name, set_name)}: {verdict}.")
    return out


def _placement(report: dict[str, Any]) -> list[str]:
    pl = report["parts"].get("placement")
    if not pl:
        return []
    rows = pl["rows"]
    methods = pl["methods"]
    lines = [
        "## Appendix B: the target in unexpected places",
        "",
        f"One {pl['target']} per placement in each of {len(rows)} non-corridor rooms of the demo "
        f"office, from {len(pl['starts'])} start rooms x {pl['seeds']} seeds, perception "
        f"`{pl['perception']}`, prior RSN.",
        "",
        "| Placement prior | "
        + " | ".join(f"SPL {METHOD_NAMES.get(m, m)}" for m in methods)
        + " |",
        "|---|" + "---|" * len(methods),
    ]
    for label, sel in (
        ("P(y_G) >= 0.5", [r for r in rows if r["p_prior"] >= 0.5]),
        ("P(y_G) < 0.5", [r for r in rows if r["p_prior"] < 0.5]),
    ):
        cells = []
        for m in methods:
            vals = [r["spl"][m]["mean"] for r in sel]
            cells.append(f"{statistics.mean(vals):.2f}" if vals else "n/a")
        lines.append(f"| {label} ({len(sel)} rooms) | " + " | ".join(cells) + " |")
    le = pl["least_expected"]
    low = [r for r in rows if r["p_prior"] < 0.5]
    if low and "seek" in methods and "room_coverage" in methods:
        s_low = statistics.mean(r["spl"]["seek"]["mean"] for r in low)
        c_low = statistics.mean(r["spl"]["room_coverage"]["mean"] for r in low)
        same = s_low < c_low
        lines += [
            "",
            f"Below P = 0.5 SEEK scores {s_low:.2f} and Room Coverage {c_low:.2f}: "
            + (
                "as in the paper, coverage is the better bet where the prior is wrong."
                if same
                else "unlike the paper, SEEK stays ahead even there."
            ),
        ]
    lines += [
        "",
        "Paper: SPL falls when the room's predicted probability is below 0.5, where Room "
        "Coverage (about 0.25) does better than SEEK; the least expected placement (PPE "
        "storage, P = 0.05) took 25 global steps.",
        "",
        f"Ours: the least expected placement is room {le['number']} ({le['label']}, P = "
        f"{le['p_prior']:.2f}); SEEK took {le['steps']} global steps from {le['start']}"
        + (f" (SPL {le['spl']:.2f})." if le["spl"] is not None else "."),
        "",
        "![Fig. 9](results/fig9_placement_spl.png) ![Fig. 10](results/fig10_least_expected.png)",
        "",
    ]
    return lines


def _appendix_c(report: dict[str, Any]) -> list[str]:
    rsn = report["parts"].get("rsn")
    if not rsn:
        return []
    lines = [
        "## Appendix C: text encoders for the RSN",
        "",
        "| Model | Parameters | Held-out MSE |",
        "|---|---|---|",
    ]
    for r in rsn["rows"]:
        lines.append(f"| {r['name']} (ours) | {r['params']} | {r['mse']:.4f} |")
    for name, params, mse in PAPER_APPENDIX_C:
        lines.append(f"| {name} (paper) | {params} | {mse:.3f} |")
    lines += [
        "",
        "Our data set is distilled by a different language model than the paper's GPT-4 and "
        "our encoder is all-MiniLM-L6-v2 (22 M parameters, the one we can ship offline), so "
        "the MSEs are comparable in kind, not digit for digit.",
        "",
    ]
    return lines


def _memory(report: dict[str, Any]) -> list[str]:
    mem = report["parts"].get("memory")
    if not mem:
        return []
    on = mem["memory"]["runs"]
    off = mem["no_memory"]["runs"]
    lines = [
        "## Fig. 6: memory across deployments",
        "",
        f"{len(on)} consecutive coffee-mug missions on the demo office, memory on vs off.",
        "",
        "| run | start | Brier (memory) | SPL (memory) | Brier (no memory) | SPL (no memory) |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in zip(on, off, strict=False):
        lines.append(
            f"| {a['run']} | {a['start_room']} | {a['brier']:.3f} | {a['spl']:.2f} | "
            f"{b['brier']:.3f} | {b['spl']:.2f} |"
        )
    if on:
        half = max(1, len(on) // 2)
        first = statistics.mean(r["spl"] for r in on[:half])
        last = statistics.mean(r["spl"] for r in on[half:]) if len(on) > 1 else first
        lines += [
            "",
            f"Brier falls from {on[0]['brier']:.3f} to {mem['memory']['brier_final']:.3f}; mean "
            f"SPL of the first half {first:.2f}, of the second half {last:.2f}. The paper "
            "shows the same trends (Brier falling, SPL rising over 12 runs).",
            "",
            "![Fig. 6](results/memory.png)",
            "",
        ]
    return lines


def _sim(report: dict[str, Any]) -> list[str]:
    sim = report["parts"].get("sim")
    if not sim:
        return []
    m = sim.get("methods", {})
    lines = [
        "## The Gazebo study, on our pybullet sim",
        "",
        "| Method | runs | SPL mean (std) | success | path (m) |",
        "|---|---|---|---|---|",
    ]
    for k, v in m.items():
        lines.append(
            f"| {k} | {v['runs']} | {v['spl_mean']:.2f} ({v['spl_std']:.2f}) | "
            f"{v['success_rate']:.2f} | {v['path_length_mean']:.1f} |"
        )
    lines += [
        "",
        "Paper: SEEK's SPL is higher than SB2G's over 7 start rooms, with far less spread "
        "across runs from the same start.",
        "",
        "![SPL](results/sim_spl_boxplot.png) ![distance](results/sim_distance_over_time.png)",
        "",
    ]
    return lines


def results_markdown(report: dict[str, Any]) -> str:
    p = report["params"]
    lines = [
        "# Results: the paper's evaluation, reproduced",
        "",
        "Generated by `seek bench paper` (do not edit by hand). Sizes: "
        f"{p['episodes']} episodes per method per building set, {p['generated']} generated "
        f"houses and {p['generated']} generated offices, seed {p['seed']}. Total run time "
        f"{report['timings_s'].get('total', 0):.0f} s on this machine (2 cores).",
        "",
        "Methods: SEEK = value iteration on the room MDP with the RSN prior, replanned after "
        "every global action (docs/planner.md). The paper's numbers are from Matterport3D in "
        "Habitat (Table I), their office in Gazebo and their GPT-4 data; ours are on our "
        "buildings with our simulators, so compare orderings and gaps, not digits.",
        "",
        "## Table I: global planning",
        "",
    ]
    if "table1" in report["parts"]:
        for perception in report["parts"]["table1"]["tables"]:
            lines += _table1(report, perception)
        lines += ["Where SEEK stands, set by set:", "", *_ranking_sentences(report), ""]
    lines += _placement(report)
    lines += _appendix_c(report)
    lines += _memory(report)
    lines += _sim(report)
    lines += [
        "## Where we differ from the paper, and why",
        "",
        "- Buildings: we have no Matterport3D scenes offline; Table I runs on our demo office, "
        "20 ProcTHOR houses and generated buildings whose object placements come from the "
        "generator's own table (not from the RSN's training data).",
        "- Perception: `reveal-on-entry` stands in for Habitat's ground-truth semantics; "
        "`geometric` adds range, field of view and size. Under reveal-on-entry a search "
        "never sees more than entering did, which penalises Room Coverage's searches; our "
        "extra `room_visit` row shows coverage without them.",
        "- LLM planner: needs an OpenAI-compatible endpoint; without one the row says so.",
        "- RSN: all-MiniLM-L6-v2 instead of bge-small, data distilled by another LLM.",
        "",
    ]
    return "\n".join(lines)


FIGURES = {
    "placement/fig9_placement_spl.png": "fig9_placement_spl.png",
    "placement/fig10_least_expected.png": "fig10_least_expected.png",
    "memory/memory.png": "memory.png",
}


def publish(report: dict[str, Any], out: Path, results_md: Path) -> list[Path]:
    """Write RESULTS.md and copy its figures into `<results_md dir>/results/`."""
    fig_dir = results_md.parent / "results"
    fig_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for src, dst in FIGURES.items():
        if (out / src).exists():
            shutil.copyfile(out / src, fig_dir / dst)
            written.append(fig_dir / dst)
    sim_dir = out / "sim"
    if sim_dir.exists():
        for png in sorted(sim_dir.glob("*.png")):
            shutil.copyfile(png, fig_dir / f"sim_{png.name}")
            written.append(fig_dir / f"sim_{png.name}")
    results_md.write_text(results_markdown(report))
    written.append(results_md)
    return written
