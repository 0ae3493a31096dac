"""`seek bench perf` plumbing: exponent fit and a tiny real run (timings are not asserted)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mission.planners import PLANNERS
from server.bench.perf import PerfParams, fit_exponent, markdown_table, run_perf, write_report


def test_fit_exponent_recovers_power_law() -> None:
    sizes = [10, 20, 50, 100]
    assert fit_exponent(sizes, [0.01 * n**2 for n in sizes]) == pytest.approx(2.0)
    assert fit_exponent(sizes, [3.0 * n for n in sizes]) == pytest.approx(1.0)


def test_small_run_writes_every_artefact(tmp_path: Path) -> None:
    report = run_perf(PerfParams(sizes=(10, 20), repeats=2, min_repeats=1))
    assert report["sizes"] == [10, 20]
    steps = ["dsg_build", "cost_table", "value_iteration", "replan", "replan_seek"]
    steps += ["replan_seek_bs", "cold_seek_bs", "cancel_seek_bs"]
    if "seek_paper" in PLANNERS:
        steps.append("replan_seek_paper")
    for n in ("10", "20"):
        r = report["results"][n]
        for step in steps:
            assert r[step]["n"] >= 1 and r[step]["median_ms"] >= 0
    assert len(report["load"]) == 2
    paths = write_report(report, tmp_path)
    assert json.loads(paths[0].read_text())["sizes"] == [10, 20]
    table = markdown_table(report)
    assert "| replan_seek_bs |" in table and "10 rooms" in table and "load average" in table
    assert paths[2].stat().st_size > 1000
