"""Database access shared by the storage aggregates: one engine, short transactions, errors.

`Database(engine)` (or `Database.open(url)`, which makes the engine and migrates) gives every
aggregate repository (`storage.site_repo`, `storage.memory_repo`, `storage.mission_repo`,
`storage.fleet_repo`, `storage.token_repo`) its sessions: `_read()` for a read transaction,
`_write(fn)` for a write transaction retried on lock time-outs and deadlocks. Methods return
`...Public` models (plain values, safe after the transaction), so repositories can be shared
by threads.

Errors: `NotFoundError` (unknown id), `ConflictError` (duplicate name or step, bad status
transition), `ValueError` for invalid input, `DatabaseBusyError` when the write lock could
not be taken within `write_deadline_s`; a failed call writes nothing.

Concurrency: writers run in `BEGIN IMMEDIATE` transactions on SQLite (the write lock is
held from the first read, so read-modify-write cycles cannot interleave) and lock the rows
they read with `SELECT ... FOR UPDATE` on PostgreSQL (the site row for posterior and object
updates, the mission row for events), always in the order mission, then site.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, Self, TypeVar

from sqlalchemy import Engine, func
from sqlalchemy.exc import OperationalError
from sqlmodel import Session, select

from storage import db
from storage.models import (
    Mission,
    MissionEvent,
    Site,
)

log = logging.getLogger(__name__)

T = TypeVar("T")


class StoreError(Exception):
    """Base class of the store's errors."""


class NotFoundError(StoreError, KeyError):
    """An id that is not in the database."""

    def __str__(self) -> str:  # KeyError quotes its argument; keep the sentence readable
        return str(self.args[0]) if self.args else "not found"


class ConflictError(StoreError, ValueError):
    """A write that contradicts what is stored (duplicate name or step, bad transition)."""


class DatabaseBusyError(StoreError):
    """No write lock within `Database.write_deadline_s`: another connection holds it (on
    SQLite, one writer at a time for every process; a stuck process holds it until it
    dies). The API answers 503; nothing was written."""


WRITE_DEADLINE_S = 15.0
"""How long a write keeps retrying lock time-outs and deadlocks before `DatabaseBusyError`
(SQLite waits up to `storage.db.SQLITE_BUSY_TIMEOUT_MS` per attempt): a request or a worker
gets a clear error in bounded time instead of waiting for a lock that may never be freed."""


def _is_transient(exc: OperationalError) -> bool:
    text = str(exc.orig).lower() if exc.orig is not None else str(exc).lower()
    return any(
        s in text
        for s in ("database is locked", "deadlock detected", "could not serialize", "busy")
    )


def notify_at_commit(s: Session, channel: str, payload: str) -> None:
    """PostgreSQL `NOTIFY channel, payload` when this write transaction commits (nothing on
    SQLite, where listeners poll). Collected and sent in ONE statement just before the
    commit, however many events the transaction appended (was a round trip per event)."""
    if s.get_bind().dialect.name == "postgresql":
        s.info.setdefault("seek_notify", set()).add((channel, payload))


def _send_notifies(s: Session) -> None:
    pending = s.info.pop("seek_notify", None)
    if not pending:
        return
    from sqlalchemy import text

    chans, payloads = zip(*sorted(pending), strict=True)
    s.execute(
        text(
            "SELECT pg_notify(c, p) FROM unnest(CAST(:c AS text[]), CAST(:p AS text[])) AS t(c, p)"
        ),
        {"c": list(chans), "p": list(payloads)},
    )


class Database:
    """One engine and its transactions; the base of every aggregate repository."""

    def __init__(self, engine: Engine, *, write_deadline_s: float = WRITE_DEADLINE_S) -> None:
        self.engine = engine
        self.write_deadline_s = write_deadline_s
        self._writer = db.writer(engine)
        self.dialect = engine.dialect.name
        # PostgreSQL reads run without BEGIN/COMMIT (two round trips fewer each): under READ
        # COMMITTED every statement takes its own snapshot anyway, so a read transaction
        # gives nothing more; SQLite keeps its BEGIN (a WAL snapshot for the whole read).
        self._reader = (
            engine.execution_options(isolation_level="AUTOCOMMIT")
            if self.dialect == "postgresql"
            else engine
        )

    @classmethod
    def open(
        cls, url: str | None = None, *, migrate: bool = True, synchronous_commit: bool = True
    ) -> Self:
        """Engine for `url` (`storage.db.resolve_database_url`), migrated to the newest schema.
        `synchronous_commit=False`: see `storage.db.make_engine`."""
        resolved = db.resolve_database_url(url)
        if migrate:
            db.upgrade(resolved)
        return cls(db.make_engine(resolved, synchronous_commit=synchronous_commit))

    def close(self) -> None:
        self.engine.dispose()

    # -- sessions ----------------------------------------------------------------
    @contextmanager
    def _read(self) -> Iterator[Session]:
        with Session(self._reader, expire_on_commit=False) as s, s.begin():
            yield s

    def _read_row(self, stmt: Any) -> dict[str, Any] | None:
        """The first row of a SQLAlchemy Core `stmt` as a dict (None when there is none),
        without an ORM session: no identity map, no model instances (the API's hot reads,
        about a third of an ORM `Session.get`'s CPU). Same transaction rules as `_read`."""
        with self._reader.connect() as c:
            row = c.execute(stmt).mappings().first()
            return None if row is None else dict(row)

    def _write(self, fn: Callable[[Session], T]) -> T:
        """Run `fn` in one write transaction; lock time-outs and deadlocks are retried until
        `write_deadline_s` has passed, then `DatabaseBusyError`."""
        t0 = time.monotonic()
        attempt = 0
        while True:
            attempt += 1
            try:
                with Session(self._writer, expire_on_commit=False) as s:
                    with s.begin():
                        result = fn(s)
                        _send_notifies(s)
                        return result
            except OperationalError as exc:
                if not _is_transient(exc):
                    raise
                waited = time.monotonic() - t0
                if waited >= self.write_deadline_s:
                    raise DatabaseBusyError(
                        f"the database is busy: no write lock after {waited:.1f} s and "
                        f"{attempt} attempts ({exc.orig}); another process holds it"
                    ) from exc
                log.warning("write retried after %s (attempt %d)", exc.orig, attempt)
                time.sleep(min(0.05 * attempt, 0.5))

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

    # -- counts (health, metrics) ---------------------------------------------------
    def count(self, table: str) -> int:
        models = {"site": Site, "mission": Mission, "mission_event": MissionEvent}
        with self._read() as s:
            return int(s.exec(select(func.count()).select_from(models[table])).one())
