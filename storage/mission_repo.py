"""Missions aggregate: missions, their status life cycle, events, global steps, detections.

create_mission(MissionCreate, *, first_event=None) -> tuple[MissionPublic, bool]
    (False: the idempotency key was seen before; the existing mission is returned)
get_mission(id);  list_missions(*, site_id=None, status=None, limit=100, offset=0)
set_status(id, status, *, reason=None, t=None)  (appends the `state` event too)
set_result(id, result, *, status=None, t=None);  finish(id, status, result, ...)
append_event(id, type, payload, *, t=None);  append_events(id, events)
events_after(id, after_seq=0, *, limit=None)  (ordered by seq)
record_step(id, StepRecord) -> StepWritten  (ONE transaction: the step, posterior
    evidence, object nodes, detections, events; a step number is written once)
write_batch([MissionWrite]) -> [MissionWritten | Exception]  (many missions' appends and
    steps in ONE transaction: a worker's writes)
list_steps(id);  list_detections(*, mission_id, site_id)
mark_interrupted(*, reason=...)  (missions left `running`)
report_worker(id, **figures);  remove_worker(id);  list_workers(*, seen_within_s=3600)
    (each worker's heartbeat row: missions running, steps/s, mean real-time factor)
"""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import Table, bindparam, func
from sqlalchemy import insert as sa_insert
from sqlalchemy import select as sa_select
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, select

from storage.database import (
    ConflictError,
    Database,
    NotFoundError,
    StoreError,
    notify_at_commit,
)
from storage.memory_repo import ObjectSighting, PosteriorEvidence, _apply_evidence, _upsert_object
from storage.models import (
    FINAL_STATUSES,
    MISSION_STATUSES,
    Deployment,
    Detection,
    DetectionCreate,
    DetectionPublic,
    Mission,
    MissionCreate,
    MissionEvent,
    MissionEventCreate,
    MissionEventPublic,
    MissionPublic,
    MissionStep,
    MissionStepPublic,
    Robot,
    Site,
    SiteRevision,
    WorkerStatus,
    WorkerStatusPublic,
    utcnow,
)
from storage.site_repo import _revision

MISSION_TABLE: Table = Mission.__table__  # type: ignore[attr-defined]
EVENT_TABLE: Table = MissionEvent.__table__  # type: ignore[attr-defined]
_SITE: Table = Site.__table__  # type: ignore[attr-defined]
_REVISION: Table = SiteRevision.__table__  # type: ignore[attr-defined]
CURRENT_REVISION_ID = (
    sa_select(_REVISION.c.id)
    .join(_SITE, _SITE.c.id == _REVISION.c.site_id)
    .where(_SITE.c.id == bindparam("site_id"), _REVISION.c.number == _SITE.c.current_revision)
)
"""The id of a site's current revision (none: no such site), built once: Core on the
session's connection, as the batched create reads it (the ORM form of this SELECT was about
a third of a one-mission `create_missions`)."""
"""The tables for SQLAlchemy Core statements on the API's hot path (no ORM session)."""

log = logging.getLogger(__name__)


_ALLOWED: dict[str, frozenset[str]] = {
    "queued": frozenset({"running", "cancelled", "failed", "interrupted"}),
    "running": frozenset({"succeeded", "not_found", "failed", "cancelled", "interrupted"}),
}


@dataclass(frozen=True)
class StepRecord:
    """Everything one global step of a mission learned, written in one transaction."""

    step: int
    action: dict[str, Any] = field(default_factory=dict)
    room_id: str | None = None
    evidence: Sequence[PosteriorEvidence] = ()
    objects: Sequence[ObjectSighting] = ()
    detections: Sequence[DetectionCreate] = ()
    events: Sequence[MissionEventCreate] = ()


@dataclass(frozen=True)
class StepWritten:
    step: int
    event_seqs: tuple[int, ...]
    posterior: dict[str, dict[str, float]]
    """object class -> room -> p after the step."""


@dataclass(frozen=True)
class MissionWrite:
    """One mission's part of `MissionRepo.write_batch`: events to append, or a global step
    (written as `record_step` writes it) followed by `events`."""

    mission_id: str
    events: Sequence[MissionEventCreate] = ()
    step: StepRecord | None = None


@dataclass(frozen=True)
class MissionWritten:
    mission_id: str
    event_seqs: tuple[int, ...]
    """The seqs the write's events were stored as, in order."""
    step: StepWritten | None


