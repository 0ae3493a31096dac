"""The mission store: every read and write the server needs, over one engine (SQLite or PostgreSQL).

`Store(engine)` or `Store.open(url)` (makes the engine and migrates to the newest schema).
Every method opens its own short transaction and returns `...Public` models (plain values,
safe to use after the transaction), so a `Store` can be shared by threads.

Sites and revisions
    create_site(name, site_json, *, description=None, note=None, dsg=None) -> SitePublic
    add_revision(site_id, site_json, *, note=None, dsg=None) -> SiteRevisionPublic
    list_sites() -> list[SitePublic]
    get_site(site_id) -> SitePublic | None;  get_site_by_name(name) -> SitePublic | None
    list_revisions(site_id) -> list[SiteRevisionPublic]
    get_revision(site_id, number=None) -> SiteRevisionWithFile | None  (None: the current one)
    save_dsg(site_id, graph, *, revision_number=None) -> DsgSnapshotPublic  (SceneGraph.to_dict())
    latest_dsg(site_id) -> DsgSnapshotPublic | None  (the current revision's snapshot)
    list_objects(site_id, object_class=None) -> list[ObjectNodePublic]
    delete_site(site_id)  (and everything that belongs to it)
Posterior (site x object class x room)
    get_posterior(site_id, object_class) -> dict[room_id, PosteriorPublic]
    apply_evidence(site_id, evidence, *, mission_id=None) -> dict[class, dict[room_id, p]]
Missions
    create_mission(MissionCreate) -> tuple[MissionPublic, bool]  (False: the idempotency key
        was seen before and the existing mission is returned unchanged)
    get_mission(id) -> MissionPublic | None
    list_missions(*, site_id=None, status=None, limit=100, offset=0) -> list[MissionPublic]
    set_status(id, status, *, reason=None, t=None) -> MissionPublic  (also appends the
        Contract-4 `state` event in the same transaction: do not append it yourself)
    set_result(id, result, *, status=None, t=None) -> MissionPublic  (stores the `result`
        payload, SPL, path length; appends the `result` event; optional final status)
    finish(id, status, result, *, reason=None, t=None) -> list[MissionEventPublic]  (ONE
        transaction: final status + `state` event, then result + `result` event)
    append_event(id, type, payload, *, t=None) -> MissionEventPublic  (seq = last + 1)
    append_events(id, events) -> list[MissionEventPublic]
    events_after(id, after_seq=0, *, limit=None) -> list[MissionEventPublic]  (ordered by seq)
    record_step(id, StepRecord) -> StepWritten  (ONE transaction: the step, posterior
        evidence, object nodes, detections, events; a step number is written once)
    list_steps(id) -> list[MissionStepPublic];  list_detections(*, mission_id, site_id)
    mark_interrupted(*, reason=...) -> list[str]  (missions left `running`, at start-up)
Robots and deployments
    get_or_create_robot(name, kind="sim") -> RobotPublic;  list_robots()
    start_deployment(robot_id, site_id, note=None) -> DeploymentPublic;  end_deployment(id)
Tokens (only a SHA-256 of each token is stored)
    create_token(name, role) -> tuple[str, ApiTokenPublic]  (the plaintext is returned once)
    verify_token(plaintext) -> ApiTokenPublic | None  (None: unknown or revoked)
    list_tokens();  revoke_token(token_id);  touch_token(token_id)  (last use)
Health
    count("site" | "mission" | "mission_event") -> int

Errors: `NotFoundError` (unknown id), `ConflictError` (duplicate name or step, bad status
transition), `ValueError` for invalid input; a failed call writes nothing.

Concurrency: writers run in `BEGIN IMMEDIATE` transactions on SQLite (the write lock is
held from the first read, so read-modify-write cycles cannot interleave) and lock the rows
they read with `SELECT ... FOR UPDATE` on PostgreSQL (the site row for posterior and object
updates, the mission row for events), always in the order mission, then site. Posterior
evidence is applied *to the stored value* inside that lock, with the naive-Bayes updates of
`mission.belief`, so two robots searching the same site never lose each other's updates.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import secrets
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, TypeVar

from sqlalchemy import Engine, func
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlmodel import Session, col, select

from mission.belief import RoomBelief, update_entered, update_searched, update_seen
from storage import db
from storage.models import (
    FINAL_STATUSES,
    MISSION_STATUSES,
    ROLES,
    ApiToken,
    ApiTokenPublic,
    Deployment,
    DeploymentPublic,
    Detection,
    DetectionCreate,
    DetectionPublic,
    DsgSnapshot,
    DsgSnapshotPublic,
    Evidence,
    Mission,
    MissionCreate,
    MissionEvent,
    MissionEventCreate,
    MissionEventPublic,
    MissionPublic,
    MissionStep,
    MissionStepPublic,
    ObjectNode,
    ObjectNodePublic,
    Posterior,
    PosteriorPublic,
    Robot,
    RobotPublic,
    Site,
    SitePublic,
    SiteRevision,
    SiteRevisionPublic,
    SiteRevisionWithFile,
    normalize_class,
    utcnow,
)

log = logging.getLogger(__name__)

T = TypeVar("T")

P_FLOOR = 0.02
P_CEILING = 0.98
"""Evidence never pushes a stored posterior outside [P_FLOOR, P_CEILING]: a room once seen
holding the class stays likely but not certain, so later misses (the object moved) can still
lower it, and a room searched many times stays searchable. (An RSN prior already outside
the band, e.g. 0.01 for a corridor, is kept as it is.)"""

TOKEN_PREFIX = "seek_"

_ALLOWED: dict[str, frozenset[str]] = {
    "queued": frozenset({"running", "cancelled", "failed", "interrupted"}),
    "running": frozenset({"succeeded", "failed", "cancelled", "interrupted"}),
}


class StoreError(Exception):
    """Base class of the store's errors."""


