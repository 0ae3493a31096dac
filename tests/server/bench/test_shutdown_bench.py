"""`seek bench shutdown`: its table and the docs block are made from result files."""

from __future__ import annotations

import json
from pathlib import Path

from server.bench.shutdown import BEGIN, END, _safe_command, main, table

RESULT = {
    "bench": "shutdown",
    "database": "sqlite",
    "missions": 1000,
    "exit_s": 2.345,
    "workers_stop_s": 2.1,
    "mark_s": 0.06,
    "statuses": {"interrupted": 1000},
    "events_complete": 1000,
    "met": True,
    "load_average_1m": 1.23,
    "load_average_5m": 2.5,
    "command": "seek bench shutdown --missions 1000",
}


def test_table_rows_carry_figures_load_and_command() -> None:
    slow = {**RESULT, "database": "postgresql", "exit_s": 6.0, "met": False, "mark_s": None}
    text = table([slow, RESULT])
    rows = text.splitlines()[2:]
    assert rows[0].startswith("| postgresql | 1000 | 1.23 / 2.5 | 6.00 | 2.1 / - |")
    assert "| not met |" in rows[0]
    assert "| 2.35 | 2.1 / 0.06 | interrupted 1000 | 1000 of 1000 | met |" in rows[1]
    assert rows[1].endswith("| `seek bench shutdown --missions 1000` |")


def test_report_writes_the_docs_block(tmp_path: Path, capsys) -> None:
    res = tmp_path / "sqlite-1000.json"
    res.write_text(json.dumps(RESULT))
    doc = tmp_path / "server.md"
    doc.write_text(f"intro\n{BEGIN}: cmd -->\nold table\n{END}\nafter\n")
    assert main(["--report", str(res), "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "old table" not in text and text.startswith(f"intro\n{BEGIN}: cmd -->\n\n| database")
    assert text.endswith(f"`seek bench shutdown --missions 1000` |\n\n{END}\nafter\n")
    assert "| sqlite | 1000 |" in capsys.readouterr().out
    assert main(["--report", str(res), "--doc", str(doc)]) == 0
    assert doc.read_text() == text  # stable


def test_command_hides_a_database_password() -> None:
    cmd = _safe_command(["--db", "postgresql+psycopg://u:secret@h:5432/d", "--json"])
    assert cmd == "seek bench shutdown --db postgresql+psycopg://u:***@h:5432/d --json"


def test_docs_table_is_the_report_of_the_committed_results() -> None:
    root = Path(__file__).resolve().parents[3]
    results = sorted((root / "docs" / "results" / "shutdown").glob("*.json"))
    assert {p.name for p in results} >= {"sqlite-1000.json", "postgresql-1000.json"}
    text = table([json.loads(p.read_text()) for p in results])
    assert f"\n\n{text}\n\n{END}" in (root / "docs" / "server.md").read_text()
