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
list_steps(id);  list_detections(*, mission_id, site_id)
mark_interrupted(*, reason=...)  (missions left `running`)
"""

from __future__ import annotations

import logging
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, select

from storage.database import ConflictError, Database, NotFoundError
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
    utcnow,
)
from storage.site_repo import _revision

log = logging.getLogger(__name__)


_ALLOWED: dict[str, frozenset[str]] = {
    "queued": frozenset({"running", "cancelled", "failed", "interrupted"}),
    "running": frozenset({"succeeded", "failed", "cancelled", "interrupted"}),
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

    def get_mission(self, mission_id: str) -> MissionPublic | None:
        with self._read() as s:
            m = s.get(Mission, mission_id)
            return None if m is None else MissionPublic.model_validate(m)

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
            s.add(
                MissionStep(
                    mission_id=mission_id,
                    step=record.step,
                    action=dict(record.action),
                    room_id=record.room_id,
                )
            )
            post = _apply_evidence(s, m.site_id, record.evidence, mission_id)
            now = utcnow()
            for o in record.objects:
                _upsert_object(s, m.site_id, m.revision_id, o, mission_id, now)
            for d in record.detections:
                s.add(
                    Detection(
                        mission_id=mission_id, site_id=m.site_id, step=record.step, **d.model_dump()
                    )
                )
            seqs = tuple(_add_event(s, m, e.type, e.payload, e.t).seq for e in record.events)
            m.steps_completed += 1
            s.add(m)
            s.flush()
            return StepWritten(step=record.step, event_seqs=seqs, posterior=post)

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