class NotFoundError(StoreError, KeyError):
    """An id that is not in the database."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the sentence readable
        return str(self.args[0]) if self.args else "not found"


class ConflictError(StoreError, ValueError):
    """A write that contradicts what is stored (duplicate name or step, bad transition)."""


# --------------------------------------------------------------------------- step records


@dataclass(frozen=True)
class PosteriorEvidence:
    """One observation about one room for one object class, as a mission made it.

    `kind`: `entered` (entered the room, class not seen; detection probability is the
    row's `p_visible`), `searched` (searched, not found; detection probability `p_detect`),
    `seen` (found there). `p_prior` / `p_visible` are the RSN's values for the room, used
    only when the site has no stored posterior for this class and room yet.
    """

    object_class: str
    room_id: str
    kind: Evidence
    p_prior: float
    p_visible: float
    p_detect: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("entered", "searched", "seen"):
            raise ValueError(f"evidence kind must be entered|searched|seen, got {self.kind!r}")
        if self.kind == "searched" and self.p_detect is None:
            raise ValueError("searched evidence needs p_detect")
        for name in ("p_prior", "p_visible", "p_detect"):
            v = getattr(self, name)
            if v is not None and not (0.0 <= v <= 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")


@dataclass(frozen=True)
class ObjectSighting:
    """An object the robot localised: becomes (or refreshes) an object node of the site."""

    object_id: str
    label: str
    room_id: str
    position: tuple[float, float, float]
    confidence: float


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


# --------------------------------------------------------------------------- helpers


def hash_token(plaintext: str) -> str:
    return hashlib.sha256(plaintext.encode("utf-8")).hexdigest()


def _site_sha(site_json: dict[str, Any]) -> str:
    return hashlib.sha256(
        json.dumps(site_json, sort_keys=True, separators=(",", ":")).encode("utf-8")
    ).hexdigest()


def _check_site_json(site_json: dict[str, Any]) -> int:
    """Validate a site file with `mission.site`; returns its room count."""
    from mission.site import site_from_dict

    site = site_from_dict(site_json)  # raises SiteError naming every problem
    return len(site.rooms)


def _bounded(new: float, old: float) -> float:
    """Evidence moves p no further than [P_FLOOR, P_CEILING]; a prior already outside stays."""
    if new < old:
        return max(new, min(old, P_FLOOR))
    if new > old:
        return min(new, max(old, P_CEILING))
    return new


def apply_evidence_value(p: float, p_visible: float, ev: PosteriorEvidence) -> float:
    """The stored p after one piece of evidence (naive Bayes of `mission.belief`, clamped)."""
    b = RoomBelief(ev.object_class, (ev.room_id,), (p,), (p_visible,))
    if ev.kind == "entered":
        b = update_entered(b, ev.room_id)
    elif ev.kind == "searched":
        assert ev.p_detect is not None
        b = update_searched(b, ev.room_id, ev.p_detect)
    else:
        b = update_seen(b, ev.room_id)
    return _bounded(b.p[0], p)


def _is_transient(exc: OperationalError) -> bool:
    text = str(exc.orig).lower() if exc.orig is not None else str(exc).lower()
    return any(
        s in text
        for s in ("database is locked", "deadlock detected", "could not serialize", "busy")
    )


# --------------------------------------------------------------------------- store


class Store:
    """CRUD over one engine; see the module docstring for the method list."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._writer = db.writer(engine)
        self.dialect = engine.dialect.name

    @classmethod
    def open(cls, url: str | None = None, *, migrate: bool = True) -> Store:
        """Engine for `url` (`storage.db.resolve_database_url`), migrated to the newest schema."""
        resolved = db.resolve_database_url(url)
        if migrate:
            db.upgrade(resolved)
        return cls(db.make_engine(resolved))

    def close(self) -> None:
        self.engine.dispose()

    # -- sessions ----------------------------------------------------------------
    @contextmanager
    def _read(self) -> Iterator[Session]:
        with Session(self.engine, expire_on_commit=False) as s, s.begin():
            yield s

    def _write(self, fn: Callable[[Session], T], *, attempts: int = 5) -> T:
        """Run `fn` in one write transaction; retried on lock time-outs and deadlocks."""
        for attempt in range(1, attempts + 1):
            try:
                with Session(self._writer, expire_on_commit=False) as s:
                    with s.begin():
                        return fn(s)
            except OperationalError as exc:
                if attempt == attempts or not _is_transient(exc):
                    raise
                log.warning("write retried after %s (attempt %d)", exc.orig, attempt)
                time.sleep(0.05 * attempt)
        raise AssertionError("unreachable")

    @staticmethod
    def _lock_site(s: Session, site_id: int) -> Site:
        site = s.exec(select(Site).where(Site.id == site_id).with_for_update()).first()
        if site is None:
            raise NotFoundError(f"site {site_id} not found")
        return site

    @staticmethod
    def _lock_mission(s: Session, mission_id: str) -> Mission:
        m = s.exec(select(Mission).where(Mission.id == mission_id).with_for_update()).first()
        if m is None:
            raise NotFoundError(f"mission {mission_id!r} not found")
        return m

    # -- sites -------------------------------------------------------------------
    def create_site(
        self,
        name: str,
        site_json: dict[str, Any],
        *,
        description: str | None = None,
        note: str | None = None,
        dsg: dict[str, Any] | None = None,
    ) -> SitePublic:
        """A new site with revision 1 holding `site_json` (validated); name must be new."""
        rooms = _check_site_json(site_json)

        def tx(s: Session) -> SitePublic:
            if s.exec(select(Site).where(Site.name == name)).first() is not None:
                raise ConflictError(f"a site named {name!r} exists already")
            site = Site(name=name, description=description, current_revision=1)
            s.add(site)
            s.flush()
            assert site.id is not None
            rev = SiteRevision(
                site_id=site.id,
                number=1,
                site_json=site_json,
                sha256=_site_sha(site_json),
                room_count=rooms,
                note=note,
            )
            s.add(rev)
            s.flush()
            if dsg is not None:
                assert rev.id is not None
                s.add(_snapshot(site.id, rev.id, dsg))
            return SitePublic.model_validate(site)

        try:
            return self._write(tx)
        except IntegrityError as exc:
            raise ConflictError(f"a site named {name!r} exists already") from exc

    def add_revision(
        self,
        site_id: int,
        site_json: dict[str, Any],
        *,
        note: str | None = None,
        dsg: dict[str, Any] | None = None,
    ) -> SiteRevisionPublic:
        """A new revision (the upload is kept whole); it becomes the site's current one."""
        rooms = _check_site_json(site_json)

        def tx(s: Session) -> SiteRevisionPublic:
            site = self._lock_site(s, site_id)
            site.current_revision += 1
            site.updated_at = utcnow()
            assert site.id is not None
            rev = SiteRevision(
                site_id=site.id,
                number=site.current_revision,
                site_json=site_json,
                sha256=_site_sha(site_json),
                room_count=rooms,
                note=note,
            )
            s.add(site)
            s.add(rev)
            s.flush()
            if dsg is not None:
                assert rev.id is not None
                s.add(_snapshot(site.id, rev.id, dsg))
            return SiteRevisionPublic.model_validate(rev)

        return self._write(tx)

    def list_sites(self) -> list[SitePublic]:
        with self._read() as s:
            return [
                SitePublic.model_validate(x) for x in s.exec(select(Site).order_by(col(Site.id)))
            ]

    def get_site(self, site_id: int) -> SitePublic | None:
        with self._read() as s:
            site = s.get(Site, site_id)
            return None if site is None else SitePublic.model_validate(site)

    def get_site_by_name(self, name: str) -> SitePublic | None:
        with self._read() as s:
            site = s.exec(select(Site).where(Site.name == name)).first()
            return None if site is None else SitePublic.model_validate(site)

    def delete_site(self, site_id: int) -> None:
        """Delete a site and everything that belongs to it (revisions, missions, memory)."""

        def tx(s: Session) -> None:
            site = self._lock_site(s, site_id)
            s.delete(site)

        self._write(tx)

    def list_revisions(self, site_id: int) -> list[SiteRevisionPublic]:
        with self._read() as s:
            rows = s.exec(
                select(SiteRevision)
                .where(SiteRevision.site_id == site_id)
                .order_by(col(SiteRevision.number))
            )
            return [SiteRevisionPublic.model_validate(r) for r in rows]

    def get_revision(self, site_id: int, number: int | None = None) -> SiteRevisionWithFile | None:
        with self._read() as s:
            rev = _revision(s, site_id, number)
            return None if rev is None else SiteRevisionWithFile.model_validate(rev)

    def save_dsg(
        self, site_id: int, graph: dict[str, Any], *, revision_number: int | None = None
    ) -> DsgSnapshotPublic:
        """Store (or replace) the DSG snapshot of a revision (default the current one)."""

        def tx(s: Session) -> DsgSnapshotPublic:
            self._lock_site(s, site_id)
            rev = _revision(s, site_id, revision_number)
            if rev is None or rev.id is None:
                raise NotFoundError(f"site {site_id} has no revision {revision_number}")
            old = s.exec(select(DsgSnapshot).where(DsgSnapshot.revision_id == rev.id)).first()
            if old is not None:
                s.delete(old)
                s.flush()
            snap = _snapshot(site_id, rev.id, graph)
            s.add(snap)
            s.flush()
            return DsgSnapshotPublic.model_validate(snap)

        return self._write(tx)

    def latest_dsg(self, site_id: int) -> DsgSnapshotPublic | None:
        """The DSG snapshot of the site's current revision (None when none was saved)."""
        with self._read() as s:
            rev = _revision(s, site_id, None)
            if rev is None:
                return None
            snap = s.exec(select(DsgSnapshot).where(DsgSnapshot.revision_id == rev.id)).first()
            return None if snap is None else DsgSnapshotPublic.model_validate(snap)

    def list_objects(self, site_id: int, object_class: str | None = None) -> list[ObjectNodePublic]:
        with self._read() as s:
            q = select(ObjectNode).where(ObjectNode.site_id == site_id)
            if object_class is not None:
                q = q.where(ObjectNode.object_class == normalize_class(object_class))
            rows = s.exec(q.order_by(col(ObjectNode.id)))
            return [ObjectNodePublic.model_validate(r) for r in rows]

    # -- posterior ---------------------------------------------------------------
    def get_posterior(self, site_id: int, object_class: str) -> dict[str, PosteriorPublic]:
        """The stored posterior of `object_class` on the site, by room id (empty: none yet)."""
        with self._read() as s:
            rows = s.exec(
                select(Posterior).where(
                    Posterior.site_id == site_id,
                    Posterior.object_class == normalize_class(object_class),
                )
            )
            return {r.room_id: PosteriorPublic.model_validate(r) for r in rows}

    def apply_evidence(
        self,
        site_id: int,
        evidence: Sequence[PosteriorEvidence],
        *,
        mission_id: str | None = None,
    ) -> dict[str, dict[str, float]]:
        """Apply evidence to the stored posterior in one transaction; returns class -> room -> p."""

        def tx(s: Session) -> dict[str, dict[str, float]]:
            self._lock_site(s, site_id)
            return _apply_evidence(s, site_id, evidence, mission_id)

        return self._write(tx)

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

    # -- robots and deployments ----------------------------------------------------
    def get_or_create_robot(self, name: str, kind: str = "sim") -> RobotPublic:
        def tx(s: Session) -> RobotPublic:
            r = s.exec(select(Robot).where(Robot.name == name)).first()
            if r is None:
                r = Robot(name=name, kind=kind)
            r.last_seen_at = utcnow()
            s.add(r)
            s.flush()
            return RobotPublic.model_validate(r)

        try:
            return self._write(tx)
        except IntegrityError:
            return self._write(tx)

    def list_robots(self) -> list[RobotPublic]:
        with self._read() as s:
            return [
                RobotPublic.model_validate(r) for r in s.exec(select(Robot).order_by(col(Robot.id)))
            ]

    def start_deployment(
        self, robot_id: int, site_id: int, note: str | None = None
    ) -> DeploymentPublic:
        def tx(s: Session) -> DeploymentPublic:
            if s.get(Robot, robot_id) is None:
                raise NotFoundError(f"robot {robot_id} not found")
            rev = _revision(s, site_id, None)
            if rev is None or rev.id is None:
                raise NotFoundError(f"site {site_id} not found")
            d = Deployment(robot_id=robot_id, site_id=site_id, revision_id=rev.id, note=note)
            s.add(d)
            s.flush()
            return DeploymentPublic.model_validate(d)

        return self._write(tx)

    def end_deployment(self, deployment_id: int) -> DeploymentPublic:
        def tx(s: Session) -> DeploymentPublic:
            d = s.get(Deployment, deployment_id)
            if d is None:
                raise NotFoundError(f"deployment {deployment_id} not found")
            if d.ended_at is None:
                d.ended_at = utcnow()
                s.add(d)
                s.flush()
            return DeploymentPublic.model_validate(d)

        return self._write(tx)

    # -- tokens --------------------------------------------------------------------
    def create_token(self, name: str, role: str) -> tuple[str, ApiTokenPublic]:
        """A new bearer token; returns `(plaintext, public record)`. Only the hash is kept."""
        if role not in ROLES:
            raise ValueError(f"role must be one of {'|'.join(ROLES)}, got {role!r}")
        plaintext = TOKEN_PREFIX + secrets.token_urlsafe(32)

        def tx(s: Session) -> ApiTokenPublic:
            tok = ApiToken(
                name=name, role=role, token_hash=hash_token(plaintext), prefix=plaintext[:12]
            )
            s.add(tok)
            s.flush()
            return ApiTokenPublic.model_validate(tok)

        return plaintext, self._write(tx)

    def verify_token(self, plaintext: str) -> ApiTokenPublic | None:
        """The token's record when `plaintext` is a live token, else None."""
        if not plaintext or len(plaintext) > 512:
            return None
        digest = hash_token(plaintext)
        with self._read() as s:
            tok = s.exec(select(ApiToken).where(ApiToken.token_hash == digest)).first()
            if tok is None or tok.revoked_at is not None:
                return None
            if not hmac.compare_digest(tok.token_hash, digest):
                return None
            return ApiTokenPublic.model_validate(tok)

    def touch_token(self, token_id: int) -> None:
        """Record a use of the token (best effort; callers may skip it on hot paths)."""

        def tx(s: Session) -> None:
            tok = s.get(ApiToken, token_id)
            if tok is not None:
                tok.last_used_at = utcnow()
                s.add(tok)

        self._write(tx)

    def list_tokens(self) -> list[ApiTokenPublic]:
        with self._read() as s:
            rows = s.exec(select(ApiToken).order_by(col(ApiToken.id)))
            return [ApiTokenPublic.model_validate(t) for t in rows]

    def revoke_token(self, token_id: int) -> ApiTokenPublic:
        def tx(s: Session) -> ApiTokenPublic:
            tok = s.get(ApiToken, token_id)
            if tok is None:
                raise NotFoundError(f"token {token_id} not found")
            if tok.revoked_at is None:
                tok.revoked_at = utcnow()
                s.add(tok)
                s.flush()
            return ApiTokenPublic.model_validate(tok)

        return self._write(tx)

    # -- counts (health, metrics) ---------------------------------------------------
    def count(self, table: str) -> int:
        models = {"site": Site, "mission": Mission, "mission_event": MissionEvent}
        with self._read() as s:
            return int(s.exec(select(func.count()).select_from(models[table])).one())


# --------------------------------------------------------------------------- tx helpers


def _revision(s: Session, site_id: int, number: int | None) -> SiteRevision | None:
    if number is None:
        site = s.get(Site, site_id)
        if site is None:
            return None
        number = site.current_revision
    return s.exec(
        select(SiteRevision).where(SiteRevision.site_id == site_id, SiteRevision.number == number)
    ).first()


def _snapshot(site_id: int, revision_id: int, graph: dict[str, Any]) -> DsgSnapshot:
    if not isinstance(graph, dict) or not isinstance(graph.get("nodes"), list):
        raise ValueError("a DSG snapshot must be SceneGraph.to_dict() (a dict with a nodes list)")
    edges = graph.get("edges", [])
    return DsgSnapshot(
        site_id=site_id,
        revision_id=revision_id,
        graph=graph,
        node_count=len(graph["nodes"]),
        edge_count=len(edges) if isinstance(edges, list) else 0,
    )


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


def _apply_evidence(
    s: Session, site_id: int, evidence: Sequence[PosteriorEvidence], mission_id: str | None
) -> dict[str, dict[str, float]]:
    """Apply evidence in order to the stored rows (caller holds the site lock)."""
    rows: dict[tuple[str, str], Posterior] = {}
    out: dict[str, dict[str, float]] = {}
    now = utcnow()
    for ev in evidence:
        cls = normalize_class(ev.object_class)
        key = (cls, ev.room_id)
        row = rows.get(key)
        if row is None:
            row = s.exec(
                select(Posterior)
                .where(
                    Posterior.site_id == site_id,
                    Posterior.object_class == cls,
                    Posterior.room_id == ev.room_id,
                )
                .with_for_update()
            ).first()
            if row is None:
                row = Posterior(
                    site_id=site_id,
                    object_class=cls,
                    room_id=ev.room_id,
                    p=ev.p_prior,
                    p_prior=ev.p_prior,
                    p_visible=ev.p_visible,
                    version=0,
                )
            rows[key] = row
        row.p = apply_evidence_value(row.p, row.p_visible, ev)
        if ev.kind == "entered":
            row.n_entered += 1
        elif ev.kind == "searched":
            row.n_searched += 1
        else:
            row.n_seen += 1
        row.version += 1
        row.updated_at = now
        row.last_mission_id = mission_id
        out.setdefault(cls, {})[ev.room_id] = row.p
    for row in rows.values():
        s.add(row)
    s.flush()
    return out


def _upsert_object(
    s: Session,
    site_id: int,
    revision_id: int,
    o: ObjectSighting,
    mission_id: str | None,
    now: datetime,
) -> None:
    if not (0.0 <= o.confidence <= 1.0):
        raise ValueError(f"object {o.object_id!r}: confidence must lie in [0, 1]")
    oid = o.object_id.removeprefix("obj:")
    row = s.exec(
        select(ObjectNode)
        .where(ObjectNode.site_id == site_id, ObjectNode.object_id == oid)
        .with_for_update()
    ).first()
    x, y, z = (float(v) for v in o.position)
    if row is None:
        row = ObjectNode(
            site_id=site_id,
            revision_id=revision_id,
            object_id=oid,
            label=o.label,
            object_class=normalize_class(o.label),
            room_id=o.room_id,
            x=x,
            y=y,
            z=z,
            confidence=o.confidence,
            first_seen=now,
            last_seen=now,
            first_mission_id=mission_id,
            last_mission_id=mission_id,
        )
    else:
        row.label = o.label
        row.object_class = normalize_class(o.label)
        row.room_id = o.room_id
        row.x, row.y, row.z = x, y, z
        row.confidence = max(row.confidence, o.confidence)
        row.times_seen += 1
        row.last_seen = now
        row.last_mission_id = mission_id
        row.revision_id = revision_id
    s.add(row)
