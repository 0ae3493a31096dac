"""`seek bench ifc`: a small run through the real command (the figures are the bench's job)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from server.cli.main import app


def test_bench_ifc_small_run_reports_every_import() -> None:
    res = CliRunner().invoke(
        app, ["bench", "ifc", "--spaces", "12", "--storeys", "2", "--seeds", "2", "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [r["seed"] for r in out["runs"]] == [0, 1]
    for r in out["runs"]:
        assert r["spaces"] == 12 and r["storeys"] == 2 and r["stairs"] == 1
        assert r["total_s"] >= r["convert_s"] > 0
    assert len(out["load_average"]) == 3


def test_bench_ifc_refuses_a_size_the_generator_cannot_make() -> None:
    res = CliRunner().invoke(app, ["bench", "ifc", "--spaces", "3", "--seeds", "1"])
    assert res.exit_code == 2 and "n_rooms" in res.output
