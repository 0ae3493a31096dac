"""Mission worker: claims queued missions from the database and runs them (`seek worker`).

The API process never runs a mission. Any number of workers, on any hosts, share one
database, which is the queue:

- claim: `MissionRepo.claim_next` takes the oldest queued mission in one transaction
  (PostgreSQL `FOR UPDATE SKIP LOCKED`; SQLite its write lock) and makes it `running` with
  a lease of `lease_seconds`, naming this worker (`host:pid:nonce`). A worker claims only
  while it has a free slot (`max_concurrent_missions`), after a cheap read saw a queued
  mission; on PostgreSQL a `NOTIFY seek_queue` from the API wakes it at once, otherwise it
  looks every `worker_poll_seconds`.
- run: the mission body runs in a thread of `server.runner.MissionRunner`, whose event bus
  writes the events in batches (`event_flush_seconds`, every global step, the end).
- write: the event and step writes of all the worker's missions go through one
  `BatchWriter` thread, which writes whatever the missions handed it meanwhile in ONE
  transaction (`MissionRepo.write_batch`). A mission thread waits for its write to commit,
  as it did for its own transaction, so per-mission order and errors are unchanged; but 64
  missions no longer hold 64 transactions (on PostgreSQL each held one of the pool's 15
  connections while waiting for the site's row lock, and the other missions waited for a
  connection; on SQLite each waited for the write lock).
- cancel: every `cancel_poll_seconds` (0.1 s) a thread of its own reads which of the
  worker's running missions have their cancel flag set (`MissionRepo.cancel_requested_of`:
  one primary-key query for all of them); a flagged mission is stopped, its body sees
  `should_stop()` and the planner its `PlannerContext.should_stop`. On PostgreSQL the
  cancel's commit sends `NOTIFY seek_cancel, '<id>'` and the worker's listener stops the
  mission at once; the poll is then the safety net (a lost connection). The cancel poll
  has its own thread so that the heartbeat's writes (figures, leases, expiry), which can
  wait for SQLite's write lock, never delay it.
- heartbeat: every `heartbeat_seconds` the worker reads the claims and cancel flags of its
  missions (one query; a mission another process ended is stopped `interrupted`, a
  cancelled one `cancelled`, as a second safety net), and renews their leases (one UPDATE)
  once a third of the lease has passed. It also ends missions of workers that are gone
  (`MissionRepo.expire_leases`: lease run out, or a dead process of this host).
- report: every `REPORT_S` the heartbeat also writes the worker's figures (missions
  running, steps written per second, the mean real-time factor of its running missions)
  to its `worker_status` row, which `GET /api/workers` and `/metrics` read.
- stop: `stop()` (SIGTERM/SIGINT in `seek worker`) stops claiming, stops the running
  missions and records them `interrupted` within `shutdown_seconds`. A worker that dies
  without stopping leaves its missions `running` until its lease runs out; then any other
  worker or API process marks them `interrupted`.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
import uuid
from concurrent.futures import Future
from typing import Any

from server.event_watch import WorkerSignal
from server.events import Event, EventBus
from server.runner import MissionBody, MissionRunner
from server.service import MissionService, event_dict, persist_with, step_event_rows
from server.settings import Settings
from storage.database import DatabaseBusyError
from storage.mission_repo import MissionWrite, MissionWritten

log = logging.getLogger(__name__)


class BatchWriter:
    """One thread that writes the event appends and global steps of all of a worker's
    missions, one transaction (`MissionRepo.write_batch`) per round: a round takes every
    write submitted while the previous one committed. `persist_events` and `record_step`
    have the signatures of `MissionService`'s (the event bus's persist function and the
    runner's step sink) and block until their write committed or failed."""

    WAIT_S = 120.0
    """A mission thread gives up waiting for its write after this long (the write
    deadline of a transaction is 15 s; this only guards against a lost writer thread)."""

    def __init__(self, store: Any) -> None:
        self.store = store
        self._pending: list[tuple[MissionWrite, Future[MissionWritten | Exception]]] = []
        self._cv = threading.Condition()
        self._closed = False
        self.transactions = 0
        self.writes = 0
        self.steps = 0
        self.events = 0
        self._thread = threading.Thread(target=self._run, name="seek-worker-writer", daemon=True)
        self._thread.start()

    def submit(self, write: MissionWrite) -> Future[MissionWritten | Exception]:
        fut: Future[MissionWritten | Exception] = Future()
        with self._cv:
            if not self._closed:
                self._pending.append((write, fut))
                self._cv.notify()
                return fut
        # closed (a mission that outlived the worker's shutdown wait): its own transaction
        fut.set_result(self.store.write_batch([write])[0])
        return fut

    def write(self, write: MissionWrite) -> MissionWritten:
        """Submit and wait; the write's own refusal (e.g. `ConflictError`) is raised."""
        got = self.submit(write).result(timeout=self.WAIT_S)
        if isinstance(got, Exception):
            raise got
        return got

    def persist_events(self, mission_id: str, events: list[Event]) -> None:
        """The event bus's persist function (as `MissionService.persist_events`)."""
        persist_with(
            mission_id, events, lambda rows: self.write(MissionWrite(mission_id, rows)).event_seqs
        )

    def record_step(self, mission_id: str, step: Any, events: list[Event]) -> None:
        """The runner's step sink (as `MissionService.record_step`): the step, then the events
        published since the last write."""
        self.write(MissionWrite(mission_id, step_event_rows(step, events), step))

    def close(self, timeout_s: float = 5.0) -> None:
        """Write what is pending, then stop the thread."""
        with self._cv:
            self._closed = True
            self._cv.notify()
        self._thread.join(timeout=timeout_s)

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._pending and not self._closed:
                    self._cv.wait()
                if not self._pending:
                    return  # closed and drained
                batch, self._pending = self._pending, []
            results = self._write_round([w for w, _ in batch])
            self.writes += len(batch)
            for (_, fut), r in zip(batch, results, strict=True):
                if not isinstance(r, Exception):
                    self.steps += r.step is not None
                    self.events += len(r.event_seqs)
                fut.set_result(r)

    def _write_round(self, writes: list[MissionWrite]) -> list[MissionWritten | Exception]:
        """One round in one transaction. When the transaction fails as a whole (a write that
        `write_batch` cannot refuse up front, e.g. an object sighting it rejects while adding
        rows), each write is tried again in its own, so one mission's bad write fails only
        that mission, as with a transaction per mission. A busy database is not retried (it
        already waited out the write deadline): every write of the round gets its error."""
        try:
            results = self.store.write_batch(writes)
        except Exception as exc:
            if len(writes) == 1 or isinstance(exc, DatabaseBusyError):
                log.warning("worker writer: %d writes failed: %s", len(writes), exc)
                return [exc] * len(writes)
            log.warning("worker writer: a round of %d failed (%s); one by one", len(writes), exc)
            return [r for w in writes for r in self._write_round([w])]
        self.transactions += 1
        return results