class MissionRepo(Database):
    """Missions with their events and steps."""

    # -- missions ----------------------------------------------------------------
    def create_mission(
        self, data: MissionCreate, *, first_event: MissionEventCreate | None = None
    ) -> tuple[MissionPublic, bool]:
        """A queued mission on the site's current revision. Idempotent on `idempotency_key`:
        a key seen before returns `(existing mission, False)`; a different request with the
        same key is refused with `ConflictError`. `first_event` (e.g. the `queued` state
        event) is appended to a new mission in the same transaction (seq 1)."""

        def find(s: Session) -> Mission | None:
            if data.idempotency_key is None:
                return None
            return s.exec(
                select(Mission).where(Mission.idempotency_key == data.idempotency_key)
            ).first()

        def same_request(m: Mission) -> bool:
            if data.request_sha256 is not None or m.request_sha256 is not None:
                return m.request_sha256 == data.request_sha256
            return (m.site_id, m.query, m.target, m.method, m.start_room) == (
                data.site_id,
                data.query,
                data.target,
                data.method,
                data.start_room,
            )

        def tx(s: Session) -> tuple[MissionPublic, bool]:
            existing = find(s)
            if existing is not None:
                if not same_request(existing):
                    raise ConflictError(
                        f"idempotency key {data.idempotency_key!r} was used for another request"
                    )
                return MissionPublic.model_validate(existing), False
            site = s.get(Site, data.site_id)
            if site is None:
                raise NotFoundError(f"site {data.site_id} not found")
            rev = _revision(s, data.site_id, None)
            assert rev is not None and rev.id is not None
            if data.robot_id is not None and s.get(Robot, data.robot_id) is None:
                raise NotFoundError(f"robot {data.robot_id} not found")
            if data.deployment_id is not None and s.get(Deployment, data.deployment_id) is None:
                raise NotFoundError(f"deployment {data.deployment_id} not found")
            m = Mission(
                id=uuid.uuid4().hex,
                revision_id=rev.id,
                **data.model_dump(),
            )
            s.add(m)
            s.flush()
            if first_event is not None:
                _add_event(s, m, first_event.type, first_event.payload, first_event.t)
                s.add(m)
                s.flush()
            _notify(s, QUEUE_CHANNEL, "")
            return MissionPublic.model_validate(m), True

        try:
            return self._write(tx)
        except IntegrityError:
            # Lost a race on the same key: the other writer's mission is the answer.
            with self._read() as s:
                existing = find(s)
                if existing is None:
                    raise
                if not same_request(existing):
                    raise ConflictError(
                        f"idempotency key {data.idempotency_key!r} was used for another request"
                    ) from None
                return MissionPublic.model_validate(existing), False

    def create_missions(
        self, items: Sequence[tuple[MissionCreate, MissionEventCreate | None]]
    ) -> list[tuple[MissionPublic, bool] | Exception]:
        """Many `create_mission` calls in ONE write transaction (group commit) and one flush
        (one multi-row INSERT per table). Every refusal (unknown site, key reused for another
        request) is decided before its item adds anything, so it does not undo the others;
        its place in the answer holds the exception. A failed INSERT (another process won a
        race on an idempotency key) fails the whole call: the caller creates one by one."""

        def tx(s: Session) -> list[tuple[MissionPublic, bool] | Exception]:
            batch = _CreateBatch()
            out: list[tuple[MissionPublic, bool] | Exception] = []
            for data, first in items:
                try:
                    out.append(_create_one(s, data, first, batch))
                except (StoreError, ValueError) as exc:
                    out.append(exc)
            batch.insert(s)
            return out

        return self._write(tx)

    def get_mission(self, mission_id: str) -> MissionPublic | None:
        t = MISSION_TABLE  # Core, not the ORM: `GET /api/missions/{id}`'s read
        row = self._read_row(sa_select(t).where(t.c.id == mission_id))
        return None if row is None else MissionPublic.model_validate(row)

    def get_missions(self, mission_ids: Sequence[str]) -> dict[str, MissionPublic]:
        """Several missions in one Core SELECT (`WHERE id IN (...)`), by id; ids that do
        not exist are left out (the API's batched `GET /api/missions/{id}` reads)."""
        if not mission_ids:
            return {}
        t = MISSION_TABLE
        with self._reader.connect() as c:
            rows = c.execute(sa_select(t).where(t.c.id.in_(list(mission_ids)))).mappings().all()
        return {str(r["id"]): MissionPublic.model_validate(dict(r)) for r in rows}

    def list_missions(
        self,
        *,
        site_id: int | None = None,
        status: str | None = None,
        limit: int = 100,
        offset: int = 0,
    ) -> list[MissionPublic]:
        """Newest first."""
        with self._read() as s:
            q = select(Mission)
            if site_id is not None:
                q = q.where(Mission.site_id == site_id)
            if status is not None:
                q = q.where(Mission.status == status)
            q = q.order_by(col(Mission.created_at).desc(), col(Mission.id)).offset(offset)
            q = q.limit(limit)
            return [MissionPublic.model_validate(m) for m in s.exec(q)]

    def set_status(
        self, mission_id: str, status: str, *, reason: str | None = None, t: float | None = None
    ) -> MissionPublic:
        """Change a mission's status and append its `state` event (one transaction)."""

        def tx(s: Session) -> MissionPublic:
            m = self._lock_mission(s, mission_id)
            _change_status(s, m, status, reason, t)
            s.add(m)
            s.flush()
            return MissionPublic.model_validate(m)

        return self._write(tx)

    def set_result(
        self,
        mission_id: str,
        result: dict[str, Any],
        *,
        status: str | None = None,
        t: float | None = None,
    ) -> MissionPublic:
        """Store the Contract-4 `result` payload (and its SPL), append the `result` event, and
        optionally move to a final `status` (whose `state` event follows)."""
        _check_result(result)

        def tx(s: Session) -> MissionPublic:
            m = self._lock_mission(s, mission_id)
            if m.status in FINAL_STATUSES and m.result is not None:
                raise ConflictError(f"mission {mission_id!r} has a result already")
            _store_result(s, m, result, t)
            if status is not None:
                _change_status(s, m, status, result.get("reason"), t)
            s.add(m)
            s.flush()
            return MissionPublic.model_validate(m)

        return self._write(tx)

    def finish(
        self,
        mission_id: str,
        status: str,
        result: dict[str, Any],
        *,
        reason: str | None = None,
        t: float | None = None,
    ) -> list[MissionEventPublic]:
        """End a mission in ONE transaction: the final `status` (its `state` event), then the
        `result` payload and its `result` event, the stream's last. Returns both events."""
        if status not in FINAL_STATUSES:
            raise ValueError(f"finish needs a final status ({'|'.join(sorted(FINAL_STATUSES))})")
        _check_result(result)

        def tx(s: Session) -> list[MissionEventPublic]:
            m = self._lock_mission(s, mission_id)
            if m.status in FINAL_STATUSES:
                raise ConflictError(f"mission {mission_id!r} is {m.status} already")
            out = [_change_status(s, m, status, reason, t), _store_result(s, m, result, t)]
            s.add(m)
            return out

        return self._write(tx)

    def append_event(
        self, mission_id: str, type: str, payload: dict[str, Any], *, t: float | None = None
    ) -> MissionEventPublic:
        """Append one event; its `seq` is the mission's previous seq + 1."""
        return self.append_events(
            mission_id,
            [MissionEventCreate(type=type, payload=payload, t=time.time() if t is None else t)],
        )[0]

    def append_events(
        self, mission_id: str, events: Sequence[MissionEventCreate]
    ) -> list[MissionEventPublic]:
        def tx(s: Session) -> list[MissionEventPublic]:
            m = self._lock_mission(s, mission_id)
            # A final mission's stream ended with its `result` event (`finish`); events after
            # it (a worker that lost its lease still publishing) would follow the end.
            if m.status in FINAL_STATUSES:
                raise ConflictError(f"mission {mission_id!r} is {m.status}; no more events")
            out = [_add_event(s, m, e.type, e.payload, e.t) for e in events]
            s.add(m)
            return out

        return self._write(tx)

    def events_after(
        self, mission_id: str, after_seq: int = 0, *, limit: int | None = None
    ) -> list[MissionEventPublic]:
        """Events with seq > after_seq, in seq order (replay: after_seq=0)."""
        with self._read() as s:
            q = (
                select(MissionEvent)
                .where(MissionEvent.mission_id == mission_id, MissionEvent.seq > after_seq)
                .order_by(col(MissionEvent.seq))
            )
            if limit is not None:
                q = q.limit(limit)
            return [MissionEventPublic.model_validate(e) for e in s.exec(q)]

    def record_step(self, mission_id: str, record: StepRecord) -> StepWritten:
        """Write one completed global step and everything it learned, in ONE transaction:
        the step row, posterior evidence (applied to the stored values), object nodes,
        detections, and its events. A crash before commit leaves none of it; a step number
        already written is refused (`ConflictError`) and nothing is written."""
        if record.step < 0:
            raise ValueError(f"step must be >= 0, got {record.step}")

        def tx(s: Session) -> StepWritten:
            m = self._lock_mission(s, mission_id)
            if m.status in FINAL_STATUSES:
                raise ConflictError(f"mission {mission_id!r} is {m.status}; no more steps")
            self._lock_site(s, m.site_id)
            dup = s.exec(
                select(MissionStep).where(
                    MissionStep.mission_id == mission_id, MissionStep.step == record.step
                )
            ).first()
            if dup is not None:
                raise ConflictError(
                    f"mission {mission_id!r} step {record.step} is recorded already"
                )
            written = _add_step(s, m, record, record.events)
            s.flush()
            return written

        return self._write(tx)

    def write_batch(self, writes: Sequence[MissionWrite]) -> list[MissionWritten | Exception]:
        """Many missions' event appends and global steps in ONE write transaction (a worker
        writes every mission it runs this way, one transaction per round instead of one per
        mission and write). Each write is what `append_events` (no `step`) or `record_step`
        (a `step`, its events in `events`) would write, in the given order, so the events of
        one mission get consecutive seqs in the order they were submitted.

        Locks: the missions' rows in id order, then the sites of the steps in id order (the
        order mission, then site, of every other writer). A write that `append_events` /
        `record_step` would refuse (unknown mission, a mission already final, a step number
        written before) is decided before it adds anything and does not undo the others; its
        place in the answer holds the exception. Any other failure fails the whole call.

        The missions' counters and the events are written with SQLAlchemy Core (one UPDATE
        executemany, one multi-row INSERT): the ORM's objects and flush for ~1,000 events a
        second were half of a worker's CPU with 64 missions (py-spy); steps, evidence, objects
        and detections go through the ORM as in `record_step`."""
        from sqlalchemy import bindparam, update

        for w in writes:
            if w.step is not None:
                if w.step.step < 0:
                    raise ValueError(f"step must be >= 0, got {w.step.step}")
                if w.step.events:
                    raise ValueError("a batched step's events go in MissionWrite.events")
        if not writes:
            return []

        def tx(s: Session) -> list[MissionWritten | Exception]:
            ids = sorted({w.mission_id for w in writes})
            t = MISSION_TABLE
            rows = s.execute(
                sa_select(t.c.id, t.c.status, t.c.site_id, t.c.revision_id, t.c.last_seq)
                .where(t.c.id.in_(ids))
                .order_by(t.c.id)
                .with_for_update()
            ).all()
            missions = {str(r.id): r for r in rows}
            last_seq = {str(r.id): int(r.last_seq) for r in rows}
            stepped_now: dict[str, int] = {}
            sites = sorted(
                {missions[w.mission_id].site_id for w in writes if w.step is not None
                 and w.mission_id in missions}
            )  # fmt: skip
            for site_id in sites:
                self._lock_site(s, site_id)
            done: set[tuple[str, int]] = set()
            stepped = sorted({w.mission_id for w in writes if w.step is not None})
            if stepped:
                numbers = sorted({w.step.step for w in writes if w.step is not None})
                done = {
                    (str(mid), int(n))
                    for mid, n in s.exec(
                        select(MissionStep.mission_id, MissionStep.step).where(
                            col(MissionStep.mission_id).in_(stepped),
                            col(MissionStep.step).in_(numbers),
                        )
                    ).all()
                }
            event_rows: list[dict[str, Any]] = []
            out: list[MissionWritten | Exception] = []
            for w in writes:
                m = missions.get(w.mission_id)
                if m is None:
                    out.append(NotFoundError(f"mission {w.mission_id!r} not found"))
                    continue
                if m.status in FINAL_STATUSES:
                    what = "steps" if w.step is not None else "events"
                    out.append(ConflictError(f"mission {m.id!r} is {m.status}; no more {what}"))
                    continue
                written: StepWritten | None = None
                if w.step is not None:
                    key = (w.mission_id, w.step.step)
                    if key in done:
                        out.append(
                            ConflictError(
                                f"mission {m.id!r} step {w.step.step} is recorded already"
                            )
                        )
                        continue
                    done.add(key)
                    post = _add_step_rows(s, m, w.step)
                    stepped_now[w.mission_id] = stepped_now.get(w.mission_id, 0) + 1
                seqs = []
                now = time.time()
                for e in w.events:
                    last_seq[w.mission_id] += 1
                    seq = last_seq[w.mission_id]
                    seqs.append(seq)
                    event_rows.append(_event_row(w.mission_id, seq, e, now))
                if w.events:
                    _notify(s, EVENTS_CHANNEL, w.mission_id)
                if w.step is not None:
                    written = StepWritten(step=w.step.step, event_seqs=tuple(seqs), posterior=post)
                out.append(MissionWritten(w.mission_id, tuple(seqs), written))
            s.flush()  # the ORM's rows (steps, evidence, objects, detections)
            if event_rows:
                s.execute(sa_insert(EVENT_TABLE), event_rows)
            changed = [
                {"b_id": mid, "b_seq": last_seq[mid], "b_steps": stepped_now.get(mid, 0)}
                for mid in ids
                if mid in missions
                and (last_seq[mid] != int(missions[mid].last_seq) or stepped_now.get(mid))
            ]
            if changed:
                s.connection().execute(
                    update(t)
                    .where(t.c.id == bindparam("b_id"))
                    .values(
                        last_seq=bindparam("b_seq"),
                        steps_completed=t.c.steps_completed + bindparam("b_steps"),
                    ),
                    changed,
                )
            return out

        return self._write(tx)

    def list_steps(self, mission_id: str) -> list[MissionStepPublic]:
        with self._read() as s:
            rows = s.exec(
                select(MissionStep)
                .where(MissionStep.mission_id == mission_id)
                .order_by(col(MissionStep.step))
            )
            return [MissionStepPublic.model_validate(r) for r in rows]

    def list_detections(
        self, *, mission_id: str | None = None, site_id: int | None = None
    ) -> list[DetectionPublic]:
        with self._read() as s:
            q = select(Detection)
            if mission_id is not None:
                q = q.where(Detection.mission_id == mission_id)
            if site_id is not None:
                q = q.where(Detection.site_id == site_id)
            return [
                DetectionPublic.model_validate(d) for d in s.exec(q.order_by(col(Detection.id)))
            ]

    # -- workers: their figures -----------------------------------------------------------
    def report_worker(self, worker_id: str, **figures: Any) -> None:
        """A worker's heartbeat: insert or update its `worker_status` row (figures are the
        `WorkerStatusBase` fields) with `heartbeat_at` = now."""
        now = utcnow()

        def tx(s: Session) -> None:
            row = s.get(WorkerStatus, worker_id)
            if row is None:
                row = WorkerStatus(id=worker_id, started_at=now, heartbeat_at=now, **figures)
            else:
                for k, v in figures.items():
                    setattr(row, k, v)
                row.heartbeat_at = now
            s.add(row)

        self._write(tx)

    def remove_worker(self, worker_id: str) -> None:
        """A worker that stops deletes its row (a crashed one's row stays, its heartbeat
        getting older)."""

        def tx(s: Session) -> None:
            row = s.get(WorkerStatus, worker_id)
            if row is not None:
                s.delete(row)

        self._write(tx)

    def list_workers(self, *, seen_within_s: float = 3600.0) -> list[WorkerStatusPublic]:
        """Workers whose last heartbeat is at most `seen_within_s` old, by id."""
        from datetime import timedelta

        since = utcnow() - timedelta(seconds=seen_within_s)
        with self._read() as s:
            rows = s.exec(
                select(WorkerStatus)
                .where(col(WorkerStatus.heartbeat_at) >= since)
                .order_by(col(WorkerStatus.id))
            )
            return [WorkerStatusPublic.model_validate(r) for r in rows]

    # -- workers: claim, lease, cancel ------------------------------------------------
    def has_queued(self) -> bool:
        """Whether any mission waits to be claimed (a cheap read before a claim's write)."""
        with self._read() as s:
            return (
                s.exec(select(Mission.id).where(Mission.status == "queued").limit(1)).first()
                is not None
            )

    def claim_next(
        self, worker_id: str, lease_s: float
    ) -> tuple[MissionPublic, MissionEventPublic] | None:
        """Claim the oldest queued mission for `worker_id`: it becomes `running` with a lease
        until now + `lease_s`, and its `running` state event is appended, in one transaction.

        PostgreSQL: `SELECT ... FOR UPDATE SKIP LOCKED`, so workers claiming at once take
        different missions without waiting on each other. SQLite: the transaction holds the
        database's write lock from its first read (`BEGIN IMMEDIATE`), so the read and the
        update are one atomic step. Returns `(mission, running event)` or None.
        """
        from datetime import timedelta

        def tx(s: Session) -> tuple[MissionPublic, MissionEventPublic] | None:
            q = (
                select(Mission)
                .where(Mission.status == "queued", col(Mission.cancel_requested).is_(False))
                .order_by(col(Mission.created_at), col(Mission.id))
                .limit(1)
                .with_for_update(skip_locked=True)
            )
            m = s.exec(q).first()
            if m is None:
                return None
            m.worker_id = worker_id
            m.lease_expires_at = utcnow() + timedelta(seconds=lease_s)
            ev = _change_status(s, m, "running", None, None)
            s.add(m)
            s.flush()
            return MissionPublic.model_validate(m), ev

        return self._write(tx)

    def renew_leases(self, worker_id: str, mission_ids: Sequence[str], lease_s: float) -> int:
        """The worker's heartbeat: extend the leases of its running missions (one statement).
        Returns how many it still holds."""
        from datetime import timedelta

        from sqlalchemy import update

        if not mission_ids:
            return 0
        until = utcnow() + timedelta(seconds=lease_s)

        def tx(s: Session) -> int:
            res = s.execute(
                update(Mission)
                .where(
                    col(Mission.id).in_(list(mission_ids)),
                    col(Mission.worker_id) == worker_id,
                    col(Mission.status) == "running",
                )
                .values(lease_expires_at=until)
            )
            return int(getattr(res, "rowcount", 0) or 0)

        return self._write(tx)

    def claim_states(self, mission_ids: Sequence[str]) -> dict[str, tuple[str, str | None, bool]]:
        """`id -> (status, worker_id, cancel_requested)` of the given missions (a read)."""
        if not mission_ids:
            return {}
        with self._read() as s:
            rows = s.exec(
                select(
                    Mission.id, Mission.status, Mission.worker_id, Mission.cancel_requested
                ).where(col(Mission.id).in_(list(mission_ids)))
            ).all()
            return {str(i): (str(st), w, bool(c)) for i, st, w, c in rows}

    def cancel_requested_of(self, mission_ids: Sequence[str]) -> list[str]:
        """Which of the given missions have their cancel flag set: a worker's cancel poll,
        one primary-key read for all its running missions (cheaper than `claim_states`,
        which the heartbeat reads)."""
        if not mission_ids:
            return []
        t = MISSION_TABLE  # Core on a reader connection, as `get_mission`: no ORM session
        stmt = sa_select(t.c.id).where(t.c.id.in_(list(mission_ids)), t.c.cancel_requested)
        with self._reader.connect() as c:
            return [str(i) for i in c.execute(stmt).scalars()]

    def last_seqs(self, mission_ids: Sequence[str]) -> dict[str, tuple[int, str]]:
        """`id -> (last_seq, status)`: what event-stream waiters poll."""
        if not mission_ids:
            return {}
        with self._read() as s:
            rows = s.exec(
                select(Mission.id, Mission.last_seq, Mission.status).where(
                    col(Mission.id).in_(list(mission_ids))
                )
            ).all()
            return {str(i): (int(n), str(st)) for i, n, st in rows}

    def latest_event(self, mission_id: str, type: str) -> MissionEventPublic | None:
        """The newest event of one type (e.g. the controller's current action)."""
        t = EVENT_TABLE  # Core: read by every GET of a running mission
        row = self._read_row(
            sa_select(t)
            .where(t.c.mission_id == mission_id, t.c.type == type)
            .order_by(t.c.seq.desc())
            .limit(1)
        )
        return None if row is None else MissionEventPublic.model_validate(row)

    def count_status(self, status: str) -> int:
        with self._read() as s:
            return int(
                s.exec(
                    select(func.count()).select_from(Mission).where(Mission.status == status)
                ).one()
            )

    def request_cancel(
        self, mission_id: str, *, t: float | None = None
    ) -> tuple[MissionPublic, list[MissionEventPublic]]:
        """Cancel a mission: a queued one is finished `cancelled` at once (its `state` and
        `result` events, one transaction); a running one gets its cancel flag set, which
        its worker reads at its next cancel poll (`cancel_requested_of`) and stops; on
        PostgreSQL the commit also sends `NOTIFY seek_cancel, '<id>'`, which wakes the
        worker at once. `ConflictError` when it is final."""

        def tx(s: Session) -> tuple[MissionPublic, list[MissionEventPublic]]:
            m = self._lock_mission(s, mission_id)
            if m.status in FINAL_STATUSES:
                raise ConflictError(f"mission {mission_id} is {m.status} already")
            events: list[MissionEventPublic] = []
            m.cancel_requested = True
            if m.status == "queued":
                reason = "cancelled before it started"
                events.append(_change_status(s, m, "cancelled", reason, t))
                events.append(
                    _store_result(s, m, {"success": False, "path_length": 0.0, "reason": reason}, t)
                )
            else:
                _notify(s, CANCEL_CHANNEL, m.id)
            s.add(m)
            s.flush()
            return MissionPublic.model_validate(m), events

        return self._write(tx)

    def expire_leases(
        self, *, reason: str = "its worker stopped while the mission ran"
    ) -> list[str]:
        """Missions `running` whose worker is gone become `interrupted` with a `result`
        event: the lease ran out (or was never set, a mission of an older server), or the
        worker was a process of this host that no longer exists. Returns their ids."""
        now = utcnow()

        def tx(s: Session) -> list[str]:
            rows = s.exec(
                select(Mission).where(Mission.status == "running").with_for_update(skip_locked=True)
            ).all()
            out = []
            for m in rows:
                lease = m.lease_expires_at
                if lease is not None and lease.tzinfo is None:
                    from datetime import UTC

                    lease = lease.replace(tzinfo=UTC)
                if lease is not None and lease > now and not local_worker_gone(m.worker_id):
                    continue
                _change_status(s, m, "interrupted", reason, None)
                _store_result(s, m, {"success": False, "path_length": 0.0, "reason": reason}, None)
                s.add(m)
                out.append(m.id)
            return out

        ids = self._write(tx)
        if ids:
            log.warning("marked %d mission(s) interrupted: %s", len(ids), ", ".join(ids))
        return ids

    def interrupt_queued(self, *, reason: str = "the server stopped before it ran") -> int:
        """Every queued mission becomes `interrupted`, with its `state` and `result` events:
        ONE `UPDATE ... RETURNING` for the missions (no id list: whatever their number, and a
        mission queued meanwhile is either in it, with its events, or stays queued) and one
        multi-row INSERT for the events (a shutdown with 1,000 queued takes milliseconds, not
        a transaction each)."""

        from sqlalchemy import insert, text, update

        now = utcnow()
        t = time.time()
        result = {"success": False, "path_length": 0.0, "reason": reason}

        def tx(s: Session) -> int:
            rows = s.execute(
                update(Mission)
                .where(col(Mission.status) == "queued")
                .values(
                    status="interrupted",
                    reason=reason,
                    finished_at=now,
                    last_seq=Mission.last_seq + 2,
                    result=result,
                    success=False,
                    path_length=0.0,
                )
                .returning(col(Mission.id), col(Mission.last_seq))
                .execution_options(synchronize_session=False)
            ).all()
            if not rows:
                return 0
            events = []
            for mid, last in rows:  # `last` is the new last_seq: the result event's
                events.append(
                    {"mission_id": mid, "seq": int(last) - 1, "type": "state", "t": t,
                     "payload": {"status": "interrupted", "reason": reason}}
                )  # fmt: skip
                events.append(
                    {"mission_id": mid, "seq": int(last), "type": "result", "t": t,
                     "payload": dict(result)}
                )  # fmt: skip
            s.execute(insert(MissionEvent), events)
            if s.get_bind().dialect.name == "postgresql":
                s.execute(text("SELECT pg_notify(:c, '*')"), {"c": EVENTS_CHANNEL})
            return len(rows)

        n = self._write(tx)
        if n:
            log.warning("marked %d queued mission(s) interrupted", n)
        return n

    def mark_interrupted(
        self, *, reason: str = "server stopped while the mission ran"
    ) -> list[str]:
        """At start-up: every mission still `running` becomes `interrupted` (its events are
        kept, and a `state` event says so). Returns their ids."""

        def tx(s: Session) -> list[str]:
            rows = s.exec(
                select(Mission).where(Mission.status == "running").with_for_update()
            ).all()
            for m in rows:
                _transition(m, "interrupted", reason)
                _add_event(s, m, "state", {"status": "interrupted", "reason": reason}, None)
                s.add(m)
            return [m.id for m in rows]

        ids = self._write(tx)
        if ids:
            log.warning("marked %d mission(s) interrupted: %s", len(ids), ", ".join(ids))
        return ids


