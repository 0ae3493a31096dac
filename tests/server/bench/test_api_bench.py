"""`seek bench api`: the latency bench drives a real `seek serve` over HTTP."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from server.cli.main import app


@pytest.mark.slow
def test_small_latency_run_reports_medians_and_no_errors() -> None:
    res = CliRunner().invoke(
        app, ["bench", "api", "--clients", "3", "--requests", "2", "--pace", "0", "--json"]
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert not out["errors"]  # a dict of error kinds -> counts, empty when all went well
    assert out["database"] == "sqlite"
    # every request was timed: 3 clients x 2 rounds of one POST and one GET each
    for key in ("post_missions", "get_mission"):
        lat = out[key]
        assert lat["n"] == 3 * 2
        assert 0 < lat["median_ms"] <= lat["p90_ms"] <= lat["p99_ms"] <= lat["max_ms"]
    assert out["requests_per_s"] > 0 and out["wall_s"] > 0
