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
    assert set(report["parts"]) == {"dev", "table1", "placement", "rsn", "memory", "sim"}
    assert report["parts"]["table1"]["seeds"] == [0, 1, 2]
    tables = report["parts"]["table1"]["tables"]
    assert set(tables) == {"reveal-on-entry", "geometric"}
    for perception in tables.values():
        assert {"demo-office", "procthor", "generated-houses", "generated-offices"} <= set(
            perception
        )
        for entry in perception.values():
            seek = entry["methods"]["seek"]
            assert seek["runs"] == entry["episodes"] > 0
            assert entry["methods"]["seek_paper"]["runs"] == entry["episodes"]
            assert entry["methods"]["oracle"]["spl"]["mean"] == pytest.approx(1.0)
            # paired on the same episodes: every episode of every seed
            pr = entry["paired"]["seek"]["room_coverage"]
            assert pr["diff"]["n"] == entry["episodes"]
            assert pr["wins"] + pr["losses"] + pr["ties"] == entry["episodes"]
    page = results.read_text()
    assert "not run: no endpoint" in page  # no LLM endpoint in tests
    assert "Appendix B" in page and "Fig. 6" in page
    assert_page_agrees_with_report(page, report)
    for fig in ("fig9_placement_spl.png", "fig10_least_expected.png", "memory.png"):
        assert (results.parent / "results" / fig).stat().st_size > 1000
    # the README block is generated from the same report
    from server.bench.results_page import summary_sentences

    readme = tmp_path / "README.md"
    readme.write_text("# x\n<!-- results:begin -->\nstale\n<!-- results:end -->\ntail\n")
    again = tmp_path / "again.md"
    res = CliRunner().invoke(
        app,
        ["bench", "paper", "--out", str(out), "--from-report", str(out / "paper.json"),
         "--readme", str(readme), "--results", str(again)],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert again.read_text() == page  # regenerated from paper.json alone: the same page
    text = readme.read_text()
    assert "stale" not in text and text.endswith("tail\n")
    for sentence in summary_sentences(report):
        assert sentence in text and sentence in page


def assert_page_agrees_with_report(page: str, report: dict) -> None:
    """Every Table I cell and paired difference of RESULTS.md is the one paper.json holds."""
    from server.bench.results_page import METHOD_NAMES, SET_TITLES, _ci, _diff

    for perception, sets in report["parts"]["table1"]["tables"].items():
        section = page.split(f"### Perception `{perception}`")[-1]
        for set_name, entry in sets.items():
            block = section.split(f"**{SET_TITLES[set_name]}**")[1].split("**(")[0]
            for m, cell in entry["methods"].items():
                row = next(x for x in block.splitlines() if x.startswith(f"| {METHOD_NAMES[m]} |"))
                assert _ci(cell["spl"]) in row and f"{cell['successes']}/{cell['runs']}" in row
                assert _ci(cell["spl_fixed"]) in row and _ci(cell["spl_movable"]) in row
            for a, row_pairs in entry["paired"].items():
                for b, pr in row_pairs.items():
                    line = next(
                        x
                        for x in block.splitlines()
                        if x.startswith(f"| {METHOD_NAMES[a]} - {METHOD_NAMES[b]} |")
                    )
                    assert _diff(pr["diff"]) in line and pr["verdict"].split()[0] in line


def test_unknown_part_is_refused(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["bench", "paper", "--out", str(tmp_path), "--parts", "tabel1"])
    assert res.exit_code == 2
    assert "tabel1" in res.output
