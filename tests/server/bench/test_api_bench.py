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
    # CPU over the timed phase: the API process and the load generator, apart
    assert out["mode"] == "closed-loop" and out["rate_per_s"] is None
    assert out["api_cpu_s"] is not None and out["api_cpu_s"] >= 0
    assert out["client_cpu_s"] > 0  # the load generator always spends some CPU
    # per request = seconds / 12 requests (client_cpu_s is rounded to 10 ms: 0.42 ms here)
    assert out["client_cpu_ms_per_request"] == pytest.approx(
        out["client_cpu_s"] / 12 * 1e3, abs=0.005 / 12 * 1e3 + 0.01
    )


@pytest.mark.slow
def test_open_loop_run_keeps_its_schedule_and_says_so() -> None:
    """`--rate 20`: 3 x 2 rounds (12 requests) offered at 20 requests/s take about 0.6 s
    whatever the latency, not back to back; the result is labelled open-loop."""
    res = CliRunner().invoke(
        app,
        ["bench", "api", "--clients", "3", "--requests", "2", "--pace", "0", "--rate", "20",
         "--json"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert not out["errors"]
    assert out["mode"] == "open-loop" and out["rate_per_s"] == 20.0
    assert out["post_missions"]["n"] == out["get_mission"]["n"] == 6
    assert out["wall_s"] >= 0.5  # the last round is due 5 x 0.1 s after the first


@pytest.mark.slow
def test_sustained_run_reports_the_workers_figures() -> None:
    res = CliRunner().invoke(app, ["bench", "api", "--sustained", "2", "--pace", "2", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["statuses"] == {"succeeded": 2}
    assert 0 < out["real_time_factor_min"] <= out["real_time_factor_median"]
    # read from GET /api/workers while the missions ran (pace 2: about 2x real time)
    assert out["worker_steps_per_s_max"] is not None and out["worker_steps_per_s_max"] > 0
    assert (
        0.5 < out["worker_real_time_factor_mean_min"] <= out["worker_real_time_factor_mean_median"]
    )
