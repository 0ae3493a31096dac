"""Engine set-up and migrations: URL resolution, SQLite pragmas, alembic schema == models."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import text

from storage import db


def test_default_url_is_a_file_in_the_data_dir(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("SEEK_DATABASE_URL", raising=False)
    monkeypatch.setenv("SEEK_DATA_DIR", str(tmp_path / "data"))
    assert db.resolve_database_url() == f"sqlite:///{tmp_path / 'data' / 'seek.db'}"
    monkeypatch.delenv("SEEK_DATA_DIR")
    assert db.data_dir() == Path("~/.local/share/seek").expanduser()
    monkeypatch.setenv("SEEK_DATABASE_URL", "postgresql://u@h/x")
    assert db.resolve_database_url() == "postgresql+psycopg://u@h/x"
    assert db.resolve_database_url("sqlite:////tmp/a.db") == "sqlite:////tmp/a.db"


@pytest.mark.parametrize(
    ("url", "match"),
    [("not a url", "not a valid"), ("mysql://x/y", "not supported"), ("sqlite://", "in-memory")],
)
def test_bad_urls_are_refused_by_name(url: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        db.make_engine(url)


def test_sqlite_pragmas(tmp_path: Path) -> None:
    engine = db.make_engine(f"sqlite:///{tmp_path / 'sub' / 'x.db'}")
    with engine.connect() as conn:
        assert conn.execute(text("PRAGMA journal_mode")).scalar() == "wal"
        assert conn.execute(text("PRAGMA foreign_keys")).scalar() == 1
        assert conn.execute(text("PRAGMA busy_timeout")).scalar() == db.SQLITE_BUSY_TIMEOUT_MS
    assert (tmp_path / "sub" / "x.db").exists()
    engine.dispose()


def test_migrations_build_exactly_the_models(db_url: str) -> None:
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext
    from sqlmodel import SQLModel

    import storage.models  # noqa: F401

    db.upgrade(db_url)
    engine = db.make_engine(db_url)
    try:
        assert db.current_revision(engine) == db.head_revision()
        with engine.connect() as conn:
            ctx = MigrationContext.configure(conn, opts={"compare_type": True})
            diff = compare_metadata(ctx, SQLModel.metadata)
        assert diff == []
        db.upgrade(db_url)  # idempotent
    finally:
        engine.dispose()


def test_foreign_keys_are_enforced(db_url: str) -> None:
    from sqlalchemy.exc import IntegrityError

    db.upgrade(db_url)
    engine = db.make_engine(db_url)
    try:
        with pytest.raises(IntegrityError), engine.begin() as conn:
            conn.execute(
                text(
                    "INSERT INTO posterior (object_class, room_id, p, p_visible, site_id, "
                    "p_prior, n_entered, n_searched, n_seen, version, updated_at) VALUES "
                    "('mug', 'r', 0.5, 0.5, 424242, 0.5, 0, 0, 0, 1, CURRENT_TIMESTAMP)"
                )
            )
    finally:
        engine.dispose()


def test_migrations_go_down_and_up_again(db_url: str) -> None:
    from alembic import command
    from sqlalchemy import inspect

    db.upgrade(db_url)
    engine = db.make_engine(db_url)
    try:
        with engine.begin() as conn:
            cfg = db.alembic_config(db_url)
            cfg.attributes["connection"] = conn
            command.downgrade(cfg, "base")
        assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
        assert db.current_revision(engine) is None
        db.upgrade(db_url)
        assert "mission_event" in inspect(engine).get_table_names()
    finally:
        engine.dispose()


def test_concurrent_upgrades_of_a_fresh_database(db_url: str) -> None:
    import threading

    errors: list[BaseException] = []
    barrier = threading.Barrier(3)

    def run() -> None:
        try:
            barrier.wait()
            db.upgrade(db_url)
        except BaseException as exc:  # surfaced below
            errors.append(exc)

    threads = [threading.Thread(target=run) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
    assert not errors, errors
    engine = db.make_engine(db_url)
    try:
        assert db.current_revision(engine) == db.head_revision()
    finally:
        engine.dispose()


@pytest.mark.postgres
def test_worker_engines_commit_without_waiting_for_the_fsync(postgres_url: str) -> None:
    """`synchronous_commit=False` (the `seek worker`'s store) sets it off on every pooled
    connection; the default (the API's store) keeps PostgreSQL's synchronous commit."""
    for flag, want in ((False, "off"), (True, "on")):
        engine = db.make_engine(postgres_url, synchronous_commit=flag)
        try:
            for _ in range(2):  # a second checkout of the pooled connection keeps it
                with engine.connect() as conn:
                    assert conn.execute(text("SHOW synchronous_commit")).scalar() == want
        finally:
            engine.dispose()
