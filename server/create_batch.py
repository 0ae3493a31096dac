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

import logging
import queue
import threading
from concurrent.futures import Future
from typing import Any

log = logging.getLogger(__name__)

MAX_BATCH = 64


class CreateBatcher:
    """`submit(data, first_event)` -> a Future of `(MissionPublic, created)`."""

    def __init__(self, store: Any) -> None:
        self._store = store
        self._queue: queue.Queue[tuple[Any, Any, Future[Any]] | None] = queue.Queue()
        self._thread = threading.Thread(target=self._run, name="seek-create-batch", daemon=True)
        self._thread.start()
        self.batches = 0
        self.created = 0

    def submit(self, data: Any, first_event: Any) -> Future[Any]:
        fut: Future[Any] = Future()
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
            batch = [first]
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

    def _store_batch(self, batch: list[tuple[Any, Any, Future[Any]]]) -> None:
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
        for (_, _, fut), res in zip(batch, results, strict=True):
            if isinstance(res, Exception):
                fut.set_exception(res)
            else:
                self.created += 1
                fut.set_result(res)
