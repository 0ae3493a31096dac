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
    "dev": "development buildings (generated, dev seed)",
}


BASELINES = ("room_coverage", "random", "semantic_utility", "llm")
"""The paper's baselines (section VI-A): what "SEEK leads" is measured against."""


def _name(m: str) -> str:
    return METHOD_NAMES.get(m, m)


def _ci(c: dict[str, Any] | None) -> str:
    if not c or not c.get("n"):
        return "n/a"
    return f"{c['mean']:.2f} [{c['lo']:.2f}, {c['hi']:.2f}]"


def _diff(c: dict[str, Any]) -> str:
    return f"{c['mean']:+.3f} [{c['lo']:+.3f}, {c['hi']:+.3f}]"


def _table1(report: dict[str, Any], perception: str, part: str = "table1") -> list[str]:
    t1 = report["parts"][part]
    tables = t1["tables"].get(perception, {})
    seeds = ", ".join(str(x) for x in t1.get("seeds", []))
    lines = [f"### Perception `{perception}`", ""]
    for set_name, entry in tables.items():
        cells = entry["methods"]
        with_paper = part == "table1"
        head = "| Method | Fixed | Movable | All | Success |"
        rule = "|---|---|---|---|---|"
        if with_paper:
            head += " Fixed (paper) | Movable (paper) |"
            rule += "---|---|"
        lines += [
            f"**{SET_TITLES.get(set_name, set_name)}**: {entry['episodes']} episodes per method "
            f"over seeds {seeds} ({entry['sites']} building runs), prior RSN. SPL mean "
            "[95 % bootstrap interval].",
            "",
            head,
            rule,
        ]
        extra = ["llm"] if with_paper and "llm" not in t1["methods"] else []
        for m in [*t1["methods"], *extra]:
            paper = PAPER_TABLE1.get(m, ("-", "-"))
            tail = f" {paper[0]} | {paper[1]} |" if with_paper else ""
            v = cells.get(m)
            if v is None:
                if m == "llm" and with_paper:
                    lines.append(
                        f"| {_name(m)} | not run: no endpoint | not run: no endpoint | - | - |"
                        + tail
                    )
                continue
            lines.append(
                f"| {_name(m)} | {_ci(v['spl_fixed'])} | {_ci(v['spl_movable'])} | "
                f"{_ci(v['spl'])} | {v['successes']}/{v['runs']} |" + tail
            )
        lines += ["", *_paired_table(entry), ""]
    return lines


def _paired_table(entry: dict[str, Any]) -> list[str]:
    pairs = entry.get("paired", {})
    if not pairs:
        return []
    lines = [
        "| Paired difference (same episodes) | SPL difference [95 %] | wins / losses / ties | "
        "verdict |",
        "|---|---|---|---|",
    ]
    for a, row in pairs.items():
        for b, pr in row.items():
            lines.append(
                f"| {_name(a)} - {_name(b)} | {_diff(pr['diff'])} | "
                f"{pr['wins']} / {pr['losses']} / {pr['ties']} | {_verdict_word(pr)} |"
            )
    return lines


def _verdict_word(pr: dict[str, Any]) -> str:
    return {"ahead": "ahead", "behind": "**behind**", "level": "level (interval spans 0)"}[
        pr["verdict"]
    ]


def set_verdicts(report: dict[str, Any], a: str = "seek") -> list[dict[str, Any]]:
    """Per (perception, set): does `a` lead every paper baseline, and who ties or beats it."""
    out = []
    for perception, tables in report["parts"]["table1"]["tables"].items():
        for set_name, entry in tables.items():
            row = entry.get("paired", {}).get(a, {})
            vs = {b: pr for b, pr in row.items() if b in BASELINES}
            if not vs:
                continue
            out.append(
                {
                    "perception": perception,
                    "set": set_name,
                    "leads": all(pr["verdict"] == "ahead" for pr in vs.values()),
                    "level": [b for b, pr in vs.items() if pr["verdict"] == "level"],
                    "behind": [b for b, pr in vs.items() if pr["verdict"] == "behind"],
                    "pairs": vs,
                }
            )
    return out


