"""Storage test fixtures: the shared database fixtures (tests/db_fixtures.py) and a demo site."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest


def _db_fixtures() -> ModuleType:
    name = "seek_tests_db_fixtures"
    if name not in sys.modules:
        path = Path(__file__).resolve().parents[1] / "db_fixtures.py"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


_dbf = _db_fixtures()
db_url = _dbf.db_url
store = _dbf.store
sqlite_url = _dbf.sqlite_url
postgres_url = _dbf.postgres_url


@pytest.fixture
def three_room_json(three_room_site: Any) -> dict[str, Any]:
    """The root conftest's three-room site as a site-file dict."""
    return dict(three_room_site.model_dump(mode="json", by_alias=True, exclude_none=True))


@pytest.fixture(scope="session")
def demo_office_json() -> dict[str, Any]:
    from storage.files import SITES_DIR

    return dict(json.loads((SITES_DIR / "demo-office.json").read_text(encoding="utf-8")))
