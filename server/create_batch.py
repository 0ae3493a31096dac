"""Group commit of new missions: concurrent `POST /api/missions` share one write transaction.

SQLite has one writer at a time and makes waiting writers sleep in its busy handler (up to
100 ms between tries), so 50 clients each opening a write transaction queue up for seconds.
`CreateBatcher` has one thread per API process take every mission waiting to be created
and store them with `MissionRepo.create_missions`: one transaction (each mission in its own
savepoint), one commit, however many requests arrived meanwhile. The database still does
the locking between processes (API replicas, workers); this only stops the requests of one
process from fighting each other for it. PostgreSQL gains one commit per batch too.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
from concurrent.futures import Future
from typing import Any

log = logging.getLogger(__name__)

MAX_BATCH = 64


class CreateBatcher:
    """`submit(data, first_event)` -> a Future of `(MissionPublic, created)` (`submit_async`
    from a coroutine)."""

    def __init__(self, store: Any) -> None:
        self._store = store
        self._queue: queue.SimpleQueue[tuple[Any, Any, Any] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="seek-create-batch", daemon=True)
        self._thread.start()
        self.batches = 0
        self.created = 0

    def submit(self, data: Any, first_event: Any) -> Future[Any]:
        fut: Future[Any] = Future()
        self._queue.put((data, first_event, fut))
        return fut

    def submit_async(self, data: Any, first_event: Any) -> asyncio.Future[Any]:
        """`submit` for a coroutine: an asyncio future of the running loop, resolved with
        the rest of its batch in one `call_soon_threadsafe` (one wake-up of the loop per
        batch, not one per request as `asyncio.wrap_future` would do)."""
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._queue.put((data, first_event, fut))
        return fut

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=5)

    def _run(self) -> None:
        while True:
            first = self._queue.get()
            if first is None:
                return
            batch: list[tuple[Any, Any, Any]] = [first]
            while len(batch) < MAX_BATCH:
                try:
                    nxt = self._queue.get_nowait()
                except queue.Empty:
                    break
                if nxt is None:
                    self._queue.put(None)
                    break
                batch.append(nxt)
            self._store_batch(batch)

    def _store_batch(self, batch: list[tuple[Any, Any, Any]]) -> None:
        from storage.database import DatabaseBusyError

        try:
            results = self._store.create_missions([(d, e) for d, e, _ in batch])
        except DatabaseBusyError as exc:  # one by one would wait the deadline once each
            log.warning("batched mission create failed: %s", exc)
            results = [exc] * len(batch)
        except Exception:  # the batch failed as a whole (e.g. the database went away)
            log.exception("batched mission create failed; creating one by one")
            results = []
            for d, e, _ in batch:
                try:
                    results.append(self._store.create_mission(d, first_event=e))
                except Exception as exc:
                    results.append(exc)
        self.batches += 1
        pairs: list[tuple[Any, Any]] = []
        for (_, _, fut), res in zip(batch, results, strict=True):
            if not isinstance(res, Exception):
                self.created += 1
            if isinstance(fut, asyncio.Future):
                pairs.append((fut, res))
            elif isinstance(res, Exception):
                fut.set_exception(res)
            else:
                fut.set_result(res)
        resolve_in_loop(pairs)


def resolve_in_loop(pairs: list[tuple[asyncio.Future[Any], Any]]) -> None:
    """From a thread: hand each asyncio future its result (or exception), with one
    `call_soon_threadsafe` per event loop for them all."""
    by_loop: dict[asyncio.AbstractEventLoop, list[tuple[asyncio.Future[Any], Any]]] = {}
    for fut, res in pairs:
        by_loop.setdefault(fut.get_loop(), []).append((fut, res))
    for loop, mine in by_loop.items():
        try:
            loop.call_soon_threadsafe(_resolve, mine)
        except RuntimeError:  # the loop is closed: nobody waits for these answers
            log.debug("event loop closed; %d answers dropped", len(mine))


def _resolve(pairs: list[tuple[asyncio.Future[Any], Any]]) -> None:
    """In the loop: hand each waiting request its answer (skipping cancelled waits)."""
    for fut, res in pairs:
        if fut.done():
            continue
        if isinstance(res, Exception):
            fut.set_exception(res)
        else:
            fut.set_result(res)
