"""Markdown tables from `seek bench api --out FILE.json` results (README, docs/server.md).

    python -m server.bench.api_report docs/results/api/*.json
    python -m server.bench.api_report --readme docs/results/api/*.json   (README's two rows)

One table for the latency runs (clients, POST / GET median and p99, CPU per request of
the API process and of the load generator; open-loop `--rate` runs and `--client raw` runs
are labelled as such and never count for the goals) and one for the
sustained runs (missions, real-time factors, API latency meanwhile); every row carries the
load average the run saw and the command that made it, so no figure is typed in by hand.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def _ms(d: dict[str, Any], key: str) -> str:
    v = d.get(key)
    return "-" if v is None else f"{float(v):.1f}"


def tables(results: list[dict[str, Any]]) -> str:
    lat = [r for r in results if "post_missions" in r]
    sus = [r for r in results if "missions" in r and "post_missions" not in r]
    out: list[str] = []
    if lat:
        out += [
            "| database | clients | load avg (1 min) | req/s | POST median / p99 (ms) "
            "| GET median / p99 (ms) | errors | CPU per request, API / load generator (ms) "
            "| command |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(lat, key=_table_order):
            p, g = r["post_missions"], r["get_mission"]
            out.append(
                f"| {r['database']} | {_clients(r)} | {r['load_average_1m']} | "
                f"{r['requests_per_s']} | {_ms(p, 'median_ms')} / {_ms(p, 'p99_ms')} | "
                f"{_ms(g, 'median_ms')} / {_ms(g, 'p99_ms')} | {sum(r['errors'].values())} | "
                f"{_cpu(r)} | `{r.get('command', '')}` |"
            )
    if sus:
        if out:
            out.append("")
        out += [
            "| database | missions | workers | load avg (1 min) | statuses | most at once "
            "| real-time factor min / median | API median / p99 (ms) | command |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(sus, key=lambda r: (r["database"], r["missions"])):
            a = r["api_while_running"]
            st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
            out.append(
                f"| {r['database']} | {r['missions']} | {r.get('workers', 1)} | "
                f"{r['load_average_1m']} | {st} | {r['most_missions_executing']} | "
                f"{r['real_time_factor_min']} / {r['real_time_factor_median']} | "
                f"{_ms(a, 'median_ms')} / {_ms(a, 'p99_ms')} | `{r.get('command', '')}` |"
            )
    return "\n".join(out)


def _rate(r: dict[str, Any]) -> float:
    """The open-loop rate of a latency run (0 for the closed loop, the headline runs)."""
    return float(r.get("rate_per_s") or 0.0)


def _raw(r: dict[str, Any]) -> bool:
    """A run whose load generator was `--client raw`, not the headline's httpx."""
    return r.get("load_generator", "httpx") == "raw"


def _table_order(r: dict[str, Any]) -> tuple[str, int, float, bool, int]:
    return (r["database"], r["clients"], _rate(r), _raw(r), _procs(r))


def _procs(r: dict[str, Any]) -> int:
    """API processes of the run's `seek serve` (`--api-processes`; 1 in older results)."""
    return int(r.get("api_processes") or 1)


def _headline(r: dict[str, Any]) -> bool:
    """The goals' runs: closed loop, httpx load generator."""
    return not _rate(r) and not _raw(r)


def _clients(r: dict[str, Any]) -> str:
    notes = []
    if _rate(r):
        notes.append(f"open loop, {_rate(r):g} req/s offered")
    if _raw(r):
        notes.append("raw HTTP client")
    if int(r.get("api_processes") or 1) > 1:
        notes.append(f"{r['api_processes']} API processes")
    return f"{r['clients']} ({', '.join(notes)})" if notes else str(r["clients"])


def _cpu(r: dict[str, Any]) -> str:
    """API and load-generator CPU per request over the timed phase ("-": not recorded)."""
    return f"{_ms(r, 'api_cpu_ms_per_request')} / {_ms(r, 'client_cpu_ms_per_request')}"


GOAL_POST_P99_MS = 50.0
GOAL_GET_P99_MS = 20.0
"""The issue's goals at 50 clients (both databases)."""


