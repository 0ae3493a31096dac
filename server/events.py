"""Per-mission event bus: ordered, persisted, replayable Contract-4 events.

A running mission publishes events from its worker thread. Each gets the next `seq` of its
mission, is kept in memory while the mission runs (so a subscriber that joins late replays
from seq 0 without touching the database, then follows live), and is written to storage in
small batches (at least every `flush_seconds`, at every global step, and at the end). A
subscriber to a mission that is not running in this process reads storage instead, polling
until the mission's `result` event (the last one of every mission) has been read; API
processes, where no mission runs, wake such subscribers with `server.event_watch`.

Subscribers are asyncio coroutines on the server's event loop; publishers are threads. The
bridge is `loop.call_soon_threadsafe(asyncio.Event.set)`, so publishing never blocks on a
slow client and a slow client never blocks a mission.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

log = logging.getLogger(__name__)

EventType = Literal[
    "state", "pose", "policy", "belief", "detection", "controller", "camera", "progress", "result"
]
EVENT_TYPES: frozenset[str] = frozenset(get_args(EventType))
FIRST_SEQ = 1
"""Events of a mission are numbered 1, 2, 3, ... (storage's `last_seq` 0 means none yet)."""
TERMINAL_STATUSES: frozenset[str] = frozenset(
    {"succeeded", "not_found", "failed", "cancelled", "interrupted"}
)

Event = dict[str, Any]
PersistFn = Callable[[str, list[Event]], None]
ReadFn = Callable[[str, int], list[Event]]
"""`(mission_id, after_seq)`: stored events with seq > after_seq, in order."""


def make_event(mission_id: str, seq: int, type_: str, payload: dict[str, Any]) -> Event:
    """One Contract-4 event: `{"type", "mission_id", "seq", "t", "payload"}`."""
    if type_ not in EVENT_TYPES:
        raise ValueError(f"unknown event type {type_!r}; expected one of {sorted(EVENT_TYPES)}")
    return {
        "type": type_,
        "mission_id": mission_id,
        "seq": seq,
        "t": time.time(),
        "payload": payload,
    }


@dataclass(eq=False)
class _Waiter:
    loop: asyncio.AbstractEventLoop
    wake: asyncio.Event
    cursor: int = 0

    def notify(self) -> None:
        try:
            self.loop.call_soon_threadsafe(self.wake.set)
        except RuntimeError:  # the subscriber's loop is gone
            pass


@dataclass(eq=False)
class _Log:
    mission_id: str
    events: list[Event] = field(default_factory=list)
    unflushed_from: int = 0
    last_flush: float = field(default_factory=time.monotonic)
    closed: bool = False
    waiters: set[_Waiter] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)
    """Guards the lists; held only for in-memory work, never during a database write."""
    persist_lock: threading.Lock = field(default_factory=threading.Lock)
    """Serialises writes of this mission's events to storage."""


