"""Two API replicas and two workers on one database, as real processes (uvicorn, `seek
worker`): a mission created through replica A runs on some worker and streams complete and
in order from replica B; a worker killed mid-mission leaves it `interrupted`; the other
worker goes on. PostgreSQL (LISTEN/NOTIFY wakes the streams) and SQLite (short poll)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.support import three_room_dict

ROOT = Path(__file__).resolve().parents[2]
ADMIN = "seek_test_admin_token_for_the_replica_test"
H = {"Authorization": f"Bearer {ADMIN}"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env(tmp: Path, db: str) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        PYTHONPATH=str(ROOT),
        SEEK_DATA_DIR=str(tmp / "data"),
        SEEK_DATABASE_URL=db,
        SEEK_ADMIN_TOKEN=ADMIN,
        SEEK_EVENT_FLUSH_SECONDS="0.2",
        HF_HUB_OFFLINE="1",
    )
    return env


def _spawn(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    out = log.open("wb")
    return subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", *args], env=env, stdout=out, stderr=out
    )


def _wait_up(url: str, proc: subprocess.Popen[bytes], log: Path, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"{url} exited: {log.read_text()[-2000:]}")
        try:
            if httpx.get(url + "/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"{url} did not come up: {log.read_text()[-2000:]}")


def _sse(url: str, mission_id: str, timeout: float = 180) -> list[dict[str, Any]]:
    out = []
    with httpx.stream(
        "GET",
        f"{url}/api/missions/{mission_id}/events",
        headers={**H, "Accept": "text/event-stream"},
        timeout=timeout,
    ) as r:
        assert r.status_code == 200
        for line in r.iter_lines():
            if line.startswith("data: "):
                out.append(json.loads(line[6:]))
    return out


def _mission(url: str, site_id: int, target: str, room: str = "r-hall") -> str:
    r = httpx.post(
        f"{url}/api/missions",
        headers=H,
        json={"site_id": site_id, "target": target, "start": {"room": room}},
        timeout=30,
    )
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def _fleet(db: str, tmp: Path) -> None:
    from server.sites import put_site
    from storage.files import load_site
    from storage.repo import Store

    site_file = tmp / "three.json"
    site_file.write_text(json.dumps(three_room_dict()))
    store = Store.open(db)
    try:
        site_id = int(put_site(store, load_site(site_file))[0].id)
    finally:
        store.close()
    env = _env(tmp, db)
    procs: list[subprocess.Popen[bytes]] = []
    try:
        urls = []
        for name in ("a", "b"):
            port = _free_port()
            log = tmp / f"replica-{name}.log"
            p = _spawn(["serve", "--workers", "0", "--port", str(port)], env, log)
            procs.append(p)
            urls.append((f"http://127.0.0.1:{port}", p, log))
        workers = [
            _spawn(["worker", "--pace", "4", "--max-missions", "2"], env, tmp / f"worker-{k}.log")
            for k in range(2)
        ]
        procs += workers
        for url, p, log in urls:
            _wait_up(url, p, log)
        a, b = urls[0][0], urls[1][0]

        # 1. created on A, run by some worker, streamed from B complete and in order
        mid = _mission(a, site_id, "fire extinguisher")
        events = _sse(b, mid)
        assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
        assert events[0]["payload"]["status"] == "queued"
        assert events[1]["payload"]["status"] == "running"
        assert events[-1]["type"] == "result" and events[-2]["type"] == "state"
        assert sum(e["type"] == "pose" for e in events) > 10
        stored = httpx.get(f"{a}/api/missions/{mid}/events", headers=H).json()
        assert stored == events
        assert httpx.get(f"{b}/api/missions/{mid}", headers=H).json()["status"] in (
            "succeeded",
            "failed",
        )

        # 2. a worker killed mid-mission: the mission ends `interrupted`, seen from both
        mid2 = _mission(b, site_id, "fire extinguisher", room="r-office")
        deadline = time.monotonic() + 120
        while True:
            evs = httpx.get(f"{a}/api/missions/{mid2}/events", headers=H).json()
            if sum(e["type"] == "pose" for e in evs) >= 3:
                break
            assert time.monotonic() < deadline, "the second mission never moved"
            time.sleep(0.1)
        owner = _owner(db, mid2)
        pid = int(owner.split(":")[-2])
        victim = next(w for w in workers if w.pid == pid)
        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=10)
        t0 = time.monotonic()
        tail = _sse(a, mid2, timeout=60)
        assert time.monotonic() - t0 < 15
        assert tail[-2]["payload"]["status"] == "interrupted" and tail[-1]["type"] == "result"
        assert [e["seq"] for e in tail] == list(range(1, len(tail) + 1))
        assert httpx.get(f"{b}/api/missions/{mid2}", headers=H).json()["status"] == "interrupted"

        # 3. the other worker still runs missions
        mid3 = _mission(a, site_id, "coffee mug")
        assert _sse(b, mid3)[-1]["type"] == "result"
        assert _owner(db, mid3) != owner
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()


def _owner(db: str, mission_id: str) -> str:
    from storage.repo import Store

    store = Store.open(db, migrate=False)
    try:
        m = store.get_mission(mission_id)
        assert m is not None and m.worker_id is not None
        return m.worker_id
    finally:
        store.close()


@pytest.mark.slow
@pytest.mark.postgres
def test_two_replicas_two_workers_postgresql(postgres_url: str, tmp_path: Path) -> None:
    _fleet(postgres_url, tmp_path)


@pytest.mark.slow
def test_two_replicas_two_workers_sqlite(sqlite_url: str, tmp_path: Path) -> None:
    _fleet(sqlite_url, tmp_path)
