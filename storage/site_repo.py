"""Sites aggregate: sites, their revisions (site files kept whole) and DSG snapshots.

create_site(name, site_json, *, description=None, note=None, dsg=None) -> SitePublic
add_revision(site_id, site_json, *, note=None, dsg=None) -> SiteRevisionPublic
list_sites();  get_site(id);  get_site_by_name(name);  delete_site(id)
list_revisions(site_id);  get_revision(site_id, number=None)  (None: the current one)
save_dsg(site_id, graph, *, revision_number=None);  latest_dsg(site_id)
"""

from __future__ import annotations

import hashlib
import json
import logging
from typing import Any

from sqlalchemy import Table
from sqlalchemy import select as sa_select
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session, col, select

from storage.database import ConflictError, Database, NotFoundError
from storage.models import (
    DsgSnapshot,
    DsgSnapshotPublic,
    Site,
    SitePublic,
    SiteRevision,
    SiteRevisionPublic,
    SiteRevisionWithFile,
    utcnow,
)

log = logging.getLogger(__name__)


def _site_sha(site_json: dict[str, Any]) -> str:
    return hashlib.sha256(
        json.dumps(site_json, sort_keys=True, separators=(",", ":")).encode("utf-8")
    ).hexdigest()


def _check_site_json(site_json: dict[str, Any]) -> int:
    """Validate a site file with `mission.site`; returns its room count."""
    from mission.site import site_from_dict

    site = site_from_dict(site_json)  # raises SiteError naming every problem
    return len(site.rooms)


MAX_SITE_NAME_CHARS = 200


def check_site_name(name: str) -> str:
    """A site name as stored: 1-200 characters, none of them a control, format (bidi
    overrides, zero-width marks) or line/paragraph separator character, not blank.
    Raises `ValueError` naming the problem (the same on SQLite and PostgreSQL)."""
    import unicodedata

    if not isinstance(name, str) or not name.strip():
        raise ValueError("the site name is empty")
    if len(name) > MAX_SITE_NAME_CHARS:
        raise ValueError(
            f"the site name is {len(name)} characters, the limit is {MAX_SITE_NAME_CHARS}"
        )
    for ch in name:
        if unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"):
            raise ValueError(
                f"the site name contains U+{ord(ch):04X} ({unicodedata.name(ch, 'unnamed')}), "
                "a control or formatting character"
            )
    return name


class SiteRepo(Database):
    """Sites, revisions and DSG snapshots."""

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
        check_site_name(name)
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

    def current_revision_number(self, site_id: int) -> int | None:
        """The site's current revision number, None for an unknown site: one Core read (every
        `POST /api/missions` asks it), no ORM session."""
        t: Table = Site.__table__  # type: ignore[attr-defined]
        row = self._read_row(sa_select(t.c.current_revision).where(t.c.id == site_id))
        return None if row is None else int(row["current_revision"])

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

    def dsg_of_revision(self, site_id: int, number: int) -> DsgSnapshotPublic | None:
        """The DSG snapshot of one revision (None when none was saved)."""
        with self._read() as s:
            rev = _revision(s, site_id, number)
            if rev is None:
                return None
            snap = s.exec(select(DsgSnapshot).where(DsgSnapshot.revision_id == rev.id)).first()
            return None if snap is None else DsgSnapshotPublic.model_validate(snap)

    def latest_dsg(self, site_id: int) -> DsgSnapshotPublic | None:
        """The DSG snapshot of the site's current revision (None when none was saved)."""
        with self._read() as s:
            rev = _revision(s, site_id, None)
            if rev is None:
                return None
            snap = s.exec(select(DsgSnapshot).where(DsgSnapshot.revision_id == rev.id)).first()
            return None if snap is None else DsgSnapshotPublic.model_validate(snap)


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
