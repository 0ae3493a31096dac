"""The worker's `BatchWriter`: every mission's event and step writes in one transaction per
round, on one connection, with each mission's events in order (both backends).

Seen on the issue-16 bench (`seek bench api --sustained 64 --site demo`): with a transaction
per mission and write, 33 of 64 mission threads of one worker waited for one of the
PostgreSQL pool's 15 connections while 9 others held one each waiting for the site's row
lock; on SQLite, 32 missions made one wait 15.5 s for the write lock and fail
(`DatabaseBusyError`)."""

from __future__ import annotations

import threading
from typing import Any

from sqlalchemy import event

from server.worker import BatchWriter
from storage.mission_repo import MissionWrite
from storage.models import MissionCreate, MissionEventCreate
from storage.repo import StepRecord, Store
from tests.support import running_mission, three_room_dict

MISSIONS = 24  # more than the pool's 5 + 10 connections
ROUNDS = 6


def test_many_missions_write_through_one_connection_in_order(db_url: str) -> None:
    store = Store.open(db_url)
    try:
        site = store.create_site("hq", three_room_dict())
        ids = [running_mission(store, site.id, "mug", "mug") for _ in range(MISSIONS)]
        out = {"now": 0, "most": 0, "commits": 0}
        lock = threading.Lock()

        def checkout(*_a: Any) -> None:
            with lock:
                out["now"] += 1
                out["most"] = max(out["most"], out["now"])

        def checkin(*_a: Any) -> None:
            with lock:
                out["now"] -= 1

        def commit(_conn: Any) -> None:
            out["commits"] += 1

        event.listen(store.engine.pool, "checkout", checkout)
        event.listen(store.engine.pool, "checkin", checkin)
        event.listen(store.engine, "commit", commit)
        writer = BatchWriter(store)
        start = threading.Barrier(MISSIONS)
        errors: list[BaseException] = []

        def mission(mid: str) -> None:
            try:
                start.wait()
                seq = 1  # its `running` state event
                for k in range(ROUNDS):
                    evs = []
                    for i in range(3):
                        seq += 1
                        evs.append({"type": "pose", "t": float(seq), "seq": seq,
                                    "payload": {"k": k, "i": i}})  # fmt: skip
                    if k % 2:
                        writer.record_step(mid, StepRecord(step=k // 2, room_id="r-hall"), evs)
                    else:
                        writer.persist_events(mid, evs)
            except BaseException as exc:  # reported by the main thread
                errors.append(exc)

        threads = [threading.Thread(target=mission, args=(mid,)) for mid in ids]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
        writer.close()
        event.remove(store.engine.pool, "checkout", checkout)
        event.remove(store.engine.pool, "checkin", checkin)
        event.remove(store.engine, "commit", commit)
        assert not errors, errors
        # batched: one connection at a time, far fewer transactions than writes
        assert out["most"] == 1
        assert out["commits"] < MISSIONS * ROUNDS / 2
        assert out["commits"] == writer.transactions and writer.writes == MISSIONS * ROUNDS
        for mid in ids:
            evs = store.events_after(mid, 0)
            assert [e.seq for e in evs] == list(range(1, 2 + 3 * ROUNDS))
            assert [(e.payload["k"], e.payload["i"]) for e in evs[1:]] == [
                (k, i) for k in range(ROUNDS) for i in range(3)
            ]
            assert [s.step for s in store.list_steps(mid)] == list(range(ROUNDS // 2))
    finally:
        store.close()


def test_events_of_a_finished_mission_are_dropped_and_others_written(sqlite_url: str) -> None:
    store = Store.open(sqlite_url)
    try:
        site = store.create_site("hq", three_room_dict())
        a, _ = store.create_mission(MissionCreate(site_id=site.id, query="mug", target="mug"))
        store.set_status(a.id, "running")
        store.finish(a.id, "interrupted", {"success": False, "path_length": 0.0})
        writer = BatchWriter(store)
        writer.persist_events(a.id, [{"type": "pose", "t": 1.0, "seq": 4, "payload": {}}])
        writer.close()
        assert store.events_after(a.id, 0)[-1].type == "result"
        # after close, a write still lands (its own transaction)
        b = running_mission(store, site.id, "mug", "mug")
        writer.persist_events(b, [{"type": "pose", "t": 1.0, "seq": 2, "payload": {}}])
        assert [e.seq for e in store.events_after(b, 0)] == [1, 2]
    finally:
        store.close()


def test_a_write_that_fails_its_round_does_not_fail_the_other_missions(db_url: str) -> None:
    """One mission's bad step (an object sighting with confidence 2, which `write_batch`
    refuses with ValueError inside the transaction) rolls back its whole round; the other
    missions' writes of that round are written again one by one, as they were written in
    their own transactions before the batch writer."""
    from storage.repo import ObjectSighting

    store = Store.open(db_url)
    try:
        site = store.create_site("hq", three_room_dict())
        good, bad = (running_mission(store, site.id, "mug", "mug") for _ in range(2))
        bad_step = StepRecord(
            step=0,
            objects=[ObjectSighting(object_id="o1", label="mug", room_id="r-hall",
                                    position=(0.0, 0.0, 0.0), confidence=2.0)],
        )  # fmt: skip
        writer = BatchWriter(store)
        with writer._cv:  # both writes wait in one round (the condition's lock is an RLock)
            f_good = writer.submit(MissionWrite(good, [_pose(2)]))
            f_bad = writer.submit(MissionWrite(bad, [], bad_step))
        got_good, got_bad = f_good.result(timeout=30), f_bad.result(timeout=30)
        writer.close()
        assert isinstance(got_bad, ValueError)
        assert not isinstance(got_good, Exception), got_good
        assert got_good.event_seqs == (2,)
        assert [e.seq for e in store.events_after(good, 0)] == [1, 2]
        assert store.list_steps(bad) == []
    finally:
        store.close()


def _pose(seq: int) -> MissionEventCreate:
    return MissionEventCreate(type="pose", t=float(seq), payload={"seq": seq})


def test_a_nan_event_on_postgresql_fails_only_its_own_mission(db_url: str) -> None:
    """PostgreSQL's JSON refuses NaN (DataError at the INSERT, the whole transaction): one
    mission's NaN in an event payload fails that mission's write, not its round's others.
    (SQLite stores the NaN, as it did before the batch writer.)"""
    store = Store.open(db_url)
    try:
        site = store.create_site("hq", three_room_dict())
        good, bad = (running_mission(store, site.id, "mug", "mug") for _ in range(2))
        nan = MissionEventCreate(type="pose", t=2.0, payload={"x": float("nan")})
        writer = BatchWriter(store)
        with writer._cv:  # one round
            f_bad = writer.submit(MissionWrite(bad, [nan]))
            f_good = writer.submit(MissionWrite(good, [_pose(2)]))
        got_bad, got_good = f_bad.result(timeout=30), f_good.result(timeout=30)
        writer.close()
        assert not isinstance(got_good, Exception), got_good
        assert [e.seq for e in store.events_after(good, 0)] == [1, 2]
        if store.engine.dialect.name == "postgresql":
            assert isinstance(got_bad, Exception)
            assert [e.seq for e in store.events_after(bad, 0)] == [1]
    finally:
        store.close()


def test_figures_of_a_worker_with_its_own_id(sqlite_url: str, tmp_path: Any) -> None:
    """`Worker(worker_id=...)` takes any id; its heartbeat figures name this host and
    process whatever the id looks like (they were parsed from a `host:pid:nonce` id, and
    an id without two colons made every report fail)."""
    import os
    import socket

    from server.settings import Settings
    from server.worker import Worker

    store = Store.open(sqlite_url)
    settings = Settings(database_url=sqlite_url, data_dir=tmp_path)
    worker = Worker(store, settings, worker_id="worker-1")
    try:
        got = worker.figures()
        assert (got["host"], got["pid"]) == (socket.gethostname(), os.getpid())
        assert got["missions_running"] == 0 and got["real_time_factor_mean"] is None
        store.report_worker(worker.id, **got)
        [row] = store.list_workers()
        assert (row.id, row.host, row.pid) == ("worker-1", socket.gethostname(), os.getpid())
    finally:
        worker.stop(timeout_s=1.0)
        store.close()
