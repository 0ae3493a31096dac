"""`seek bench cancel`: how long a cancel takes while a mission starts on a large site.

Issue 16: "a cancelled mission stops within 1 s, whatever the site". Starts `seek serve`
(one worker, a fresh SQLite file or --db URL) with a generated dev office (default
`generated-office-500`: the largest site the default limits allow, as `seek bench api
--site` builds it), then:

1. two probe missions, each cancelled once it moves: the first warms the worker (its
   first mission on a revision reads the stored scene graph and loads what the RSN needs:
   36.7 s at load 12); the second's time from POST to its first `pose` event is the start
   phase of a warm worker (scene graph, prior, room costs, world build, first solve);
2. `--trials` missions, each cancelled `delay` after its POST, the delays spread evenly
   over `--span` times the probe's start phase (1: cancels land in every phase of the
   start; 2: half of them once the robot moves). For each: what the
   cancel route answered and after how long, and the time from the cancel request to the
   mission's final state (polled by GET every 20 ms, and the stored `state` event's time).

Prints (and with --out writes) JSON with every trial, p50 / max of the latencies, the
count that ended `cancelled`, the command, and the load average before and after (the host
is shared: figures under load are labelled by it).

    python -m server.bench.cancel --report docs/results/cancel/*.json --doc docs/server.md

prints the Markdown table of result files (one row per file, named by it) and with
`--doc FILE` writes it between the `<!-- cancel-bench-table ... -->` and
`<!-- /cancel-bench-table -->` lines of FILE.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

FINAL = {"succeeded", "not_found", "failed", "cancelled", "interrupted"}
GOAL_S = 1.0
"""Issue 16, point 1: a cancelled mission stops within 1 s, whatever the site."""
BEGIN = "<!-- cancel-bench-table"
END = "<!-- /cancel-bench-table -->"


def _loadavg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return []


def _office(n: int) -> dict[str, Any]:
    from mission.generate import GeneratorParams, generate_site

    doc = generate_site(
        GeneratorParams(kind="office", n_rooms=n, floors=max(1, -(-n // 50)), seed=0)
    ).to_dict()
    doc["name"] = f"generated office, {n} rooms (dev seed 0)"
    return doc


def _create(c: httpx.Client, site_id: int, seed: int) -> str:
    r = c.post(
        "/api/missions", json={"site_id": site_id, "target": "fire extinguisher", "seed": seed}
    )
    r.raise_for_status()
    return str(r.json()["id"])


def _wait_final(
    c: httpx.Client, mid: str, timeout_s: float = 300.0
) -> tuple[dict[str, Any], float]:
    deadline = time.monotonic() + timeout_s
    while True:
        m = c.get(f"/api/missions/{mid}").json()
        if m["status"] in FINAL:
            return m, time.monotonic()
        if time.monotonic() > deadline:
            raise RuntimeError(f"mission {mid} not final after {timeout_s} s: {m['status']}")
        time.sleep(0.02)


def _events(c: httpx.Client, mid: str) -> list[dict[str, Any]]:
    return list(c.get(f"/api/missions/{mid}/events").json())


def _start_phase(c: httpx.Client, site_id: int) -> float:
    """Seconds from POST to the first `pose` event of one mission (then cancelled)."""
    t0 = time.monotonic()
    mid = _create(c, site_id, 10**6)
    while True:
        if any(e["type"] == "pose" for e in _events(c, mid)):
            start_s = time.monotonic() - t0
            break
        if time.monotonic() - t0 > 600:
            raise RuntimeError("the probe mission never moved")
        time.sleep(0.05)
    c.post(f"/api/missions/{mid}/cancel")
    _wait_final(c, mid)
    return start_s


def trial(c: httpx.Client, site_id: int, delay_s: float, seed: int) -> dict[str, Any]:
    mid = _create(c, site_id, seed)
    time.sleep(delay_s)
    moving = any(e["type"] == "pose" for e in _events(c, mid))
    sent_wall, sent = time.time(), time.monotonic()
    r = c.post(f"/api/missions/{mid}/cancel")
    answered_s = time.monotonic() - sent
    answered = r.json().get("status") if r.status_code == 200 else f"http {r.status_code}"
    m, seen = _wait_final(c, mid)
    state = [e for e in _events(c, mid) if e["type"] == "state"]
    stored_s = float(state[-1]["t"]) - sent_wall if state and "t" in state[-1] else None
    return {
        "mission": mid,
        "delay_s": round(delay_s, 3),
        "moving_before_cancel": moving,
        "answered_status": answered,
        "answered_s": round(answered_s, 3),
        "final_status": m["status"],
        "final_s": round(seen - sent, 3),
        "final_event_s": None if stored_s is None else round(stored_s, 3),
    }


def _summary(xs: list[float]) -> dict[str, float]:
    xs = sorted(xs)
    return {"p50": round(statistics.median(xs), 3), "max": round(xs[-1], 3), "n": len(xs)}


def _safe_command(argv: list[str]) -> str:
    """The command as run (a password in a --db URL hidden)."""
    text = "seek bench cancel " + " ".join(shlex.quote(a) for a in argv)
    return re.sub(r"://([^:/@\s]+):[^@\s]+@", r"://\1:***@", text).strip()


def _command_of(r: dict[str, Any]) -> str:
    """The command of a result (files written before `command` was stored: rebuilt from
    their options, the database shown by its kind)."""
    if r.get("command"):
        return str(r["command"])
    parts = ["seek bench cancel", f"--trials {len(r['trials'])}"]
    if r.get("span", 1.0) != 1.0:
        parts.append(f"--span {r['span']:g}")
    if r.get("site", "generated-office-500") != "generated-office-500":
        parts.append(f"--site {r['site']}")
    if r.get("pace", 1.0) != 1.0:
        parts.append(f"--pace {r['pace']:g}")
    if str(r.get("database", "")).startswith("postgresql"):
        parts.append("--db postgresql+psycopg://...")
    return " ".join(parts)


def load_results(paths: list[Path]) -> list[dict[str, Any]]:
    """Result files, each with its file name under `file` (the table names rows by it)."""
    return [{**json.loads(p.read_text()), "file": p.name} for p in paths]


def table(results: list[dict[str, Any]]) -> str:
    """The Markdown table of `seek bench cancel` results, one row per result file."""

    def load(xs: list[float]) -> str:
        return " / ".join(f"{x:g}" for x in xs[:2]) if xs else "-"

    out = [
        "| result | database | site | start phase (s) | trials (no pose yet) | cancel -> "
        "final p50 / max (s) | within 1 s | ended cancelled | load avg before (1 / 5 min) | "
        "load avg after | command |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(
        results, key=lambda r: (str(r["database"]), str(r.get("file", "")).removesuffix(".json"))
    ):
        n = len(r["trials"])
        lat = r["cancel_to_final_s"]
        db = "postgresql" if str(r["database"]).startswith("postgresql") else str(r["database"])
        name = str(r.get("file", "-")).removesuffix(".json")
        out.append(
            f"| {name} | {db} | {r['site']} | {r['start_phase_s']:.2f} | {n} "
            f"({r['cancelled_while_starting']}) | {lat['p50']:.3f} / {lat['max']:.3f} | "
            f"{r['within_1s']} of {n} | {r['cancelled']} of {n} | {load(r['loadavg_before'])} "
            f"| {load(r['loadavg_after'])} | `{_command_of(r)}` |"
        )
    return "\n".join(out)


def write_doc(doc: Path, text: str) -> None:
    """Replace the lines between this table's markers in `doc` by `text`."""
    from server.bench.shutdown import write_doc as write_between

    write_between(doc, text, BEGIN, END)


