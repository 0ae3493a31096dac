"""Database tables (SQLModel): one family per entity, `XBase` / `XCreate` / `X` (table) / `XPublic`.

- `XBase`: the fields a client may set; `XCreate`: what creating one takes; `X`: the table
  (adds ids, timestamps, server-owned columns); `XPublic`: what the API returns (never a
  secret, e.g. a token's hash).
- Timestamps are timezone-aware UTC (`UtcDateTime` keeps them so on SQLite too).
- JSON columns hold values that are read whole (a site file, an event payload, a result).

Entities: sites and their revisions (a new upload is a new revision; the site file is
kept), the DSG snapshot of each revision, observed object nodes, the RSN posterior per
site x object class x room with its evidence counts, robots, deployments, missions, their
global steps, their events (Contract 4, ordered by `seq`), detections, API tokens.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, Literal

import sqlalchemy as sa
from sqlalchemy.types import TypeDecorator
from sqlmodel import Field, SQLModel

MissionStatus = Literal[
    "queued", "running", "succeeded", "not_found", "failed", "cancelled", "interrupted"
]
MISSION_STATUSES: tuple[str, ...] = (
    "queued",
    "running",
    "succeeded",
    "not_found",
    "failed",
    "cancelled",
    "interrupted",
)
FINAL_STATUSES: frozenset[str] = frozenset(
    {"succeeded", "not_found", "failed", "cancelled", "interrupted"}
)
Role = Literal["viewer", "operator", "admin"]
ROLES: tuple[str, ...] = ("viewer", "operator", "admin")
DetectionStatus = Literal["candidate", "confirmed", "rejected"]
Evidence = Literal["entered", "searched", "seen"]


def utcnow() -> datetime:
    return datetime.now(UTC)


class UtcDateTime(TypeDecorator[datetime]):
    """A timezone-aware UTC datetime on every backend (SQLite drops the zone; this restores it)."""

    impl = sa.DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("naive datetime given to a UTC column")
        value = value.astimezone(UTC)
        return value.replace(tzinfo=None) if dialect.name == "sqlite" else value

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


def _ts(nullable: bool = False, **kw: Any) -> Any:
    if nullable:
        return Field(default=None, sa_type=UtcDateTime, nullable=True, **kw)
    return Field(default_factory=utcnow, sa_type=UtcDateTime, nullable=False, **kw)


def _json(nullable: bool = False) -> Any:
    if nullable:
        return Field(default=None, sa_type=sa.JSON, nullable=True)
    return Field(default_factory=dict, sa_type=sa.JSON, nullable=False)


# --------------------------------------------------------------------------- sites


class SiteBase(SQLModel):
    name: str = Field(min_length=1, max_length=200, index=True, unique=True)
    description: str | None = Field(default=None, max_length=2000)


class SiteCreate(SiteBase):
    site_json: dict[str, Any]
    """The site file (`seek.site/v1`) as parsed JSON."""


class Site(SiteBase, table=True):
    __tablename__ = "site"

    id: int | None = Field(default=None, primary_key=True)
    current_revision: int = Field(default=0)
    """Number of the newest revision (1 after the first upload)."""
    created_at: datetime = _ts()
    updated_at: datetime = _ts()


class SitePublic(SiteBase):
    id: int
    current_revision: int
    created_at: datetime
    updated_at: datetime


class SiteRevisionBase(SQLModel):
    note: str | None = Field(default=None, max_length=2000)


class SiteRevisionCreate(SiteRevisionBase):
    site_json: dict[str, Any]


class SiteRevision(SiteRevisionBase, table=True):
    __tablename__ = "site_revision"
    __table_args__ = (sa.UniqueConstraint("site_id", "number", name="uq_site_revision_number"),)

    id: int | None = Field(default=None, primary_key=True)
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    number: int
    site_json: dict[str, Any] = _json()
    sha256: str = Field(max_length=64)
    room_count: int = 0
    created_at: datetime = _ts()


class SiteRevisionPublic(SiteRevisionBase):
    id: int
    site_id: int
    number: int
    sha256: str
    room_count: int
    created_at: datetime


class SiteRevisionWithFile(SiteRevisionPublic):
    site_json: dict[str, Any]


# --------------------------------------------------------------------------- DSG


class DsgSnapshotBase(SQLModel):
    graph: dict[str, Any] = _json()
    """`SceneGraph.to_dict()` of the revision: nodes (layer, label, position) and edges."""


class DsgSnapshotCreate(DsgSnapshotBase):
    pass


class DsgSnapshot(DsgSnapshotBase, table=True):
    __tablename__ = "dsg_snapshot"

    id: int | None = Field(default=None, primary_key=True)
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    revision_id: int = Field(foreign_key="site_revision.id", unique=True, ondelete="CASCADE")
    node_count: int = 0
    edge_count: int = 0
    created_at: datetime = _ts()


class DsgSnapshotPublic(DsgSnapshotBase):
    id: int
    site_id: int
    revision_id: int
    node_count: int
    edge_count: int
    created_at: datetime


class ObjectNodeBase(SQLModel):
    object_id: str = Field(max_length=200)
    """DSG node id without the `obj:` prefix; stable across sightings of the same object."""
    label: str = Field(max_length=200)
    """The object class as detected (e.g. "coffee mug")."""
    room_id: str = Field(max_length=200)
    x: float
    y: float
    z: float
    confidence: float = Field(ge=0.0, le=1.0)


class ObjectNodeCreate(ObjectNodeBase):
    pass


class ObjectNode(ObjectNodeBase, table=True):
    """An object the robot observed on a site: an object node of the DSG, kept across missions."""

    __tablename__ = "object_node"
    __table_args__ = (sa.UniqueConstraint("site_id", "object_id", name="uq_object_node_site"),)

    id: int | None = Field(default=None, primary_key=True)
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    revision_id: int = Field(foreign_key="site_revision.id", ondelete="CASCADE")
    object_class: str = Field(max_length=200, index=True)
    """`normalize_class(label)`: the key the posterior uses."""
    times_seen: int = 1
    first_seen: datetime = _ts()
    last_seen: datetime = _ts()
    first_mission_id: str | None = Field(default=None, max_length=64)
    last_mission_id: str | None = Field(default=None, max_length=64)


class ObjectNodePublic(ObjectNodeBase):
    id: int
    site_id: int
    revision_id: int
    object_class: str
    times_seen: int
    first_seen: datetime
    last_seen: datetime
    last_mission_id: str | None


# --------------------------------------------------------------------------- posterior


class PosteriorBase(SQLModel):
    object_class: str = Field(max_length=200)
    room_id: str = Field(max_length=200)
    p: float = Field(ge=0.0, le=1.0)
    """P(room holds at least one instance of the class), after all evidence so far."""
    p_visible: float = Field(ge=0.0, le=1.0)
    """P(seen on entry | in room), from the RSN."""


class Posterior(PosteriorBase, table=True):
    """The RSN posterior for one site x object class x room, and the evidence behind it."""

    __tablename__ = "posterior"
    __table_args__ = (
        sa.UniqueConstraint("site_id", "object_class", "room_id", name="uq_posterior_key"),
    )

    id: int | None = Field(default=None, primary_key=True)
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    p_prior: float = Field(ge=0.0, le=1.0)
    """The RSN prior the first evidence was applied to."""
    n_entered: int = 0
    """Entries into the room without seeing the class."""
    n_searched: int = 0
    """Searches of the room that did not find the class."""
    n_seen: int = 0
    """Times the class was seen in the room."""
    version: int = 1
    """Incremented on every write (optimistic check, audit)."""
    updated_at: datetime = _ts()
    last_mission_id: str | None = Field(default=None, max_length=64)


class PosteriorPublic(PosteriorBase):
    site_id: int
    p_prior: float
    n_entered: int
    n_searched: int
    n_seen: int
    version: int
    updated_at: datetime


# --------------------------------------------------------------------------- robots


class RobotBase(SQLModel):
    name: str = Field(min_length=1, max_length=200, unique=True, index=True)
    kind: str = Field(default="sim", max_length=50)
    """`sim` or the real platform's name."""