@dataclass
class _CreateBatch:
    """The rows `create_missions` inserts at the end, with SQLAlchemy Core (one multi-row
    INSERT per table, no ORM unit of work: the ORM flush was the largest CPU cost of
    `POST /api/missions`), and what its items found out: current revisions by site, and
    the missions of this batch by idempotency key (two POSTs with one key in one batch)."""

    revisions: dict[int, int | None] = field(default_factory=dict)
    missions: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    by_key: dict[str, tuple[MissionPublic, str | None]] = field(default_factory=dict)

    def insert(self, s: Session) -> None:
        if self.missions:
            s.execute(sa_insert(MISSION_TABLE), self.missions)
        if self.events:
            s.execute(sa_insert(EVENT_TABLE), self.events)


def _model_defaults(model: Any) -> Callable[[], dict[str, Any]]:
    """A function returning the defaults a table model's constructor fills in, by field
    (factories called anew each time): a Core INSERT of the model's rows then writes what
    an ORM insert writes, e.g. `result` as JSON null, not SQL NULL, without a second copy
    of the model's column list."""
    static: dict[str, Any] = {}
    factories: dict[str, Callable[[], Any]] = {}
    for name, info in model.model_fields.items():
        if info.default_factory is not None:
            factories[name] = info.default_factory
        elif not info.is_required():
            static[name] = info.default
    return lambda: {**static, **{name: make() for name, make in factories.items()}}