def summary_sentences(report: dict[str, Any]) -> list[str]:
    """The headline claims, each computed from the paired intervals (never typed in)."""
    if "table1" not in report["parts"]:
        return []
    lines = []
    for a in ("seek", "seek_paper"):
        vs = set_verdicts(report, a)
        if not vs:
            continue
        lead = [v for v in vs if v["leads"]]
        sentence = (
            f"{_name(a)} leads every paper baseline (paired 95 % interval above zero) on "
            f"{len(lead)} of {len(vs)} set x perception cells"
        )
        rest = [v for v in vs if not v["leads"]]
        if rest:
            parts = []
            for v in rest:
                who = []
                for b in v["behind"]:
                    who.append(f"{_name(b)} beats it ({_diff(v['pairs'][b]['diff'])})")
                for b in v["level"]:
                    who.append(f"{_name(b)} is level ({_diff(v['pairs'][b]['diff'])})")
                parts.append(
                    f"{SET_TITLES.get(v['set'], v['set'])}, `{v['perception']}`: " + "; ".join(who)
                )
            sentence += ". Where it does not: " + ". ".join(parts)
        lines.append(f"- {sentence}.")
    # ours against the paper's MDP
    both = []
    for perception, tables in report["parts"]["table1"]["tables"].items():
        for set_name, entry in tables.items():
            pr = entry.get("paired", {}).get("seek", {}).get("seek_paper")
            if pr:
                both.append((perception, set_name, pr))
    if both:
        counts = {k: sum(1 for *_, pr in both if pr["verdict"] == k) for k in ("ahead", "level")}
        behind = [(pc, sn, pr) for pc, sn, pr in both if pr["verdict"] == "behind"]
        sentence = (
            f"{_name('seek')} against {_name('seek_paper')}: ahead on {counts['ahead']}, level "
            f"on {counts['level']}, behind on {len(behind)} of {len(both)} cells"
        )
        if behind:
            sentence += (
                " (behind: "
                + "; ".join(
                    f"{SET_TITLES.get(sn, sn)}, `{pc}`, {_diff(pr['diff'])}"
                    for pc, sn, pr in behind
                )
                + ")"
            )
        lines.append(f"- {sentence}.")
    return lines


BS_AGAINST = ("seek_paper", "seek", "room_coverage")


def belief_search_verdicts(report: dict[str, Any]) -> dict[str, dict[str, list[Any]]]:
    """`seek_bs` against each rival: the cells (prior, perception, set) it is ahead, level,
    behind on."""
    part = report["parts"].get("belief_search") or {}
    out: dict[str, dict[str, list[Any]]] = {}
    for prior, tables in part.get("priors", {}).items():
        for perception, sets in tables.items():
            for set_name, entry in sets.items():
                for b, pr in entry.get("paired", {}).get("seek_bs", {}).items():
                    cells = out.setdefault(b, {"ahead": [], "level": [], "behind": []})
                    cells[pr["verdict"]].append((prior, perception, set_name, pr))
    return out


def belief_search_sentences(report: dict[str, Any]) -> list[str]:
    """What the paired table says, and whether seek_bs meets the bar to become the default
    (at least level on every cell against seek and seek_paper, ahead on most)."""
    verdicts = belief_search_verdicts(report)
    if not verdicts:
        return []
    lines = []
    for b in BS_AGAINST:
        v = verdicts.get(b)
        if not v:
            continue
        n = sum(len(x) for x in v.values())
        sentence = (
            f"{_name('seek_bs')} against {_name(b)}: ahead on {len(v['ahead'])}, level on "
            f"{len(v['level'])}, behind on {len(v['behind'])} of {n} cells"
        )
        if v["behind"]:
            sentence += "; it loses on " + "; ".join(
                f"{SET_TITLES.get(sn, sn)}, `{pc}`, prior {pr_}, {_diff(pr['diff'])}"
                for pr_, pc, sn, pr in v["behind"]
            )
        lines.append(f"- {sentence}.")
    rivals = [verdicts[b] for b in ("seek", "seek_paper") if b in verdicts]
    if rivals:
        never_behind = all(not v["behind"] for v in rivals)
        most_ahead = all(len(v["ahead"]) > sum(len(x) for x in v.values()) / 2 for v in rivals)
        met = never_behind and most_ahead
        lines.append(
            "- Default rule (at least level on every cell against both SEEK rows and ahead on "
            f"most): {'met' if met else 'not met'}; `seek` "
            + ("can become seek_bs." if met else "stays the default, seek_bs a named method.")
        )
    return lines


