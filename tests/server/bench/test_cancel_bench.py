"""`seek bench cancel`: its options and the measured JSON it wrote (docs/results/cancel/)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.bench.cancel import (
    BEGIN,
    END,
    _safe_command,
    _summary,
    load_results,
    main,
    parser,
    table,
)

RESULTS = Path(__file__).resolve().parents[3] / "docs" / "results" / "cancel"


@pytest.mark.parametrize(
    "argv", [["--site", "demo"], ["--trials", "0"], ["--site", "generated-office-x1"]]
)
def test_bad_options_are_refused_before_any_server_starts(argv: list[str]) -> None:
    with pytest.raises((SystemExit, ValueError)):
        main(argv)


def test_summary() -> None:
    assert _summary([0.3, 0.1, 0.2]) == {"p50": 0.2, "max": 0.3, "n": 3}


def test_stored_results_are_consistent() -> None:
    files = sorted(RESULTS.glob("*.json"))
    assert files
    for f in files:
        r = json.loads(f.read_text())
        finals = [t["final_s"] for t in r["trials"]]
        assert r["cancel_to_final_s"] == _summary(finals)
        assert r["within_1s"] == sum(x <= 1.0 for x in finals)
        assert r["cancelled"] == sum(t["final_status"] == "cancelled" for t in r["trials"])
        assert r["loadavg_before"] and r["loadavg_after"]


def _result(**kw: object) -> dict[str, object]:
    trials = [
        {"final_s": 0.2, "final_status": "cancelled", "moving_before_cancel": False},
        {"final_s": 1.2, "final_status": "cancelled", "moving_before_cancel": True},
    ]
    r: dict[str, object] = {
        "site": "generated-office-500",
        "database": "sqlite",
        "pace": 1.0,
        "span": 2.0,
        "start_phase_s": 4.8456,
        "cancelled_while_starting": 1,
        "trials": trials,
        "cancelled": 2,
        "cancel_to_final_s": _summary([0.2, 1.2]),
        "within_1s": 1,
        "loadavg_before": [6.5, 7.25, 9.0],
        "loadavg_after": [8.0, 7.5, 9.1],
        "command": "seek bench cancel --trials 2 --span 2",
    }
    r.update(kw)
    return r


def test_table_rows_carry_figures_load_and_command() -> None:
    old = _result(database="postgresql+psycopg", command=None, span=1.0, file="pg-old.json")
    text = table([_result(file="sqlite-span2.json"), old])
    head, rule, *rows = text.splitlines()
    assert head.count("|") == rule.count("|") == rows[0].count("|")
    assert rows[0].startswith("| pg-old | postgresql | generated-office-500 | 4.85 | 2 (1) |")
    # a file without its command: rebuilt from its options, no database URL shown
    assert rows[0].endswith("| `seek bench cancel --trials 2 --db postgresql+psycopg://...` |")
    assert "| 0.700 / 1.200 | 1 of 2 | 2 of 2 | 6.5 / 7.25 | 8 / 7.5 |" in rows[1]
    assert rows[1].endswith("| `seek bench cancel --trials 2 --span 2` |")


def test_report_writes_the_docs_block(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    res = tmp_path / "sqlite-span2.json"
    res.write_text(json.dumps(_result()))
    doc = tmp_path / "server.md"
    doc.write_text(f"intro\n{BEGIN}: cmd -->\nold table\n{END}\nafter\n")
    assert main(["--report", str(res), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "old table" not in text and text.startswith(f"intro\n{BEGIN}: cmd -->\n\n| result")
    assert text.endswith(f"`seek bench cancel --trials 2 --span 2` |\n\n{END}\nafter\n")
    assert "| sqlite-span2 | sqlite |" in capsys.readouterr().out
    assert main(["--report", str(res), "--doc", str(doc)]) == 0
    assert doc.read_text() == text  # stable


def test_command_hides_a_database_password() -> None:
    cmd = _safe_command(["--db", "postgresql+psycopg://u:secret@h:5432/d", "--span", "2"])
    assert cmd == "seek bench cancel --db postgresql+psycopg://u:***@h:5432/d --span 2"


def test_help_describes_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    options = {"--site", "--trials", "--db", "--pace", "--span", "--out", "--report", "--doc"}
    actions = [a for a in parser()._actions if a.option_strings != ["-h", "--help"]]
    assert {o for a in actions for o in a.option_strings} == options
    assert all(a.help and len(a.help) > 20 for a in actions), [a.option_strings for a in actions]
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert all(o in out for o in options) and "final status" in out


def test_docs_table_is_the_report_of_the_committed_results() -> None:
    root = RESULTS.parents[2]
    results = sorted(RESULTS.glob("*.json"))
    assert {p.name for p in results} >= {"sqlite-span2.json", "postgresql-span2.json"}
    text = table(load_results(results))
    assert f"\n\n{text}\n\n{END}" in (root / "docs" / "server.md").read_text()