def readme_rows(results: list[dict[str, Any]]) -> str:
    """README's two result rows (latency runs, sustained runs), figures from the results."""
    names = {"sqlite": "SQLite", "postgresql": "PostgreSQL"}
    every = [r for r in results if "post_missions" in r]
    lat = sorted(
        (r for r in every if _headline(r)), key=lambda r: (r["clients"], r["database"], _procs(r))
    )
    others = sorted((r for r in every if not _headline(r)), key=_table_order)
    parts: list[str] = []
    for clients in sorted({r["clients"] for r in lat}):
        runs = []
        for r in (r for r in lat if r["clients"] == clients):
            p, g = r["post_missions"], r["get_mission"]
            procs = f" ({_procs(r)} API processes)" if _procs(r) > 1 else ""
            runs.append(
                f"{names.get(r['database'], r['database'])}{procs} {p['median_ms']:.0f} / "
                f"{g['median_ms']:.0f} ms median (p99 {p['p99_ms']:.0f} / {g['p99_ms']:.0f}), "
                f"load {r['load_average_1m']}"
            )
        parts.append(f"{clients} client{'s' if clients != 1 else ''}: " + "; ".join(runs))
    at50 = [r for r in lat if r["clients"] == 50]
    met = bool(at50) and all(
        r["post_missions"]["p99_ms"] <= GOAL_POST_P99_MS
        and r["get_mission"]["p99_ms"] <= GOAL_GET_P99_MS
        for r in at50
    )
    goal = f"Goals at 50 clients (p99 {GOAL_POST_P99_MS:.0f} / {GOAL_GET_P99_MS:.0f} ms) "
    goal += "met" if met else "not met"
    extra = [
        f"{_other(r)}: {names.get(r['database'], r['database'])} "
        f"{r['post_missions']['median_ms']:.0f} / {r['get_mission']['median_ms']:.0f} ms "
        f"median (p99 {r['post_missions']['p99_ms']:.0f} / {r['get_mission']['p99_ms']:.0f}), "
        f"load {r['load_average_1m']}"
        for r in others
    ]
    tail = ["Not the goals' runs: " + "; ".join(extra)] if extra else []
    row1 = (
        "| `POST /api/missions` / `GET /api/missions/{id}` (missions running in a worker) | "
        + ". ".join(parts + [goal] + tail)
        + " | `seek bench api --clients 1\\|50 [--db URL]`, tables in docs/server.md |"
    )
    sus = [r for r in results if r.get("missions", 0) > 1 and "post_missions" not in r]
    cells = [
        f"{names.get(r['database'], r['database'])}, {r['missions']} missions on "
        f"{_site_of(r)}, {r.get('workers', 1)} worker(s): "
        f"at most {r['most_missions_executing']} at once, "
        f"real-time factor min / median {r['real_time_factor_min']} / "
        f"{r['real_time_factor_median']}, API median / p99 "
        f"{r['api_while_running']['median_ms']:.0f} / {r['api_while_running']['p99_ms']:.0f} ms, "
        f"load {r['load_average_1m']}"
        for r in sorted(sus, key=lambda r: r["database"])
    ]
    row2 = (
        "| concurrent simulated missions (`--sustained`) | "
        + ("; ".join(cells) if cells else "not measured")
        + " | `seek bench api --sustained 64 [--db URL]` |"
    )
    return row1 + "\n" + row2


def _other(r: dict[str, Any]) -> str:
    """How a run that does not decide the goals differs from the headline runs."""
    how = []
    if _rate(r):
        how.append(f"open loop, {r['clients']} connections at {_rate(r):g} req/s offered")
    else:
        how.append(f"{r['clients']} clients")
    if _raw(r):
        how.append("raw HTTP client instead of httpx")
    if _procs(r) > 1:
        how.append(f"{_procs(r)} API processes")
    return ", ".join(how)


def _site_of(result: dict[str, Any]) -> str:
    """The site a run used, read from its recorded command (`--site`; else the bench's own)."""
    words = str(result.get("command", "")).split()
    if "--site" in words[:-1]:
        name = words[words.index("--site") + 1]
        return "the demo office" if name == "demo" else name
    return "the three-room site"


def main(argv: list[str] | None = None) -> int:
    args = list(argv if argv is not None else sys.argv[1:])
    readme = "--readme" in args
    paths = [Path(p) for p in args if p != "--readme"]
    if not paths:
        print(
            "usage: python -m server.bench.api_report [--readme] RESULT.json ...", file=sys.stderr
        )
        return 2
    results = [json.loads(p.read_text(encoding="utf-8")) for p in paths]
    print(readme_rows(results) if readme else tables(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