class RobotCreate(RobotBase):
    pass


class Robot(RobotBase, table=True):
    __tablename__ = "robot"

    id: int | None = Field(default=None, primary_key=True)
    created_at: datetime = _ts()
    last_seen_at: datetime | None = _ts(nullable=True)


class RobotPublic(RobotBase):
    id: int
    created_at: datetime
    last_seen_at: datetime | None


class DeploymentBase(SQLModel):
    note: str | None = Field(default=None, max_length=2000)


class DeploymentCreate(DeploymentBase):
    robot_id: int
    site_id: int


class Deployment(DeploymentBase, table=True):
    """A robot put to work on a site (one revision) for a while."""

    __tablename__ = "deployment"

    id: int | None = Field(default=None, primary_key=True)
    robot_id: int = Field(foreign_key="robot.id", index=True, ondelete="CASCADE")
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    revision_id: int = Field(foreign_key="site_revision.id", ondelete="CASCADE")
    started_at: datetime = _ts()
    ended_at: datetime | None = _ts(nullable=True)


class DeploymentPublic(DeploymentBase):
    id: int
    robot_id: int
    site_id: int
    revision_id: int
    started_at: datetime
    ended_at: datetime | None


# --------------------------------------------------------------------------- missions


class MissionBase(SQLModel):
    query: str = Field(min_length=1, max_length=2000)
    """The operator's request as typed ("find the nearest fire extinguisher")."""
    target: str = Field(min_length=1, max_length=200)
    """The object class searched for."""
    method: str = Field(default="seek", max_length=50)
    start_room: str | None = Field(default=None, max_length=200)