def _belief_search(report: dict[str, Any]) -> list[str]:
    part = report["parts"].get("belief_search")
    if not part or not part.get("priors"):
        return []
    seeds = ", ".join(str(x) for x in part.get("seeds", []))
    lines = [
        "## Belief search (`seek_bs`) against the SEEK rows and Room Coverage",
        "",
        "`seek_bs` plans the whole remaining search over the belief (docs/planner.md). Its "
        "parameters were chosen on the development buildings only. Every cell: the same "
        f"episodes for every method, {part.get('episodes', '?')} per set and evaluation seed "
        f"(seeds {seeds}); SPL of `seek_bs` with its 95 % "
        "bootstrap interval, then the paired difference `seek_bs` - rival [95 %] and its "
        "verdict (ahead / behind only when the interval excludes zero).",
        "",
        *belief_search_sentences(report),
        "",
    ]
    for prior, tables in part["priors"].items():
        lines += [
            f"### Prior `{prior}`",
            "",
            "| Set | Perception | episodes | "
            + _name("seek_bs")
            + " SPL | "
            + " | ".join(f"- {_name(b)}" for b in BS_AGAINST)
            + " |",
            "|---|---|---|---|" + "---|" * len(BS_AGAINST),
        ]
        for perception, sets in tables.items():
            for set_name, entry in sets.items():
                mine = entry["methods"].get("seek_bs")
                pairs = entry.get("paired", {}).get("seek_bs", {})
                cells = []
                for b in BS_AGAINST:
                    pr = pairs.get(b)
                    cells.append(
                        f"{_diff(pr['diff'])} {_verdict_word(pr)}" if pr is not None else "n/a"
                    )
                lines.append(
                    f"| {SET_TITLES.get(set_name, set_name)} | `{perception}` | "
                    f"{entry['episodes']} | {_ci(mine['spl'] if mine else None)} | "
                    + " | ".join(cells)
                    + " |"
                )
        lines.append("")
    return lines


