"""`seek demo`'s operator token: made once, kept in the data directory, shown again."""

from __future__ import annotations

import stat
from pathlib import Path

from server.cli.demo import TOKEN_FILE, demo_token


def test_demo_reuses_its_operator_token_across_starts(tmp_path: Path) -> None:
    from storage.repo import Store

    db = f"sqlite:///{tmp_path / 'seek.db'}"
    data = tmp_path / "data"
    store = Store.open(db)
    try:
        first, made = demo_token(store, data)
        assert made and store.verify_token(first).role == "operator"
    finally:
        store.close()
    kept = data / TOKEN_FILE
    assert kept.read_text().strip() == first
    assert stat.S_IMODE(kept.stat().st_mode) == 0o600
    # A second start (a new process would open the store again) shows the same token.
    store = Store.open(db)
    try:
        again, made = demo_token(store, data)
        assert (again, made) == (first, False)
        assert len(store.list_tokens()) == 1
        # Revoked: the next start makes a new one and keeps that instead.
        store.revoke_token(store.verify_token(first).id)
        new, made = demo_token(store, data)
        assert made and new != first and kept.read_text().strip() == new
    finally:
        store.close()


def test_a_token_of_another_database_is_replaced(tmp_path: Path) -> None:
    from storage.repo import Store

    data = tmp_path / "data"
    data.mkdir()
    (data / TOKEN_FILE).write_text("seek_not_in_this_database\n")
    store = Store.open(f"sqlite:///{tmp_path / 'other.db'}")
    try:
        token, made = demo_token(store, data)
        assert made and token != "seek_not_in_this_database"
        assert store.verify_token(token) is not None
    finally:
        store.close()
