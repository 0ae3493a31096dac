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
    steps += ["replan_seek_bs", "cold_seek_bs", "cancel_seek_bs", "cancel_seek"]
    if "seek_paper" in PLANNERS:
        steps += ["replan_seek_paper", "cancel_seek_paper"]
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


def test_doc_block_is_replaced_and_the_rest_kept(tmp_path: Path) -> None:
    from server.bench.perf import splice_doc

    report = run_perf(
        PerfParams(sizes=(10, 12), repeats=1, min_repeats=1, steps=("replan_seek", "cancel_seek"))
    )
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nbefore\n<!-- perf:begin -->\nold table\n<!-- perf:end -->\nafter\n")
    splice_doc(page, report, "seek bench perf --sizes 10,12")
    text = page.read_text()
    assert text.startswith("# Title\n\nbefore\n<!-- perf:begin -->\n")
    assert text.endswith("<!-- perf:end -->\nafter\n")
    assert "old table" not in text
    assert "`seek bench perf --sizes 10,12`" in text
    assert [r for r in text.splitlines() if r.startswith("| cancel_seek |")][0].endswith("| - |")
    assert "load average before / after" in text
    splice_doc(page, report, "again")  # a second run replaces the block again
    assert page.read_text().count("<!-- perf:begin -->") == 1 and "`again`" in page.read_text()
    page.write_text("no markers\n")
    with pytest.raises(ValueError, match="perf:begin"):
        splice_doc(page, report, "x")


def test_cli_refuses_a_doc_without_markers(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from server.cli.main import app

    page = tmp_path / "page.md"
    page.write_text("no markers here\n")
    res = CliRunner().invoke(
        app, ["bench", "perf", "--sizes", "10", "--steps", "replan_seek", "--doc", str(page)]
    )
    assert res.exit_code == 2
    assert "perf:begin" in res.output
    assert page.read_text() == "no markers here\n"
