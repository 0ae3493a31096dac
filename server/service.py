"""Mission service: the server's use of `storage.repo.Store` for missions and their events.

It turns storage records into the plain dicts the runner, the event bus and the routes use,
and keeps the rule that every event of a mission gets its `seq` from storage: events the
bus buffers are written with `append_events` / `record_step` in order, and status changes
(`set_status`, `set_result`) return the events storage appended for them.

A mission's request details that have no column of their own (start pose, seed, robot) are
kept in the payload of its first event, `state` `queued`, under `request`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from server.events import Event
from storage.models import FINAL_STATUSES, MissionCreate, MissionEventCreate, MissionPublic
from storage.repo import ConflictError, NotFoundError, Store

log = logging.getLogger(__name__)


def event_dict(ev: Any) -> Event:
    """A `MissionEventPublic` as the Contract-4 dict."""
    return {
        "type": ev.type,
        "mission_id": ev.mission_id,
        "seq": int(ev.seq),
        "t": float(ev.t),
        "payload": ev.payload,
    }


def _ts(dt: Any) -> float | None:
    return None if dt is None else float(dt.timestamp())


class MissionService:
    """Missions and events over a `Store`; implements the runner's `RunnerStore`."""

    def __init__(self, store: Store) -> None:
        self.store = store
        self._request_cache: dict[str, dict[str, Any]] = {}
        self._site_cache: dict[tuple[int, int], Any] = {}
        # No process-wide write lock: the database orders writers (SQLite's write lock, taken
        # at BEGIN IMMEDIATE; PostgreSQL's row locks), across the API and worker processes.
        self._lock = threading.Lock()
        self._batcher: Any = None
        self._reads: Any = None
        self._prep: Any = None

    def _get_batcher(self) -> Any:
        if self._batcher is None:
            with self._lock:
                if self._batcher is None:
                    from server.create_batch import CreateBatcher

                    self._batcher = CreateBatcher(self.store)
        return self._batcher

    def _create(self, data: MissionCreate, first_event: MissionEventCreate) -> Any:
        """Through the process's `CreateBatcher` (one transaction for concurrent creates)."""
        from sqlalchemy.exc import IntegrityError

        try:
            return self._get_batcher().submit(data, first_event).result(timeout=120)
        except IntegrityError:  # lost a race on the key with another process: its answer
            return self.store.create_mission(data, first_event=first_event)

    def _read_thread(self) -> Any:
        if self._reads is None:
            with self._lock:
                if self._reads is None:
                    from server.read_thread import ReadThread

                    self._reads = ReadThread(batch_fn=self.public_many)
        return self._reads

    def prepare_async(self, fn: Callable[..., Any], *args: Any) -> Any:
        """Awaitable: `fn(*args)` on the thread that checks new missions' requests (a
        `server.read_thread.ReadThread` of its own, so a slow check, e.g. a site parsed
        for its new revision, never holds up the GETs' reads)."""
        if self._prep is None:
            with self._lock:
                if self._prep is None:
                    from server.read_thread import ReadThread

                    self._prep = ReadThread(name="seek-create-prep")
        return self._prep.run(fn, *args)

    def public_async(self, mission_id: str) -> Any:
        """Awaitable: the mission's API form (`public` with its current action), None when
        there is no such mission; read with the other ids waiting (`public_many`)."""
        return self._read_thread().read(mission_id)

    def public_many(self, mission_ids: list[str]) -> dict[str, dict[str, Any]]:
        """The API form of every mission of `mission_ids` that exists, by id: one SELECT of
        their rows, and for each running one its newest `controller` event."""
        wanted = {i for i in mission_ids if i and len(i) <= 64}
        found = self.store.get_missions(sorted(wanted))
        return {i: self.public(m, self.current_action(m)) for i, m in found.items()}

    def close(self) -> None:
        if self._batcher is not None:
            self._batcher.close()
        for thread in (self._reads, self._prep):
            if thread is not None:
                thread.close()

    # ----- creating and reading -----

    def create(
        self,
        *,
        site_id: int,
        query: str,
        target: str,
        method: str,
        start_room: str | None,
        request: dict[str, Any],
        idempotency_key: str | None,
        request_sha256: str | None = None,
    ) -> tuple[MissionPublic, bool, list[Event]]:
        """Store a queued mission and its `queued` event.

        Returns `(mission, created, events)`: `created` False for an Idempotency-Key replay;
        `events` the stored events of a new mission (its `queued` event).
        """
        data, queued = _create_args(
            site_id, query, target, method, start_room, request, idempotency_key, request_sha256
        )
        mission, created = self._create(data, queued)
        return self._created(mission, created, queued, request)

    async def create_async(
        self,
        *,
        site_id: int,
        query: str,
        target: str,
        method: str,
        start_room: str | None,
        request: dict[str, Any],
        idempotency_key: str | None,
        request_sha256: str | None = None,
    ) -> tuple[MissionPublic, bool, list[Event]]:
        """`create` for the event loop: the batcher's future is awaited, so no thread waits
        for the group commit (the API's POST takes one thread hop, for its validation)."""
        import asyncio

        from sqlalchemy.exc import IntegrityError

        data, queued = _create_args(
            site_id, query, target, method, start_room, request, idempotency_key, request_sha256
        )
        try:
            mission, created = await asyncio.wait_for(
                self._get_batcher().submit_async(data, queued), timeout=120
            )
        except IntegrityError:  # lost a race on the key with another process: its answer
            mission, created = await asyncio.to_thread(
                self.store.create_mission, data, first_event=queued
            )
        return self._created(mission, created, queued, request)

    def _created(
        self,
        mission: MissionPublic,
        created: bool,
        queued: MissionEventCreate,
        request: dict[str, Any],
    ) -> tuple[MissionPublic, bool, list[Event]]:
        events: list[Event] = []
        if created:
            events.append(
                {
                    "type": queued.type,
                    "mission_id": mission.id,
                    "seq": int(mission.last_seq),
                    "t": queued.t,
                    "payload": queued.payload,
                }
            )
            with self._lock:
                self._request_cache[mission.id] = dict(request)
        return mission, created, events

    def site_of(self, site_id: int) -> tuple[int, Any] | None:
        """`(revision number, Site)` of the site's current revision; parsed sites are cached
        per (site, revision), as revisions never change."""
        from mission.site import site_from_dict

        number = self.store.current_revision_number(site_id)  # one Core read per call
        if number is None:
            return None
        key = (site_id, number)
        with self._lock:
            hit = self._site_cache.get(key)
        if hit is not None:
            return number, hit
        rev = self.store.get_revision(site_id, number)
        if rev is None:
            return None
        site = site_from_dict(rev.site_json)
        with self._lock:
            if len(self._site_cache) > 256:
                self._site_cache.clear()
            self._site_cache[key] = site
        return number, site

    def get(self, mission_id: str) -> MissionPublic | None:
        if not mission_id or len(mission_id) > 64:
            return None
        return self.store.get_mission(mission_id)

    def mission_exists(self, mission_id: str) -> bool:
        return self.get(mission_id) is not None

    def request_of(self, mission_id: str) -> dict[str, Any]:
        """The request details stored in the mission's `queued` event."""
        hit = self._request_cache.get(mission_id)  # one dict read: atomic without the lock
        if hit is not None:
            return hit
        first = self.store.events_after(mission_id, 0, limit=1)
        req: dict[str, Any] = {}
        if first and first[0].type == "state":
            req = dict(first[0].payload.get("request") or {})
        with self._lock:
            if len(self._request_cache) > 10_000:
                self._request_cache.clear()
            self._request_cache[mission_id] = req
        return req

    def public(self, m: MissionPublic, current_action: dict[str, Any] | None = None) -> dict:
        """The API form of a mission (`server.models.MissionOut`)."""
        req = self.request_of(m.id)
        start = req.get("start")
        if start is None and m.start_room is not None:
            start = {"room": m.start_room}
        return {
            "id": m.id,
            "site_id": m.site_id,
            "target": m.target,
            "status": m.status,
            "robot": req.get("robot", "sim"),
            "method": m.method,
            "prior": _prior_name(req.get("prior")),
            "start": start,
            "reason": m.reason,
            "created_at": _ts(m.created_at),
            "started_at": _ts(m.started_at),
            "finished_at": _ts(m.finished_at),
            "current_action": current_action if m.status == "running" else None,
            "target_resolved": req.get("target_resolved"),
            "result": m.result,
        }

    def current_action(self, m: MissionPublic) -> dict[str, Any] | None:
        """The controller's latest state of a running mission (its newest `controller`
        event, whichever worker runs it)."""
        if m.status != "running":
            return None
        ev = self.store.latest_event(m.id, "controller")
        return None if ev is None else dict(ev.payload)

    def events_after(self, mission_id: str, after_seq: int) -> list[Event]:
        return [event_dict(e) for e in self.store.events_after(mission_id, after_seq)]

    def is_final(self, mission_id: str) -> bool:
        m = self.store.get_mission(mission_id)
        return m is None or m.status in FINAL_STATUSES

    def count_by_status(self) -> dict[str, int]:
        from sqlalchemy import func
        from sqlmodel import Session, select

        from storage.models import Mission

        with Session(self.store.engine) as s:
            rows = s.exec(select(Mission.status, func.count()).group_by(Mission.status)).all()
        return {str(status): int(n) for status, n in rows}

    # ----- the runner's side (RunnerStore) -----

    def mission_record(self, mission_id: str) -> dict[str, Any]:
        m = self.store.get_mission(mission_id)
        if m is None:
            raise NotFoundError(f"mission {mission_id!r} not found")
        rec = m.model_dump()
        rec["request"] = self.request_of(mission_id)
        return rec

    def persist_events(self, mission_id: str, events: list[Event]) -> None:
        """The event bus's persist function: the events in one transaction (`append_events`)."""

        def append(rows: list[MissionEventCreate]) -> list[int]:
            return [e.seq for e in self.store.append_events(mission_id, rows)]

        persist_with(mission_id, events, append)

    def _last_events(self, mission_id: str, m: MissionPublic, n: int) -> list[Event]:
        return self.events_after(mission_id, m.last_seq - n)

    def set_running(self, mission_id: str) -> list[Event]:
        m = self.store.set_status(mission_id, "running", t=time.time())
        return self._last_events(mission_id, m, 1)

    def finish(
        self, mission_id: str, status: str, reason: str | None, result: dict[str, Any]
    ) -> list[Event]:
        """Final status (its `state` event), then the `result` event, the stream's last: one
        transaction (`Store.finish`)."""
        events = self.store.finish(mission_id, status, result, reason=reason, t=time.time())
        return [event_dict(e) for e in events]

    def record_step(self, mission_id: str, step: Any, events: list[Event]) -> None:
        """One global step and the events published since the last write, in one
        transaction (`Store.record_step`); `step` is a `storage.repo.StepRecord`."""
        from dataclasses import replace

        rows = step_event_rows(step, events)
        self.store.record_step(mission_id, replace(step, events=rows))

    def recover_unfinished(self) -> list[str]:
        """Missions of workers that are gone become `interrupted`, each with a `result`
        event so its stream ends (`MissionRepo.expire_leases`); returns their ids."""
        return list(self.store.expire_leases())


