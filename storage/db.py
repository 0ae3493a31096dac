"""Database engine: one SQLAlchemy engine from a URL, SQLite by default, PostgreSQL for fleets.

The URL comes from, in order: the caller (`--db URL`), `SEEK_DATABASE_URL`, else a SQLite
file `seek.db` in the data directory (`SEEK_DATA_DIR`, default `~/.local/share/seek`).
The same code runs on both databases; what differs is set up here:

- SQLite: WAL journal (readers never block the writer), `foreign_keys=ON`, a busy timeout,
  and explicit transactions (`BEGIN`, or `BEGIN IMMEDIATE` for writers, see `writer()`),
  so that a read-modify-write holds the database's write lock from its first read and two
  writers can never interleave and lose an update.
- PostgreSQL (`postgresql+psycopg://...`): a pool (no pre-ping, recycled after 30 min);
  reads run in autocommit, writers lock the rows they read (`SELECT ... FOR UPDATE`, done
  in `storage.repo`).

`upgrade(url)` brings a database to the newest alembic revision (`seek db upgrade`).
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url

log = logging.getLogger(__name__)

DEFAULT_DATA_DIR = "~/.local/share/seek"
SQLITE_BUSY_TIMEOUT_MS = 5_000
"""How long one SQLite statement waits for a lock (busy handler); a write retries until
`storage.database.WRITE_DEADLINE_S`."""
MIGRATION_LOCK_ID = 0x5EE4_0001
"""PostgreSQL advisory lock key held while migrating."""
WRITER_OPTION = "seek_writer"
"""Execution option: a connection with this option set starts its SQLite transaction with
`BEGIN IMMEDIATE` (take the write lock up front)."""


def data_dir() -> Path:
    """The data directory: `SEEK_DATA_DIR`, else `~/.local/share/seek` (not created here)."""
    return Path(os.environ.get("SEEK_DATA_DIR") or DEFAULT_DATA_DIR).expanduser()


def default_database_url() -> str:
    """`sqlite:///<data dir>/seek.db`."""
    return f"sqlite:///{data_dir() / 'seek.db'}"


def resolve_database_url(url: str | None = None) -> str:
    """The URL to use: `url` if given, else `SEEK_DATABASE_URL`, else the default SQLite file.

    A bare `postgresql://` URL is given the psycopg (v3) driver, the one installed.
    Raises `ValueError` naming the URL when it cannot be parsed.
    """
    chosen = url or os.environ.get("SEEK_DATABASE_URL") or default_database_url()
    try:
        parsed = make_url(chosen)
    except Exception as exc:  # sqlalchemy raises ArgumentError with a terse message
        raise ValueError(f"database URL {chosen!r} is not a valid SQLAlchemy URL: {exc}") from exc
    if parsed.drivername in ("postgresql", "postgres"):
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() not in ("sqlite", "postgresql"):
        raise ValueError(
            f"database URL {chosen!r}: backend {parsed.get_backend_name()!r} is not supported "
            "(use sqlite:///FILE or postgresql+psycopg://...)"
        )
    return parsed.render_as_string(hide_password=False)


def is_sqlite(engine: Engine) -> bool:
    return engine.dialect.name == "sqlite"


def make_engine(
    url: str | None = None,
    *,
    echo: bool = False,
    busy_timeout_ms: int = SQLITE_BUSY_TIMEOUT_MS,
    synchronous_commit: bool = True,
) -> Engine:
    """An engine for `url` (resolved with `resolve_database_url`), configured as above.

    For a SQLite file the parent directory is created. In-memory SQLite is refused: every
    connection would get its own empty database.
    """
    resolved = resolve_database_url(url)
    parsed = make_url(resolved)
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database or ""
        if database in ("", ":memory:") or database.startswith("file::memory:"):
            raise ValueError(
                f"database URL {resolved!r}: in-memory SQLite is not supported; give a file path"
            )
        Path(database).expanduser().parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(
            resolved,
            echo=echo,
            connect_args={"timeout": busy_timeout_ms / 1000, "check_same_thread": False},
        )
        _configure_sqlite(engine, busy_timeout_ms)
        return engine
    # No pre-ping: it is one more round trip per checkout, every transaction (tens of ms per
    # request on a loaded host). A connection the server closed fails its one use and is
    # dropped from the pool (SQLAlchemy invalidates it); recycling keeps them young.
    engine = create_engine(
        resolved, echo=echo, pool_pre_ping=False, pool_recycle=1800, pool_size=5, max_overflow=10
    )
    if not synchronous_commit:
        # A commit returns before its WAL record is flushed to disk (PostgreSQL flushes within
        # 3 x wal_writer_delay, 0.6 s by default): no fsync wait per commit, and the disk is
        # left to the API's commits. A PostgreSQL or host crash may lose the last ~0.6 s of
        # these commits (never corrupts); a crash of this process loses nothing.
        @event.listens_for(engine, "connect")
        def _async_commit(dbapi_connection: Any, _record: Any) -> None:
            with dbapi_connection.cursor() as cur:
                cur.execute("SET synchronous_commit TO off")
            dbapi_connection.commit()

    return engine


def _configure_sqlite(engine: Engine, busy_timeout_ms: int = SQLITE_BUSY_TIMEOUT_MS) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy, not pysqlite, decide where transactions begin (see "begin" below).
        dbapi_connection.isolation_level = None
        cur = dbapi_connection.cursor()
        cur.execute("PRAGMA journal_mode=WAL")
        cur.execute("PRAGMA foreign_keys=ON")
        cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_ms)}")
        cur.execute("PRAGMA synchronous=NORMAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn: Any) -> None:
        if conn.get_execution_options().get(WRITER_OPTION):
            conn.exec_driver_sql("BEGIN IMMEDIATE")
        else:
            conn.exec_driver_sql("BEGIN")


def writer(engine: Engine) -> Engine:
    """The same engine (same pool) whose transactions take SQLite's write lock at BEGIN.

    On PostgreSQL the option is ignored; there the repository locks rows explicitly.
    """
    return engine.execution_options(**{WRITER_OPTION: True})


def alembic_config(url: str) -> Any:
    """An alembic `Config` for the migrations shipped in `storage/migrations/`."""
    from alembic.config import Config

    here = Path(__file__).resolve().parent / "migrations"
    cfg = Config(str(here / "alembic.ini"))
    cfg.set_main_option("script_location", str(here))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str | None = None, revision: str = "head") -> str:
    """Migrate the database at `url` to `revision` (default the newest); returns the URL used."""
    from alembic import command

    resolved = resolve_database_url(url)
    engine = make_engine(resolved)
    try:
        cfg = alembic_config(resolved)
        # Two processes may migrate the same fresh database at once (a server and a CLI):
        # SQLite takes its write lock at BEGIN IMMEDIATE, PostgreSQL an advisory lock.
        with writer(engine).begin() as connection:
            if engine.dialect.name == "postgresql":
                connection.exec_driver_sql(f"SELECT pg_advisory_xact_lock({MIGRATION_LOCK_ID})")
            cfg.attributes["connection"] = connection
            command.upgrade(cfg, revision)
    finally:
        engine.dispose()
    log.info("database %s upgraded to %s", make_url(resolved).render_as_string(), revision)
    return resolved


def current_revision(engine: Engine) -> str | None:
    """The alembic revision the database is at (None when never migrated)."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def head_revision() -> str | None:
    """The newest alembic revision shipped with this code."""
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(alembic_config("sqlite://")).get_current_head()