_mission_defaults = _model_defaults(Mission)


def _event_row(mission_id: str, seq: int, event: MissionEventCreate, now: float) -> dict[str, Any]:
    """A `mission_event` row for a Core INSERT, as `_add_event` adds it (no `t`: `now`)."""
    return {
        "mission_id": mission_id,
        "seq": seq,
        "type": event.type,
        "t": now if event.t is None else event.t,
        "payload": event.payload,
    }


def _same_request(existing: Any, data: MissionCreate) -> bool:
    """Whether a stored mission (or one of this batch) answers `data` under its key."""
    if data.request_sha256 is not None or existing.request_sha256 is not None:
        return bool(existing.request_sha256 == data.request_sha256)
    return bool(
        (existing.site_id, existing.target, existing.method, existing.start_room)
        == (data.site_id, data.target, data.method, data.start_room)
    )


def _add_step_rows(s: Session, m: Any, record: StepRecord) -> dict[str, dict[str, float]]:
    """A global step's rows (step, posterior evidence, object nodes, detections) for a
    locked mission `m` (anything with `id`, `site_id`, `revision_id`) whose site the caller
    holds locked; returns the posterior after the step. Events and counters: the caller."""
    s.add(
        MissionStep(
            mission_id=m.id, step=record.step, action=dict(record.action), room_id=record.room_id
        )
    )
    post = _apply_evidence(s, m.site_id, record.evidence, m.id)
    now = utcnow()
    for o in record.objects:
        _upsert_object(s, m.site_id, m.revision_id, o, m.id, now)
    for d in record.detections:
        s.add(Detection(mission_id=m.id, site_id=m.site_id, step=record.step, **d.model_dump()))
    return post


