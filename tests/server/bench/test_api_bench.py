"""`seek bench api`: the latency bench drives a real `seek serve` over HTTP."""

from __future__ import annotations

import json
from typing import Any

import pytest
from typer.testing import CliRunner

from server.cli.main import app


def _bench_json(*args: str) -> dict[str, Any]:
    """`seek bench api ARGS --json`, which must exit 0: its JSON line (the output's last)."""
    res = CliRunner().invoke(app, ["bench", "api", *args, "--json"])
    assert res.exit_code == 0, res.output
    out: dict[str, Any] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


@pytest.mark.slow
def test_small_latency_run_reports_medians_and_no_errors() -> None:
    out = _bench_json("--clients", "3", "--requests", "2", "--pace", "0")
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
    out = _bench_json("--clients", "3", "--requests", "2", "--pace", "0", "--rate", "20")
    assert not out["errors"]
    assert out["mode"] == "open-loop" and out["rate_per_s"] == 20.0
    assert out["post_missions"]["n"] == out["get_mission"]["n"] == 6
    assert out["wall_s"] >= 0.5  # the last round is due 5 x 0.1 s after the first


@pytest.mark.slow
def test_sustained_run_reports_the_workers_figures() -> None:
    out = _bench_json("--sustained", "2", "--pace", "2")
    assert out["statuses"] == {"succeeded": 2}
    assert 0 < out["real_time_factor_min"] <= out["real_time_factor_median"]
    # read from GET /api/workers while the missions ran (pace 2: about 2x real time)
    assert out["worker_steps_per_s_max"] is not None and out["worker_steps_per_s_max"] > 0
    assert (
        0.5 < out["worker_real_time_factor_mean_min"] <= out["worker_real_time_factor_mean_median"]
    )


@pytest.mark.slow
def test_raw_client_run_times_every_request_and_names_its_load_generator() -> None:
    out = _bench_json("--clients", "3", "--requests", "2", "--pace", "0", "--client", "raw")
    assert not out["errors"] and out["load_generator"] == "raw"
    assert out["post_missions"]["n"] == out["get_mission"]["n"] == 6
    assert out["mode"] == "closed-loop"


def test_raw_client_speaks_http_to_a_real_server(tmp_path: Any) -> None:
    """`RawHttp` against uvicorn: status and body of a 200 and a 401, a reused connection,
    and a connection the server closed while idle reopened once (counted)."""
    import asyncio
    import socket
    import threading
    import time

    import uvicorn
    from starlette.applications import Starlette
    from starlette.responses import JSONResponse
    from starlette.routing import Route

    from server.bench.api import RawHttp

    async def echo(request: Any) -> JSONResponse:
        if request.headers.get("authorization") != "Bearer t0k":
            return JSONResponse({"detail": "no"}, status_code=401)
        body = await request.body()
        return JSONResponse({"method": request.method, "len": len(body)}, status_code=201)

    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    config = uvicorn.Config(
        Starlette(routes=[Route("/x", echo, methods=["GET", "POST"])]),
        log_level="warning", timeout_keep_alive=1,
    )  # fmt: skip
    server = uvicorn.Server(config)
    th = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    th.start()
    while not server.started:
        time.sleep(0.02)

    async def go() -> tuple[list[tuple[int, bytes]], int]:
        raw = RawHttp(f"http://127.0.0.1:{port}", "t0k", connections=1)
        bad = RawHttp(f"http://127.0.0.1:{port}", "wrong", connections=1)
        got = [await raw.request("POST", "/x", {"a": 1}), await raw.request("GET", "/x")]
        await asyncio.sleep(1.6)  # past the server's keep-alive: it closes the connection
        got.append(await raw.request("GET", "/x"))
        got.append(await bad.request("GET", "/x"))
        await raw.close()
        await bad.close()
        return got, raw.reconnects

    try:
        got, reconnects = asyncio.run(go())
    finally:
        server.should_exit = True
        th.join(timeout=10)
    assert got[0] == (201, b'{"method":"POST","len":8}')
    assert got[1] == (201, b'{"method":"GET","len":0}')
    assert got[2] == (201, b'{"method":"GET","len":0}')
    assert got[3] == (401, b'{"detail":"no"}')
    assert reconnects == 1
