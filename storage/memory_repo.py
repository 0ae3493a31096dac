"""Site memory aggregate: the RSN posterior per site x object class x room, and object nodes.

    get_posterior(site_id, object_class) -> dict[room_id, PosteriorPublic]
    apply_evidence(site_id, evidence, *, mission_id=None) -> dict[class, dict[room_id, p]]
    list_objects(site_id, object_class=None) -> list[ObjectNodePublic]

Posterior evidence is applied *to the stored value* inside the site's row lock, with the
naive-Bayes updates of `mission.belief`, so two robots searching the same site never lose
each other's updates. The transaction helpers (`_apply_evidence`, `_upsert_object`) are
shared with `storage.mission_repo.MissionRepo.record_step`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

from sqlmodel import Session, col, select

from mission.belief import RoomBelief, update_entered, update_searched, update_seen
from storage.database import Database
from storage.models import (
    Evidence,
    ObjectNode,
    ObjectNodePublic,
    Posterior,
    PosteriorPublic,
    normalize_class,
    utcnow,
)

log = logging.getLogger(__name__)


P_FLOOR = 0.02
P_CEILING = 0.98
"""Evidence never pushes a stored posterior outside [P_FLOOR, P_CEILING]: a room once seen
holding the class stays likely but not certain, so later misses (the object moved) can still
lower it, and a room searched many times stays searchable. (An RSN prior already outside
the band, e.g. 0.01 for a corridor, is kept as it is.)"""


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


class MemoryRepo(Database):
    """The posterior and the object nodes of sites."""

    def list_objects(self, site_id: int, object_class: str | None = None) -> list[ObjectNodePublic]:
        """The site's object nodes (optionally of one class), oldest first."""
        with self._read() as s:
            q = select(ObjectNode).where(ObjectNode.site_id == site_id)
            if object_class is not None:
                q = q.where(ObjectNode.object_class == normalize_class(object_class))
            rows = s.exec(q.order_by(col(ObjectNode.id)))
            return [ObjectNodePublic.model_validate(r) for r in rows]

    def objects_stamp(self, site_id: int) -> tuple[int, int, str, int]:
        """A value that changes whenever the site's object nodes change (count, newest id,
        newest sighting, total sightings): the key of caches built from them."""
        from sqlalchemy import func

        with self._read() as s:
            n, top, last, seen = s.exec(
                select(
                    func.count(col(ObjectNode.id)),
                    func.max(col(ObjectNode.id)),
                    func.max(col(ObjectNode.last_seen)),
                    func.sum(col(ObjectNode.times_seen)),
                ).where(ObjectNode.site_id == site_id)
            ).one()
        return int(n or 0), int(top or 0), str(last or ""), int(seen or 0)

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
