"""Durability and concurrency: a writer SIGKILLed mid-run, restart marking, two writers."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from mission.belief import miss_update
from storage.db import make_engine
from storage.models import MissionCreate, MissionEventCreate
from storage.repo import P_FLOOR, PosteriorEvidence, StepRecord, Store

WORKER = Path(__file__).with_name("crash_worker.py")


def _sequential(p: float, d: float, n: int) -> float:
    for _ in range(n):
        p = max(P_FLOOR, miss_update(p, d))
    return p


@pytest.mark.slow
def test_sigkill_mid_run_loses_at_most_the_step_in_flight(
    store: Store, db_url: str, three_room_json: dict[str, Any]
) -> None:
    site = store.create_site("hq", three_room_json)
    mission, _ = store.create_mission(
        MissionCreate(site_id=site.id, query="find a coffee mug", target="coffee mug")
    )
    store.set_status(mission.id, "running")
    rooms = ["r-kitchen", "r-hall", "r-office"]
    completed = 0
    events: list[Any] = []
    for round_ in range(3):  # three kills, each at a different moment of a later step
        proc = subprocess.Popen(
            [sys.executable, str(WORKER), db_url, str(site.id), mission.id, ",".join(rooms)]
            + [str(completed)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        last_printed = completed - 1
        try:
            assert proc.stdout is not None
            deadline = time.monotonic() + 60
            while last_printed < completed + 4 and time.monotonic() < deadline:
                line = proc.stdout.readline()
                if not line:
                    break
                last_printed = int(line.split()[1])
            assert last_printed >= completed + 4, (
                f"worker did not get going: {proc.stderr.read() if proc.stderr else ''}"
            )
            time.sleep(0.004 + 0.007 * round_)  # land the kill inside a later step
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
            if proc.stdout is not None:
                proc.stdout.close()
            if proc.stderr is not None:
                proc.stderr.close()
        assert proc.returncode == -signal.SIGKILL

        # A fresh store, as a restarted server would open it.
        fresh = Store.open(db_url)
        try:
            steps = [s.step for s in fresh.list_steps(mission.id)]
            completed = len(steps)
            assert steps == list(range(completed)), "steps must be contiguous from 0"
            assert completed >= last_printed + 1, "a step the worker saw committed is missing"
            m = fresh.get_mission(mission.id)
            assert m is not None and m.steps_completed == completed and m.status == "running"
            post = fresh.get_posterior(site.id, "coffee mug")
            assert set(post) == set(rooms)
            expected = _sequential(0.6, 0.5, completed)
            for room, row in post.items():
                assert row.n_searched == completed, f"{room}: half-written posterior"
                assert row.version == completed
                assert row.p == pytest.approx(expected)
            events = fresh.events_after(mission.id)
            assert [e.seq for e in events] == list(range(1, 2 + 2 * completed))
            assert len(fresh.list_objects(site.id, "chair")) == completed
        finally:
            fresh.close()

    fresh = Store.open(db_url)
    try:
        assert fresh.mark_interrupted() == [mission.id]
        m = fresh.get_mission(mission.id)
        assert m is not None and m.status == "interrupted"
        kept = fresh.events_after(mission.id)
        assert len(kept) == len(events) + 1 and kept[-1].payload["status"] == "interrupted"
    finally:
        fresh.close()


def test_two_writers_on_one_site_lose_no_update(
    store: Store, db_url: str, three_room_json: dict[str, Any]
) -> None:
    """Two robots (two stores, two engines) search the same room at the same time."""
    site = store.create_site("hq", three_room_json)
    n = 25
    missions = []
    for _ in range(2):
        m, _ = store.create_mission(MissionCreate(site_id=site.id, query="q", target="coffee mug"))
        store.set_status(m.id, "running")
        missions.append(m.id)
    stores = [Store.open(db_url, migrate=False) for _ in range(2)]
    barrier = threading.Barrier(2)
    errors: list[BaseException] = []

    def run(st: Store, mission_id: str) -> None:
        try:
            barrier.wait()
            for i in range(n):
                st.record_step(
                    mission_id,
                    StepRecord(
                        step=i,
                        evidence=[
                            PosteriorEvidence("coffee mug", "r-hall", "searched", 0.9, 0.2, 0.1),
                            PosteriorEvidence("coffee mug", "r-office", "entered", 0.9, 0.2),
                        ],
                        events=[MissionEventCreate(type="belief", t=float(i), payload={})],
                    ),
                )
                # The other robot also appends events outside steps.
                st.append_event(mission_id, "pose", {"i": i})
        except BaseException as exc:  # surfaced below
            errors.append(exc)

    threads = [
        threading.Thread(target=run, args=(st, m)) for st, m in zip(stores, missions, strict=True)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    for st in stores:
        st.close()
    assert not errors, errors
    post = store.get_posterior(site.id, "coffee mug")
    assert post["r-hall"].n_searched == 2 * n
    assert post["r-hall"].version == 2 * n
    assert post["r-hall"].p == pytest.approx(_sequential(0.9, 0.1, 2 * n))
    assert post["r-office"].n_entered == 2 * n
    assert post["r-office"].p == pytest.approx(_sequential(0.9, 0.2, 2 * n))
    for mid in missions:
        assert [e.seq for e in store.events_after(mid)] == list(range(1, 2 + 2 * n))


@pytest.mark.slow
def test_two_writer_processes_on_one_site(
    store: Store, db_url: str, three_room_json: dict[str, Any]
) -> None:
    """Two processes (as two servers would) write steps for two missions on the same rooms."""
    site = store.create_site("hq", three_room_json)
    rooms = ["r-kitchen", "r-hall", "r-office"]
    n = 30
    missions = []
    for _ in range(2):
        m, _ = store.create_mission(MissionCreate(site_id=site.id, query="q", target="coffee mug"))
        store.set_status(m.id, "running")
        missions.append(m.id)
    procs = [
        subprocess.Popen(
            [sys.executable, str(WORKER), db_url, str(site.id), mid, ",".join(rooms), "0", str(n)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for mid in missions
    ]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    post = store.get_posterior(site.id, "coffee mug")
    for room in rooms:
        assert post[room].n_searched == 2 * n
        assert post[room].p == pytest.approx(_sequential(0.6, 0.5, 2 * n))
    for mid in missions:
        assert len(store.list_steps(mid)) == n
        assert [e.seq for e in store.events_after(mid)] == list(range(1, 2 + 2 * n))


@pytest.mark.slow
def test_sigkill_of_a_process_running_whole_missions(db_url: str, tmp_path: Path) -> None:
    """`seek bench memory` runs real missions (episode -> record_step -> result) into the
    store; it is SIGKILLed after a few missions, and the store must still be consistent."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "bench", "memory", "--out", str(tmp_path)]
        + ["--runs", "200", "--prior", "table", "--no-baseline", "--db", db_url],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    poll = Store(make_engine(db_url))
    try:
        deadline = time.monotonic() + 120
        done = 0
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
            try:
                done = len(poll.list_missions(status="succeeded", limit=1000))
            except Exception:  # the tables are not there yet (migration in flight)
                continue
            if done >= 3:
                break
        assert done >= 3, "the bench did not get going"
        time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        poll.close()
    assert proc.returncode == -signal.SIGKILL

    fresh = Store.open(db_url)
    try:
        missions = fresh.list_missions(limit=1000)
        by_status: dict[str, list[Any]] = {}
        for m in missions:
            by_status.setdefault(m.status, []).append(m)
        assert set(by_status) <= {"succeeded", "failed", "running", "queued"}
        in_flight = by_status.get("running", []) + by_status.get("queued", [])
        assert len(in_flight) <= 1, "only the mission in flight may be unfinished"
        for m in missions:
            steps = [s.step for s in fresh.list_steps(m.id)]
            assert steps == list(range(len(steps))) and m.steps_completed == len(steps)
            events = fresh.events_after(m.id)
            assert [e.seq for e in events] == list(range(1, m.last_seq + 1))
            if m.status == "queued":
                assert not steps
            elif m.status != "running":
                assert m.result is not None and m.spl is not None and steps
                assert events[-1].type == "state" and events[-2].type == "result"
        site_id = missions[0].site_id
        seen = sum(p.n_seen for p in fresh.get_posterior(site_id, "coffee mug").values())
        finished = len(by_status.get("succeeded", []))
        assert finished <= seen <= finished + len(by_status.get("running", []))
        interrupted = fresh.mark_interrupted()
        assert interrupted == [m.id for m in by_status.get("running", [])]
    finally:
        fresh.close()


def test_a_write_lock_held_elsewhere_gives_database_busy_in_bounded_time(
    sqlite_url: str, three_room_json: dict[str, Any]
) -> None:
    """Another process keeps SQLite's write lock (as a frozen worker did): a write gives up
    with `DatabaseBusyError` after the store's deadline, not after minutes of retries, and
    writes nothing; once the lock is free the same write goes through."""
    import sqlite3

    from storage import db
    from storage.database import DatabaseBusyError

    Store.open(sqlite_url).close()  # migrated
    st = Store(db.make_engine(sqlite_url, busy_timeout_ms=200), write_deadline_s=1.0)
    holder = sqlite3.connect(sqlite_url.removeprefix("sqlite:///"), isolation_level=None)
    try:
        holder.execute("BEGIN IMMEDIATE")
        t0 = time.monotonic()
        with pytest.raises(DatabaseBusyError, match="database is busy.*another process"):
            st.create_site("hq", three_room_json)
        waited = time.monotonic() - t0
        assert 1.0 <= waited < 4.0, waited
        holder.execute("ROLLBACK")
        assert st.list_sites() == []
        assert st.create_site("hq", three_room_json).name == "hq"
    finally:
        holder.close()
        st.close()