def new_worker_id() -> str:
    """`host:pid:nonce`: unique, and tells `expire_leases` where the worker ran."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"


class Worker:
    """Claims and runs missions until stopped; see the module docstring."""

    REPORT_S = 1.0
    """How often the heartbeat writes the worker's figures (`MissionRepo.report_worker`)."""
    START_WAIT_S = 5.0
    """The claim loop starts one mission at a time: it claims the next only once the last
    one published its first event (world built, first plan made), or after this long.
    Seen on `seek bench api --sustained 64 --site demo`: 64 missions claimed at once built
    their pybullet worlds together (the GIL held in C), and the missions already planning
    lost up to 6 s that their pacing never made up (it paces from the first tick)."""

    def __init__(
        self,
        store: Any,
        settings: Settings,
        body: MissionBody | None = None,
        *,
        worker_id: str | None = None,
        rsn: Any = None,
        on_plan_seconds: Any = None,
    ) -> None:
        self.store = store
        self.settings = settings
        self.id = worker_id or new_worker_id()
        self.service = MissionService(store)
        self.live = WorkerSignal(store)  # SQLite: watched missions, wake the API processes
        self.writer = BatchWriter(store)
        self.bus = EventBus(
            self.writer.persist_events,
            self.service.events_after,
            self.service.is_final,
            flush_seconds=settings.event_flush_seconds,
            live_flush_seconds=settings.event_live_flush_seconds,
            is_watched=self.live.is_watched,
            on_stored=self.live.stored,
        )
        if body is None:
            from server.dsg_cache import DsgCache
            from server.mission_body import make_sim_mission_body

            body = make_sim_mission_body(store, settings, rsn=rsn, dsg=DsgCache(store))
        self.slots = settings.max_concurrent_missions
        self.runner = MissionRunner(
            self.service,
            self.bus,
            body,
            max_workers=self.slots,
            pace=settings.mission_pace,
            step_sink=self.writer.record_step,
            on_plan_seconds=on_plan_seconds,
            is_watched=self.live.is_watched,
        )
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._threads: list[threading.Thread] = []
        self.claimed = 0

    # ----- life cycle -----

    def start(self) -> Worker:
        loops = (
            ("claim", self._claim_loop),
            ("heartbeat", self._heartbeat_loop),
            ("cancel", self._cancel_loop),
        )
        for name, target in loops:
            t = threading.Thread(target=target, name=f"seek-worker-{name}", daemon=True)
            t.start()
            self._threads.append(t)
        if self.store.dialect == "postgresql":
            t = threading.Thread(target=self._listen, name="seek-worker-listen", daemon=True)
            t.start()
            self._threads.append(t)
        log.info("worker %s started (%d slots)", self.id, self.slots)
        return self

    def stop(self, timeout_s: float | None = None) -> None:
        """Stop claiming; running missions are stopped and recorded `interrupted`."""
        self._stop.set()
        self._wake.set()
        self.runner.shutdown(
            timeout_s=self.settings.shutdown_seconds if timeout_s is None else timeout_s
        )
        self.writer.close()
        for t in self._threads:
            t.join(timeout=2.0)
        try:
            self.store.remove_worker(self.id)
        except Exception:
            log.exception("worker %s: could not remove its figures", self.id)
        self.live.close()
        log.info("worker %s stopped", self.id)

    def wake(self) -> None:
        """Look for queued missions now (e.g. one was just created in this process)."""
        self._wake.set()

    # ----- loops -----

    def _claim_loop(self) -> None:
        poll = self.settings.worker_poll_seconds
        while not self._stop.is_set():
            try:
                if self.runner.starting(self.START_WAIT_S) > 0:
                    self._stop.wait(0.02)  # one mission starting at a time
                    continue
                if self.runner.active() < self.slots and self.store.has_queued():
                    got = self.store.claim_next(self.id, self.settings.lease_seconds)
                    if got is not None:
                        mission, _running = got
                        self.claimed += 1
                        stored = [event_dict(e) for e in self.store.events_after(mission.id, 0)]
                        self.runner.submit(mission.id, stored, claimed=True)
                        continue  # maybe more are queued
            except Exception:  # the database went away for a moment; try again later
                log.exception("worker %s: claim failed", self.id)
            self._wake.wait(poll)
            self._wake.clear()

    def figures(self, steps_per_s: float = 0.0) -> dict[str, Any]:
        """What `report_worker` stores for this worker now."""
        factors = self.runner.real_time_factors()
        return {
            "host": socket.gethostname(),  # this process's, whatever its id looks like
            "pid": os.getpid(),
            "slots": self.slots,
            "missions_running": self.runner.executing(),
            "steps_total": self.writer.steps,
            "steps_per_s": round(steps_per_s, 3),
            "real_time_factor_mean": round(sum(factors) / len(factors), 4) if factors else None,
        }

    def _report(self, last: tuple[float, int] | None) -> tuple[float, int]:
        now, steps = time.monotonic(), self.writer.steps
        rate = 0.0
        if last is not None and now > last[0]:
            rate = (steps - last[1]) / (now - last[0])
        self.store.report_worker(self.id, **self.figures(rate))
        return now, steps

    def _heartbeat_loop(self) -> None:
        beat = self.settings.heartbeat_seconds
        lease = self.settings.lease_seconds
        renewed = time.monotonic()
        expired_check = 0.0
        reported: tuple[float, int] | None = None
        try:
            reported = self._report(None)
        except Exception:
            log.exception("worker %s: could not report its figures", self.id)
        while not self._stop.wait(beat):
            if reported is None or time.monotonic() - reported[0] >= self.REPORT_S:
                try:
                    reported = self._report(reported)
                except Exception:
                    log.exception("worker %s: could not report its figures", self.id)
                    reported = (time.monotonic(), self.writer.steps)
            try:
                ids = self.runner.running_ids()
                if ids:
                    for mid, (status, owner, cancel) in self.store.claim_states(ids).items():
                        if cancel:
                            self.runner.stop(mid, "cancelled")
                        elif status != "running" or owner != self.id:
                            self.runner.stop(mid, "interrupted")  # someone ended our claim
                    if time.monotonic() - renewed >= lease / 3:
                        self.store.renew_leases(self.id, ids, lease)
                        renewed = time.monotonic()
                else:
                    renewed = time.monotonic()
                if time.monotonic() - expired_check >= lease / 2:
                    expired_check = time.monotonic()
                    self.store.expire_leases()
            except Exception:
                log.exception("worker %s: heartbeat failed", self.id)

    def _cancel_loop(self) -> None:
        """Stop the running missions whose cancel flag is set, every `cancel_poll_seconds`
        (one read; nothing while the worker runs no mission)."""
        every = self.settings.cancel_poll_seconds
        while not self._stop.wait(every):
            ids = self.runner.running_ids()
            if not ids:
                continue
            try:
                for mid in self.store.cancel_requested_of(ids):
                    self.runner.stop(mid, "cancelled")
            except Exception:
                log.exception("worker %s: cancel poll failed", self.id)

    def _on_cancel_notify(self, mission_id: str) -> None:
        """`NOTIFY seek_cancel, '<id>'` (sent when the cancel committed): stop the mission if
        it runs here (any other worker's notification is ignored)."""
        if mission_id:
            self.runner.stop(mission_id, "cancelled")

    def _listen(self) -> None:
        """PostgreSQL, one connection: wake the claim loop on `NOTIFY seek_queue`, stop a
        mission on `NOTIFY seek_cancel`."""
        from server.event_watch import listen_many
        from storage.mission_repo import CANCEL_CHANNEL, QUEUE_CHANNEL

        listen_many(
            self.store,
            {
                QUEUE_CHANNEL: lambda _payload: self._wake.set(),
                CANCEL_CHANNEL: lambda payload: self._on_cancel_notify(payload),
            },
            self._stop,
        )


