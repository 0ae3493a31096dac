"""Shutdown in bounded time: SIGTERM to `seek serve` with N queued missions (default 1,000).

    seek bench shutdown [--missions 1000] [--db URL] [--json] [--out FILE]
    python -m server.bench.shutdown ...      (the same)
    python -m server.bench.shutdown --report RESULT.json ... [--doc docs/server.md]

Starts `seek serve` in its own process on a fresh SQLite file (or `--db URL`) with one
worker process that runs one mission at a time (`--max-missions 1`) at a slow pace
(`--pace 0.05`), so one mission runs and the other N - 1 stay queued. Queues N missions
through `POST /api/missions` (16 clients), waits until the worker runs one, sends SIGTERM
and measures the time until the process has exited. Then it reads the database: every
mission must be `interrupted`, its events ending with `state` `interrupted` and `result`
(seq without gaps), and no worker process of the server may be left. The goal (issue 16,
point 6) is an exit within 5 s.

`--report` prints the Markdown table of result files (every row names its command and
load average); `--doc FILE` writes it between the `<!-- shutdown-bench-table ... -->` and
`<!-- /shutdown-bench-table -->` lines of FILE.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

GOAL_S = 5.0
"""Issue 16, point 6: SIGTERM with 1,000 queued missions finishes within 5 s."""

THREE_ROOMS: dict[str, Any] = {
    "schema": "seek.site/v1",
    "name": "bench three rooms",
    "rooms": [
        {"id": "r-kitchen", "label": "kitchen", "polygon": [[0, 0], [6, 0], [6, 4], [0, 4]]},
        {"id": "r-hall", "label": "hall", "center": [8.0, 2.0, 1.4], "size": [4.0, 2.0, 2.8]},
        {"id": "r-office", "label": "office", "polygon": [[10, 0], [14, 0], [14, 4], [10, 4]]},
    ],
    "connections": [
        {"rooms": ["r-kitchen", "r-hall"], "position": [6.0, 2.0], "width": 0.9},
        {"rooms": ["r-hall", "r-office"], "position": [10.0, 2.0], "width": 0.9},
    ],
    "objects": [
        {"id": "fe-1", "label": "fire extinguisher", "room": "r-kitchen",
         "position": [5.6, 0.3, 0.4], "size": [0.2, 0.2, 0.6]},
    ],
}  # fmt: skip

BEGIN = "<!-- shutdown-bench-table"
END = "<!-- /shutdown-bench-table -->"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except (OSError, ValueError):
        return []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


def _database(url: str) -> str:
    return "postgresql" if url.startswith("postgresql") else "sqlite"


def _safe_command(argv: list[str]) -> str:
    """The command as run (a password in a --db URL hidden)."""
    text = "seek bench shutdown " + " ".join(shlex.quote(a) for a in argv)
    return re.sub(r"://([^:/@\s]+):[^@\s]+@", r"://\1:***@", text).strip()


async def _queue(url: str, token: str, site_id: int, n: int, clients: int = 16) -> list[str]:
    ids: list[str] = []
    todo = iter(range(n))
    headers = {"Authorization": f"Bearer {token}"}

    async def client() -> None:
        async with httpx.AsyncClient(base_url=url, headers=headers, timeout=60) as c:
            for k in todo:
                body = {"site_id": site_id, "target": "fire extinguisher", "seed": k,
                        "start": {"room": "r-office"}}  # fmt: skip
                r = await c.post("/api/missions", json=body)
                r.raise_for_status()
                ids.append(str(r.json()["id"]))

    await asyncio.gather(*(client() for _ in range(clients)))
    return ids


def _counts(db: str) -> dict[str, int]:
    """Missions queued and running (a read of the database beside the server)."""
    from storage.repo import Store

    store = Store.open(db)
    try:
        return {s: int(store.count_status(s)) for s in ("queued", "running")}
    finally:
        store.close()


def _check(db: str, ids: list[str]) -> dict[str, Any]:
    """Statuses of the bench's missions and whether each one's events end the stream."""
    from storage.repo import Store

    store = Store.open(db)
    try:
        statuses: dict[str, int] = {}
        complete = 0
        for mid in ids:
            m = store.get_mission(mid)
            status = "missing" if m is None else str(m.status)
            statuses[status] = statuses.get(status, 0) + 1
            evs = store.events_after(mid, 0)
            if (
                [e.seq for e in evs] == list(range(1, len(evs) + 1))
                and len(evs) >= 3
                and evs[-2].type == "state"
                and evs[-2].payload.get("status") == "interrupted"
                and evs[-1].type == "result"
            ):
                complete += 1
        return {"statuses": statuses, "events_complete": complete}
    finally:
        store.close()


def run(
    missions: int,
    db: str | None,
    shutdown_seconds: float | None,
    up_timeout: float = 900.0,
) -> dict[str, Any]:
    tmp = Path(tempfile.mkdtemp(prefix="seek-bench-shutdown-"))
    site = tmp / "site.json"
    site.write_text(json.dumps(THREE_ROOMS))
    db = db or f"sqlite:///{tmp / 'bench.db'}"
    token = "seek_bench_" + os.urandom(16).hex()
    port = _free_port()
    url = f"http://127.0.0.1:{port}"
    env = {**os.environ, "SEEK_ADMIN_TOKEN": token, "SEEK_DATA_DIR": str(tmp / "data"),
           "HF_HUB_OFFLINE": "1"}  # fmt: skip
    if shutdown_seconds is not None:
        env["SEEK_SHUTDOWN_SECONDS"] = str(shutdown_seconds)
    here = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--db", db, "--port", str(port),
           "--site", str(site), "--pace", "0.05", "--max-missions", "1",
           "--workers", "1"]  # fmt: skip
    log_path = tmp / "server.log"
    with log_path.open("wb") as log_file:
        proc = subprocess.Popen(cmd, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + up_timeout
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"seek serve exited: {log_path.read_text()[-2000:]}")
            try:
                if httpx.get(url + "/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError("seek serve did not answer /health")
            time.sleep(0.2)
        h = {"Authorization": f"Bearer {token}"}
        sites = httpx.get(url + "/api/sites", headers=h, timeout=30).json()
        site_id = int(sites[0]["id"])
        t0 = time.monotonic()
        ids = asyncio.run(_queue(url, token, site_id, missions))
        queue_s = time.monotonic() - t0
        # the worker loads its models first; measure with a mission running, as in use
        while int(httpx.get(url + "/health", timeout=10).json()["missions_executing"]) < 1:
            if time.monotonic() > deadline:
                raise RuntimeError("no worker ran a mission")
            time.sleep(0.5)
        at_sigterm = _counts(db)
        workers = _children(proc.pid)
        load = os.getloadavg()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=120)
        exit_s = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    left = [p for p in workers if _alive(p)]
    log = log_path.read_text(errors="replace")
    m = re.search(r"workers stopped in ([\d.]+) s; (\d+) queued missions marked interrupted "
                  r"in ([\d.]+) s", log)  # fmt: skip
    checked = _check(db, ids)
    return {
        "bench": "shutdown",
        "database": _database(db),
        "missions": missions,
        "at_sigterm": at_sigterm,
        "workers": 1,
        "shutdown_seconds": shutdown_seconds,
        "queue_s": round(queue_s, 2),
        "exit_s": round(exit_s, 3),
        "exit_code": code,
        "workers_stop_s": float(m.group(1)) if m else None,
        "marked_interrupted": int(m.group(2)) if m else None,
        "mark_s": float(m.group(3)) if m else None,
        "worker_processes_left": len(left),
        **checked,
        "all_interrupted": checked["statuses"] == {"interrupted": missions}
        and checked["events_complete"] == missions,
        "goal_s": GOAL_S,
        "met": exit_s <= GOAL_S and checked["statuses"] == {"interrupted": missions} and not left,
        "load_average_1m": round(load[0], 2),
        "load_average_5m": round(load[1], 2),
        "cpus": os.cpu_count(),
    }


def table(results: list[dict[str, Any]]) -> str:
    """The Markdown table of `seek bench shutdown` results, one row per run."""
    out = [
        "| database | missions | load avg (1 min / 5 min) | SIGTERM -> exit (s) | workers "
        "stopped / queued marked (s) | statuses after | events end the stream | goal 5 s "
        "| command |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(results, key=lambda r: (r["database"], r["missions"], r["exit_s"])):
        st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
        stop = "-" if r.get("workers_stop_s") is None else f"{r['workers_stop_s']:.1f}"
        mark = "-" if r.get("mark_s") is None else f"{r['mark_s']:.2f}"
        out.append(
            f"| {r['database']} | {r['missions']} | {r['load_average_1m']} / "
            f"{r['load_average_5m']} | {r['exit_s']:.2f} | {stop} / {mark} | {st} | "
            f"{r['events_complete']} of {r['missions']} | {'met' if r['met'] else 'not met'} "
            f"| `{r.get('command', '')}` |"
        )
    return "\n".join(out)


def write_doc(doc: Path, text: str, begin: str = BEGIN, end_marker: str = END) -> None:
    """Replace the lines between a table's markers in `doc` (this bench's by default) by
    `text`; `seek bench cancel` writes its table through this too."""
    lines = doc.read_text(encoding="utf-8").splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.startswith(begin))
    end = next(i for i, line in enumerate(lines) if line.startswith(end_marker) and i > start)
    lines[start + 1 : end] = ["\n", text + "\n", "\n"]
    doc.write_text("".join(lines), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ap = argparse.ArgumentParser(prog="seek bench shutdown", description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=1000, help="Missions queued (default 1000).")
    ap.add_argument("--db", default=None, help="Database URL (default: a fresh SQLite file).")
    ap.add_argument(
        "--shutdown-seconds",
        type=float,
        default=None,
        help="SEEK_SHUTDOWN_SECONDS for the server (default: the server's own, 3 s).",
    )
    ap.add_argument("--json", action="store_true", help="Print the result as JSON only.")
    ap.add_argument("--out", type=Path, default=None, help="Also write the result here.")
    ap.add_argument(
        "--report", nargs="+", type=Path, default=None, metavar="RESULT",
        help="Print the table of these result files instead of running.",
    )  # fmt: skip
    ap.add_argument("--doc", type=Path, default=None, help="With --report: write it into FILE.")
    args = ap.parse_args(argv)
    if args.report:
        text = table([json.loads(p.read_text()) for p in args.report])
        if args.doc:
            write_doc(args.doc, text)
        print(text)
        return 0
    if args.missions < 1:
        ap.error("--missions must be >= 1")
    result = run(args.missions, args.db, args.shutdown_seconds)
    result["command"] = _safe_command(argv)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(table([result]))
    return 0 if result["all_interrupted"] and not result["worker_processes_left"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