def parser() -> argparse.ArgumentParser:
    """The options of `seek bench cancel` (each with its help text)."""
    ap = argparse.ArgumentParser(
        prog="seek bench cancel",
        description="Cancel latency while missions start and run on a large generated dev "
        "office (issue 16: a cancelled mission stops within 1 s). Starts `seek serve` with one "
        "worker, cancels --trials missions at delays spread over --span times the start "
        "phase, and times each cancel request to a GET showing the final status.",
    )
    ap.add_argument(
        "--site",
        default="generated-office-500",
        help="generated-office-N: the generator's dev office of N rooms, seed 0 (default "
        "generated-office-500, the largest site the default limits allow).",
    )
    ap.add_argument(
        "--trials", type=int, default=10, help="Missions cancelled and timed (default 10)."
    )
    ap.add_argument(
        "--db",
        default=None,
        help="Database URL for the server (default: a fresh SQLite file in a temporary "
        "folder); a PostgreSQL database should be empty (createdb first).",
    )
    ap.add_argument(
        "--pace",
        type=float,
        default=1.0,
        help="The server's mission pace (real-time factor of the simulated robot; default 1, "
        "real time).",
    )
    ap.add_argument(
        "--span",
        type=float,
        default=1.0,
        help="Spread the cancel delays over this multiple of the start phase (default 1: "
        "cancels while starting; 2: half of them while the robot moves).",
    )
    ap.add_argument("--out", type=Path, default=None, help="Also write the JSON here.")
    ap.add_argument(
        "--report", nargs="+", type=Path, default=None, metavar="RESULT",
        help="Print the Markdown table of these result files instead of running.",
    )  # fmt: skip
    ap.add_argument(
        "--doc",
        type=Path,
        default=None,
        help="With --report: also write the table between the cancel-bench-table markers "
        "of this file (docs/server.md).",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    import sys

    from server.bench.api import _free_port, start_server

    argv = list(sys.argv[1:] if argv is None else argv)
    ap = parser()
    args = ap.parse_args(argv)
    if args.report:
        text = table(load_results(args.report))
        if args.doc:
            write_doc(args.doc, text)
        print(text)
        return 0
    if args.doc:
        ap.error("--doc needs --report")
    if not args.site.startswith("generated-office-"):
        ap.error("--site must be generated-office-N")
    if args.trials < 1:
        ap.error("--trials must be >= 1")
    n = int(args.site.removeprefix("generated-office-"))
    tmp = Path(tempfile.mkdtemp(prefix="seek-bench-cancel-"))
    site = tmp / "site.json"
    site.write_text(json.dumps(_office(n)))
    db = args.db or f"sqlite:///{tmp / 'bench.db'}"
    token = "seek_bench_" + os.urandom(16).hex()
    load_before = _loadavg()
    port = _free_port()
    proc = start_server(db, port, site, token, tmp, args.pace, 1, 1, 1)
    try:
        base = f"http://127.0.0.1:{port}"
        with httpx.Client(
            base_url=base, headers={"Authorization": f"Bearer {token}"}, timeout=60.0
        ) as c:
            site_id = int(c.get("/api/sites").json()[0]["id"])
            cold_s = _start_phase(c, site_id)
            start_s = _start_phase(c, site_id)
            trials = []
            for k in range(args.trials):
                delay = args.span * start_s * (k + 0.5) / args.trials
                trials.append(trial(c, site_id, delay, k))
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except Exception:
            proc.kill()
    finals = [t["final_s"] for t in trials]
    stored = [t["final_event_s"] for t in trials if t["final_event_s"] is not None]
    result = {
        "site": args.site,
        "database": db.split(":", 1)[0],
        "pace": args.pace,
        "span": args.span,
        "cpus": os.cpu_count(),
        "first_start_s": round(cold_s, 3),
        "start_phase_s": round(start_s, 3),
        "cancelled_while_starting": sum(not t["moving_before_cancel"] for t in trials),
        "trials": trials,
        "cancelled": sum(t["final_status"] == "cancelled" for t in trials),
        "answered_cancelled": sum(t["answered_status"] == "cancelled" for t in trials),
        "cancel_to_final_s": _summary(finals),
        "cancel_to_stored_state_s": _summary(stored) if stored else None,
        "within_1s": sum(x <= 1.0 for x in finals),
        "loadavg_before": load_before,
        "loadavg_after": _loadavg(),
        "command": _safe_command(argv),
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
