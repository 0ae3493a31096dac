"""API latency under load: `POST /api/missions` and `GET /api/missions/{id}` with N clients.

    python -m server.bench.api [--clients 50] [--requests 20] [--pace 1] [--db URL] [--json]
    python -m server.bench.api --sustained 16 [--pace 1] [--site demo]

Starts `seek serve` in a subprocess (its own process, so the load generator does not share
its interpreter) with `--workers` worker processes (default 1) that run the missions, on a
fresh SQLite database (or `--db`) with a three-room site (or `--site`),
then runs `--clients` concurrent asyncio clients; each does `--requests` rounds of
POST a mission + GET it. The missions really run (simulated robot, up to
`--max-missions` at once, the rest queued), so the API is measured while missions execute.
Prints median / p90 / p99 / max per endpoint, throughput and how many missions ran at once.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

THREE_ROOMS: dict[str, Any] = {
    "schema": "seek.site/v1",
    "name": "bench three rooms",
    "floors": [{"id": "F1", "elevation": 0.0, "height": 2.8}],
    "rooms": [
        {"id": "r-kitchen", "label": "kitchen", "floor": "F1",
         "polygon": [[0, 0], [6, 0], [6, 4], [0, 4]]},
        {"id": "r-hall", "label": "Corridor 2.01", "floor": "F1",
         "center": [8.0, 2.0, 1.4], "size": [4.0, 2.0, 2.8]},
        {"id": "r-office", "label": "office", "floor": "F1",
         "polygon": [[10, 0], [14, 0], [14, 4], [10, 4]]},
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _percentile(xs: list[float], q: float) -> float:
    ys = sorted(xs)
    return ys[min(len(ys) - 1, int(round(q * (len(ys) - 1))))]


def _summary(xs: list[float]) -> dict[str, float]:
    return {
        "n": len(xs),
        "median_ms": round(statistics.median(xs) * 1000, 2),
        "p90_ms": round(_percentile(xs, 0.90) * 1000, 2),
        "p99_ms": round(_percentile(xs, 0.99) * 1000, 2),
        "max_ms": round(max(xs) * 1000, 2),
    }


def _cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a process (Linux /proc), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _children(pid: int) -> list[int]:
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except (OSError, ValueError):
        return []


def _is_api_replica(pid: int) -> bool:
    """A child of `seek serve` that is one of its `--api-processes` replicas (not a worker)."""
    try:
        return b"--replica" in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
    except OSError:
        return False


def _cpu_tree(pid: int) -> tuple[float | None, float | None]:
    """`(API processes' CPU s, worker processes' CPU s)`: `seek serve` and its API
    replicas, and its worker processes."""
    own = _cpu_seconds(pid)
    kids = _children(pid)
    api = [c for c in (_cpu_seconds(k) for k in kids if _is_api_replica(k)) if c is not None]
    work = [c for c in (_cpu_seconds(k) for k in kids if not _is_api_replica(k)) if c is not None]
    return (None if own is None else own + sum(api)), (sum(work) if work else None)


def _listeners(port: int) -> int:
    """Sockets listening on `port` (Linux /proc/net/tcp and tcp6; 0 elsewhere)."""
    n = 0
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            f = row.split()
            if len(f) > 3 and f[3] == "0A" and int(f[1].rsplit(":", 1)[1], 16) == port:
                n += 1
    return n


def start_server(
    db: str,
    port: int,
    site: Path,
    token: str,
    data: Path,
    pace: float,
    max_missions: int,
    workers: int = 1,
    api_processes: int = 1,
) -> subprocess.Popen[bytes]:
    env = {**os.environ, "SEEK_ADMIN_TOKEN": token, "SEEK_DATA_DIR": str(data),
           "HF_HUB_OFFLINE": "1"}  # fmt: skip
    cmd = [sys.executable, "-m", "server.cli.main", "serve", "--db", db, "--port", str(port),
           "--site", str(site), "--pace", str(pace),
           "--max-missions", str(max_missions), "--workers", str(workers),
           "--api-processes", str(api_processes)]  # fmt: skip
    log_file = open(data / "server.log", "wb")  # noqa: SIM115 - the child keeps it
    proc = subprocess.Popen(cmd, env=env, stdout=log_file, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 300  # a loaded machine takes long to import torch
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError("seek serve exited during start-up")
        try:
            up = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200
            # every API process listening, or the first connections would all go to one
            if up and (api_processes == 1 or _listeners(port) >= api_processes):
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("seek serve did not answer /health within 300 s")


async def _until_a_mission_runs(
    client: httpx.AsyncClient, site_id: int, start: dict[str, Any]
) -> None:
    """Start one mission and wait until a worker runs it (workers load the RSN first), so
    the API is measured while missions execute, not while the workers are still starting."""
    body = {"site_id": site_id, "target": "fire extinguisher", "seed": 10**6, **start}
    r = await client.post("/api/missions", json=body)
    r.raise_for_status()
    deadline = time.monotonic() + 900
    while time.monotonic() < deadline:
        if int((await client.get("/health")).json()["missions_executing"]) >= 1:
            return
        await asyncio.sleep(0.5)
    raise RuntimeError("no worker ran a mission within 900 s")


class RawHttp:
    """A minimal HTTP/1.1 keep-alive client for the load generator (`--client raw`): one
    connection per concurrent request slot, requests written as bytes, responses read by
    their Content-Length. httpx spends about 4-5 ms of CPU per request on this host, more
    than the API process; on 2 shared cores the load generator then takes the CPU the
    server would use. This one exists to tell the two costs apart, not to replace httpx
    (the headline runs keep httpx)."""

    def __init__(self, base: str, token: str, connections: int) -> None:
        host_port = base.split("://", 1)[1].rstrip("/")
        self.host, _, port = host_port.partition(":")
        self.port = int(port or 80)
        self._auth = f"Authorization: Bearer {token}\r\n".encode()
        self._free: asyncio.Queue[tuple[asyncio.StreamReader, asyncio.StreamWriter] | None] = (
            asyncio.Queue()
        )
        for _ in range(connections):
            self._free.put_nowait(None)  # opened on first use
        self.reconnects = 0

    async def _open(self) -> tuple[asyncio.StreamReader, asyncio.StreamWriter]:
        return await asyncio.open_connection(self.host, self.port)

    async def request(self, method: str, path: str, body: Any = None) -> tuple[int, bytes]:
        """`(status, body)`; a connection the server closed while idle is reopened once."""
        conn = await self._free.get()
        try:
            for attempt in (0, 1):
                if conn is None:
                    conn = await self._open()
                try:
                    status, data = await self._exchange(conn, method, path, body)
                    return status, data
                except (asyncio.IncompleteReadError, ConnectionError):
                    conn[1].close()
                    conn = None
                    if attempt:
                        raise
                    self.reconnects += 1
            raise AssertionError("unreachable")
        finally:
            self._free.put_nowait(conn)

    async def _exchange(
        self, conn: tuple[asyncio.StreamReader, asyncio.StreamWriter], method: str, path: str,
        body: Any,
    ) -> tuple[int, bytes]:  # fmt: skip
        reader, writer = conn
        payload = b"" if body is None else json.dumps(body).encode()
        head = f"{method} {path} HTTP/1.1\r\nHost: {self.host}\r\n".encode() + self._auth
        if body is not None:
            head += b"Content-Type: application/json\r\n"
        head += b"Content-Length: %d\r\n\r\n" % len(payload)
        writer.write(head + payload)
        raw = await reader.readuntil(b"\r\n\r\n")
        lines = raw.split(b"\r\n")
        status = int(lines[0].split(b" ", 2)[1])
        length = None
        for line in lines[1:]:
            name, _, value = line.partition(b":")
            name = name.strip().lower()
            if name == b"content-length":
                length = int(value)
            elif name == b"transfer-encoding":
                raise RuntimeError("chunked responses are not supported by --client raw")
        return status, await reader.readexactly(length or 0)

    async def close(self) -> None:
        while not self._free.empty():
            conn = self._free.get_nowait()
            if conn is not None:
                conn[1].close()


async def load(
    base: str,
    token: str,
    site_id: int,
    clients: int,
    rounds: int,
    start: dict[str, Any],
    *,
    rate: float | None = None,
    server_pid: int | None = None,
    raw_client: bool = False,
) -> dict[str, Any]:
    """The latency run. Closed loop (default): `clients` clients each do `rounds` POST+GET
    rounds back to back. Open loop (`rate` requests/s): the same `clients * rounds` rounds
    start on a fixed schedule (a round every 2 / `rate` s: its POST and GET are two
    requests) over at most `clients` connections; a request's latency runs from its
    scheduled start, so waiting for a free connection counts (no coordinated omission).

    With `server_pid`, CPU seconds over the timed phase only: the API process, its worker
    processes, and this process (the load generator, which shares the host's cores).
    `raw_client`: the timed requests go through `RawHttp` instead of httpx."""
    post_lat: list[float] = []
    get_lat: list[float] = []
    errors: dict[str, int] = {}
    most_executing = 0
    # Idle connections are dropped before uvicorn's 5 s keep-alive timeout closes them, so a
    # request never races the server closing its connection.
    limits = httpx.Limits(
        max_connections=clients + 1, max_keepalive_connections=clients + 1, keepalive_expiry=2.0
    )
    headers = {"Authorization": f"Bearer {token}"}
    async with httpx.AsyncClient(
        base_url=base, headers=headers, limits=limits, timeout=60
    ) as client:
        # The RSN loads in the background at start; wait for it via the belief route.
        await client.get(
            f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"}, timeout=900
        )

        await _until_a_mission_runs(client, site_id, start)
        raw = RawHttp(base, token, clients) if raw_client else None

        async def send(method: str, path: str, body: Any = None) -> tuple[int, Any]:
            """`(status, parsed JSON body or None)` through httpx or `RawHttp`."""
            if raw is not None:
                status, data = await raw.request(method, path, body)
                return status, (json.loads(data) if status == 201 else None)
            r = await client.request(method, path, json=body)
            return r.status_code, (r.json() if r.status_code == 201 else None)

        def count(key: str) -> None:
            errors[key] = errors.get(key, 0) + 1

        async def timed_request(
            method: str, path: str, body: Any, t: float, lat: list[float], want: int
        ) -> tuple[bool, Any]:
            """One request whose latency counts from `t` into `lat`; `(False, None)` after
            an error (counted in `errors` by method and exception or status)."""
            try:
                status, data = await send(method, path, body)
            except (httpx.HTTPError, OSError, asyncio.IncompleteReadError) as exc:
                count(f"{method} {type(exc).__name__}")
                return False, None
            lat.append(time.perf_counter() - t)
            if status != want:
                count(f"{method} {status}")
                return False, None
            return True, data

        async def one_round(k: int, i: int, t: float) -> None:
            """POST a mission then GET it; the POST's latency counts from `t`."""
            body = {"site_id": site_id, "target": "fire extinguisher",
                    "seed": k * rounds + i, **start}  # fmt: skip
            ok, made = await timed_request("POST", "/api/missions", body, t, post_lat, 201)
            if ok:
                path = f"/api/missions/{made['id']}"
                await timed_request("GET", path, None, time.perf_counter(), get_lat, 200)

        async def worker(k: int) -> None:  # closed loop: the next round when one ends
            for i in range(rounds):
                await one_round(k, i, time.perf_counter())

        async def scheduled(t0: float) -> None:  # open loop: rounds on a fixed schedule
            slots = asyncio.Semaphore(clients)  # at most `clients` connections in use
            interval = 2.0 / float(rate or 1.0)

            async def timed(n: int) -> None:
                due = t0 + n * interval
                await asyncio.sleep(max(0.0, due - time.perf_counter()))
                async with slots:
                    await one_round(n % clients, n // clients, due)

            await asyncio.gather(*(timed(n) for n in range(clients * rounds)))

        async def watch(stop: asyncio.Event) -> None:
            nonlocal most_executing
            while not stop.is_set():
                h = (await client.get("/health")).json()
                most_executing = max(most_executing, int(h["missions_executing"]))
                await asyncio.sleep(0.25)

        stop = asyncio.Event()
        watcher = asyncio.create_task(watch(stop))
        cpu0 = _cpu_tree(server_pid) if server_pid else (None, None)
        own0 = time.process_time()
        t0 = time.perf_counter()
        if rate:
            await scheduled(t0)
        else:
            await asyncio.gather(*(worker(k) for k in range(clients)))
        wall = time.perf_counter() - t0
        own = time.process_time() - own0
        cpu1 = _cpu_tree(server_pid) if server_pid else (None, None)
        stop.set()
        await watcher
        if raw is not None:
            await raw.close()
    n = len(post_lat) + len(get_lat)
    api_cpu = _delta(cpu0[0], cpu1[0])
    return {
        "clients": clients,
        "rounds_per_client": rounds,
        "mode": "open-loop" if rate else "closed-loop",
        "load_generator": "raw" if raw_client else "httpx",
        "reconnects": None if raw is None else raw.reconnects,
        "rate_per_s": rate,
        "wall_s": round(wall, 2),
        "requests_per_s": round(n / wall, 1),
        "post_missions": _summary(post_lat),
        "get_mission": _summary(get_lat),
        "errors": errors,
        "most_missions_executing": most_executing,
        # CPU over the timed phase: the API process, its workers, the load generator
        "api_cpu_s": api_cpu,
        "workers_cpu_timed_s": _delta(cpu0[1], cpu1[1]),
        "client_cpu_s": round(own, 2),
        "api_cpu_ms_per_request": None if api_cpu is None or not n else round(api_cpu / n * 1e3, 2),
        "client_cpu_ms_per_request": round(own / n * 1e3, 2) if n else None,
    }


def _delta(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else round(b - a, 2)


def sustained(
    base: str, token: str, site_id: int, missions: int, start: dict[str, Any]
) -> dict[str, Any]:
    """Start `missions` missions at once; poll the API from one client until all end.

    Reports how many executed at once, each mission's real-time factor (mission time /
    wall time: at pace 1 a mission that kept up is at 1.0) and the API latency meanwhile.
    """
    h = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=base, headers=h, timeout=60) as c:
        c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"}, timeout=900)
        ids = []
        for k in range(missions):
            body = {"site_id": site_id, "target": "fire extinguisher",
                    "seed": k, **start}  # fmt: skip
            r = c.post("/api/missions", json=body)
            ids.append(r.json()["id"])
        lat: list[float] = []
        most = 0
        worker_rtf: list[float] = []  # the workers' own mean real-time factor, per sample
        steps_per_s: list[float] = []  # all workers' steps written per second, per sample
        t0 = time.perf_counter()
        while True:
            t = time.perf_counter()
            most = max(most, int(c.get("/health").json()["missions_executing"]))
            lat.append(time.perf_counter() - t)
            t = time.perf_counter()
            rows = [c.get(f"/api/missions/{i}").json() for i in ids]
            lat.append((time.perf_counter() - t) / len(ids))
            if all(m["status"] not in ("queued", "running") for m in rows):
                break
            workers = c.get("/api/workers").json()  # not timed: what the workers report
            rtfs = [w["real_time_factor_mean"] for w in workers if w["missions_running"]]
            if rtfs and all(isinstance(x, int | float) for x in rtfs):
                worker_rtf.append(statistics.fmean(rtfs))
            if workers:
                steps_per_s.append(sum(float(w["steps_per_s"]) for w in workers))
            time.sleep(0.1)
        wall = time.perf_counter() - t0
    factors = sorted(float(m["result"].get("real_time_factor") or 0.0) for m in rows)
    return {
        "missions": missions,
        "most_missions_executing": most,
        "statuses": {s: sum(m["status"] == s for m in rows) for s in {m["status"] for m in rows}},
        "real_time_factor_min": round(factors[0], 3),
        "real_time_factor_median": round(statistics.median(factors), 3),
        "wall_s": round(wall, 1),
        "api_while_running": _summary(lat),
        # GET /api/workers while missions ran: the lowest and the median of the workers' mean
        # real-time factor of their running missions, and the most steps/s they wrote
        "worker_real_time_factor_mean_min": round(min(worker_rtf), 3) if worker_rtf else None,
        "worker_real_time_factor_mean_median": (
            round(statistics.median(worker_rtf), 3) if worker_rtf else None
        ),
        "worker_steps_per_s_max": round(max(steps_per_s), 2) if steps_per_s else None,
        "errors": {},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="seek bench api", description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50, help="Concurrent clients (default 50).")
    ap.add_argument("--requests", type=int, default=20, help="POST+GET rounds per client.")
    ap.add_argument("--pace", type=float, default=1.0, help="Mission real-time factor.")
    ap.add_argument(
        "--max-missions", type=int, default=8, help="Missions each worker runs at once."
    )
    ap.add_argument(
        "--workers", type=int, default=1, help="Worker processes seek serve starts (default 1)."
    )
    ap.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="R",
        help="Open loop instead of closed: R requests/s (POST+GET rounds on a fixed schedule) "
        "over at most --clients connections; latency counts from each scheduled start.",
    )
    ap.add_argument(
        "--api-processes",
        type=int,
        default=1,
        help="API processes seek serve runs on the port (default 1; see seek serve).",
    )
    ap.add_argument(
        "--client",
        choices=("httpx", "raw"),
        default="httpx",
        help="Load generator for the timed requests: httpx (default, the headline runs) or "
        "raw (a minimal HTTP/1.1 client using far less CPU; to separate server from client).",
    )
    ap.add_argument("--db", default=None, help="Database URL (default: a fresh SQLite file).")
    ap.add_argument("--json", action="store_true", help="Print the result as JSON only.")
    ap.add_argument(
        "--out", type=Path, default=None, help="Also write the result as JSON to this file."
    )
    ap.add_argument(
        "--site",
        default=None,
        help="Site file, 'demo', or generated-office-N (a generated dev office of N rooms; "
        "default: a three-room site).",
    )
    ap.add_argument(
        "--sustained",
        type=int,
        default=0,
        metavar="N",
        help="Instead of the latency run: start N missions at once (max-missions = N) and "
        "report their real-time factors and the API latency meanwhile.",
    )
    args = ap.parse_args(argv)
    if args.clients < 1 or args.requests < 1:
        ap.error("--clients and --requests must be >= 1")
    if args.rate is not None and args.rate <= 0:
        ap.error("--rate must be > 0")
    tmp = Path(tempfile.mkdtemp(prefix="seek-bench-api-"))
    site = tmp / "site.json"
    start: dict[str, Any] = {}
    if args.site and args.site.startswith("generated-office-"):
        # a dev building of the generator (seed 0), e.g. generated-office-500: the largest
        # site the default limits allow (site_max_rooms 500), 50 rooms per floor
        from mission.generate import GeneratorParams, generate_site

        n = int(args.site.removeprefix("generated-office-"))
        doc = generate_site(
            GeneratorParams(kind="office", n_rooms=n, floors=max(1, -(-n // 50)), seed=0)
        ).to_dict()
        doc["name"] = f"generated office, {n} rooms (dev seed 0)"
        site.write_text(json.dumps(doc))
    elif args.site:
        from storage.files import resolve_site

        site.write_text(Path(resolve_site(args.site)).read_text(encoding="utf-8"))
    else:
        site.write_text(json.dumps(THREE_ROOMS))
        start = {"start": {"room": "r-office"}}  # the far end from the extinguisher
    db = args.db or f"sqlite:///{tmp / 'bench.db'}"
    token = "seek_bench_" + os.urandom(16).hex()
    port = _free_port()
    max_missions = args.max_missions
    if args.sustained > 0:  # every mission runs at once, spread over the workers
        max_missions = -(-args.sustained // max(1, args.workers))
    proc = start_server(
        db, port, site, token, tmp, args.pace, max_missions, args.workers, args.api_processes
    )
    try:
        base = f"http://127.0.0.1:{port}"
        sites = httpx.get(f"{base}/api/sites", headers={"Authorization": f"Bearer {token}"})
        site_id = int(sites.json()[0]["id"])
        cpu0, wcpu0 = _cpu_tree(proc.pid)
        if args.sustained > 0:
            result = sustained(base, token, site_id, args.sustained, start)
        else:
            result = asyncio.run(
                load(
                    base, token, site_id, args.clients, args.requests, start,
                    rate=args.rate, server_pid=proc.pid, raw_client=args.client == "raw",
                )
            )  # fmt: skip
        cpu1, wcpu1 = _cpu_tree(proc.pid)
        result.update(
            {
                "database": db.split(":", 1)[0],
                "pace": args.pace,
                "cpus": os.cpu_count(),
                "load_average_1m": round(os.getloadavg()[0], 2),
                "workers": args.workers,
                "api_processes": args.api_processes,
                "max_missions_per_worker": max_missions,
                # CPU from /health answering to the end: the API process (with its start-up:
                # the RSN and resolver loading in the background) and its worker processes;
                # the timed phase alone is `api_cpu_s` / `workers_cpu_timed_s`
                "server_cpu_s": None if cpu0 is None or cpu1 is None else round(cpu1 - cpu0, 2),
                "workers_cpu_s": None
                if wcpu0 is None or wcpu1 is None
                else round(wcpu1 - wcpu0, 2),
            }
        )
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
    result["command"] = "seek bench api " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.db:
        result["database"] = "postgresql" if args.db.startswith("postgres") else "sqlite"
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))
    return 0 if not result["errors"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