class MissionCreate(MissionBase):
    site_id: int
    robot_id: int | None = None
    deployment_id: int | None = None
    idempotency_key: str | None = Field(default=None, max_length=200)
    request_sha256: str | None = Field(default=None, max_length=64)
    """Hash of the whole normalised request: an idempotency key replayed with another
    request is refused."""


class Mission(MissionBase, table=True):
    __tablename__ = "mission"
    __table_args__ = (sa.Index("ix_mission_status_created", "status", "created_at"),)

    id: str = Field(primary_key=True, max_length=64)
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    revision_id: int = Field(foreign_key="site_revision.id", ondelete="CASCADE")
    robot_id: int | None = Field(default=None, foreign_key="robot.id", ondelete="SET NULL")
    deployment_id: int | None = Field(
        default=None, foreign_key="deployment.id", ondelete="SET NULL"
    )
    idempotency_key: str | None = Field(default=None, max_length=200, unique=True)
    request_sha256: str | None = Field(default=None, max_length=64)
    status: str = Field(default="queued", max_length=20, index=True)
    reason: str | None = Field(default=None, max_length=2000)
    result: dict[str, Any] | None = _json(nullable=True)
    """The Contract-4 `result` payload."""
    success: bool | None = None
    spl: float | None = None
    path_length: float | None = None
    last_seq: int = 0
    """Seq of the newest event (events are numbered 1, 2, ... per mission)."""
    steps_completed: int = 0
    created_at: datetime = _ts()
    started_at: datetime | None = _ts(nullable=True)
    finished_at: datetime | None = _ts(nullable=True)
    cancel_requested: bool = Field(default=False, sa_column_kwargs={"server_default": sa.false()})
    """Set by the API; the worker running the mission stops at its next check."""
    worker_id: str | None = Field(default=None, max_length=64)
    """The worker that claimed the mission (None while queued)."""
    lease_expires_at: datetime | None = _ts(nullable=True)
    """The claim holds until then; the worker's heartbeat renews it."""


class MissionPublic(MissionBase):
    id: str
    site_id: int
    revision_id: int
    robot_id: int | None
    deployment_id: int | None
    idempotency_key: str | None
    status: str
    reason: str | None
    result: dict[str, Any] | None
    success: bool | None
    spl: float | None
    path_length: float | None
    last_seq: int
    steps_completed: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    cancel_requested: bool = False
    worker_id: str | None = None
    lease_expires_at: datetime | None = None


class MissionStepBase(SQLModel):
    step: int = Field(ge=0)
    action: dict[str, Any] = _json()
    """The global action executed, e.g. `{"kind": "search", "room": "r-kitchen"}`."""
    room_id: str | None = Field(default=None, max_length=200)
    """The room the robot was in when the step ended."""


class MissionStep(MissionStepBase, table=True):
    """One completed global step of a mission (written with everything it learned)."""

    __tablename__ = "mission_step"
    __table_args__ = (sa.UniqueConstraint("mission_id", "step", name="uq_mission_step"),)

    id: int | None = Field(default=None, primary_key=True)
    mission_id: str = Field(foreign_key="mission.id", index=True, ondelete="CASCADE")
    created_at: datetime = _ts()


