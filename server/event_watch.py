"""Waking event streams when a worker (any process, any host) stores a mission's events.

Workers write events to the database; every API replica streams them from there. An
`EventWatcher` per API process keeps the set of missions its streams wait on and wakes a
stream when its mission's `last_seq` passed the stream's cursor or the mission ended:

- PostgreSQL: a listener thread on its own connection (`LISTEN seek_events`; storage sends
  `NOTIFY seek_events, <mission id>` in the transaction that appends events) wakes the
  waiters of that mission at once; a slow poll (`event_poll_seconds` x 10) is the safety net
  for a lost connection.
- SQLite (no notifications): one poll for all waiting streams of the process every
  `event_poll_seconds` (one `SELECT id, last_seq, status ... WHERE id IN (...)`), and a
  `LiveSignal` between the processes of this host that share the database file: a worker
  that wrote events of a mission says `stored <mission>` and the API processes wake the
  streams waiting on it at once; an API process with a stream waiting on a mission says `watch
  <mission>` (at most once a second per mission) and the workers write that mission's
  events within `event_live_flush_seconds` instead of batching them for
  `event_flush_seconds`. Unix datagrams, best effort: a lost one costs a poll period.
  On PostgreSQL the same watch hint goes to every worker as `NOTIFY seek_watch, <id>`.

Either way the database is read by one task per process, not one per stream.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import os
import socket
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

log = logging.getLogger(__name__)

FINAL = frozenset({"succeeded", "not_found", "failed", "cancelled", "interrupted"})


def listen(
    store: Any, channel: str, on_notify: Callable[[str], Any], stop: threading.Event
) -> None:
    """Call `on_notify(payload)` for every PostgreSQL NOTIFY on `channel` until `stop` is
    set (reconnecting after errors). Runs in the caller's thread."""
    listen_many(store, {channel: on_notify}, stop)


def listen_many(
    store: Any, handlers: dict[str, Callable[[str], Any]], stop: threading.Event
) -> None:
    """`listen` for several channels on ONE connection: `handlers[channel](payload)` for
    every NOTIFY on one of them. Notifications sent while the connection is down are lost
    (callers keep a poll as the safety net)."""
    import psycopg

    dsn = store.engine.url.set(drivername="postgresql").render_as_string(hide_password=False)
    names = ", ".join(handlers)
    while not stop.is_set():
        try:
            with psycopg.connect(dsn, autocommit=True, connect_timeout=5) as conn:
                for channel in handlers:
                    conn.execute(f"LISTEN {channel}")
                while not stop.is_set():
                    for n in conn.notifies(timeout=0.5, stop_after=64):
                        fn = handlers.get(n.channel)
                        if fn is not None:
                            fn(n.payload)
        except Exception as exc:
            if stop.is_set():
                return
            log.warning("LISTEN %s: %s; reconnecting", names, exc)
            stop.wait(1.0)


Role = Literal["api", "worker"]
WATCH_EVERY_S = 1.0
"""An API process repeats `watch <mission>` this often while a stream waits on it."""
WATCHED_FOR_S = 3.0
"""A worker treats a mission as watched this long after the last `watch`."""


def sqlite_file(store: Any) -> Path | None:
    """The database file of a SQLite store (None for PostgreSQL or in-memory SQLite)."""
    url = getattr(getattr(store, "engine", None), "url", None)
    if url is None or not str(url.drivername).startswith("sqlite"):
        return None
    db = url.database
    if not db or db == ":memory:" or db.startswith("file:"):
        return None
    return Path(db).resolve()


