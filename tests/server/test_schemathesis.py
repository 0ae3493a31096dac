"""Property-based API run: schemathesis generates requests from the server's own OpenAPI
(valid and invalid ones, a bounded number per operation) against the real uvicorn server,
with an admin token, and no response may be a 5xx."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from tests.server.conftest import LiveServer, scripted_body

MAX_EXAMPLES = 25


@pytest.fixture(scope="module")
def api_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    from server.app import create_app
    from server.settings import Settings

    tmp = tmp_path_factory.mktemp("schemathesis")
    cfg = Settings(
        database_url=f"sqlite:///{tmp / 'api.db'}",
        data_dir=tmp,
        mission_pace=50.0,
        max_body_bytes=256 * 1024,
    )
    srv = LiveServer(create_app(cfg, mission_body=scripted_body(steps=1))).start()
    srv.add_site()  # site 1 exists, so generated site ids sometimes hit a real site
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def api_schema(api_server: LiveServer) -> Any:
    return schemathesis.openapi.from_url(f"{api_server.url}/openapi.json")


def test_no_server_errors(api_schema: Any, api_server: LiveServer) -> None:
    from hypothesis import given
    from hypothesis.errors import Unsatisfiable
    from schemathesis import GenerationMode

    failures: list[str] = []
    skipped: list[str] = []
    operations = [r.ok() for r in api_schema.get_all_operations()]
    assert len(operations) >= 10
    for op in operations:
        for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):

            @given(case=op.as_strategy(generation_mode=mode))
            @settings(
                max_examples=MAX_EXAMPLES,
                deadline=None,
                suppress_health_check=list(HealthCheck),
                derandomize=True,
                database=None,
            )
            def run(case: Any) -> None:
                response = case.call(headers=api_server.auth("admin"), timeout=30)
                if response.status_code >= 500:
                    failures.append(
                        f"{case.method} {case.formatted_path} -> {response.status_code}: "
                        f"{response.text[:200]}"
                    )

            try:
                run()
            except Unsatisfiable:
                # Nothing to break (e.g. GET /health has no parameters): no negative cases.
                assert mode == GenerationMode.NEGATIVE, op.label
                skipped.append(op.label)
    assert not failures, "\n".join(failures[:20])
    with api_server.client("viewer") as c:
        assert c.get("/health").status_code == 200
