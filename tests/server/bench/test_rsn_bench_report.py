"""`python -m server.bench.rsn_bench_report`: the docs' speed table from bench JSON."""

from __future__ import annotations

import json
from pathlib import Path

from server.bench.rsn_bench_report import main


def _run(load_s: float, load: float) -> dict:
    return {
        "load_s": load_s,
        "load_cpu_s": 1.25,
        "rss_mb_after_load": 303.4,
        "rss_mb_after_bench": 394.0,
        "predict_ms_new_object": {"p50": 14.67, "p95": 36.9},
        "predict_cpu_ms_new_object": {"p50": 8.46, "p95": 10.93},
        "predict_ms_new_object_new_site": {"p50": 85.9},
        "batch_1000x40": {"seconds": 5.21, "cpu_seconds": 1.89},
        "load_average_1min": load,
    }


def test_table_cells_come_from_the_json(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_run(8.14, 0.94)))
    b.write_text(json.dumps(_run(2.65, 6.92)))
    assert main([f"old={a}", f"new={b}"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "| | old | new | target |"
    assert "| load: wall / CPU | 8.14 s / 1.25 s | 2.65 s / 1.25 s | <= 5 s |" in out
    assert "| new object, 21 rooms, p50: wall / CPU | 14.7 / 8.5 ms | 14.7 / 8.5 ms" in out[4]
    assert out[-1] == "| 1-minute load average (2 cores) | 0.9 | 6.9 | |"


def test_bad_arguments(tmp_path: Path) -> None:
    assert main([]) == 2
    assert main(["nofile"]) == 2
    assert main([f"x={tmp_path / 'missing.json'}"]) == 2


def test_eval_tables_come_from_the_json(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    rows = [
        {"model": m, "mse": 0.001 * (i + 1), "brier": 0.01 * (i + 1)}
        for i, m in enumerate(["shipped (mlp)", "training mean", "nearest neighbour (k=1)", "5-NN"])
    ]
    checks = {
        "placement_annotations": {"auc": 0.8591, "spearman": 0.642},
        "ithor_rooms": {"auc": 0.88, "spearman_share": 0.69, "brier": 0.12},
    }
    f = tmp_path / "e.json"
    f.write_text(json.dumps({"heldout": {"rows": rows}, "checks": checks}))
    assert main(["--eval", f"new={f}"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "| shipped model | shipped (mlp): 0.00100 / 0.01000 |" in out
    assert "| training mean | 0.00200 / 0.02000 |" in out
    assert "| AI2-THOR placement annotations | 0.859 / 0.642 |" in out
    assert "| iTHOR 120 rooms | 0.880 / 0.690 / 0.120 |" in out
    assert "| 20 ProcTHOR houses | not checked |" in out


def test_appendix_table_comes_from_the_json(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    def row(model: str, mse: float) -> dict:
        return {"model": model, "mse": mse, "brier": mse + 0.006}

    doc = {
        "heldout": {"rows": [row("shipped (knn)", 0.00445), row("training mean", 0.00432)]},
        "appendix_c": [
            {
                "encoder": "all-MiniLM-L6-v2",
                "encoder_params": 22_713_216,
                "chosen": "mlp",
                "chosen_on": "validation by category: 5 folds",
                "validation": {"mean": 0.02193, "knn": 0.01998, "shrink": 0.01972, "mlp": 0.01776},
                "heldout_chosen": row("mlp", 0.00486),
                "heldout_knn": row("20-NN", 0.00454),
                "heldout_mlp": row("mlp", 0.00486),
            },
            {
                "encoder": "char trigrams",
                "encoder_params": 0,
                "chosen": "knn",
                "chosen_on": "validation by category: 5 folds",
                "validation": {"mean": 0.02193, "knn": 0.021},
                "heldout_chosen": row("knn", 0.0045),
                "heldout_knn": row("5-NN", 0.0045),
                "heldout_mlp": row("MLP (fit part)", 0.0049),
            },
        ],
    }
    f = tmp_path / "a.json"
    f.write_text(json.dumps(doc))
    assert main(["--appendix", f"categories={f}"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("| categories: encoder | params | validation MSE")
    assert out[2] == (
        "| all-MiniLM-L6-v2 | 22.7 M | 0.02193 / 0.01998 / 0.01972 / 0.01776 | mlp "
        "| 0.00486 / 0.01086 | 0.00454 (20-NN) | 0.00486 |"
    )
    assert out[3] == (
        "| char trigrams | 0.0 M | 0.02193 / 0.02100 / - / - | knn | 0.00450 / 0.01050 "
        "| 0.00450 (5-NN) | 0.00490 (fit part of fold 1) |"
    )
    assert out[4] == "| training mean | 0 | | | 0.00432 / 0.01032 | | |"
    assert out[-1] == (
        "Chosen on all-MiniLM-L6-v2: validation by category: 5 folds; "
        "char trigrams: validation by category: 5 folds."
    )


def test_eval_table_has_the_within_object_diagnostic(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    rows = [{"model": m, "mse": 0.001, "brier": 0.01} for m in "abcd"]
    wo = {"auc_within_object": 0.9123, "objects_with_both_classes": 80, "auc_normalised": 0.8}
    checks = {"placement_annotations": {"auc": 0.871, "spearman": 0.661, "within_object": wo}}
    f, g = tmp_path / "e.json", tmp_path / "old.json"
    f.write_text(json.dumps({"heldout": {"rows": rows}, "checks": checks}))
    g.write_text(json.dumps({"heldout": {"rows": rows}, "checks": {}}))
    assert main(["--eval", f"new={f}", f"old={g}"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "| AI2-THOR placement annotations | 0.871 / 0.661 | not checked |" in out
    assert out[-1] == (
        "| diagnostic, not the goal: placement annotations, within-object AUC / AUC of p / "
        "max room p | 0.912 (80 types) / 0.800 | not measured |"
    )
