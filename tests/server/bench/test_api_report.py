"""The bench tables are generated from the bench's JSON results, with load and command."""

from __future__ import annotations

from server.bench.api_report import tables


def test_tables_carry_every_figure_with_load_and_command() -> None:
    lat = {
        "database": "sqlite", "clients": 50, "load_average_1m": 3.2, "requests_per_s": 120.5,
        "post_missions": {"median_ms": 12.34, "p99_ms": 48.0},
        "get_mission": {"median_ms": 3.0, "p99_ms": 19.9},
        "errors": {}, "command": "seek bench api --clients 50",
    }  # fmt: skip
    sus = {
        "database": "postgresql", "missions": 64, "workers": 2, "load_average_1m": 5.0,
        "statuses": {"succeeded": 60, "failed": 4}, "most_missions_executing": 64,
        "real_time_factor_min": 0.8, "real_time_factor_median": 0.97,
        "api_while_running": {"median_ms": 4.0, "p99_ms": 44.0},
        "command": "seek bench api --sustained 64",
    }  # fmt: skip
    md = tables([sus, lat])
    assert "| sqlite | 50 | 3.2 | 120.5 | 12.3 / 48.0 | 3.0 / 19.9 | 0 |" in md
    assert "`seek bench api --clients 50`" in md
    assert (
        "| postgresql | 64 | 2 | 5.0 | failed 4, succeeded 60 | 64 | 0.8 / 0.97 | 4.0 / 44.0" in md
    )


def test_readme_rows_take_their_figures_and_the_goal_verdict_from_the_results() -> None:
    from server.bench.api_report import readme_rows

    def lat(db: str, clients: int, post_p99: float, get_p99: float) -> dict:
        return {
            "database": db, "clients": clients, "load_average_1m": 7.5,
            "post_missions": {"median_ms": 10.4, "p99_ms": post_p99},
            "get_mission": {"median_ms": 4.6, "p99_ms": get_p99},
        }  # fmt: skip

    rows = readme_rows([lat("sqlite", 1, 30.0, 9.0), lat("postgresql", 50, 49.0, 19.0),
                        lat("sqlite", 50, 40.0, 21.0)])  # fmt: skip
    first, second = rows.splitlines()
    assert "1 client: SQLite 10 / 5 ms median (p99 30 / 9), load 7.5" in first
    assert "50 clients: PostgreSQL 10 / 5 ms median (p99 49 / 19)" in first
    assert "SQLite 10 / 5 ms median (p99 40 / 21)" in first
    assert first.count("|") >= 4 and "not met" in first  # SQLite's GET p99 21 > 20
    assert "met" in readme_rows([lat("sqlite", 50, 50.0, 20.0)]) and "not met" not in (
        readme_rows([lat("sqlite", 50, 50.0, 20.0)])
    )
    assert second.endswith("|") and "not measured" in second


def test_readme_sustained_cells_name_the_site_of_each_run() -> None:
    from server.bench.api_report import readme_rows

    def sus(command: str) -> dict:
        return {
            "database": "sqlite", "missions": 64, "workers": 1, "load_average_1m": 3.5,
            "most_missions_executing": 64, "real_time_factor_min": 0.83,
            "real_time_factor_median": 0.92,
            "api_while_running": {"median_ms": 5.5, "p99_ms": 13.9}, "command": command,
        }  # fmt: skip

    second = readme_rows(
        [
            sus("seek bench api --sustained 64 --site demo --json"),
            sus("seek bench api --sustained 64"),
        ]
    ).splitlines()[1]
    assert "64 missions on the demo office, 1 worker(s)" in second
    assert "64 missions on the three-room site, 1 worker(s)" in second


