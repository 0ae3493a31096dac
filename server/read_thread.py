"""One thread for the API's hot reads (`GET /api/missions/{id}`), its answers handed to the
event loop in batches.

`run_in_threadpool` costs, per call, a wake-up of a pool thread, anyio's checkpoint and
capacity limiter, and a `call_soon_threadsafe` back to the loop; under 50 clients the
thread hand-offs were about a tenth of the API's CPU in a `seek bench api` profile (the
API process is one GIL: more threads do not read faster). `ReadThread` runs the calls
waiting for it one after another and resolves all their futures with one
`call_soon_threadsafe` per batch; an idle thread is woken once per batch, not per call.
`read(key)` goes further: the keys of a batch are read with one call (missions: one
`SELECT ... WHERE id IN (...)` for every GET of the batch, `MissionService.public_many`).
Only short, bounded reads belong here (mission rows, a running mission's newest controller
event): a slow call delays the others in its batch.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
from collections.abc import Callable
from typing import Any

from server.create_batch import MAX_BATCH, resolve_in_loop

log = logging.getLogger(__name__)


class ReadThread:
    """`await run(fn, *args)`: `fn(*args)` on this object's thread. With `batch_fn`,
    `await read(key)`: the keys waiting together are read with one `batch_fn(keys)` call
    (a dict by key; a key it leaves out reads as None)."""

    def __init__(
        self,
        name: str = "seek-hot-reads",
        batch_fn: Callable[[list[Any]], dict[Any, Any]] | None = None,
    ) -> None:
        self._batch_fn = batch_fn
        self._queue: queue.SimpleQueue[tuple[Callable[..., Any], tuple[Any, ...], Any] | None]
        self._queue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def run(self, fn: Callable[..., Any], *args: Any) -> asyncio.Future[Any]:
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._queue.put((fn, args, fut))
        return fut

    def read(self, key: Any) -> asyncio.Future[Any]:
        """`batch_fn`'s answer for `key`, read together with the other keys waiting."""
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._queue.put((_BATCHED, (key,), fut))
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
            pairs: list[tuple[asyncio.Future[Any], Any]] = []
            keyed = [(args[0], fut) for fn, args, fut in batch if fn is _BATCHED]
            if keyed:
                try:
                    found: Any = self._batch_fn([k for k, _ in keyed])  # type: ignore[misc]
                    pairs.extend((fut, found.get(k)) for k, fut in keyed)
                except Exception as exc:
                    pairs.extend((fut, exc) for _, fut in keyed)
            for fn, args, fut in batch:
                if fn is _BATCHED:
                    continue
                try:
                    res: Any = fn(*args)
                except Exception as exc:
                    res = exc
                pairs.append((fut, res))
            resolve_in_loop(pairs)


def _BATCHED() -> None:
    """Marks a `read(key)` item in the queue."""
