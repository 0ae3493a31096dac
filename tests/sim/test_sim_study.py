"""The simulation study (seek bench sim): runs, summary and plots on a small budget."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from server.bench.sim_study import run_study, summarize, write_outputs
from storage.files import load_site_named


def prior_fn(obj: str, room_label: str) -> tuple[float, float]:
    label = room_label.lower()
    return (0.7 if ("kitchen" in label or "battery" in label or "reception" in label) else 0.1), 0.8


@pytest.mark.slow
def test_study_writes_runs_summary_and_plots(tmp_path: Path) -> None:
    site = load_site_named("demo")
    runs = run_study(site, prior_fn, start_rooms=["r-server"], seeds=[0, 1])
    assert [(r.method, r.seed) for r in runs] == [
        ("seek", 0),
        ("seek", 1),
        ("sb2g", 0),
        ("sb2g", 1),
    ]
    summary = write_outputs(runs, tmp_path, "fire extinguisher")
    for name in ("runs.jsonl", "summary.json", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0
    for name in ("spl_boxplot.png", "distance_over_time.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = [json.loads(x) for x in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert len(lines) == 4 and all(0.0 <= x["spl"] <= 1.0 for x in lines)
    s = summary["methods"]
    assert set(s) == {"seek", "sb2g"} and s["seek"]["runs"] == 2
    assert summarize(runs)["methods"]["sb2g"]["spl_mean"] == pytest.approx(s["sb2g"]["spl_mean"])


def test_study_rejects_unknown_rooms_and_methods() -> None:
    site = load_site_named("demo")
    with pytest.raises(ValueError, match="unknown start room"):
        run_study(site, prior_fn, start_rooms=["r-nowhere"])
    with pytest.raises(ValueError, match="unknown study method"):
        run_study(site, prior_fn, methods=["magic"])


def test_cli_bench_sim_bad_input() -> None:
    base = [sys.executable, "-m", "server.cli.main", "bench", "sim", "--prior", "uniform"]
    out = subprocess.run(
        base + ["--start-rooms", "r-x"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "unknown start room" in out.stderr
    out = subprocess.run(
        base + ["--methods", "seek,zzz"], capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 2 and "unknown method" in out.stderr
