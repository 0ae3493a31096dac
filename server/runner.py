"""Background mission runner: a thread pool executing missions off the request event loop.

Each mission runs in a worker thread of its own (the pool has `max_concurrent_missions`
workers; more missions wait `queued`). The runner owns the mission's life cycle:

    queued -> running -> succeeded | not_found | failed | cancelled | interrupted

and every transition is both stored and published as a `state` event; every mission ends with
a `result` event, the last of its stream. The mission's work itself is a `MissionBody`
(`server.mission_body.run_sim_mission` for the simulated robot) that gets a `MissionContext`
with the callbacks it needs: `publish(type, payload)`, `on_step(step)`, `should_stop()` and a
paced, cancellable `sleep`.

- Cancel: a queued mission is finished `cancelled` at once by the caller; a running one gets
  its stop flag set, which the executor polls at every control tick, and `sleep` wakes up at
  once; the worker then records `cancelled`.
- Not found: a body whose result says `status: not_found` (the executor searched every
  reachable room without a sighting: outcome `exhausted`) ends the mission `not_found`;
  any other result without success (a budget ran out, a room unreachable) is `failed`.
- Failure: any exception out of the body marks the mission `failed` with the exception as
  the reason; the worker thread survives and so does the server.
- Shutdown: running missions are stopped and recorded `interrupted`; missions a crashed
  server left `queued`/`running` are marked `interrupted` by `recover()` at the next start.
"""

from __future__ import annotations

import logging
import threading
import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

from server.events import EventBus

log = logging.getLogger(__name__)

Outcome = Literal["succeeded", "not_found", "failed", "cancelled", "interrupted"]


class MissionCancelled(Exception):
    """Raised inside a mission body to end it early because its stop flag is set."""


class RunnerStore(Protocol):
    """What the runner needs from storage (implemented by `server.service.MissionService`).

    Status changes return the events storage appended for them (a `state` event; for
    `finish` the `state` then the `result` event), which the runner hands to the bus.
    """

    def mission_record(self, mission_id: str) -> dict[str, Any]: ...
    def set_running(self, mission_id: str) -> list[dict[str, Any]]: ...
    def finish(
        self, mission_id: str, status: Outcome, reason: str | None, result: dict[str, Any]
    ) -> list[dict[str, Any]]: ...
    def events_after(self, mission_id: str, after_seq: int) -> list[dict[str, Any]]: ...
    def recover_unfinished(self) -> list[str]: ...


@dataclass
class MissionContext:
    """What a mission body gets: its record and the callbacks into the server."""

    mission_id: str
    mission: dict[str, Any]
    pace: float
    publish: Callable[[str, dict[str, Any]], None]
    on_step: Callable[[Any], None]
    stop_event: threading.Event
    on_plan_seconds: Callable[[float], None] | None = None
    watched: Callable[[], bool] = lambda: True
    """Whether someone streams this mission live now (a console, an SSE or WebSocket
    client): the body sends camera images only then (after its first), as nobody else sees
    them. Without a watch hint (tests, a runner without a worker): always."""

    def should_stop(self) -> bool:
        return self.stop_event.is_set()

    def sleep(self, sim_seconds: float) -> bool:
        """Wait `sim_seconds` of mission time at the configured pace; True when stopped.

        With pace 0 it only yields the GIL (so many fast missions cannot starve the API).
        """
        if self.pace <= 0:
            time.sleep(0)
            return self.stop_event.is_set()
        return self.stop_event.wait(max(0.0, sim_seconds) / self.pace)


MissionBody = Callable[[MissionContext], dict[str, Any]]
"""Runs a mission to its end and returns the `result` payload (success, spl, ...)."""

StepSink = Callable[[str, Any, list[dict[str, Any]]], None]
"""`(mission_id, step, events)`: stores one global step and its events in one transaction."""


@dataclass(eq=False)
class _Slot:
    mission_id: str
    stop: threading.Event = field(default_factory=threading.Event)
    stop_reason: Outcome = "cancelled"
    state: Literal["queued", "running", "done"] = "queued"
    lock: threading.Lock = field(default_factory=threading.Lock)
    done: threading.Event = field(default_factory=threading.Event)
    future: Future[None] | None = None
    current_action: dict[str, Any] | None = None
    claimed: bool = False
    first_pose: tuple[float, float] | None = None
    """(mission time, wall clock) of its first `pose` event; with `last_pose`, its
    real-time factor so far (`MissionRunner.real_time_factors`)."""
    last_pose: tuple[float, float] | None = None
    started: float | None = None
    """`time.monotonic()` when its body started; `published` once it published an event."""
    published: bool = False