class LiveSignal:
    """Unix datagram sockets between the processes of one host that share a SQLite file.

    Each process binds `<tmp>/seek-live-<hash of the file path>/<role>-<pid>-<nonce>`
    (short, whatever the database path: socket paths are limited to ~100 bytes) and
    sends `<kind> <mission id>` to every socket of the other role in that directory
    (the listing is cached for a second; a socket nobody listens on any more is removed).
    `on_message(kind, mission_id)` runs in the receiving thread. Best effort throughout:
    a failed send is dropped, never raised.
    """

    def __init__(self, db_file: Path, role: Role, on_message: Callable[[str, str], None]):
        digest = hashlib.sha1(str(db_file).encode()).hexdigest()[:16]
        self.directory = Path(tempfile.gettempdir()) / f"seek-live-{digest}"
        self.role = role
        self.path = self.directory / f"{role}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self._on_message = on_message
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        for attempt in range(3):  # the last process out may remove the folder meanwhile
            self.directory.mkdir(mode=0o700, exist_ok=True)
            try:
                self._sock.bind(str(self.path))
                break
            except FileNotFoundError:
                if attempt == 2:
                    self._sock.close()
                    raise
        self._sock.settimeout(0.5)
        self._out = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._out.setblocking(False)
        self._peers: dict[str, tuple[float, list[str]]] = {}
        self._stop = threading.Event()
        self.sent = 0
        self.received = 0
        self._thread = threading.Thread(
            target=self._recv_loop, name=f"seek-live-{role}", daemon=True
        )
        self._thread.start()

    @classmethod
    def for_store(
        cls, store: Any, role: Role, on_message: Callable[[str, str], None]
    ) -> LiveSignal | None:
        """A signal for a store on a SQLite file, else None (PostgreSQL has NOTIFY)."""
        db = sqlite_file(store)
        if db is None:
            return None
        try:
            return cls(db, role, on_message)
        except OSError as exc:  # e.g. no writable temp directory: streams just poll
            log.warning("live signal unavailable (%s); event streams poll", exc)
            return None

    def send(self, to: Role, kind: str, mission_id: str) -> None:
        data = f"{kind} {mission_id}".encode()
        now = time.monotonic()
        cached = self._peers.get(to)
        if cached is None or now - cached[0] > 1.0:
            try:
                names = [n for n in os.listdir(self.directory) if n.startswith(f"{to}-")]
            except OSError:
                names = []
            cached = (now, names)
            self._peers[to] = cached
        for name in list(cached[1]):
            try:
                self._out.sendto(data, str(self.directory / name))
                self.sent += 1
            except (ConnectionRefusedError, FileNotFoundError):
                with contextlib.suppress(ValueError):  # another thread saw it first
                    cached[1].remove(name)  # its process is gone
                if not name.startswith(f"{self.role}-"):
                    with contextlib.suppress(OSError):
                        (self.directory / name).unlink()
            except OSError:  # full buffer and the like: best effort
                pass

    def _recv_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._sock.recv(512)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                time.sleep(0.1)
                continue
            kind, _, mission_id = data.decode(errors="replace").partition(" ")
            self.received += 1
            try:
                self._on_message(kind, mission_id)
            except Exception:  # noqa: BLE001 - a handler error must not end the thread
                log.exception("live signal handler failed")

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self.path.unlink()
        with contextlib.suppress(OSError):  # the last one out (not an error if others remain)
            self.directory.rmdir()
        self._thread.join(timeout=2.0)
        self._sock.close()
        self._out.close()


WATCH_CHANNEL = "seek_watch"
"""PostgreSQL NOTIFY channel: a stream of an API replica waits on a mission (payload: id)."""


