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
    assert set(report["parts"]) == {
        "dev",
        "table1",
        "belief_search",
        "placement",
        "rsn",
        "memory",
        "sim",
    }
    bs = report["parts"]["belief_search"]
    assert set(bs["priors"]) == {"rsn", "table", "uniform"}
    for tables in bs["priors"].values():
        assert set(tables) == {"reveal-on-entry", "geometric"}
        for sets in tables.values():
            assert {"demo-office", "procthor", "generated-houses", "generated-offices"} <= set(sets)
            for entry in sets.values():
                pairs = entry["paired"]["seek_bs"]
                assert set(pairs) == {"seek_paper", "seek", "room_coverage"}
                for pr in pairs.values():
                    assert pr["diff"]["n"] == entry["episodes"] > 0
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
    assert_belief_search_agrees(page, report)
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


def assert_belief_search_agrees(page: str, report: dict) -> None:
    """Every paired difference of the belief-search table is the one paper.json holds."""
    from server.bench.results_page import SET_TITLES, _diff, belief_search_sentences

    section = page.split("## Belief search")[1].split("\n## ")[0]
    for sentence in belief_search_sentences(report):
        assert sentence in section
    for prior, tables in report["parts"]["belief_search"]["priors"].items():
        block = section.split(f"### Prior `{prior}`")[1].split("### Prior")[0]
        for perception, sets in tables.items():
            for set_name, entry in sets.items():
                row = next(
                    x
                    for x in block.splitlines()
                    if x.startswith(f"| {SET_TITLES[set_name]} | `{perception}` |")
                )
                for pr in entry["paired"]["seek_bs"].values():
                    assert _diff(pr["diff"]) in row


def test_merge_keeps_the_other_parts_and_the_page_renders_the_added_one() -> None:
    from server.bench.paper import merge_reports
    from server.bench.results_page import belief_search_sentences, results_markdown

    def pr(mean: float, lo: float, hi: float) -> dict:
        verdict = "ahead" if lo > 0 else "behind" if hi < 0 else "level"
        d = {"n": 10, "mean": mean, "lo": lo, "hi": hi}
        return {"diff": d, "wins": 5, "losses": 3, "ties": 2, "verdict": verdict}

    spl = {"n": 10, "mean": 0.5, "lo": 0.4, "hi": 0.6}
    entry = {
        "sites": 1,
        "episodes": 10,
        "methods": {"seek_bs": {"spl": spl, "runs": 10, "successes": 10}},
        "paired": {
            "seek_bs": {
                "seek_paper": pr(0.05, 0.01, 0.09),
                "seek": pr(-0.04, -0.07, -0.01),
                "room_coverage": pr(0.01, -0.02, 0.04),
            }
        },
    }
    base = {
        "params": {"episodes": 50, "generated": 50, "seed": 0, "seeds": [0, 1, 2]},
        "parts": {"other": {"kept": True}},
        "timings_s": {"rsn": 1.0, "total": 1.0},
    }
    new = {
        "params": {"episodes": 10},
        "parts": {
            "belief_search": {
                "seeds": [0],
                "episodes": 10,
                "priors": {"table": {"geometric": {"demo-office": entry}}},
            }
        },
        "timings_s": {"belief_search": 2.0, "total": 2.0},
    }
    merged = merge_reports(base, new)
    assert merged["parts"]["other"] == {"kept": True}
    assert merged["timings_s"] == {"rsn": 1.0, "total": 1.0, "belief_search": 2.0}
    assert merged["added"][0]["parts"] == ["belief_search"]
    sentences = belief_search_sentences(merged)
    assert any(
        "against SEEK (ours, default): ahead on 0, level on 0, behind on 1" in x for x in sentences
    )
    assert sentences[-1].endswith("stays the default, seek_bs a named method.")
    page = results_markdown(merged)
    assert "### Prior `table`" in page and "-0.040 [-0.070, -0.010] **behind**" in page


def test_unknown_part_is_refused(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["bench", "paper", "--out", str(tmp_path), "--parts", "tabel1"])
    assert res.exit_code == 2
    assert "tabel1" in res.output
