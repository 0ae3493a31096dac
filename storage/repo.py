"""The mission store: every read and write the server needs, over one engine (SQLite or PostgreSQL).

`Store(engine)` or `Store.open(url)` (makes the engine and migrates to the newest schema) is
every aggregate repository over one engine, for callers that use several of them. Each
aggregate and its transactions lives in its own module, and a process that needs only one
(a worker: missions) can open that one alone:

- `storage.site_repo.SiteRepo`: sites, revisions, DSG snapshots
- `storage.memory_repo.MemoryRepo`: posterior per site x class x room, object nodes
- `storage.mission_repo.MissionRepo`: missions, events, steps, detections
- `storage.fleet_repo.FleetRepo`: robots, deployments
- `storage.token_repo.TokenRepo`: API tokens
- `storage.database.Database`: the engine, transactions and errors they share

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
    get_missions(ids) -> dict[id, MissionPublic]  (one SELECT; unknown ids left out)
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
transition), `ValueError` for invalid input, `DatabaseBusyError` (no write lock in bounded
time); a failed call writes nothing.

Concurrency and lock order: see `storage.database`.
"""

from __future__ import annotations

from storage.database import (
    ConflictError,
    Database,
    DatabaseBusyError,
    NotFoundError,
    StoreError,
    _is_transient,
)
from storage.fleet_repo import FleetRepo
from storage.memory_repo import (
    P_CEILING,
    P_FLOOR,
    MemoryRepo,
    ObjectSighting,
    PosteriorEvidence,
    _apply_evidence,
    _bounded,
    _upsert_object,
    apply_evidence_value,
)
from storage.mission_repo import MissionRepo, StepRecord, StepWritten
from storage.site_repo import SiteRepo, _check_site_json, _revision, _site_sha, _snapshot
from storage.token_repo import TOKEN_PREFIX, TokenRepo, hash_token

__all__ = [
    "P_CEILING",
    "P_FLOOR",
    "TOKEN_PREFIX",
    "ConflictError",
    "Database",
    "DatabaseBusyError",
    "NotFoundError",
    "ObjectSighting",
    "PosteriorEvidence",
    "StepRecord",
    "StepWritten",
    "Store",
    "StoreError",
    "_apply_evidence",
    "_bounded",
    "_check_site_json",
    "_is_transient",
    "_revision",
    "_site_sha",
    "_snapshot",
    "_upsert_object",
    "apply_evidence_value",
    "hash_token",
]


class Store(SiteRepo, MemoryRepo, MissionRepo, FleetRepo, TokenRepo):
    """Every aggregate repository over one engine (see the module docstring)."""
