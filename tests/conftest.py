"""Shared fixtures: small sites built in code, and an isolated data directory per test."""

from __future__ import annotations

from typing import Any

import pytest

from mission.site import Site, site_from_dict
from tests.support import three_room_dict


@pytest.fixture(autouse=True)
def _isolated_data_dir(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Tests never touch a user's real data directory."""
    monkeypatch.setenv("SEEK_DATA_DIR", str(tmp_path_factory.mktemp("seek-data")))
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")


@pytest.fixture
def three_room_site() -> Site:
    return site_from_dict(three_room_dict())


@pytest.fixture(scope="session")
def target_resolver() -> Any:
    """The target resolver (MiniLM), loaded once per test process before any server starts:
    a mission's POST resolves its target, and a first load inside a request would outlast
    the clients' timeouts (the product preloads it with `preload_rsn`)."""
    from storage.vocabulary_store import load_resolver

    return load_resolver()
