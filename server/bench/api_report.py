"""Markdown tables from `seek bench api --out FILE.json` results (README, docs/server.md).

    python -m server.bench.api_report docs/results/api/*.json

One table for the latency runs (clients, POST / GET median and p99) and one for the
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
            "| GET median / p99 (ms) | errors | command |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in sorted(lat, key=lambda r: (r["database"], r["clients"])):
            p, g = r["post_missions"], r["get_mission"]
            out.append(
                f"| {r['database']} | {r['clients']} | {r['load_average_1m']} | "
                f"{r['requests_per_s']} | {_ms(p, 'median_ms')} / {_ms(p, 'p99_ms')} | "
                f"{_ms(g, 'median_ms')} / {_ms(g, 'p99_ms')} | {sum(r['errors'].values())} | "
                f"`{r.get('command', '')}` |"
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


def main(argv: list[str] | None = None) -> int:
    paths = [Path(p) for p in (argv if argv is not None else sys.argv[1:])]
    if not paths:
        print("usage: python -m server.bench.api_report RESULT.json ...", file=sys.stderr)
        return 2
    print(tables([json.loads(p.read_text(encoding="utf-8")) for p in paths]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