def event_rows(events: Sequence[Event]) -> list[MissionEventCreate]:
    """Published events as the rows storage appends (storage numbers them again)."""
    return [MissionEventCreate(type=e["type"], t=e["t"], payload=e["payload"]) for e in events]


def persist_with(
    mission_id: str,
    events: list[Event],
    append: Callable[[list[MissionEventCreate]], Sequence[int]],
) -> None:
    """An event bus's persist function around `append` (stores the rows, returns their
    seqs): events of a mission finished elsewhere are dropped with a warning, a seq stored
    other than published is logged (the bus numbered them from the stored last seq)."""
    rows = event_rows(events)
    try:
        stored = append(rows)
    except ConflictError as exc:
        # Finished elsewhere (its lease expired and it was marked interrupted, or it was
        # cancelled and finished): the stream is closed, so these events are dropped.
        log.warning("mission %s: %d events dropped: %s", mission_id, len(rows), exc)
        return
    for want, got in zip(events, stored, strict=True):
        if want["seq"] != got:
            log.error(
                "mission %s: event stored as seq %s, published as %s", mission_id, got, want["seq"]
            )


def step_event_rows(step: Any, events: Sequence[Event]) -> tuple[MissionEventCreate, ...]:
    """A step sink's checks (`step` a `storage.repo.StepRecord` without events of its own)
    and the rows of the events published since the last write."""
    from storage.repo import StepRecord

    if not isinstance(step, StepRecord):
        raise TypeError(f"on_step needs a storage.repo.StepRecord, got {type(step).__name__}")
    if step.events:
        raise ValueError("a step's events go through the event bus (publish), not the record")
    return tuple(event_rows(events))


def _create_args(
    site_id: int,
    query: str,
    target: str,
    method: str,
    start_room: str | None,
    request: dict[str, Any],
    idempotency_key: str | None,
    request_sha256: str | None,
) -> tuple[MissionCreate, MissionEventCreate]:
    """The stored mission and its first (`queued`) event, carrying the request details."""
    queued = MissionEventCreate(
        type="state", t=time.time(), payload={"status": "queued", "request": request}
    )
    data = MissionCreate(
        site_id=site_id,
        query=query,
        target=target,
        method=method,
        start_room=start_room,
        idempotency_key=idempotency_key,
        request_sha256=request_sha256,
    )
    return data, queued


def _prior_name(prior: Any) -> str:
    """How a mission's prior is shown: its name, or "uploaded table (N rows)"."""
    if prior is None:
        return "rsn"
    if isinstance(prior, str):
        return prior
    return f"uploaded table ({len(prior)} rows)"
