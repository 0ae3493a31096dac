"""Security fixes: `?token=` only on event streams, auth before the body, idempotency per
token and bound to the whole request, site names, local Swagger UI, redacted access log."""

from __future__ import annotations

import logging
from typing import Any

import httpx
import pytest

from server.access_log import RedactQueryFilter
from tests.server.conftest import scripted_body
from tests.support import three_room_dict


def test_query_token_only_on_event_streams(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=1))
    site_id = srv.add_site()
    with srv.client("operator") as c:
        mid = c.post("/api/missions", json={"site_id": site_id, "target": "mug"}).json()["id"]
    srv.wait_status(mid, {"succeeded"})
    admin = {"token": srv.tokens["admin"]}
    assert (
        httpx.post(srv.url + "/api/sites", params=admin, json=three_room_dict()).status_code == 401
    )
    assert httpx.get(srv.url + "/api/sites", params=admin).status_code == 401
    assert httpx.get(f"{srv.url}/api/missions/{mid}", params=admin).status_code == 401
    viewer = {"token": srv.tokens["viewer"]}
    r = httpx.get(
        f"{srv.url}/api/missions/{mid}/events",
        params=viewer,
        headers={"Accept": "text/event-stream"},
        timeout=20,
    )
    assert r.status_code == 200 and "event: result" in r.text


def test_auth_is_checked_before_the_body_is_parsed(live: Any) -> None:
    srv = live()
    bad = b'{"site_id": 1, "target": '
    r = httpx.post(
        srv.url + "/api/missions", content=bad, headers={"Content-Type": "application/json"}
    )
    assert r.status_code == 401
    r = httpx.post(
        srv.url + "/api/missions",
        content=bad,
        headers={"Content-Type": "application/json", **srv.auth("viewer")},
    )
    assert r.status_code == 403
    r = httpx.post(
        srv.url + "/api/missions",
        content=bad,
        headers={"Content-Type": "application/json", **srv.auth("operator")},
    )
    assert r.status_code == 422


def test_idempotency_is_per_token_and_bound_to_the_whole_request(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=1))
    site_id = srv.add_site()
    body = {"site_id": site_id, "target": "mug", "seed": 1, "start": {"room": "r-hall"}}
    h = {"Idempotency-Key": "k-1"}
    with srv.client("operator") as c:
        first = c.post("/api/missions", json=body, headers=h)
        assert first.status_code == 201
        assert c.post("/api/missions", json=body, headers=h).json()["id"] == first.json()["id"]
        for other in (
            {**body, "seed": 2},
            {**body, "start": {"room": "r-kitchen"}},
            {**body, "start": {"pose": {"x": 8.0, "y": 2.0}}},
            {**body, "method": "random"},
        ):
            r = c.post("/api/missions", json=other, headers=h)
            assert r.status_code == 422, other
            assert "k-1" in r.text and "another request" in r.text
    # the same key from another token is another mission
    plain, _ = srv.app.state.seek.store.create_token("second operator", "operator")
    r = httpx.post(
        srv.url + "/api/missions", json=body, headers={**h, "Authorization": f"Bearer {plain}"}
    )
    assert r.status_code == 201 and r.json()["id"] != first.json()["id"]


@pytest.mark.parametrize(
    "name",
    [
        "x" * 201,
        "nul\x00name",
        "esc\x1b[31m",
        "bidi\u202eevil",
        "two\nlines",
        "zero\u200bwidth",
        " ",
    ],
)
def test_site_names_are_checked_on_both_databases(live: Any, db_url: str, name: str) -> None:
    srv = live(db_url=db_url)
    doc = {**three_room_dict(), "name": name}
    with srv.client("admin") as c:
        r = c.post("/api/sites", json=doc)
        assert r.status_code == 422, r.text
        assert c.get("/api/sites").json() == []
        ok = c.post("/api/sites", json={**three_room_dict(), "name": "é" * 200})
        assert ok.status_code == 201, ok.text


def test_swagger_ui_is_served_locally(live: Any) -> None:
    srv = live()
    page = httpx.get(srv.url + "/docs")
    assert page.status_code == 200
    assert "http://" not in page.text and "https://" not in page.text
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css", "favicon.png"):
        r = httpx.get(f"{srv.url}/docs-assets/{asset}")
        assert r.status_code == 200 and len(r.content) > 100, asset
    assert httpx.get(srv.url + "/openapi.json").json()["components"]["securitySchemes"]


def test_access_log_query_strings_are_redacted() -> None:
    record = logging.LogRecord(
        "uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", "/api/missions/x/events?token=seek_secret&after=3", "1.1", 200),
        None,
    )  # fmt: skip
    assert RedactQueryFilter().filter(record)
    line = record.getMessage()
    assert "seek_secret" not in line and "/api/missions/x/events?[redacted]" in line
