"""Site memory across deployments: the next mission's prior, step evidence, JSON export/import.

What a site remembers is its revisions (the site files), their DSG snapshots, the object
nodes the robots observed and the RSN posterior per object class x room with its evidence
counts (`storage.repo`). This module turns that into:

- `next_prior(...)`: the prior belief a new mission on the site starts from. The RSN prior
  (`mission.belief.prior_belief`) is carried over to the stored posterior
  (`mission.rsn.posterior.carry_over`), so a room searched without finding the class is less
  likely and a room where it was seen is likely; then every remembered object node of the
  class that is newer than the room's last posterior update makes its room likely
  (`remembered_p` x its confidence), so a mug seen while the robot looked for something else
  is visited first next time.
- `step_evidence(...)`: the `PosteriorEvidence` of one global step, by the same rules as
  `mission.planners.advance_state` (first entry of a room = a miss at p_visible, a search
  without sighting = a miss at p_detect, a sighting = seen), for `Store.record_step`.
- `export_memory` / `import_memory`: one site's whole memory as a `seek.memory/v1` JSON
  document (missions and their events are history, not memory, and are not included).
  Import validates the whole document first and writes it in one transaction.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy import delete
from sqlmodel import Session, col, select

from mission.actions import GlobalAction, Search
from mission.belief import PriorFn, RoomBelief, prior_belief
from mission.planners import SearchState
from mission.rsn.posterior import carry_over
from storage.models import (
    DsgSnapshot,
    ObjectNode,
    ObjectNodePublic,
    Posterior,
    PosteriorPublic,
    Site,
    SiteRevision,
    normalize_class,
    utcnow,
)
from storage.repo import (
    P_CEILING,
    ConflictError,
    NotFoundError,
    PosteriorEvidence,
    Store,
    _check_site_json,
    _site_sha,
    _snapshot,
)

MEMORY_SCHEMA = "seek.memory/v1"


@dataclass(frozen=True)
class MemoryParams:
    """How much the next mission trusts what earlier ones learned.

    weight: `carry_over` weight of the stored posterior against the RSN prior (1 = fully).
    remembered_p: probability given to a room holding a remembered object of the class
        (times the object's confidence), unless later evidence about the room exists.
    """

    weight: float = 1.0
    remembered_p: float = P_CEILING

    def __post_init__(self) -> None:
        for name in ("weight", "remembered_p"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {v!r}")


def remembered_belief(
    base: RoomBelief,
    posterior: Mapping[str, PosteriorPublic],
    objects: Sequence[ObjectNodePublic],
    params: MemoryParams = MemoryParams(),
) -> RoomBelief:
    """The prior of a new mission: `base` (the RSN's) updated by the site's memory.

    Rooms in `posterior` take the stored value (through `carry_over`); a remembered object
    node of the target class raises its room to `remembered_p * confidence` when the object
    was seen at or after the room's last posterior update (newer evidence wins). Rooms the
    memory knows nothing about keep the RSN prior. Unknown rooms (an old revision's) are
    ignored.
    """
    stored = {room: row.p for room, row in posterior.items() if room in base.rooms}
    b = carry_over(base, stored, params.weight)
    want = normalize_class(base.target)
    for obj in objects:
        if obj.object_class != want or obj.room_id not in b.rooms:
            continue
        row = posterior.get(obj.room_id)
        if row is not None and row.updated_at > obj.last_seen:
            continue
        p_obj = params.remembered_p * obj.confidence
        if p_obj > b.prob(obj.room_id):
            b = b.with_p(obj.room_id, p_obj)
    return b


def next_prior(
    store: Store,
    site_id: int,
    target: str,
    rooms: Sequence[str],
    labels: Sequence[str],
    prior_fn: PriorFn,
    params: MemoryParams = MemoryParams(),
) -> RoomBelief:
    """The prior belief a new mission for `target` on the site starts from (see module doc)."""
    base = prior_belief(target, rooms, labels, prior_fn)
    return remembered_belief(
        base,
        store.get_posterior(site_id, target),
        store.list_objects(site_id, target),
        params,
    )


def step_evidence(
    before: SearchState,
    after: SearchState,
    action: GlobalAction,
    p_detect: float,
    rsn_prior: RoomBelief,
    seen_in: str | None = None,
    false_alarm_in: str | None = None,
) -> list[PosteriorEvidence]:
    """The evidence of one global step (`before` -> `after` by `advance_state`).

    `rsn_prior` gives `p_prior` / `p_visible` for rooms the store has no row for yet.
    `false_alarm_in`: a candidate rejected there after a closer look (a miss at p_detect).
    """
    target = rsn_prior.target

    def ev(room: str, kind: Literal["entered", "searched", "seen"]) -> PosteriorEvidence:
        return PosteriorEvidence(
            target,
            room,
            kind,
            rsn_prior.prob(room),
            rsn_prior.visible(room),
            p_detect if kind == "searched" else None,
        )

    out: list[PosteriorEvidence] = []
    already = set(before.visited) | {before.room}
    for room in sorted(set(after.visited) - already):
        if room != seen_in and room in rsn_prior.rooms:
            out.append(ev(room, "entered"))
    if isinstance(action, Search) and seen_in != action.room and action.room in rsn_prior.rooms:
        out.append(ev(action.room, "searched"))
    if false_alarm_in is not None and false_alarm_in in rsn_prior.rooms:
        out.append(ev(false_alarm_in, "searched"))
    if seen_in is not None and seen_in in rsn_prior.rooms:
        out.append(ev(seen_in, "seen"))
    return out


# --------------------------------------------------------------------------- export / import


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RevisionDoc(_Strict):
    number: int = Field(ge=1)
    note: str | None = None
    created_at: datetime
    site_json: dict[str, Any]
    dsg: dict[str, Any] | None = None


class PosteriorDoc(_Strict):
    object_class: str = Field(min_length=1)
    room_id: str = Field(min_length=1)
    p: float = Field(ge=0.0, le=1.0)
    p_visible: float = Field(ge=0.0, le=1.0)
    p_prior: float = Field(ge=0.0, le=1.0)
    n_entered: int = Field(ge=0)
    n_searched: int = Field(ge=0)
    n_seen: int = Field(ge=0)
    updated_at: datetime


class ObjectDoc(_Strict):
    object_id: str = Field(min_length=1)
    label: str = Field(min_length=1)
    room_id: str = Field(min_length=1)
    position: tuple[float, float, float]
    confidence: float = Field(ge=0.0, le=1.0)
    times_seen: int = Field(ge=1)
    first_seen: datetime
    last_seen: datetime
    revision: int = Field(ge=1)


class MemoryDocument(_Strict):
    """`seek.memory/v1`: one site's whole memory."""

    schema_: Literal["seek.memory/v1"] = Field(alias="schema")
    exported_at: datetime
    site: dict[str, Any]
    """`{"name", "description"}`."""
    revisions: list[RevisionDoc] = Field(min_length=1)
    posterior: list[PosteriorDoc] = Field(default_factory=list)
    objects: list[ObjectDoc] = Field(default_factory=list)


def export_memory(store: Store, site_id: int) -> dict[str, Any]:
    """The site's memory as a JSON-safe `seek.memory/v1` dict."""
    engine = store.engine
    if store.dialect == "postgresql":  # one snapshot for every table read below
        engine = engine.execution_options(isolation_level="REPEATABLE READ")
    with Session(engine) as s, s.begin():
        site = s.get(Site, site_id)
        if site is None:
            raise NotFoundError(f"site {site_id} not found")
        revs = s.exec(
            select(SiteRevision)
            .where(SiteRevision.site_id == site_id)
            .order_by(col(SiteRevision.number))
        ).all()
        snaps = {
            d.revision_id: d.graph
            for d in s.exec(select(DsgSnapshot).where(DsgSnapshot.site_id == site_id))
        }
        number_of = {r.id: r.number for r in revs}
        post = s.exec(
            select(Posterior)
            .where(Posterior.site_id == site_id)
            .order_by(col(Posterior.object_class), col(Posterior.room_id))
        ).all()
        objs = s.exec(
            select(ObjectNode).where(ObjectNode.site_id == site_id).order_by(col(ObjectNode.id))
        ).all()
        doc = MemoryDocument.model_validate(
            {
                "schema": MEMORY_SCHEMA,
                "exported_at": utcnow(),
                "site": {"name": site.name, "description": site.description},
                "revisions": [
                    {
                        "number": r.number,
                        "note": r.note,
                        "created_at": r.created_at,
                        "site_json": r.site_json,
                        "dsg": snaps.get(r.id) if r.id is not None else None,
                    }
                    for r in revs
                ],
                "posterior": [
                    {
                        k: getattr(p, k)
                        for k in (
                            "object_class",
                            "room_id",
                            "p",
                            "p_visible",
                            "p_prior",
                            "n_entered",
                            "n_searched",
                            "n_seen",
                            "updated_at",
                        )
                    }
                    for p in post
                ],
                "objects": [
                    {
                        "object_id": o.object_id,
                        "label": o.label,
                        "room_id": o.room_id,
                        "position": (o.x, o.y, o.z),
                        "confidence": o.confidence,
                        "times_seen": o.times_seen,
                        "first_seen": o.first_seen,
                        "last_seen": o.last_seen,
                        "revision": number_of[o.revision_id],
                    }
                    for o in objs
                ],
            }
        )
    return doc.model_dump(mode="json", by_alias=True)


@dataclass(frozen=True)
class ImportSummary:
    site_id: int
    site_name: str
    created: bool
    revisions_added: int
    posterior_rows: int
    objects: int


def parse_memory(data: Any) -> MemoryDocument:
    """Validate a `seek.memory/v1` document; raises `ValueError` naming what is wrong."""
    from pydantic import ValidationError

    if not isinstance(data, dict) or data.get("schema") != MEMORY_SCHEMA:
        got = data.get("schema") if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"not a {MEMORY_SCHEMA} document (schema={got!r})")
    try:
        doc = MemoryDocument.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise ValueError(
            f"memory document: {where}: {first['msg']} ({exc.error_count()} errors)"
        ) from exc
    numbers = [r.number for r in doc.revisions]
    if numbers != list(range(1, len(numbers) + 1)):
        raise ValueError(f"memory document: revisions must be numbered 1..n, got {numbers}")
    if not str(doc.site.get("name") or "").strip():
        raise ValueError("memory document: site.name is missing")
    for r in doc.revisions:
        _check_site_json(r.site_json)  # SiteError names the problem
    latest_rooms = {room["id"] for room in doc.revisions[-1].site_json["rooms"]}
    for i, p in enumerate(doc.posterior):
        if p.room_id not in latest_rooms:
            raise ValueError(f"memory document: posterior[{i}]: unknown room {p.room_id!r}")
    seen_keys: set[tuple[str, str]] = set()
    for i, p in enumerate(doc.posterior):
        key = (normalize_class(p.object_class), p.room_id)
        if key in seen_keys:
            raise ValueError(f"memory document: posterior[{i}]: duplicate {key}")
        seen_keys.add(key)
    ids: set[str] = set()
    for i, o in enumerate(doc.objects):
        if o.revision > len(doc.revisions):
            raise ValueError(f"memory document: objects[{i}]: no revision {o.revision}")
        if o.object_id in ids:
            raise ValueError(f"memory document: objects[{i}]: duplicate id {o.object_id!r}")
        ids.add(o.object_id)
    return doc


def import_memory(
    store: Store, data: Any, *, name: str | None = None, replace: bool = False
) -> ImportSummary:
    """Import a `seek.memory/v1` document in one transaction.

    A new site name creates the site with every revision, DSG snapshot, object node and
    posterior row. An existing name is refused unless `replace`: then the site keeps its
    missions, gets the document's newest site file as a new revision when it differs, and
    its posterior and object nodes are replaced by the document's.
    """
    doc = parse_memory(data)
    site_name = name or str(doc.site["name"])

    def tx(s: Session) -> ImportSummary:
        site = s.exec(select(Site).where(Site.name == site_name).with_for_update()).first()
        created = site is None
        rev_ids: dict[int, int] = {}
        added = 0
        if site is None:
            site = Site(
                name=site_name,
                description=doc.site.get("description"),
                current_revision=len(doc.revisions),
            )
            s.add(site)
            s.flush()
            assert site.id is not None
            for r in doc.revisions:
                row = SiteRevision(
                    site_id=site.id,
                    number=r.number,
                    site_json=r.site_json,
                    sha256=_site_sha(r.site_json),
                    room_count=len(r.site_json["rooms"]),
                    note=r.note,
                    created_at=r.created_at,
                )
                s.add(row)
                s.flush()
                assert row.id is not None
                rev_ids[r.number] = row.id
                if r.dsg is not None:
                    s.add(_snapshot(site.id, row.id, r.dsg))
                added += 1
        else:
            if not replace:
                raise ConflictError(
                    f"a site named {site_name!r} exists; pass replace to overwrite its memory"
                )
            assert site.id is not None
            current = s.exec(
                select(SiteRevision).where(
                    SiteRevision.site_id == site.id,
                    SiteRevision.number == site.current_revision,
                )
            ).one()
            newest = doc.revisions[-1]
            if current.sha256 != _site_sha(newest.site_json):
                site.current_revision += 1
                current = SiteRevision(
                    site_id=site.id,
                    number=site.current_revision,
                    site_json=newest.site_json,
                    sha256=_site_sha(newest.site_json),
                    room_count=len(newest.site_json["rooms"]),
                    note=f"imported memory (revision {newest.number})",
                )
                s.add(current)
                s.flush()
                if newest.dsg is not None:
                    assert current.id is not None
                    s.add(_snapshot(site.id, current.id, newest.dsg))
                added = 1
            assert current.id is not None
            rev_ids = {r.number: current.id for r in doc.revisions}
            s.execute(delete(Posterior).where(col(Posterior.site_id) == site.id))
            s.execute(delete(ObjectNode).where(col(ObjectNode.site_id) == site.id))
            site.updated_at = utcnow()
            s.add(site)
        assert site.id is not None
        for p in doc.posterior:
            s.add(
                Posterior(
                    site_id=site.id,
                    object_class=normalize_class(p.object_class),
                    room_id=p.room_id,
                    p=p.p,
                    p_visible=p.p_visible,
                    p_prior=p.p_prior,
                    n_entered=p.n_entered,
                    n_searched=p.n_searched,
                    n_seen=p.n_seen,
                    updated_at=p.updated_at,
                )
            )
        for o in doc.objects:
            s.add(
                ObjectNode(
                    site_id=site.id,
                    revision_id=rev_ids[o.revision],
                    object_id=o.object_id,
                    label=o.label,
                    object_class=normalize_class(o.label),
                    room_id=o.room_id,
                    x=o.position[0],
                    y=o.position[1],
                    z=o.position[2],
                    confidence=o.confidence,
                    times_seen=o.times_seen,
                    first_seen=o.first_seen,
                    last_seen=o.last_seen,
                )
            )
        s.flush()
        return ImportSummary(
            site_id=site.id,
            site_name=site_name,
            created=created,
            revisions_added=added,
            posterior_rows=len(doc.posterior),
            objects=len(doc.objects),
        )

    return store._write(tx)


def remembered_graph(store: Store, site_id: int) -> Any:
    """The site's DSG as the next mission sees it: the current revision's snapshot (built
    from its site file when none was saved) with every remembered object node added
    (label, confidence, first/last seen, times seen). Returns a `SceneGraph`."""
    from mission.scene_graph import SceneGraph
    from mission.site import site_from_dict

    snap = store.latest_dsg(site_id)
    if snap is not None:
        graph = SceneGraph.from_dict(snap.graph)
    else:
        rev = store.get_revision(site_id)
        if rev is None:
            raise NotFoundError(f"site {site_id} not found")
        graph = SceneGraph.from_site(site_from_dict(rev.site_json))
    for o in store.list_objects(site_id):
        graph.add_object(
            o.object_id,
            o.label,
            (o.x, o.y, o.z),
            confidence=o.confidence,
            first_seen=o.first_seen.isoformat(),
            last_seen=o.last_seen.isoformat(),
            times_seen=o.times_seen,
            remembered=True,
        )
    return graph
