"""Database fixtures shared by the storage and server tests: SQLite and PostgreSQL runs.

- `db_url`: parametrised over `sqlite` (a file in the test's tmp dir) and `postgresql` (a
  schema of its own in a throwaway database that the test run creates and drops, on the
  server at `SEEK_TEST_POSTGRES_URL`, default
  `postgresql+psycopg://postgres@127.0.0.1:5432/postgres`).
- `store`: a migrated `storage.repo.Store` on `db_url`.
- `sqlite_url` / `postgres_url`: one backend only.

When no PostgreSQL server answers, the PostgreSQL runs are skipped with the reason, except
under `CI=true`, where they fail loudly (CI machines have the server; a silent skip would hide
that the PostgreSQL half never ran).

Tests are not an importable package under `--import-mode=importlib`, so a conftest.py loads
this file by path and re-exports the fixtures (see tests/storage/conftest.py):

    import importlib.util, sys
    from pathlib import Path

    def _db_fixtures():
        name = "seek_tests_db_fixtures"
        if name not in sys.modules:
            path = Path(__file__).resolve().parents[1] / "db_fixtures.py"
            spec = importlib.util.spec_from_file_location(name, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        return sys.modules[name]

    _dbf = _db_fixtures()
    db_url, store = _dbf.db_url, _dbf.store
    sqlite_url, postgres_url = _dbf.sqlite_url, _dbf.postgres_url
"""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

DEFAULT_ADMIN_URL = "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
_probe_cache: dict[str, str | None] = {}


def postgres_admin_url() -> str:
    return os.environ.get("SEEK_TEST_POSTGRES_URL") or DEFAULT_ADMIN_URL


def _libpq(url: str) -> Any:
    from sqlalchemy.engine import make_url

    u = make_url(url)
    return u.set(drivername="postgresql").render_as_string(hide_password=False)


def _probe(url: str) -> str | None:
    """None when the server answers, else why not (cached per process)."""
    if url not in _probe_cache:
        import psycopg

        try:
            with psycopg.connect(_libpq(url), connect_timeout=3, autocommit=True) as conn:
                conn.execute("SELECT 1")
            _probe_cache[url] = None
        except Exception as exc:  # any failure means "no usable server"
            _probe_cache[url] = f"{type(exc).__name__}: {str(exc).strip()[:200]}"
    return _probe_cache[url]


def _require_postgres() -> str:
    admin = postgres_admin_url()
    why = _probe(admin)
    if why is not None:
        msg = f"no PostgreSQL server at {admin} ({why})"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(f"CI=true and {msg}: the PostgreSQL runs are mandatory in CI")
        pytest.skip(f"{msg}; set SEEK_TEST_POSTGRES_URL to run the PostgreSQL half")
    return admin


_run_database: dict[str, str] = {}


def _drop_database(admin: str, name: str) -> None:
    import psycopg

    try:
        with psycopg.connect(_libpq(admin), autocommit=True, connect_timeout=5) as conn:
            conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
    except Exception:  # the server went away; nothing left to clean
        pass


def postgres_database() -> str:
    """URL of this test process's throwaway PostgreSQL database, created on first use and
    dropped when the process exits (one per xdist worker)."""
    import atexit

    import psycopg
    from sqlalchemy.engine import make_url

    admin = _require_postgres()
    if admin not in _run_database:
        name = f"seek_test_{uuid.uuid4().hex[:16]}"
        with psycopg.connect(_libpq(admin), autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        atexit.register(_drop_database, admin, name)
        _run_database[admin] = (
            make_url(admin)
            .set(drivername="postgresql+psycopg", database=name)
            .render_as_string(hide_password=False)
        )
    return _run_database[admin]


@pytest.fixture
def postgres_url() -> Iterator[str]:
    """An empty PostgreSQL schema of its own for this test, inside the run's throwaway database.

    The URL sets `search_path` to the schema, so tables, alembic's version table and every
    query of the test live there; the schema is dropped after the test. (A database per test
    would cost a checkpoint per DROP DATABASE, seconds each.)
    """
    import psycopg
    from sqlalchemy.engine import make_url

    database = postgres_database()
    schema = f"t_{uuid.uuid4().hex[:16]}"
    with psycopg.connect(_libpq(database), autocommit=True) as conn:
        conn.execute(f'CREATE SCHEMA "{schema}"')
    url = make_url(database).update_query_dict({"options": f"-csearch_path={schema}"})
    try:
        yield url.render_as_string(hide_password=False)
    finally:
        with psycopg.connect(_libpq(database), autocommit=True) as conn:
            conn.execute("SET lock_timeout = '10s'")
            conn.execute(f'DROP SCHEMA IF EXISTS "{schema}" CASCADE')


@pytest.fixture
def sqlite_url(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'seek-test.db'}"


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request: pytest.FixtureRequest) -> str:
    """A database URL, once per backend."""
    name = "sqlite_url" if request.param == "sqlite" else "postgres_url"
    return str(request.getfixturevalue(name))


@pytest.fixture
def store(db_url: str) -> Iterator[Any]:
    """A `Store` on a migrated, empty database (both backends)."""
    from storage.repo import Store

    st = Store.open(db_url)
    try:
        yield st
    finally:
        st.close()