def _add_step(
    s: Session, m: Mission, record: StepRecord, events: Sequence[MissionEventCreate]
) -> StepWritten:
    """A global step on a locked mission whose site the caller holds locked: the step row,
    posterior evidence, object nodes, detections, then `events`; counts the step."""
    post = _add_step_rows(s, m, record)
    evs = [_add_event(s, m, e.type, e.payload, e.t) for e in events]
    m.steps_completed += 1
    s.add(m)
    return StepWritten(step=record.step, event_seqs=tuple(e.seq for e in evs), posterior=post)


def _create_one(
    s: Session, data: MissionCreate, first_event: MissionEventCreate | None, batch: _CreateBatch
) -> tuple[MissionPublic, bool]:
    """One item of the batched `create_missions`: a replay of an idempotency key (stored, or
    earlier in this batch), a refusal, or a new mission whose rows `batch` inserts later."""
    key = data.idempotency_key
    if key is not None:
        pending = batch.by_key.get(key)
        if pending is not None:
            mission, sha = pending
            if not _same_request(_Requested(mission, sha), data):
                raise ConflictError(f"idempotency key {key!r} was used for another request")
            return mission, False
        existing = s.exec(select(Mission).where(Mission.idempotency_key == key)).first()
        if existing is not None:
            if not _same_request(existing, data):
                raise ConflictError(f"idempotency key {key!r} was used for another request")
            return MissionPublic.model_validate(existing), False
    if data.site_id not in batch.revisions:  # its current revision in one query (unknown: None)
        batch.revisions[data.site_id] = (
            s.connection().execute(CURRENT_REVISION_ID, {"site_id": data.site_id}).scalar()
        )
    rev_id = batch.revisions[data.site_id]
    if rev_id is None:
        raise NotFoundError(f"site {data.site_id} not found")
    row: dict[str, Any] = {
        **_mission_defaults(),  # every column, as `Mission(...)` fills them in
        "id": uuid.uuid4().hex,
        "revision_id": rev_id,
        **data.model_dump(),
        "last_seq": 1 if first_event is not None else 0,
    }
    batch.missions.append(row)
    if first_event is not None:  # seq 1, inserted in the same statement as the batch's others
        batch.events.append(_event_row(row["id"], 1, first_event, time.time()))
        _notify(s, EVENTS_CHANNEL, row["id"])
    _notify(s, QUEUE_CHANNEL, "")
    mission = MissionPublic.model_validate(row)
    if key is not None:
        batch.by_key[key] = (mission, data.request_sha256)
    return mission, True


