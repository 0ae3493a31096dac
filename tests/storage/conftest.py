"""Storage test fixtures: the shared database fixtures (tests/db_fixtures.py) and a demo site."""

from __future__ import annotations

import json
from typing import Any

import pytest

from tests.db_fixtures import db_url, postgres_url, sqlite_url, store  # noqa: F401 (fixtures)


@pytest.fixture
def three_room_json(three_room_site: Any) -> dict[str, Any]:
    """The root conftest's three-room site as a site-file dict."""
    return dict(three_room_site.model_dump(mode="json", by_alias=True, exclude_none=True))


@pytest.fixture(scope="session")
def demo_office_json() -> dict[str, Any]:
    from storage.files import SITES_DIR

    return dict(json.loads((SITES_DIR / "demo-office.json").read_text(encoding="utf-8")))
