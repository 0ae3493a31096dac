"""Security fixes: `?token=` only on event streams, auth before the body, idempotency per
token and bound to the whole request, site names, local Swagger UI, redacted access log."""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from typing import Any

import httpx
import pytest
from sqlalchemy.exc import IntegrityError

from server.access_log import RedactQueryFilter
from tests.server.conftest import scripted_body
from tests.support import three_room_dict


def test_query_token_only_on_event_streams(db_url: str, live: Any) -> None:
    srv = live(db_url=db_url, mission_body=scripted_body(steps=1))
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


def test_auth_is_checked_before_the_body_is_parsed(db_url: str, live: Any) -> None:
    srv = live(db_url=db_url)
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


def test_idempotency_is_per_token_and_bound_to_the_whole_request(db_url: str, live: Any) -> None:
    srv = live(db_url=db_url, mission_body=scripted_body(steps=1))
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
def test_site_names_are_checked_on_both_databases(db_url: str, live: Any, name: str) -> None:
    srv = live(db_url=db_url)
    doc = {**three_room_dict(), "name": name}
    with srv.client("admin") as c:
        r = c.post("/api/sites", json=doc)
        assert r.status_code == 422, r.text
        assert c.get("/api/sites").json() == []
        ok = c.post("/api/sites", json={**three_room_dict(), "name": "é" * 200})
        assert ok.status_code == 201, ok.text


def test_swagger_ui_is_served_locally(db_url: str, live: Any) -> None:
    srv = live(db_url=db_url)
    page = httpx.get(srv.url + "/docs")
    assert page.status_code == 200
    assert "http://" not in page.text and "https://" not in page.text
    for asset in ("swagger-ui-bundle.js", "swagger-ui.css", "favicon.png"):
        r = httpx.get(f"{srv.url}/docs-assets/{asset}")
        assert r.status_code == 200 and len(r.content) > 100, asset
    assert httpx.get(srv.url + "/openapi.json").json()["components"]["securitySchemes"]


def test_access_log_of_a_live_server_has_no_query_strings(db_url: str, live: Any) -> None:
    """Over real HTTP: uvicorn's access lines for `?token=` requests carry `?[redacted]`
    (the filter `seek serve` installs with `redact_access_log()`)."""
    from server.access_log import redact_access_log

    srv = live(db_url=db_url, mission_body=scripted_body(steps=1))
    site_id = srv.add_site()
    with srv.client("operator") as c:
        mid = c.post("/api/missions", json={"site_id": site_id, "target": "mug"}).json()["id"]
    srv.wait_status(mid, {"succeeded"})
    logger = logging.getLogger("uvicorn.access")
    lines: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            lines.append(record.getMessage())

    handler, level, filters = Keep(), logger.level, list(logger.filters)
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    redact_access_log()
    try:
        secret = srv.tokens["viewer"]
        r = httpx.get(
            f"{srv.url}/api/missions/{mid}/events",
            params={"token": secret, "after": 0},
            headers={"Accept": "text/event-stream"},
            timeout=20,
        )
        assert r.status_code == 200 and "event: result" in r.text
        assert httpx.get(f"{srv.url}/api/sites", params={"token": secret}).status_code == 401
        deadline = time.monotonic() + 5
        while len(lines) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.filters[:] = filters
    assert any(f"/api/missions/{mid}/events?[redacted]" in line for line in lines), lines
    assert any("/api/sites?[redacted]" in line for line in lines), lines
    assert not any(secret in line or "token=" in line for line in lines), lines


@pytest.mark.postgres
def test_same_idempotency_key_on_two_replicas_at_once_is_one_mission(
    postgres_url: str, live: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two API instances on one PostgreSQL database get the same Idempotency-Key (same
    token) at the same moment: both batches find no mission with the key, both INSERT, the
    unique index refuses the second (IntegrityError); its request falls back and answers
    with the winner's mission. Exactly one mission per key; both answers name it."""
    from storage.repo import Store

    a = live(db_url=postgres_url, worker=False)
    b = live(db_url=postgres_url, worker=False)
    site_id = a.add_site()
    token = a.tokens["operator"]  # one token: the key is scoped per token
    # Hold each replica's batch at a barrier so both transactions start together (each
    # then reads "no such key" before either commits), and count the lost races.
    real = Store.create_missions
    barrier = threading.Barrier(2, timeout=10)
    lost: list[str] = []

    def together(self: Any, items: Any) -> Any:
        with contextlib.suppress(threading.BrokenBarrierError):
            barrier.wait()
        try:
            return real(self, items)
        except IntegrityError:
            lost.append(items[0][0].idempotency_key)
            raise

    monkeypatch.setattr(Store, "create_missions", together)
    keys = [f"race-{k}" for k in range(8)]
    answers: dict[str, list[httpx.Response]] = {k: [] for k in keys}

    def post(url: str, key: str) -> None:
        r = httpx.post(
            url + "/api/missions",
            json={"site_id": site_id, "target": "mug", "seed": 7},
            headers={"Authorization": f"Bearer {token}", "Idempotency-Key": key},
            timeout=60,
        )
        answers[key].append(r)

    for key in keys:
        barrier.reset()
        threads = [threading.Thread(target=post, args=(u, key)) for u in (a.url, b.url)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=90)
    monkeypatch.setattr(Store, "create_missions", real)
    for key, (r1, r2) in answers.items():
        assert sorted((r1.status_code, r2.status_code)) == [200, 201], (key, r1.text, r2.text)
        assert r1.json()["id"] == r2.json()["id"], key
    with a.client("viewer") as c:
        listed = c.get("/api/missions", params={"limit": 100}).json()
    assert len(listed) == len(keys)
    assert {m["id"] for m in listed} == {rs[0].json()["id"] for rs in answers.values()}
    assert lost, "no race was lost: the IntegrityError fallback never ran"


def test_access_log_query_strings_are_redacted() -> None:
    record = logging.LogRecord(
        "uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
        ("127.0.0.1:5", "GET", "/api/missions/x/events?token=seek_secret&after=3", "1.1", 200),
        None,
    )  # fmt: skip
    assert RedactQueryFilter().filter(record)
    line = record.getMessage()
    assert "seek_secret" not in line and "/api/missions/x/events?[redacted]" in line