@dataclass
class _Requested:
    """A mission of this batch seen as `_same_request` sees a stored one."""

    mission: MissionPublic
    request_sha256: str | None

    def __getattr__(self, name: str) -> Any:
        return getattr(self.mission, name)


EVENTS_CHANNEL = "seek_events"
"""PostgreSQL NOTIFY channel: a mission's stored events advanced (payload: its id)."""
QUEUE_CHANNEL = "seek_queue"
"""PostgreSQL NOTIFY channel: a mission was queued (workers wake up to claim it)."""
CANCEL_CHANNEL = "seek_cancel"
"""PostgreSQL NOTIFY channel: a running mission's cancel flag was set (payload: its id;
its worker stops it at once, the cancel poll is the safety net)."""


def _notify(s: Session, channel: str, payload: str) -> None:
    """NOTIFY on PostgreSQL when the transaction commits, one statement for all of them
    (`storage.database.notify_at_commit`); nothing on SQLite, where listeners poll."""
    notify_at_commit(s, channel, payload)


def local_worker_gone(worker_id: str | None) -> bool:
    """True when `worker_id` (`host:pid:nonce`, see `server.worker`) names a process on this
    host that no longer exists: its missions need not wait for their lease to run out."""
    import os
    import socket

    if not worker_id:
        return False
    parts = worker_id.split(":")
    if len(parts) < 3 or ":".join(parts[:-2]) != socket.gethostname():
        return False
    try:
        pid = int(parts[-2])
    except ValueError:
        return False
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _transition(m: Mission, status: str, reason: str | None) -> None:
    if status not in MISSION_STATUSES:
        raise ValueError(f"status must be one of {'|'.join(MISSION_STATUSES)}, got {status!r}")
    if status == m.status:
        return
    if status not in _ALLOWED.get(m.status, frozenset()):
        raise ConflictError(f"mission {m.id!r} cannot go from {m.status} to {status}")
    m.status = status
    m.reason = reason
    now = utcnow()
    if status == "running" and m.started_at is None:
        m.started_at = now
    if status in FINAL_STATUSES:
        m.finished_at = now


