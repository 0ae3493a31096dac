"""`server.hot_path`: POST /api/missions and GET /api/missions/{id} answered without FastAPI's
request handling give the same answers as through FastAPI (`hot_path=False`), field by
field, over real HTTP through uvicorn; requests it does not take (invalid bodies, other
content types, bad headers, too large) get FastAPI's own answers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.support import three_room_dict

VOLATILE = {"id", "created_at"}


def _pair(live: Any, tmp_path: Path, **kw: Any) -> tuple[Any, Any]:
    fast = live(db_url=f"sqlite:///{tmp_path / 'fast.db'}", worker=False, hot_path=True, **kw)
    slow = live(db_url=f"sqlite:///{tmp_path / 'slow.db'}", worker=False, hot_path=False, **kw)
    assert fast.add_site() == slow.add_site()
    return fast, slow


def _send(srv: Any, role: str | None, method: str, path: str, **kw: Any) -> httpx.Response:
    headers = {**(srv.auth(role) if role else {}), **kw.pop("headers", {})}
    with httpx.Client(base_url=srv.url, timeout=30.0) as c:
        return c.request(method, path, headers=headers, **kw)


def _same(a: httpx.Response, b: httpx.Response, *, ids: tuple[str, str] | None = None) -> None:
    """Same status, content type, header names and body (mission ids and creation times
    aside: `ids` = (fast id, slow id) are the same mission on the two servers)."""
    assert a.status_code == b.status_code, (a.text, b.text)
    assert a.headers.get("content-type") == b.headers.get("content-type")
    assert sorted(a.headers.keys()) == sorted(b.headers.keys())
    text_a, text_b = a.text, b.text
    if ids is not None:
        text_b = text_b.replace(ids[1], ids[0])
    if a.status_code in (200, 201):
        da, db = a.json(), b.json()
        assert set(da) == set(db)
        for field in da:
            if field in VOLATILE:
                assert type(da[field]) is type(db[field]), field
            else:
                assert da[field] == db[field], field
    else:
        assert text_a == text_b


BODY: dict[str, Any] = {"site_id": 1, "target": "fire extinguisher", "seed": 3}


def test_hot_routes_answer_as_fastapi_does(live: Any, tmp_path: Path) -> None:
    fast, slow = _pair(live, tmp_path)
    both = (fast, slow)

    created = [_send(s, "operator", "POST", "/api/missions", json=BODY) for s in both]
    _same(*created)
    assert created[0].status_code == 201
    ids = (created[0].json()["id"], created[1].json()["id"])
    got = [_send(s, "viewer", "GET", f"/api/missions/{i}") for s, i in zip(both, ids, strict=True)]
    _same(*got, ids=ids)
    assert got[0].json()["status"] == "queued"
    assert {k: v for k, v in got[0].json().items() if k != "created_at"} == {
        k: v for k, v in created[0].json().items() if k != "created_at"
    }

    key = {"Idempotency-Key": "order-17"}
    first = [_send(s, "operator", "POST", "/api/missions", json=BODY, headers=key) for s in both]
    _same(*first)
    key_ids = (first[0].json()["id"], first[1].json()["id"])
    replay = [_send(s, "operator", "POST", "/api/missions", json=BODY, headers=key) for s in both]
    _same(*replay, ids=key_ids)
    assert replay[0].status_code == 200 and replay[0].json()["id"] == key_ids[0]
    other = {**BODY, "seed": 4}
    refused = [_send(s, "operator", "POST", "/api/missions", json=other, headers=key) for s in both]
    _same(*refused)
    assert refused[0].status_code == 422

    cases: list[tuple[str | None, str, str, dict[str, Any]]] = [
        ("operator", "POST", "/api/missions", {"json": {"site_id": 1}}),  # no target
        ("operator", "POST", "/api/missions", {"json": {**BODY, "extra": 1}}),
        ("operator", "POST", "/api/missions", {"json": {**BODY, "site_id": 99}}),  # 404
        ("operator", "POST", "/api/missions", {"json": {**BODY, "start": {"room": "attic"}}}),
        (
            "operator",
            "POST",
            "/api/missions",
            {"json": {**BODY, "start": {"pose": {"x": 500.0, "y": 500.0}}}},
        ),
        ("operator", "POST", "/api/missions", {"json": [1, 2]}),
        ("operator", "POST", "/api/missions", {"content": b"{not json"}),
        (
            "operator",
            "POST",
            "/api/missions",
            {"content": b'{"site_id": 1}', "headers": {"Content-Type": "application/json"}},
        ),
        (
            "operator",
            "POST",
            "/api/missions",
            {"content": b"site_id=1", "headers": {"Content-Type": "text/plain"}},
        ),
        ("operator", "POST", "/api/missions", {"json": BODY, "headers": {"Idempotency-Key": ""}}),
        (
            "operator",
            "POST",
            "/api/missions",
            {"json": BODY, "headers": {"Idempotency-Key": "a b"}},
        ),
        (
            "operator",
            "POST",
            "/api/missions",
            {"json": BODY, "headers": {"Idempotency-Key": "k" * 201}},
        ),
        ("viewer", "POST", "/api/missions", {"json": BODY}),  # 403
        (None, "POST", "/api/missions", {"json": BODY}),  # 401
        ("viewer", "GET", "/api/missions/" + "f" * 32, {}),  # 404
        ("viewer", "GET", "/api/missions/" + "f" * 65, {}),  # 422
        ("viewer", "GET", "/api/missions/abc/", {}),
        (None, "GET", f"/api/missions/{ids[0]}", {}),
    ]
    served = dict(fast.app.state.seek.hot_path_served)
    assert served == {"GET": 1, "POST": 4}  # the hot path answered the plain requests
    assert slow.app.state.seek.hot_path_served == {"GET": 0, "POST": 0}
    for role, method, path, kw in cases:
        a = _send(fast, role, method, path, **kw)
        b = _send(slow, role, method, path, **kw)
        _same(a, b)
        assert a.status_code >= 300, (method, path, kw, a.text)  # none taken by the hot path

    # the route's own refusals (unknown site or mission, a start room or pose not on the
    # site) came through the hot path; everything else went through FastAPI
    assert fast.app.state.seek.hot_path_served == {"GET": 2, "POST": 7}
    assert _send(fast, None, "GET", "/openapi.json").json() == (
        _send(slow, None, "GET", "/openapi.json").json()
    )
    metrics = _send(fast, "viewer", "GET", "/metrics").text
    for route, status in (("/api/missions", "201"), ("/api/missions/{mission_id}", "200")):
        line = (
            f'seek_http_request_duration_seconds_count{{method="{method_of(route)}",'
            f'route="{route}",status="{status}"}}'
        )
        assert line in metrics


def method_of(route: str) -> str:
    return "POST" if route == "/api/missions" else "GET"


def test_body_limit_and_chunked_bodies_take_fastapis_path(live: Any, tmp_path: Path) -> None:
    fast, slow = _pair(live, tmp_path, max_body_bytes=4096)
    big = {**BODY, "target_class": None, "prior": [{"object": "x" * 100, "room": "kitchen",
                                                     "p": 0.5}] * 40}  # fmt: skip
    a = _send(fast, "operator", "POST", "/api/missions", json=big)
    b = _send(slow, "operator", "POST", "/api/missions", json=big)
    _same(a, b)
    assert a.status_code == 413

    def chunks() -> Any:
        yield b'{"site_id": 1, '
        yield b'"target": "fire extinguisher"}'

    headers = {"Content-Type": "application/json"}
    a = _send(fast, "operator", "POST", "/api/missions", content=chunks(), headers=headers)
    b = _send(slow, "operator", "POST", "/api/missions", content=chunks(), headers=headers)
    _same(a, b)
    assert a.status_code == 201


@pytest.mark.parametrize("hot", [True, False])
def test_running_mission_reads_the_same(live: Any, tmp_path: Path, hot: bool) -> None:
    """A mission that runs and ends reads alike through either path (the in-process worker
    runs it; the read thread serves its GETs)."""
    srv = live(hot_path=hot)
    site = srv.add_site(three_room_dict())
    with srv.client("operator") as c:
        r = c.post("/api/missions", json={**BODY, "site_id": site})
        assert r.status_code == 201, r.text
        mission_id = r.json()["id"]
    done = srv.wait_status(mission_id, {"succeeded", "not_found", "failed"}, timeout=60)
    assert done["id"] == mission_id and done["finished_at"] is not None
    assert done["current_action"] is None and done["result"] is not None