class MissionStepPublic(MissionStepBase):
    mission_id: str
    created_at: datetime


class MissionEventBase(SQLModel):
    type: str = Field(max_length=50)
    t: float
    """Seconds since the epoch (Contract 4)."""
    payload: dict[str, Any] = _json()


class MissionEventCreate(MissionEventBase):
    pass


class MissionEvent(MissionEventBase, table=True):
    __tablename__ = "mission_event"
    __table_args__ = (sa.UniqueConstraint("mission_id", "seq", name="uq_mission_event_seq"),)

    id: int | None = Field(default=None, primary_key=True)
    mission_id: str = Field(foreign_key="mission.id", index=True, ondelete="CASCADE")
    seq: int


class MissionEventPublic(MissionEventBase):
    mission_id: str
    seq: int

    def to_contract(self) -> dict[str, Any]:
        """The Contract-4 wire form `{"type","mission_id","seq","t","payload"}`."""
        return {
            "type": self.type,
            "mission_id": self.mission_id,
            "seq": self.seq,
            "t": self.t,
            "payload": self.payload,
        }


class DetectionBase(SQLModel):
    label: str = Field(max_length=200)
    confidence: float = Field(ge=0.0, le=1.0)
    x: float
    y: float
    z: float
    room_id: str | None = Field(default=None, max_length=200)
    status: str = Field(default="candidate", max_length=20)
    object_id: str | None = Field(default=None, max_length=200)
    t: float


class DetectionCreate(DetectionBase):
    pass


class Detection(DetectionBase, table=True):
    __tablename__ = "detection"

    id: int | None = Field(default=None, primary_key=True)
    mission_id: str = Field(foreign_key="mission.id", index=True, ondelete="CASCADE")
    site_id: int = Field(foreign_key="site.id", index=True, ondelete="CASCADE")
    step: int | None = None


class DetectionPublic(DetectionBase):
    id: int
    mission_id: str
    site_id: int
    step: int | None


# --------------------------------------------------------------------------- tokens


class WorkerStatusBase(SQLModel):
    host: str = Field(max_length=255)
    pid: int
    slots: int = 0
    """Missions the worker runs at once (`max_concurrent_missions`)."""
    missions_running: int = 0
    steps_total: int = 0
    """Global steps its missions wrote since it started."""
    steps_per_s: float = 0.0
    """Steps written per second over the last report interval."""
    real_time_factor_mean: float | None = None
    """Mean over its running missions of mission time / wall time since each started
    moving (None: none has yet)."""


class WorkerStatus(WorkerStatusBase, table=True):
    """A `seek worker`'s figures, written by its heartbeat (one row per worker process)."""

    __tablename__ = "worker_status"

    id: str = Field(primary_key=True, max_length=64)
    """The worker's id (`host:pid:nonce`, as in `mission.worker_id`)."""
    started_at: datetime = _ts()
    heartbeat_at: datetime = _ts()


class WorkerStatusPublic(WorkerStatusBase):
    id: str
    started_at: datetime
    heartbeat_at: datetime


class ApiTokenBase(SQLModel):
    name: str = Field(min_length=1, max_length=200)
    role: str = Field(max_length=20)
    """viewer | operator | admin."""


class ApiTokenCreate(ApiTokenBase):
    pass


class ApiToken(ApiTokenBase, table=True):
    """A bearer token; only its SHA-256 is stored (tokens are 256-bit random, so no salt)."""

    __tablename__ = "api_token"

    id: int | None = Field(default=None, primary_key=True)
    token_hash: str = Field(max_length=64, unique=True, index=True)
    prefix: str = Field(max_length=16)
    """The first characters of the token, to tell tokens apart in listings."""
    created_at: datetime = _ts()
    last_used_at: datetime | None = _ts(nullable=True)
    revoked_at: datetime | None = _ts(nullable=True)


class ApiTokenPublic(ApiTokenBase):
    id: int
    prefix: str
    created_at: datetime
    last_used_at: datetime | None
    revoked_at: datetime | None


def normalize_class(label: str) -> str:
    """The posterior's key for an object label: the planner's `normalize_label` (case, spacing,
    `_` and `-` do not change the class), so store and planner agree on what a class is."""
    from mission.planners import normalize_label

    return normalize_label(label)