def _add_event(
    s: Session, m: Mission, type: str, payload: dict[str, Any], t: float | None
) -> MissionEventPublic:
    """Append an event to a mission whose row the caller holds locked."""
    m.last_seq += 1
    ev = MissionEvent(
        mission_id=m.id,
        seq=m.last_seq,
        type=type,
        t=time.time() if t is None else t,
        payload=payload,
    )
    s.add(ev)
    _notify(s, EVENTS_CHANNEL, m.id)
    return MissionEventPublic(mission_id=m.id, seq=ev.seq, type=type, t=ev.t, payload=payload)


def _change_status(
    s: Session, m: Mission, status: str, reason: str | None, t: float | None
) -> MissionEventPublic:
    """Move a locked mission to `status` and append its `state` event."""
    _transition(m, status, reason)
    payload: dict[str, Any] = {"status": status}
    if reason is not None:
        payload["reason"] = reason
    return _add_event(s, m, "state", payload, t)


def _check_result(result: dict[str, Any]) -> None:
    for key in ("success", "path_length"):
        if key not in result:
            raise ValueError(f"result payload lacks {key!r}")


def _store_result(
    s: Session, m: Mission, result: dict[str, Any], t: float | None
) -> MissionEventPublic:
    """Keep the Contract-4 result on a locked mission (with its SPL) and append its event."""
    m.result = dict(result)
    m.success = bool(result["success"])
    spl = result.get("spl")
    m.spl = None if spl is None else float(spl)
    m.path_length = float(result["path_length"])
    return _add_event(s, m, "result", dict(result), t)
