"""Waking event streams when a worker (any process, any host) stores a mission's events.

Workers write events to the database; every API replica streams them from there. An
`EventWatcher` per API process keeps the set of missions its streams wait on and wakes a
stream when its mission's `last_seq` passed the stream's cursor or the mission ended:

- PostgreSQL: a listener thread on its own connection (`LISTEN seek_events`; storage sends
  `NOTIFY seek_events, <mission id>` in the transaction that appends events) wakes the
  waiters of that mission at once; a slow poll (`event_poll_seconds` x 10) is the safety net
  for a lost connection.
- SQLite (no notifications): one poll for all waiting streams of the process every
  `event_poll_seconds` (one `SELECT id, last_seq, status ... WHERE id IN (...)`).

Either way the database is read by one task per process, not one per stream.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

log = logging.getLogger(__name__)

FINAL = frozenset({"succeeded", "not_found", "failed", "cancelled", "interrupted"})


def listen(
    store: Any, channel: str, on_notify: Callable[[str], Any], stop: threading.Event
) -> None:
    """Call `on_notify(payload)` for every PostgreSQL NOTIFY on `channel` until `stop` is
    set (reconnecting after errors). Runs in the caller's thread."""
    import psycopg

    dsn = store.engine.url.set(drivername="postgresql").render_as_string(hide_password=False)
    while not stop.is_set():
        try:
            with psycopg.connect(dsn, autocommit=True, connect_timeout=5) as conn:
                conn.execute(f"LISTEN {channel}")
                while not stop.is_set():
                    for n in conn.notifies(timeout=0.5, stop_after=64):
                        on_notify(n.payload)
        except Exception as exc:
            if stop.is_set():
                return
            log.warning("LISTEN %s: %s; reconnecting", channel, exc)
            stop.wait(1.0)


@dataclass(eq=False)
class _Wait:
    mission_id: str
    after_seq: int
    loop: asyncio.AbstractEventLoop
    event: asyncio.Event = field(default_factory=asyncio.Event)


class EventWatcher:
    """See the module docstring. `wait()` is called from the event loop."""

    def __init__(self, store: Any, poll_seconds: float = 0.1) -> None:
        self._store = store
        self._pg = store.dialect == "postgresql"
        self._poll = poll_seconds * (10 if self._pg else 1)
        self._waits: set[_Wait] = set()
        self._lock = threading.Lock()
        self._task: asyncio.Task[None] | None = None
        self._kick: asyncio.Event | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop = threading.Event()
        self._listener: threading.Thread | None = None
        self.polls = 0

    async def wait(self, mission_id: str, after_seq: int, timeout: float) -> None:
        """Return when the mission has an event after `after_seq` or ended, or on timeout."""
        self._ensure_running()
        w = _Wait(mission_id, after_seq, asyncio.get_running_loop())
        with self._lock:
            self._waits.add(w)
        if self._kick is not None:
            self._kick.set()  # a new waiter: poll now rather than after a full period
        try:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(w.event.wait(), timeout)
        finally:
            with self._lock:
                self._waits.discard(w)

    def close(self) -> None:
        self._stop.set()
        if self._task is not None:
            self._task.cancel()
        if self._listener is not None:
            self._listener.join(timeout=2.0)

    # ----- internals -----

    def _ensure_running(self) -> None:
        loop = asyncio.get_running_loop()
        if self._task is not None and self._loop is loop and not self._task.done():
            return
        self._loop = loop
        self._kick = asyncio.Event()
        self._task = loop.create_task(self._run())
        if self._pg and self._listener is None:
            self._listener = threading.Thread(
                target=listen,
                args=(self._store, "seek_events", self._notified, self._stop),
                name="seek-events-listen",
                daemon=True,
            )
            self._listener.start()

    def _notified(self, payload: str) -> None:
        loop, kick = self._loop, self._kick
        if loop is not None and kick is not None:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(kick.set)

    async def _run(self) -> None:
        assert self._kick is not None
        kick = self._kick
        while not self._stop.is_set():
            with self._lock:
                waits = list(self._waits)
            if waits:
                ids = sorted({w.mission_id for w in waits})
                try:
                    seqs = await asyncio.to_thread(self._store.last_seqs, ids)
                    self.polls += 1
                except Exception as exc:  # the database is away; the streams wait longer
                    log.warning("event watch poll failed: %s", exc)
                    seqs = {}
                for w in waits:
                    got = seqs.get(w.mission_id)
                    if got is None or got[0] > w.after_seq or got[1] in FINAL:
                        w.event.set()
            kick.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(kick.wait(), self._poll)
