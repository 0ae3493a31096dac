"""Markdown tables of `seek rsn bench --json` and `seek rsn eval --json` outputs (docs/rsn.md).

    python -m server.bench.rsn_bench_report NAME=BENCH.json [NAME=BENCH.json ...]
    python -m server.bench.rsn_bench_report --eval NAME=EVAL.json [NAME=EVAL.json ...]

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
    return out


def main(argv: Sequence[str]) -> int:
    table = rows
    if argv and argv[0] == "--eval":
        table, argv = eval_rows, argv[1:]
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
