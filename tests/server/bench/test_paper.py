"""`seek bench paper --quick`: the whole reproduction pipeline runs end to end (CI size)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from server.cli.main import app


@pytest.mark.slow
def test_quick_paper_run_writes_every_part_and_the_results_page(tmp_path: Path) -> None:
    out = tmp_path / "paper"
    results = tmp_path / "docs" / "RESULTS.md"
    res = CliRunner().invoke(
        app, ["bench", "paper", "--quick", "--out", str(out), "--results", str(results)]
    )
    assert res.exit_code == 0, res.output
    report = json.loads((out / "paper.json").read_text())
    assert set(report["parts"]) == {"table1", "placement", "rsn", "memory", "sim"}
    tables = report["parts"]["table1"]["tables"]
    assert set(tables) == {"reveal-on-entry", "geometric"}
    for perception in tables.values():
        assert {"demo-office", "procthor", "generated-houses", "generated-offices"} <= set(
            perception
        )
        for entry in perception.values():
            seek = entry["summary"]["methods"]["seek"]
            assert seek["runs"] == entry["episodes"] > 0
            assert entry["summary"]["methods"]["oracle"]["spl"]["mean"] == pytest.approx(1.0)
    page = results.read_text()
    assert "not run: no endpoint" in page  # no LLM endpoint in tests
    assert "| SEEK (ours) |" in page and "Appendix B" in page and "Fig. 6" in page
    for fig in ("fig9_placement_spl.png", "fig10_least_expected.png", "memory.png"):
        assert (results.parent / "results" / fig).stat().st_size > 1000


def test_unknown_part_is_refused(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["bench", "paper", "--out", str(tmp_path), "--parts", "tabel1"])
    assert res.exit_code == 2
    assert "tabel1" in res.output