class EventBus:
    """Sequences, persists and fans out the events of every mission of this process."""

    def __init__(
        self,
        persist: PersistFn,
        read: ReadFn,
        is_final: Callable[[str], bool],
        flush_seconds: float = 0.2,
        poll_seconds: float = 0.5,
        wait: Callable[[str, int, float], Awaitable[None]] | None = None,
        *,
        live_flush_seconds: float | None = None,
        is_watched: Callable[[str], bool] | None = None,
        on_stored: Callable[[str], None] | None = None,
    ) -> None:
        """`wait(mission_id, after_seq, timeout)`: how a subscriber to a mission stored by
        another process waits for more (`server.event_watch.EventWatcher.wait`); without
        it, a plain sleep of `poll_seconds`.

        A worker's bus batches writes for `flush_seconds` (fewer transactions), except for
        a mission `is_watched(mission_id)` says someone streams live: its events are
        written within `live_flush_seconds`, so the operator's view stays live.
        `on_stored(mission_id)` is called after each write of that mission's events
        (`server.event_watch.LiveSignal` tells the API processes of this host)."""
        self._persist = persist
        self._read = read
        self._is_final = is_final
        self._flush_seconds = flush_seconds
        self._live_flush_seconds = live_flush_seconds
        self._is_watched = is_watched
        self._on_stored = on_stored
        self._poll_seconds = poll_seconds
        self._wait = wait
        self._live: dict[str, _Log] = {}
        self._lock = threading.Lock()
        self._subscribers: set[_Waiter] = set()
        self.published_total = 0

    # ----- publishing side (worker threads) -----

    def open(self, mission_id: str, existing: list[Event] | None = None) -> None:
        """Start the live log of a mission; `existing` are its events already in storage."""
        lg = _Log(mission_id, events=list(existing or []))
        lg.unflushed_from = len(lg.events)
        with self._lock:
            self._live[mission_id] = lg

    def is_live(self, mission_id: str) -> bool:
        with self._lock:
            return mission_id in self._live

    def publish(self, mission_id: str, type_: str, payload: dict[str, Any]) -> Event:
        """Append one event (next seq) and wake the mission's subscribers.

        A `result` event is the mission's last: it is flushed and the live log closed.
        """
        lg = self._get(mission_id)
        with lg.lock:
            if lg.closed:
                raise RuntimeError(f"mission {mission_id} already published its result")
            seq = int(lg.events[-1]["seq"]) + 1 if lg.events else FIRST_SEQ
            ev = make_event(mission_id, seq, type_, payload)
            lg.events.append(ev)
            waiters = list(lg.waiters)
            due = time.monotonic() - lg.last_flush >= self._flush_after(mission_id)
        self.published_total += 1
        for w in waiters:
            w.notify()
        if type_ == "result":
            self.close(mission_id)
        elif due:
            self.flush(mission_id)
        return ev

    def _flush_after(self, mission_id: str) -> float:
        if self._live_flush_seconds is not None and self._is_watched is not None:
            try:
                if self._is_watched(mission_id):
                    return min(self._flush_seconds, self._live_flush_seconds)
            except Exception:  # a best-effort hint; never stop a mission publishing
                log.exception("is_watched failed")
        return self._flush_seconds

    def _stored(self, mission_id: str) -> None:
        if self._on_stored is not None:
            try:
                self._on_stored(mission_id)
            except Exception:  # a best-effort wake; the streams' poll is the safety net
                log.exception("on_stored failed")

    def flush(self, mission_id: str, writer: Callable[[list[Event]], None] | None = None) -> None:
        """Write the mission's pending events to storage (in the calling thread).

        `writer(batch)` replaces the bus's own persist function for this batch: the runner
        uses it to store a global step and its events in one `record_step` transaction (it
        is called even with an empty batch). The log lock is never held during the write,
        so subscribers on the event loop never wait for the database.
        """
        lg = self._get(mission_id)
        with lg.persist_lock:
            self._flush_persisting(lg, writer)

    def _flush_persisting(
        self, lg: _Log, writer: Callable[[list[Event]], None] | None = None
    ) -> None:
        """Flush; the caller holds `lg.persist_lock` (batches reach storage in seq order)."""
        with lg.lock:
            batch = lg.events[lg.unflushed_from :]
        if writer is not None:
            writer(batch)
        elif batch:
            self._persist(lg.mission_id, batch)
        with lg.lock:
            lg.unflushed_from += len(batch)
            lg.last_flush = time.monotonic()
        if batch:
            self._stored(lg.mission_id)

    def add_persisted(self, mission_id: str, event: Event) -> None:
        """Add an event storage wrote itself (e.g. the `state` event of a status change).

        Pending events are flushed first so storage numbered it after them; its `seq` must
        then be the next one. A `result` event closes the log.
        """
        lg = self._get(mission_id)
        with lg.persist_lock:
            self._flush_persisting(lg)
            with lg.lock:
                expected = int(lg.events[-1]["seq"]) + 1 if lg.events else FIRST_SEQ
                if int(event["seq"]) != expected:
                    log.error(
                        "mission %s: stored event seq %s, expected %s (another writer?)",
                        mission_id,
                        event["seq"],
                        expected,
                    )
                lg.events.append(event)
                lg.unflushed_from = len(lg.events)
                waiters = list(lg.waiters)
        self._stored(mission_id)
        self.published_total += 1
        for w in waiters:
            w.notify()
        if event["type"] == "result":
            self.close(mission_id)

    def close(self, mission_id: str) -> None:
        """Flush, mark closed and wake subscribers; new subscribers will read storage."""
        with self._lock:
            lg = self._live.get(mission_id)
        if lg is None:
            return
        try:
            self.flush(mission_id)
        finally:
            with lg.lock:
                lg.closed = True
                waiters = list(lg.waiters)
            with self._lock:
                self._live.pop(mission_id, None)
            for w in waiters:
                w.notify()

    def _get(self, mission_id: str) -> _Log:
        with self._lock:
            lg = self._live.get(mission_id)
        if lg is None:
            raise KeyError(f"mission {mission_id} has no live event log")
        return lg

    # ----- subscribing side (event loop) -----

    async def subscribe(self, mission_id: str, after_seq: int = 0) -> AsyncIterator[Event]:
        """Every event with `seq > after_seq` in order, then live ones, until the result.

        The default replays the whole mission from its first event.
        """
        with self._lock:
            lg = self._live.get(mission_id)
        if lg is None:
            async for ev in self._from_storage(mission_id, after_seq):
                yield ev
            return
        with lg.lock:
            start = sum(1 for ev in lg.events if int(ev["seq"]) <= after_seq)
        waiter = _Waiter(asyncio.get_running_loop(), asyncio.Event(), cursor=start)
        with lg.lock:
            lg.waiters.add(waiter)
        with self._lock:
            self._subscribers.add(waiter)
        try:
            while True:
                while waiter.cursor < len(lg.events):
                    ev = lg.events[waiter.cursor]
                    waiter.cursor += 1
                    yield ev
                if lg.closed and waiter.cursor >= len(lg.events):
                    return
                waiter.wake.clear()
                if waiter.cursor < len(lg.events) or lg.closed:
                    continue
                await waiter.wake.wait()
        finally:
            with lg.lock:
                lg.waiters.discard(waiter)
            with self._lock:
                self._subscribers.discard(waiter)

    async def _from_storage(self, mission_id: str, after_seq: int) -> AsyncIterator[Event]:
        cursor = after_seq
        while True:
            batch = await asyncio.to_thread(self._read, mission_id, cursor)
            for ev in batch:
                cursor = int(ev["seq"])
                yield ev
                if ev["type"] == "result":
                    return
            # Not finished: it may be live here now (a race with open) or in another process.
            with self._lock:
                lg = self._live.get(mission_id)
            if lg is not None:
                async for ev in self.subscribe(mission_id, cursor):
                    yield ev
                return
            if not batch and await asyncio.to_thread(self._is_final, mission_id):
                # Final now, but the read above may have run just before the transaction
                # that made it final (its state and result events) committed: read once
                # more, so such a stream still ends with its result event.
                for ev in await asyncio.to_thread(self._read, mission_id, cursor):
                    cursor = int(ev["seq"])
                    yield ev
                return  # (no result event at all: e.g. a crash while finishing)
            if self._wait is not None:
                await self._wait(mission_id, cursor, 5.0)
            else:
                await asyncio.sleep(self._poll_seconds)

    def snapshot(self, mission_id: str, after_seq: int = 0) -> list[Event] | None:
        """The live events with seq > after_seq now, or None when the mission is not live."""
        with self._lock:
            lg = self._live.get(mission_id)
        if lg is None:
            return None
        with lg.lock:
            return [ev for ev in lg.events if int(ev["seq"]) > after_seq]

    def queue_depth(self) -> int:
        """Events published but not yet delivered to a subscriber, plus not yet persisted."""
        with self._lock:
            logs = list(self._live.values())
        depth = 0
        for lg in logs:
            with lg.lock:
                depth += len(lg.events) - lg.unflushed_from
                for w in lg.waiters:
                    depth += max(0, len(lg.events) - w.cursor)
        return depth

    def subscriber_count(self) -> int:
        with self._lock:
            return len(self._subscribers)