class StallWatchdog:
    """Ends the process when its Python threads stop running for `stall_s`.

    A thread re-arms `faulthandler.dump_traceback_later(stall_s, exit=True)` every quarter
    of `stall_s`; the timer runs in faulthandler's own C thread, which needs no GIL. When a
    C call holds the GIL (pybullet's renderer once did, for hours), nothing re-arms it: the
    tracebacks of every thread go to stderr and the process `_exit(1)`s, so the operating
    system frees its SQLite locks and closes its PostgreSQL connections, and its missions
    end `interrupted` (dead local pid or lease). `seek serve` starts a new worker."""

    def __init__(self, stall_s: float) -> None:
        import faulthandler
        import sys

        self.stall_s = stall_s
        self._stop = threading.Event()
        self._faulthandler = faulthandler
        self._file = sys.stderr
        faulthandler.dump_traceback_later(stall_s, exit=True, file=self._file)
        self._thread = threading.Thread(target=self._run, name="seek-worker-watchdog", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.stall_s / 4):
            self._faulthandler.dump_traceback_later(self.stall_s, exit=True, file=self._file)

    def cancel(self) -> None:
        self._stop.set()
        self._faulthandler.cancel_dump_traceback_later()


def run_worker(settings: Settings, *, ready: Any = None) -> int:
    """`seek worker`: run one worker until SIGTERM/SIGINT; returns the exit code."""
    import signal

    from storage.repo import Store

    # Mission events, steps and leases commit without waiting for PostgreSQL's fsync (the
    # bulk of all commits); mission creation and cancel in the API stay synchronous.
    store = Store.open(settings.resolved_database_url(), synchronous_commit=False)
    rsn_holder: dict[str, Any] = {}
    lock = threading.Lock()

    def rsn() -> Any:
        with lock:
            if "rsn" not in rsn_holder:
                from storage.rsn_store import load_rsn

                rsn_holder["rsn"] = load_rsn()
            return rsn_holder["rsn"]

    worker = Worker(store, settings, rsn=rsn)
    done = threading.Event()

    def on_signal(signum: int, _frame: Any) -> None:
        log.info("worker %s: signal %d, stopping", worker.id, signum)
        done.set()

    if settings.preload_rsn:  # before the handlers: a SIGTERM now just ends the process
        try:
            rsn()
        except Exception as exc:  # reported again by the first mission that needs it
            log.warning("RSN not loaded: %s", exc)
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    watchdog = (
        StallWatchdog(settings.worker_stall_seconds) if settings.worker_stall_seconds else None
    )
    worker.start()
    if ready is not None:
        ready(worker)
    parent = os.getppid()
    try:
        while not done.wait(0.5):
            if settings.exit_with_parent and os.getppid() != parent:
                log.warning("worker %s: parent process is gone, stopping", worker.id)
                break
    finally:
        worker.stop()
        store.close()
        if watchdog is not None:
            watchdog.cancel()
    return 0