def test_open_loop_runs_are_labelled_and_do_not_decide_the_goals() -> None:
    from server.bench.api_report import readme_rows

    def lat(clients: int, p99: float, rate: float | None = None) -> dict:
        return {
            "database": "sqlite", "clients": clients, "load_average_1m": 2.0,
            "requests_per_s": 99.0, "errors": {}, "rate_per_s": rate,
            "post_missions": {"median_ms": 5.0, "p99_ms": p99},
            "get_mission": {"median_ms": 2.0, "p99_ms": 10.0},
            "api_cpu_ms_per_request": 1.25, "client_cpu_ms_per_request": 3.5,
        }  # fmt: skip

    closed, open_ = lat(50, 900.0), lat(50, 30.0, rate=100.0)
    md = tables([open_, closed])
    assert "| sqlite | 50 | 2.0 | 99.0 | 5.0 / 900.0 | 2.0 / 10.0 | 0 | 1.2 / 3.5 |" in md
    assert "| sqlite | 50 (open loop, 100 req/s offered) | 2.0 |" in md
    first = readme_rows([open_, closed]).splitlines()[0]
    assert "not met" in first  # the closed loop decides, however good the open loop looks
    assert "Not the goals' runs: open loop, 50 connections at 100 req/s offered: SQLite" in first
    assert "50 clients: SQLite 5 / 2 ms median (p99 900 / 10)" in first


def test_raw_client_runs_are_labelled_and_do_not_decide_the_goals() -> None:
    from server.bench.api_report import readme_rows

    def lat(p99: float, gen: str | None) -> dict:
        r = {
            "database": "postgresql", "clients": 50, "load_average_1m": 2.0,
            "requests_per_s": 99.0, "errors": {},
            "post_missions": {"median_ms": 5.0, "p99_ms": p99},
            "get_mission": {"median_ms": 2.0, "p99_ms": 10.0},
        }  # fmt: skip
        if gen is not None:
            r["load_generator"] = gen
        return r

    runs = [lat(20.0, "raw"), lat(900.0, None)]  # older results name no load generator
    assert "| postgresql | 50 (raw HTTP client) | 2.0 |" in tables(runs)
    first = readme_rows(runs).splitlines()[0]
    assert "not met" in first
    assert "Not the goals' runs: 50 clients, raw HTTP client instead of httpx: PostgreSQL" in first


def test_api_processes_are_named_and_every_closed_loop_run_decides() -> None:
    from server.bench.api_report import readme_rows

    def lat(p99: float, procs: int) -> dict:
        return {
            "database": "sqlite", "clients": 50, "load_average_1m": 2.0,
            "requests_per_s": 99.0, "errors": {}, "api_processes": procs,
            "post_missions": {"median_ms": 5.0, "p99_ms": p99},
            "get_mission": {"median_ms": 2.0, "p99_ms": 10.0},
        }  # fmt: skip

    runs = [lat(30.0, 2), lat(900.0, 1)]
    assert "| sqlite | 50 (2 API processes) | 2.0 |" in tables(runs)
    first = readme_rows(runs).splitlines()[0]
    assert "SQLite (2 API processes) 5 / 2 ms median (p99 30 / 10)" in first
    assert "not met" in first  # the one-process run misses: not met
    assert "not met" not in readme_rows([lat(30.0, 2)]).splitlines()[0]


def test_readme_names_each_extra_run_apart() -> None:
    from server.bench.api_report import readme_rows

    def lat(raw: bool, procs: int, rate: float | None) -> dict:
        return {
            "database": "sqlite", "clients": 50, "load_average_1m": 2.0, "errors": {},
            "load_generator": "raw" if raw else "httpx", "api_processes": procs,
            "rate_per_s": rate, "requests_per_s": 99.0,
            "post_missions": {"median_ms": 5.0, "p99_ms": 20.0},
            "get_mission": {"median_ms": 2.0, "p99_ms": 10.0},
        }  # fmt: skip

    first = readme_rows(
        [lat(True, 1, None), lat(True, 2, None), lat(False, 1, 50.0), lat(False, 1, None)]
    ).splitlines()[0]
    assert first.count("Not the goals' runs: ") == 1
    assert "50 clients, raw HTTP client instead of httpx: SQLite" in first
    assert "50 clients, raw HTTP client instead of httpx, 2 API processes: SQLite" in first
    assert "open loop, 50 connections at 50 req/s offered: SQLite" in first
    assert "met" in first and "not met" not in first  # the goals' run meets them
