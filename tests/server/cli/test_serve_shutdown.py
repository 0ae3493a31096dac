"""`seek serve` on SIGTERM with 1,000 queued missions: every queued mission `interrupted` with
its `state` and `result` events (one UPDATE and one multi-row INSERT, not a transaction
each), on SQLite and PostgreSQL. A correctness test: the time bound here (60 s) only catches
a hang; the 5 s goal is measured by `seek bench shutdown` (docs/server.md)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.support import three_room_dict

ROOT = Path(__file__).resolve().parents[3]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_sigterm_with_1000_queued_missions_interrupts_them_all(db_url: str, tmp_path: Path) -> None:
    from mission.site import site_from_dict
    from server.sites import put_site
    from storage.models import MissionCreate, MissionEventCreate
    from storage.repo import Store

    db = db_url
    store = Store.open(db)
    site_id = int(put_site(store, site_from_dict(three_room_dict()))[0].id)
    created = store.create_missions(
        [
            (
                MissionCreate(site_id=site_id, query="mug", target="mug", start_room="r-hall"),
                MissionEventCreate(
                    type="state",
                    t=time.time(),
                    payload={"status": "queued", "request": {"seed": k}},
                ),
            )
            for k in range(1000)
        ]
    )
    assert store.count_status("queued") == 1000, [c for c in created if isinstance(c, Exception)]
    port = _free_port()
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "SEEK_ADMIN_TOKEN": "seek_test_admin_token_for_shutdown",
        "SEEK_DATA_DIR": str(tmp_path / "data"),
        "SEEK_SHUTDOWN_SECONDS": "1",
        "HF_HUB_OFFLINE": "1",
    }
    log = (tmp_path / "serve.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--db", db, "--port", str(port),
         "--workers", "1", "--max-missions", "1"],
        env=env, stdout=log, stderr=log,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, (tmp_path / "serve.log").read_text()[-2000:]
            try:
                if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "seek serve did not come up"
            time.sleep(0.2)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=90)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert took <= 60.0, f"SIGTERM took {took:.1f} s: a hang?"
    counts = {s: store.count_status(s) for s in ("queued", "running", "interrupted")}
    assert counts["queued"] == 0 and counts["running"] == 0, counts
    assert counts["interrupted"] >= 999, counts
    some = store.list_missions(status="interrupted", limit=3)
    for m in some:
        evs = store.events_after(m.id, 0)
        assert [e.seq for e in evs] == list(range(1, len(evs) + 1))
        assert evs[-2].payload["status"] == "interrupted" and evs[-1].type == "result"
        assert m.result is not None and m.result["success"] is False
    store.close()
