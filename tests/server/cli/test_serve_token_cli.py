"""`seek token ...` and `seek serve` first start (database created, admin token printed once)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from typer.testing import CliRunner

from server.cli.main import app
from tests.support import three_room_dict

runner = CliRunner()


def test_token_create_prints_once_and_stores_only_a_hash(tmp_path: Path) -> None:
    from storage.repo import Store, hash_token

    db = f"sqlite:///{tmp_path / 't.db'}"
    res = runner.invoke(app, ["token", "create", "--role", "operator", "--name", "ci", "--db", db])
    assert res.exit_code == 0, res.output
    token = res.stdout.strip().splitlines()[0]
    assert token.startswith("seek_") and len(token) > 30
    store = Store.open(db)
    try:
        rec = store.verify_token(token)
        assert rec is not None and rec.role == "operator" and rec.name == "ci"
        raw = store.engine.raw_connection()
        try:
            rows = raw.execute("SELECT token_hash FROM api_token").fetchall()
        finally:
            raw.close()
        assert rows == [(hash_token(token),)]
    finally:
        store.close()
    listed = runner.invoke(app, ["token", "list", "--db", db])
    assert listed.exit_code == 0 and token not in listed.stdout and "operator" in listed.stdout
    header = next(ln for ln in listed.stdout.splitlines() if "role" in ln)
    assert all(col in header for col in ("id", "name", "starts with", "created", "revoked"))
    revoked = runner.invoke(app, ["token", "revoke", "1", "--db", db])
    assert revoked.exit_code == 0
    assert runner.invoke(app, ["token", "revoke", "99", "--db", db]).exit_code == 1


def test_token_create_refuses_a_bad_role_or_url(tmp_path: Path) -> None:
    db = f"sqlite:///{tmp_path / 't.db'}"
    res = runner.invoke(app, ["token", "create", "--role", "root", "--db", db])
    assert res.exit_code == 2 and "--role" in res.output
    res = runner.invoke(app, ["token", "create", "--role", "viewer", "--db", "mysql://x/y"])
    assert res.exit_code == 2 and "not supported" in res.output


def test_ensure_admin_token_once(tmp_path: Path) -> None:
    from server.cli.serve import ensure_admin_token
    from server.settings import Settings
    from storage.repo import Store

    store = Store.open(f"sqlite:///{tmp_path / 'a.db'}")
    try:
        first = ensure_admin_token(store, Settings())
        assert first is not None and store.verify_token(first).role == "admin"
        assert ensure_admin_token(store, Settings()) is None
        other = Store.open(f"sqlite:///{tmp_path / 'b.db'}")
        try:
            assert ensure_admin_token(other, Settings(admin_token="seek_from_env")) is None
            assert other.list_tokens() == []
        finally:
            other.close()
    finally:
        store.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _run_serve(tmp_path: Path, db: str, port: int) -> tuple[str, bool]:
    """Start `seek serve`, wait for /health, stop it; (stderr, health answered)."""
    site = tmp_path / "site.json"
    site.write_text(json.dumps(three_room_dict()))
    env = {**os.environ, "SEEK_DATA_DIR": str(tmp_path / "data"), "HF_HUB_OFFLINE": "1"}
    env.pop("SEEK_ADMIN_TOKEN", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "server.cli.main", "serve", "--db", db, "--port", str(port),
         "--site", str(site)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    ok = False
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                ok = httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200
            except httpx.HTTPError:
                ok = False
            if ok:
                break
            time.sleep(0.2)
        time.sleep(0.5)
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=30)
    return err.decode(), ok


@pytest.mark.slow
def test_serve_first_start_creates_db_and_prints_admin_token_once(tmp_path: Path) -> None:
    db_file = tmp_path / "fresh" / "seek.db"
    db = f"sqlite:///{db_file}"
    port = _free_port()
    err, ok = _run_serve(tmp_path, db, port)
    assert ok, err[-2000:]
    assert db_file.exists()
    lines = [ln for ln in err.splitlines() if "admin token" in ln]
    assert len(lines) == 1, err[-2000:]
    token = lines[0].split()[-1]
    from storage.repo import Store

    store = Store.open(db)
    try:
        assert store.verify_token(token).role == "admin"
        assert [s.name for s in store.list_sites()] == ["three rooms"]
    finally:
        store.close()
    err2, ok2 = _run_serve(tmp_path, db, port)
    assert ok2 and "admin token" not in err2
