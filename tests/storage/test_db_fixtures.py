"""The PostgreSQL fixture's rule: skipped with a reason locally, a loud failure under CI=true."""

from __future__ import annotations

import socket

import pytest

from tests import db_fixtures


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize(("ci", "outcome"), [("true", "failed"), ("", "skipped")])
def test_no_server_means_skip_or_ci_failure(
    monkeypatch: pytest.MonkeyPatch, ci: str, outcome: str
) -> None:
    monkeypatch.setenv(
        "SEEK_TEST_POSTGRES_URL", f"postgresql+psycopg://x@127.0.0.1:{_closed_port()}/x"
    )
    monkeypatch.setenv("CI", ci)
    expected = pytest.fail.Exception if outcome == "failed" else pytest.skip.Exception
    with pytest.raises(expected) as info:
        db_fixtures._require_postgres()
    assert "no PostgreSQL server at" in str(info.value)
    if outcome == "failed":
        assert "mandatory in CI" in str(info.value)
