"""The live signal between API processes and workers on one SQLite file (server.event_watch)
and the bus's live flush (server.events): a watched mission's events are written at once,
and the API's waiting stream wakes on `stored` instead of its next poll."""

from __future__ import annotations

import asyncio
import threading
import time
from pathlib import Path

import pytest

from server.event_watch import EventWatcher, LiveSignal, WorkerSignal, sqlite_file
from server.events import EventBus
from storage.repo import Store


def _until(pred, timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def test_live_signal_delivers_both_ways_and_forgets_dead_peers(tmp_path: Path) -> None:
    db = tmp_path / ("x" * 150) / "server.db"  # a path too long for a socket path itself
    got_api: list[tuple[str, str]] = []
    got_worker: list[tuple[str, str]] = []
    api = LiveSignal(db, "api", lambda k, m: got_api.append((k, m)))
    worker = LiveSignal(db, "worker", lambda k, m: got_worker.append((k, m)))
    other = LiveSignal(tmp_path / "other.db", "api", lambda k, m: got_api.append(("?", m)))
    try:
        worker.send("api", "stored", "m-1")
        api.send("worker", "watch", "m-2")
        assert _until(lambda: got_api == [("stored", "m-1")])
        assert _until(lambda: got_worker == [("watch", "m-2")])
        # A peer that went away without closing: its socket file is removed on the next send.
        dead = LiveSignal(db, "api", lambda k, m: None)
        # As a killed process: its socket released, its file left. The receive thread is
        # stopped first: a close() while it sits in recv() keeps the kernel socket (and so
        # its address) alive until that recv returns, and the send below would be delivered.
        dead._stop.set()
        dead._thread.join(timeout=2.0)
        dead._sock.close()
        worker._peers.clear()
        worker.send("api", "stored", "m-3")
        assert not dead.path.exists()
        assert _until(lambda: ("stored", "m-3") in got_api)
        assert all(k != "?" for k, _ in got_api)  # another database's processes hear nothing
        dead.close()
    finally:
        for s in (api, worker, other):
            s.close()


def test_sqlite_file_only_for_sqlite_files(tmp_path: Path) -> None:
    store = Store.open(f"sqlite:///{tmp_path / 'a.db'}")
    try:
        assert sqlite_file(store) == (tmp_path / "a.db").resolve()
    finally:
        store.close()

    class Pg:
        class engine:  # noqa: N801 - a stand-in
            class url:  # noqa: N801
                drivername = "postgresql+psycopg"
                database = "test"

    assert sqlite_file(Pg()) is None


def test_watched_mission_is_flushed_within_the_live_interval() -> None:
    written: list[int] = []
    stored: list[str] = []
    watched = {"m-live"}
    bus = EventBus(
        lambda mid, evs: written.extend(int(e["seq"]) for e in evs if mid == "m-live"),
        lambda mid, after: [],
        lambda mid: False,
        flush_seconds=60.0,
        live_flush_seconds=0.0001,
        is_watched=lambda mid: mid in watched,
        on_stored=stored.append,
    )
    for mid in ("m-live", "m-batched"):
        bus.open(mid)
        bus.publish(mid, "state", {"status": "running"})
        time.sleep(0.002)
        bus.publish(mid, "pose", {"x": 0.0, "y": 0.0})
    assert written == [1, 2]  # each publish flushed what was pending
    assert set(stored) == {"m-live"}  # the batched mission wrote nothing yet
    watched.clear()
    bus.publish("m-live", "pose", {"x": 1.0, "y": 0.0})
    assert written == [1, 2]  # no longer watched: batched again


def test_api_stream_wakes_on_stored_not_on_its_poll(tmp_path: Path) -> None:
    """A stream waiting in the API process wakes when a worker of this host says it stored
    events, long before its (here 30 s) poll; the worker hears `watch` meanwhile."""
    store = Store.open(f"sqlite:///{tmp_path / 'server.db'}")
    worker = WorkerSignal(store)
    watcher = EventWatcher(store, poll_seconds=30.0)
    woke = threading.Event()
    try:
        assert worker.signal is not None

        async def main() -> float:
            # last_seqs of an unknown mission is None: the first poll would wake the wait,
            # so stand in a store whose mission has no new event until told.
            state = {"seq": 0}
            watcher._store = _FakeSeqs(state, store.engine)
            t0 = time.monotonic()
            task = asyncio.create_task(watcher.wait("m-1", 0, 20.0))
            await asyncio.sleep(0.3)  # the first poll ran and found nothing new
            assert not task.done()
            assert _until(lambda: worker.is_watched("m-1"), 2.0)
            state["seq"] = 1
            worker.stored("m-1")
            await task
            woke.set()
            return time.monotonic() - t0

        elapsed = asyncio.run(main())
        assert woke.is_set() and elapsed < 5.0, elapsed
    finally:
        watcher.close()
        worker.close()
        store.close()


class _FakeSeqs:
    dialect = "sqlite"

    def __init__(self, state: dict[str, int], engine: object) -> None:
        self.state = state
        self.engine = engine  # the real file: the live signal is keyed by it

    def last_seqs(self, ids: list[str]) -> dict[str, tuple[int, str]]:
        return {i: (self.state["seq"], "running") for i in ids}


@pytest.mark.postgres
def test_postgresql_watch_hint_reaches_the_worker(postgres_url: str) -> None:
    """On PostgreSQL a waiting stream's watch hint goes to workers as NOTIFY seek_watch."""
    store = Store.open(postgres_url)
    worker = WorkerSignal(store)
    watcher = EventWatcher(store, poll_seconds=0.1)
    try:
        assert worker.signal is None  # no datagrams on PostgreSQL
        time.sleep(0.5)  # the worker's LISTEN connection is up

        async def main() -> None:
            await watcher.wait("m-pg", 0, 1.0)  # unknown mission: returns after one poll
            await asyncio.sleep(0.2)  # the NOTIFY runs in the loop's executor

        asyncio.run(main())
        assert _until(lambda: worker.is_watched("m-pg"), 10.0)
        assert not worker.is_watched("m-other")
    finally:
        watcher.close()
        worker.close()
        store.close()


@pytest.mark.postgres
def test_postgresql_stream_wakes_on_notify_not_on_its_poll(postgres_url: str) -> None:
    """On PostgreSQL a waiting stream wakes on storage's `NOTIFY seek_events` when events
    are appended: the safety poll is set to 30 s, so only the notification can wake it
    within the 10 s allowed (a broken NOTIFY or LISTEN times the wait out at 25 s)."""
    from mission.site import site_from_dict
    from server.sites import put_site
    from storage.models import MissionCreate, MissionEventCreate
    from tests.support import three_room_dict

    store = Store.open(postgres_url)
    site_id = int(put_site(store, site_from_dict(three_room_dict()))[0].id)
    mission, _ = store.create_mission(
        MissionCreate(site_id=site_id, query="mug", target="mug", start_room="r-hall"),
        first_event=MissionEventCreate(type="state", t=time.time(), payload={"status": "queued"}),
    )
    watcher = EventWatcher(store, poll_seconds=3.0)  # PostgreSQL polls every 10 x 3 s
    assert watcher._poll == 30.0
    stop = threading.Event()
    appended: list[float] = []

    def append_until_woken() -> None:
        # The LISTEN connection comes up in the watcher's thread; until it does a NOTIFY is
        # lost, so append one event every 0.5 s until the stream wakes (none after 10 s).
        while not stop.wait(0.5) and len(appended) < 20:
            store.append_events(
                mission.id, [MissionEventCreate(type="pose", t=time.time(), payload={"x": 1.0})]
            )
            appended.append(time.monotonic())

    try:

        async def main() -> float:
            t0 = time.monotonic()
            task = asyncio.create_task(watcher.wait(mission.id, mission.last_seq, 25.0))
            await asyncio.sleep(0.3)  # the first poll ran: nothing after seq 1 yet
            assert not task.done() and watcher.polls == 1
            thread = threading.Thread(target=append_until_woken, daemon=True)
            thread.start()
            await task
            stop.set()
            thread.join(timeout=5)
            return time.monotonic() - t0

        elapsed = asyncio.run(main())
        assert appended, "the stream woke before any event was stored"
        assert elapsed < 10.0, f"woke after {elapsed:.1f} s: not by NOTIFY"
        assert watcher.polls == 2  # the notification's poll, not the 30 s one
    finally:
        stop.set()
        watcher.close()
        store.close()
