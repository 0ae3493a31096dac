"""`seek serve --api-processes 2`: two API processes on one port (SO_REUSEPORT), one worker,
real HTTP, on SQLite and PostgreSQL: connections land on both processes, a mission created
through either runs and reads the same through both, and SIGTERM stops every process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.bench.api import _children, _free_port, _is_api_replica, _listeners
from tests.support import three_room_dict

ROOT = Path(__file__).resolve().parents[3]
TOKEN = "seek_test_admin_token_api_processes"


def _server_ports_by_pid(pids: list[int], port: int) -> dict[int, set[int]]:
    """For each pid: the client ports of its established connections on `port`."""
    inodes: dict[str, int] = {}
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                link = os.readlink(fd)
            except OSError:
                continue
            if link.startswith("socket:["):
                inodes[link[8:-1]] = pid
    out: dict[int, set[int]] = {pid: set() for pid in pids}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for row in Path(table).read_text().splitlines()[1:]:
            f = row.split()
            if f[3] == "01" and int(f[1].rsplit(":", 1)[1], 16) == port and f[9] in inodes:
                out[inodes[f[9]]].add(int(f[2].rsplit(":", 1)[1], 16))
    return out


@pytest.mark.slow
def test_two_api_processes_share_the_port_and_the_missions(db_url: str, tmp_path: Path) -> None:
    site = tmp_path / "site.json"
    site.write_text(json.dumps(three_room_dict()))
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SEEK_ADMIN_TOKEN": TOKEN,
           "SEEK_DATA_DIR": str(tmp_path / "data"), "HF_HUB_OFFLINE": "1"}  # fmt: skip
    log = (tmp_path / "serve.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--db", db_url, "--port", str(port),
         "--site", str(site), "--pace", "0", "--workers", "1", "--api-processes", "2"],
        env=env, stdout=log, stderr=log,
    )  # fmt: skip
    clients: list[httpx.Client] = []
    try:
        deadline = time.monotonic() + 240
        while True:
            assert proc.poll() is None, (tmp_path / "serve.log").read_text()[-3000:]
            try:
                up = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200
            except httpx.HTTPError:
                up = False
            if up and _listeners(port) >= 2:
                break
            assert time.monotonic() < deadline, "seek serve --api-processes 2 did not start"
            time.sleep(0.2)
        replicas = [k for k in _children(proc.pid) if _is_api_replica(k)]
        assert len(replicas) == 1
        pids = [proc.pid, replicas[0]]
        # 16 connections: the kernel hashes each to one of the two listening sockets
        h = {"Authorization": f"Bearer {TOKEN}"}
        where: dict[int, httpx.Client] = {}
        for _ in range(16):
            c = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers=h, timeout=30)
            r = c.get("/api/sites")
            assert r.status_code == 200
            clients.append(c)
            where[r.extensions["network_stream"].get_extra_info("client_addr")[1]] = c
        served = _server_ports_by_pid(pids, port)
        assert all(served[pid] for pid in pids), served  # both processes hold connections
        on = {pid: where[next(iter(served[pid] & set(where)))] for pid in pids}
        site_id = int(on[pids[0]].get("/api/sites").json()[0]["id"])
        made = []
        for pid in pids:  # one mission created through each process
            body = {"site_id": site_id, "target": "fire extinguisher", "start": {"room": "r-hall"}}
            r = on[pid].post("/api/missions", json=body)
            assert r.status_code == 201, r.text
            made.append(r.json())
        deadline = time.monotonic() + 240
        for m in made:
            while True:  # read through the other process than the one that created it
                other = on[pids[1]] if m is made[0] else on[pids[0]]
                got = other.get(f"/api/missions/{m['id']}").json()
                if got["status"] not in ("queued", "running"):
                    break
                assert time.monotonic() < deadline, f"mission stuck {got['status']}"
                time.sleep(0.2)
            assert got["status"] in ("succeeded", "not_found"), got
            for key in ("target_resolved", "start", "created_at", "prior", "robot"):
                assert got[key] == m[key]  # the creating process's answer, read elsewhere
            assert on[pids[0]].get(f"/api/missions/{m['id']}").json() == (
                on[pids[1]].get(f"/api/missions/{m['id']}").json()
            )
    finally:
        for c in clients:
            c.close()
        kids = _children(proc.pid)
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            raise
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{k}").exists() and _alive(k) for k in kids):
        assert time.monotonic() < deadline, "a replica or worker outlived seek serve"
        time.sleep(0.1)


def _alive(pid: int) -> Any:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
