"""How a cancel reaches a running mission in its worker (issue 16: "a cancelled mission
stops within 1 s, whatever the site"), on both databases.

Two paths, each tested with the other ones out of the way. The cancel is sent right after
a heartbeat read the mission's claim (the heartbeat also reads the cancel flag, the last
safety net), with a 3 s heartbeat: without the path under test the mission would stop at
the next heartbeat, about 3 s later, and each test's 1.5 s bound fails.

- the cancel poll (`cancel_poll_seconds`, a thread of its own): on SQLite, and on
  PostgreSQL with the NOTIFY handler made a no-op;
- PostgreSQL's `NOTIFY seek_cancel` from `request_cancel`, with the cancel poll at 60 s.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest

from server.settings import Settings
from server.worker import Worker
from storage.models import MissionCreate
from storage.repo import Store
from tests.support import three_room_dict

FINAL = {"succeeded", "not_found", "failed", "cancelled", "interrupted"}
BEAT_S = 3.0
BOUND_S = 1.5


def _cancel_latency(db_url: str, tmp_path: Path, cancel_poll_s: float) -> dict[str, Any]:
    """Run one mission on a worker, cancel it right after a heartbeat read it, and return
    the seconds from the cancel's commit to the body seeing its stop and to the stored
    final status."""
    store = Store.open(db_url)
    beats: list[list[str]] = []
    read_claims = store.claim_states

    def claim_states(ids: Any) -> Any:  # the heartbeat's read, recorded after it returned
        got = read_claims(ids)
        beats.append(list(ids))
        return got

    store.claim_states = claim_states  # type: ignore[method-assign]
    seen: dict[str, float] = {}
    moving = threading.Event()

    def body(ctx: Any) -> dict[str, Any]:
        ctx.publish("pose", {"x": 0.0, "y": 0.0, "z": 0.0, "yaw": 0.0, "room": "r-hall", "t": 0})
        moving.set()
        while not ctx.sleep(0.05):
            pass
        seen["stop"] = time.monotonic()
        return {"success": False, "path_length": 0.0}

    settings = Settings(
        database_url=db_url,
        data_dir=tmp_path,
        heartbeat_seconds=BEAT_S,
        cancel_poll_seconds=cancel_poll_s,
        mission_pace=1.0,
    )
    worker = Worker(store, settings, body)
    try:
        worker.start()
        site = store.create_site("hq", three_room_dict())
        m, _ = store.create_mission(MissionCreate(site_id=site.id, query="q", target="mug"))
        worker.wake()
        assert moving.wait(30), "the worker never ran the mission"
        deadline = time.monotonic() + 30
        while not any(m.id in ids for ids in beats):
            assert time.monotonic() < deadline, "no heartbeat read the mission"
            time.sleep(0.005)
        sent = time.monotonic()
        store.request_cancel(m.id)
        committed = time.monotonic()
        while (got := store.get_mission(m.id)) is not None and got.status not in FINAL:
            assert time.monotonic() < committed + 30, "the mission never ended"
            time.sleep(0.01)
        final = time.monotonic()
        assert got is not None and got.status == "cancelled", got
        return {
            "request_s": committed - sent,
            "stop_s": seen["stop"] - committed,
            "final_s": final - committed,
        }
    finally:
        worker.stop(timeout_s=5.0)
        store.close()


def test_cancel_poll_stops_a_running_mission_between_heartbeats(
    db_url: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The cancel poll alone (0.1 s) stops the mission well before the next heartbeat;
    fails when the poll thread does nothing (then the heartbeat stops it, ~3 s later)."""
    monkeypatch.setattr(Worker, "_on_cancel_notify", lambda self, mission_id: None)
    got = _cancel_latency(db_url, tmp_path, cancel_poll_s=0.1)
    assert got["stop_s"] < BOUND_S and got["final_s"] < BOUND_S, got


def test_cancel_notify_stops_a_running_mission_without_the_poll(
    postgres_url: str, tmp_path: Path
) -> None:
    """PostgreSQL: `NOTIFY seek_cancel` stops the mission at once with the cancel poll at
    60 s; fails when `request_cancel` sends no NOTIFY or the worker does not listen."""
    got = _cancel_latency(postgres_url, tmp_path, cancel_poll_s=60.0)
    assert got["stop_s"] < BOUND_S and got["final_s"] < BOUND_S, got


def test_cancel_requested_of_names_the_flagged_running_missions(db_url: str) -> None:
    """The cancel poll's read: the running missions with their flag set, nothing else
    (a queued mission's cancel ends it at once; it needs no worker)."""
    from tests.support import running_mission

    store = Store.open(db_url)
    try:
        site = store.create_site("hq", three_room_dict())
        a, b, c = (running_mission(store, site.id, "mug", "mug") for _ in range(3))
        assert store.cancel_requested_of([a, b, c]) == []
        assert store.cancel_requested_of([]) == []
        store.request_cancel(b)
        assert store.cancel_requested_of([a, b, c]) == [b]
        assert store.cancel_requested_of([a, c]) == []
    finally:
        store.close()
