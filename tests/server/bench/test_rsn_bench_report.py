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