class WorkerSignal:
    """A worker's side of the watch hint and the wake: which missions someone streams live
    (SQLite: `LiveSignal` datagrams of this host; PostgreSQL: `NOTIFY seek_watch` from any
    replica), and `stored` datagrams to this host's API processes (SQLite; on PostgreSQL
    storage's own NOTIFY wakes them)."""

    def __init__(self, store: Any) -> None:
        self._watched: dict[str, float] = {}
        self._stop = threading.Event()
        self._listener: threading.Thread | None = None
        self.signal = LiveSignal.for_store(store, "worker", self._message)
        if getattr(store, "dialect", None) == "postgresql":
            self._listener = threading.Thread(
                target=listen,
                args=(store, WATCH_CHANNEL, lambda mid: self._message("watch", mid), self._stop),
                name="seek-worker-watch",
                daemon=True,
            )
            self._listener.start()

    def _message(self, kind: str, mission_id: str) -> None:
        if kind == "watch" and mission_id:
            now = time.monotonic()
            if len(self._watched) > 4096:  # a long-lived worker: forget old missions
                self._watched = {k: v for k, v in self._watched.items() if now - v < 60}
            self._watched[mission_id] = now

    def is_watched(self, mission_id: str) -> bool:
        seen = self._watched.get(mission_id)
        return seen is not None and time.monotonic() - seen < WATCHED_FOR_S

    def stored(self, mission_id: str) -> None:
        if self.signal is not None:
            self.signal.send("api", "stored", mission_id)

    def close(self) -> None:
        self._stop.set()
        if self.signal is not None:
            self.signal.close()
        if self._listener is not None:
            self._listener.join(timeout=2.0)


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
        self._live: LiveSignal | None = None
        self._live_started = False
        self._watch_sent: dict[str, float] = {}

    async def wait(self, mission_id: str, after_seq: int, timeout: float) -> None:
        """Return when the mission has an event after `after_seq` or ended, or on timeout."""
        self._ensure_running()
        w = _Wait(mission_id, after_seq, asyncio.get_running_loop())
        with self._lock:
            self._waits.add(w)
        if self._kick is not None:
            self._kick.set()  # a new waiter: poll now rather than after a full period
        self._say_watching(mission_id)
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
        if self._live is not None:
            self._live.close()

    def _say_watching(self, mission_id: str) -> None:
        """Tell the workers a stream waits on the mission (rate-limited): SQLite a datagram
        to this host's workers, PostgreSQL `NOTIFY seek_watch` (sent from a thread)."""
        if self._live is None and not self._pg:
            return
        now = time.monotonic()
        if now - self._watch_sent.get(mission_id, -WATCH_EVERY_S) < WATCH_EVERY_S:
            return
        self._watch_sent[mission_id] = now
        if len(self._watch_sent) > 4096:  # forget old missions
            self._watch_sent = {
                k: v for k, v in self._watch_sent.items() if now - v < WATCH_EVERY_S
            }
        if self._live is not None:
            self._live.send("worker", "watch", mission_id)
        elif self._pg and self._loop is not None:
            self._loop.run_in_executor(None, self._notify_watch, mission_id)

    def _notify_watch(self, mission_id: str) -> None:
        from sqlalchemy import text

        try:
            with self._store.engine.connect() as conn:
                conn.execute(
                    text("SELECT pg_notify(:c, :p)"), {"c": WATCH_CHANNEL, "p": mission_id}
                )
                conn.commit()
        except Exception as exc:  # a hint: the worker batches until the next one
            log.warning("NOTIFY %s failed: %s", WATCH_CHANNEL, exc)

    def _live_message(self, kind: str, mission_id: str) -> None:
        """A worker stored events of `mission_id`: wake the streams waiting on it (they
        read what is new; no poll of the mission table first)."""
        if kind != "stored":
            return
        with self._lock:
            waits = [w for w in self._waits if w.mission_id == mission_id]
        for w in waits:
            with contextlib.suppress(RuntimeError):  # its loop is gone
                w.loop.call_soon_threadsafe(w.event.set)

    # ----- internals -----

    def _ensure_running(self) -> None:
        loop = asyncio.get_running_loop()
        if self._task is not None and self._loop is loop and not self._task.done():
            return
        self._loop = loop
        self._kick = asyncio.Event()
        self._task = loop.create_task(self._run())
        if not self._pg and not self._live_started:
            self._live_started = True
            self._live = LiveSignal.for_store(self._store, "api", self._live_message)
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