class MissionRunner:
    """Executes missions in a thread pool; see the module docstring for the life cycle."""

    def __init__(
        self,
        store: RunnerStore,
        bus: EventBus,
        body: MissionBody,
        max_workers: int = 8,
        pace: float = 1.0,
        step_sink: StepSink | None = None,
        on_plan_seconds: Callable[[float], None] | None = None,
        is_watched: Callable[[str], bool] | None = None,
    ) -> None:
        """`is_watched(mission_id)`: the watch hint of `MissionContext.watched`."""
        self._store = store
        self._is_watched = is_watched
        self._bus = bus
        self._body = body
        self._pace = pace
        self._step_sink = step_sink
        self._on_plan_seconds = on_plan_seconds
        self._pool = ThreadPoolExecutor(max_workers=max_workers, thread_name_prefix="mission")
        self._slots: dict[str, _Slot] = {}
        self._lock = threading.Lock()
        self._closed = False
        self.max_workers = max_workers

    # ----- public API (request threads) -----

    def submit(
        self, mission_id: str, stored: list[dict[str, Any]] | None = None, *, claimed: bool = False
    ) -> None:
        """Queue a stored mission for execution; `stored` are its events in storage (read
        from storage when not given). `claimed`: a worker's claim already made it `running`
        (and stored that `state` event), so the runner does not set it again."""
        with self._lock:
            if self._closed:
                raise RuntimeError("the mission runner is shut down")
            if mission_id in self._slots:
                return
            slot = _Slot(mission_id, claimed=claimed)
            self._slots[mission_id] = slot
        if stored is None:
            stored = self._store.events_after(mission_id, 0)
        self._bus.open(mission_id, stored)
        slot.future = self._pool.submit(self._run, slot)

    def cancel(self, mission_id: str, wait_s: float = 2.0) -> bool:
        """Stop a mission of this process; False when it is not queued or running here.

        Waits up to `wait_s` for the worker to record `cancelled`.
        """
        with self._lock:
            slot = self._slots.get(mission_id)
        if slot is None:
            return False
        with slot.lock:
            if slot.state == "done":
                return False
            slot.stop_reason = "cancelled"
            slot.stop.set()
            queued = slot.state == "queued"
            if queued:
                slot.state = "done"
        if queued:
            if slot.future is not None:
                slot.future.cancel()
            self._finish(slot, "cancelled", "cancelled before it started", None)
            return True
        slot.done.wait(wait_s)
        return True

    def stop(self, mission_id: str, reason: Outcome) -> bool:
        """Ask a running mission to stop (no waiting): its body sees `should_stop()` at its
        next check and the runner records `reason`. False when it is not here."""
        with self._lock:
            slot = self._slots.get(mission_id)
        if slot is None:
            return False
        with slot.lock:
            if slot.state == "done":
                return False
            slot.stop_reason = reason
            slot.stop.set()
        return True

    def running_ids(self) -> list[str]:
        """Missions this runner holds (queued in its pool or running)."""
        with self._lock:
            return list(self._slots)

    def is_active(self, mission_id: str) -> bool:
        with self._lock:
            return mission_id in self._slots

    def current_action(self, mission_id: str) -> dict[str, Any] | None:
        with self._lock:
            slot = self._slots.get(mission_id)
        return slot.current_action if slot is not None else None

    def executing(self) -> int:
        """Missions running (not queued) now."""
        with self._lock:
            return sum(1 for s in self._slots.values() if s.state == "running")

    def active(self) -> int:
        with self._lock:
            return len(self._slots)

    def starting(self, max_s: float) -> int:
        """Missions whose body started less than `max_s` ago and has not published an event
        yet (the simulated body: building its world and making its first plan)."""
        now = time.monotonic()
        with self._lock:
            slots = list(self._slots.values())
        return sum(
            1
            for s in slots
            if s.state == "running"
            and not s.published
            and (s.started is None or now - s.started < max_s)
        )

    def real_time_factors(self, min_wall_s: float = 1.0) -> list[float]:
        """Of each running mission that moved for at least `min_wall_s` of wall time: its
        mission time / wall time between its first and its latest `pose` event (1.0 keeps
        real time at pace 1)."""
        with self._lock:
            slots = list(self._slots.values())
        out = []
        for slot in slots:
            first, last = slot.first_pose, slot.last_pose
            if first is None or last is None or slot.state != "running":
                continue
            wall = last[1] - first[1]
            if wall >= min_wall_s:
                out.append((last[0] - first[0]) / wall)
        return out

    def recover(self) -> list[str]:
        """Mark missions a previous server left queued or running as `interrupted`.

        Call once at start-up, before any mission of this process is submitted.
        """
        return self._store.recover_unfinished()

    def shutdown(self, timeout_s: float = 5.0) -> None:
        """Stop every mission (recorded `interrupted`) and the pool."""
        with self._lock:
            self._closed = True
            slots = list(self._slots.values())
        for slot in slots:
            queued = False
            with slot.lock:
                if slot.state == "done":
                    continue
                slot.stop_reason = "interrupted"
                slot.stop.set()
                if slot.state == "queued":
                    slot.state = "done"
                    queued = True
            if queued:
                if slot.future is not None:
                    slot.future.cancel()
                self._finish(slot, "interrupted", "the server shut down before it started", None)
        deadline = time.monotonic() + timeout_s
        for slot in slots:
            slot.done.wait(max(0.0, deadline - time.monotonic()))
        self._pool.shutdown(wait=False, cancel_futures=True)

    # ----- worker side -----

    def _run(self, slot: _Slot) -> None:
        mid = slot.mission_id
        with slot.lock:
            if slot.state != "queued":
                return  # cancelled while queued; already finished
            slot.state = "running"
        try:
            record = self._store.mission_record(mid)
            self._bus.flush(mid)
            if not slot.claimed:
                for ev in self._store.set_running(mid):
                    self._bus.add_persisted(mid, ev)
        except Exception as exc:
            log.exception("mission %s could not start", mid)
            self._finish(slot, "failed", f"could not start: {type(exc).__name__}: {exc}", None)
            return

        def publish(type_: str, payload: dict[str, Any]) -> None:
            slot.published = True
            if type_ == "result":
                raise ValueError("a mission body returns its result; it does not publish it")
            if type_ == "state":
                raise ValueError("the runner owns state events")
            if type_ == "controller":
                slot.current_action = payload
            if type_ == "pose" and isinstance(payload.get("t"), int | float):
                mark = (float(payload["t"]), time.monotonic())
                if slot.first_pose is None:
                    slot.first_pose = mark
                slot.last_pose = mark
            if type_ == "policy" and self._on_plan_seconds is not None:
                plan_ms = payload.get("plan_ms")
                if isinstance(plan_ms, int | float):
                    self._on_plan_seconds(float(plan_ms) / 1000.0)
            self._bus.publish(mid, type_, payload)

        def on_step(step: Any) -> None:
            if self._step_sink is None:
                self._bus.flush(mid)
                return
            sink = self._step_sink
            self._bus.flush(mid, writer=lambda batch: sink(mid, step, batch))

        is_watched = self._is_watched

        def watched() -> bool:
            if is_watched is None:
                return True
            try:
                return bool(is_watched(mid))
            except Exception:  # a best-effort hint: show the images
                log.exception("is_watched failed")
                return True

        ctx = MissionContext(
            mid, record, self._pace, publish, on_step, slot.stop, self._on_plan_seconds, watched
        )
        slot.started = time.monotonic()
        try:
            result = self._body(ctx)
        except MissionCancelled:
            self._finish(slot, slot.stop_reason, self._stop_text(slot), None)
            return
        except Exception as exc:
            log.warning("mission %s failed: %s\n%s", mid, exc, traceback.format_exc())
            if slot.stop.is_set():
                self._finish(slot, slot.stop_reason, self._stop_text(slot), None)
            else:
                self._finish(slot, "failed", f"{type(exc).__name__}: {exc}", None)
            return
        if slot.stop.is_set():
            self._finish(slot, slot.stop_reason, self._stop_text(slot), result)
            return
        if result.get("success"):
            self._finish(slot, "succeeded", None, result)
        elif result.get("status") == "not_found":  # every room searched (outcome exhausted)
            self._finish(slot, "not_found", str(result.get("reason") or "target not found"), result)
        else:
            self._finish(slot, "failed", str(result.get("reason") or "target not found"), result)

    @staticmethod
    def _stop_text(slot: _Slot) -> str:
        if slot.stop_reason == "cancelled":
            return "cancelled by an operator"
        return "the worker shut down while the mission ran"

    def _finish(
        self, slot: _Slot, status: Outcome, reason: str | None, result: dict[str, Any] | None
    ) -> None:
        """Publish the terminal state and result, store the outcome, release the slot."""
        mid = slot.mission_id
        payload: dict[str, Any] = dict(result or {})
        payload.setdefault("success", False)
        payload.setdefault("path_length", 0.0)
        if reason is not None:
            payload.setdefault("reason", reason)
        try:
            if not self._bus.is_live(mid):
                self._bus.open(mid, self._store.events_after(mid, 0))
            self._bus.flush(mid)
            for ev in self._store.finish(mid, status, reason, payload):
                self._bus.add_persisted(mid, ev)
        except Exception:
            log.exception("mission %s: could not record its outcome %s", mid, status)
            try:
                self._bus.close(mid)
            except Exception:
                log.exception("mission %s: could not close its event log", mid)
        finally:
            with slot.lock:
                slot.state = "done"
            with self._lock:
                self._slots.pop(mid, None)
            slot.done.set()
