"""Markdown tables of `seek rsn bench --json` and `seek rsn eval [--appendix] --json` outputs
(docs/rsn.md).

    python -m server.bench.rsn_bench_report NAME=BENCH.json [NAME=BENCH.json ...]
    python -m server.bench.rsn_bench_report --eval NAME=EVAL.json [NAME=EVAL.json ...]
    python -m server.bench.rsn_bench_report --appendix NAME=EVAL.json   # --appendix runs

One column per run, named NAME; every cell is read from the JSON the command printed (the
docs' figures are never typed in); bench tables end with the run's 1-minute load average.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

TARGETS = {
    "load": "<= 5 s",
    "rss": "<= 500 MB",
    "new": "<= 10 ms",
    "batch": "< 10 s",
}


def rows(runs: Sequence[tuple[str, dict[str, Any]]]) -> list[str]:
    def cells(f: Any) -> str:
        return " | ".join(f(r) for _, r in runs)

    head = "| | " + " | ".join(n for n, _ in runs) + " | target |"
    out = [head, "|---" * (len(runs) + 2) + "|"]
    out.append(
        "| load: wall / CPU | "
        + cells(lambda r: f"{r['load_s']:.2f} s / {r['load_cpu_s']:.2f} s")
        + f" | {TARGETS['load']} |"
    )
    out.append(
        "| resident memory after load / after bench | "
        + cells(lambda r: f"{r['rss_mb_after_load']:.0f} / {r['rss_mb_after_bench']:.0f} MB")
        + f" | {TARGETS['rss']} |"
    )
    out.append(
        "| new object, 21 rooms, p50: wall / CPU | "
        + cells(
            lambda r: (
                f"{r['predict_ms_new_object']['p50']:.1f} / "
                f"{r['predict_cpu_ms_new_object']['p50']:.1f} ms"
            )
        )
        + f" | {TARGETS['new']} |"
    )
    out.append(
        "| same, p95: wall / CPU | "
        + cells(
            lambda r: (
                f"{r['predict_ms_new_object']['p95']:.1f} / "
                f"{r['predict_cpu_ms_new_object']['p95']:.1f} ms"
            )
        )
        + " | |"
    )
    out.append(
        "| new object and new labels (a new site), p50 wall | "
        + cells(lambda r: f"{r['predict_ms_new_object_new_site']['p50']:.1f} ms")
        + " | |"
    )
    out.append(
        "| one batch, 1,000 new objects x 40 new labels: wall / CPU | "
        + cells(
            lambda r: (
                f"{r['batch_1000x40']['seconds']:.2f} s / {r['batch_1000x40']['cpu_seconds']:.2f} s"
            )
        )
        + f" | {TARGETS['batch']} |"
    )
    out.append(
        "| 1-minute load average (2 cores) | "
        + cells(lambda r: f"{r['load_average_1min']:.1f}")
        + " | |"
    )
    return out


def eval_rows(runs: Sequence[tuple[str, dict[str, Any]]]) -> list[str]:
    """Held-out rows (the shipped model, mean, 1-NN, the validation k-NN) and the checks."""
    out = ["| held-out (frozen, new categories): MSE / Brier | " + " | ".join(n for n, _ in runs)]
    out[0] += " |"
    out.append("|---" * (len(runs) + 1) + "|")
    titles = ("shipped model", "training mean", "nearest neighbour (k=1)", "k-NN of validation")
    for i, title in enumerate(titles):
        cells = []
        for _, r in runs:
            row = r["heldout"]["rows"][i]
            what = f"{row['model']}: " if i in (0, 3) else ""
            cells.append(f"{what}{row['mse']:.5f} / {row['brier']:.5f}")
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    checks = (
        ("placement_annotations", "AI2-THOR placement annotations", "spearman"),
        ("ithor_rooms", "iTHOR 120 rooms", "spearman_share"),
        ("procthor_houses", "20 ProcTHOR houses", "spearman_share"),
    )
    out += ["", "| check (home): AUC / rank corr. / Brier | " + " | ".join(n for n, _ in runs)]
    out[-1] += " |"
    out.append("|---" * (len(runs) + 1) + "|")
    for key, title, rho in checks:
        cells = []
        for _, r in runs:
            c = r["checks"].get(key, {})
            if "auc" not in c:
                cells.append("not checked")
                continue
            brier = f" / {c['brier']:.3f}" if "brier" in c else ""
            cells.append(f"{c['auc']:.3f} / {c[rho]:.3f}{brier}")
        out.append(f"| {title} | " + " | ".join(cells) + " |")
    if any("within_object" in r["checks"].get("placement_annotations", {}) for _, r in runs):
        cells = []
        for _, r in runs:
            w = r["checks"].get("placement_annotations", {}).get("within_object")
            cells.append(
                f"{w['auc_within_object']:.3f} ({w['objects_with_both_classes']} types) / "
                f"{w['auc_normalised']:.3f}"
                if w
                else "not measured"
            )
        out.append(
            "| diagnostic, not the goal: placement annotations, within-object AUC / AUC of "
            "p / max room p | " + " | ".join(cells) + " |"
        )
    return out


def appendix_rows(runs: Sequence[tuple[str, dict[str, Any]]]) -> list[str]:
    """Appendix C per encoder (`seek rsn eval --appendix --json`): what validation chose,
    its validation MSE per candidate, and held-out MSE / Brier; one block per run."""
    out: list[str] = []
    for name, r in runs:
        if out:
            out.append("")
        out += [
            f"| {name}: encoder | params | validation MSE: mean / k-NN / shrunk k-NN / MLP "
            "| chosen on validation | held-out MSE / Brier, chosen | held-out MSE, k-NN "
            "| held-out MSE, MLP |",
            "|---|---|---|---|---|---|---|",
        ]
        for a in r["appendix_c"]:
            v = a["validation"]
            val = " / ".join(
                f"{v[k]:.5f}" if k in v else "-" for k in ("mean", "knn", "shrink", "mlp")
            )
            ch = a["heldout_chosen"]
            knn = a["heldout_knn"]
            mlp = a.get("heldout_mlp")
            mlp_cell = "not trained"
            if mlp:
                part = " (fit part of fold 1)" if "fit part" in mlp["model"] else ""
                mlp_cell = f"{mlp['mse']:.5f}{part}"
            out.append(
                f"| {a['encoder']} | {a['encoder_params'] / 1e6:.1f} M | {val} | {a['chosen']} "
                f"| {ch['mse']:.5f} / {ch['brier']:.5f} | {knn['mse']:.5f} ({knn['model']}) "
                f"| {mlp_cell} |"
            )
        mean = next(
            (h for h in r.get("heldout", {}).get("rows", []) if h["model"] == "training mean"),
            None,
        )
        if mean:
            out.append(f"| training mean | 0 | | | {mean['mse']:.5f} / {mean['brier']:.5f} | | |")
        ons = [f"{a['encoder']}: {a['chosen_on']}" for a in r["appendix_c"] if "chosen_on" in a]
        if ons:
            out += ["", "Chosen on " + "; ".join(ons) + "."]
    return out


def main(argv: Sequence[str]) -> int:
    table = rows
    if argv and argv[0] == "--eval":
        table, argv = eval_rows, argv[1:]
    elif argv and argv[0] == "--appendix":
        table, argv = appendix_rows, argv[1:]
    runs = []
    for arg in argv:
        name, sep, path = arg.partition("=")
        if not sep or not name or not path:
            print(f"expected NAME=FILE.json, got {arg!r}", file=sys.stderr)
            return 2
        try:
            runs.append((name, json.loads(Path(path).read_text(encoding="utf-8"))))
        except (OSError, ValueError) as exc:
            print(f"{path}: {exc}", file=sys.stderr)
            return 2
    if not runs:
        print(__doc__, file=sys.stderr)
        return 2
    print("\n".join(table(runs)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