def _dev(report: dict[str, Any]) -> list[str]:
    if "dev" not in report["parts"]:
        return []
    dev = report["parts"]["dev"]
    lines = [
        "## Development set (where choices were made)",
        "",
        "The planners' parameters and the choice of the default planner were made on these "
        "generated development buildings only (seeds disjoint from every evaluation seed; "
        "`seek bench run --sites dev`). Every evaluation number below is reported, not tuned.",
        "",
    ]
    for perception in dev["tables"]:
        lines += _table1(report, perception, part="dev")
    return lines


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
        b0, b1 = on[0]["brier"], mem["memory"]["brier_final"]
        brier = "falls" if b1 < b0 else ("stays" if b1 == b0 else "rises")
        spl_trend = "rises" if last > first else ("stays level" if last == first else "falls")
        agree = brier == "falls" and spl_trend == "rises"
        lines += [
            "",
            f"Brier {brier} from {b0:.3f} to {b1:.3f}; mean SPL {spl_trend} from the first "
            f"half ({first:.2f}) to the second half ({last:.2f}). The paper reports Brier "
            "falling and SPL rising over 12 runs: "
            + ("ours shows both trends." if agree else "ours does not show both trends."),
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
    lines += ["", *_sim_sentence(m), ""]
    lines += [
        "![SPL](results/sim_spl_boxplot.png) ![distance](results/sim_distance_over_time.png)",
        "",
    ]
    return lines


def _sim_sentence(m: dict[str, Any]) -> list[str]:
    seek, other = m.get("seek"), m.get("sb2g")
    if not seek or not other:
        return []
    higher = seek["spl_mean"] > other["spl_mean"]
    tighter = seek["spl_std"] < other["spl_std"]
    return [
        "Paper: SEEK's SPL is higher than SB2G's over 7 start rooms, with far less spread "
        f"across runs from the same start. Ours: SEEK's SPL is "
        f"{'higher' if higher else 'not higher'} ({seek['spl_mean']:.2f} vs "
        f"{other['spl_mean']:.2f}) and its spread {'smaller' if tighter else 'not smaller'} "
        f"(std {seek['spl_std']:.2f} vs {other['spl_std']:.2f})."
    ]


def _provenance(report: dict[str, Any]) -> str:
    pv = report.get("provenance")
    if not pv:
        return ""
    commit = pv.get("commit") or "unknown"
    if pv.get("dirty"):
        commit += " with uncommitted changes"
    return (
        f" Measured at commit {commit} with RSN checkpoint {pv.get('rsn_checkpoint')} "
        f"(sha256 {pv.get('rsn_sha256')}), load average {pv.get('load_average_1m')} at start."
    )


def results_markdown(report: dict[str, Any]) -> str:
    p = report["params"]
    seeds = ", ".join(str(x) for x in p.get("seeds", [p["seed"]]))
    lines = [
        "# Results: the paper's evaluation, reproduced",
        "",
        "Generated by `seek bench paper` (do not edit by hand). Sizes: "
        f"{p['episodes']} episodes per method per building set and seed, evaluation seeds "
        f"{seeds}, {p['generated']} generated houses and {p['generated']} generated offices "
        f"per seed. Total run time {report['timings_s'].get('total', 0):.0f} s on this "
        "machine (2 cores)." + _provenance(report),
        "",
        "Methods (docs/planner.md): `SEEK (ours, default)` is value iteration on the room MDP "
        "with two deviations from the paper (a failed search hands over to a greedy base "
        "policy's expected cost; each room's entry look counts once), replanned after every "
        "global action. `SEEK (paper's MDP)` is the paper's MDP exactly: value iteration to "
        "convergence on its stationary search model, receding horizon. The baselines choose "
        "rooms only, as in the paper (section VI-A); on arrival every method does what the "
        "perception model gives: a reveal under `reveal-on-entry`, SEEK's search tour under "
        "`geometric`. All methods use the RSN prior and run on the same episodes. The "
        "paper's numbers are from Matterport3D in Habitat (Table I), their office in Gazebo "
        "and their GPT-4 data; ours are on our buildings with our simulators, so compare "
        "orderings and gaps, not digits.",
        "",
    ]
    head = summary_sentences(report)
    if head:
        lines += ["## Summary", "", *head, ""]
    lines += _dev(report)
    if "table1" in report["parts"]:
        lines += ["## Table I: global planning (evaluation sets)", ""]
        for perception in report["parts"]["table1"]["tables"]:
            lines += _table1(report, perception)
    lines += _belief_search(report)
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
        "never sees more than entering did, so no method tours a room there unless it "
        "chooses to (SEEK's Search); the baselines move from room to room.",
        "- Semantic Utility: the paper used BERT embeddings; we use the project's encoder "
        "(all-MiniLM-L6-v2), the one we can ship offline.",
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


README_BEGIN = "<!-- results:begin -->"
README_END = "<!-- results:end -->"


def readme_block(report: dict[str, Any]) -> str:
    """The README's results summary: the generated headline sentences and a link."""
    p = report["params"]
    seeds = ", ".join(str(x) for x in p.get("seeds", [p["seed"]]))
    lines = [
        README_BEGIN,
        "<!-- generated by `seek bench paper --readme README.md`; do not edit by hand -->",
        "",
        f"SPL on the evaluation sets, {p['episodes']} episodes per method, set and seed "
        f"(seeds {seeds}), RSN prior, paired 95 % intervals (from docs/RESULTS.md):",
        "",
        *summary_sentences(report),
        "",
        "The full tables, the development-set runs the choices were made on, and the paper's "
        "numbers beside ours are in [docs/RESULTS.md](docs/RESULTS.md). The whole run "
        f"(`seek bench paper`) took {report['timings_s'].get('total', 0):.0f} s on this "
        "machine (2 cores, shared)." + _provenance(report),
        README_END,
    ]
    return "\n".join(lines)


def update_readme(report: dict[str, Any], readme: Path) -> None:
    """Replace the README's generated results block; ValueError when its markers are missing."""
    text = readme.read_text(encoding="utf-8")
    i, j = text.find(README_BEGIN), text.find(README_END)
    if i < 0 or j < i:
        raise ValueError(f"{readme} has no {README_BEGIN} ... {README_END} block to rewrite")
    new = text[:i] + readme_block(report) + text[j + len(README_END) :]
    tmp = readme.with_suffix(readme.suffix + ".tmp")
    tmp.write_text(new, encoding="utf-8")
    tmp.replace(readme)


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
