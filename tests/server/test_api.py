"""REST API through a real uvicorn server: auth, sites, bad input, missions, cancel, failure,
idempotency and the event stream over WebSocket and SSE (runner driven by `scripted_body`)."""

from __future__ import annotations

import json
import threading
import time
from typing import Any

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.server.conftest import scripted_body
from tests.support import three_room_dict


def _ws_events(srv: Any, mission_id: str, role: str = "viewer", after: int = 0) -> tuple[list, Any]:
    url = f"{srv.ws_url}/api/missions/{mission_id}/events"
    if after:
        url += f"?after={after}"
    events = []
    with connect(url, additional_headers=srv.auth(role), open_timeout=10) as ws:
        while True:
            try:
                msg = ws.recv(timeout=30)
            except Exception as exc:  # ConnectionClosedOK after the result
                close = exc
                break
            events.append(json.loads(msg))
    return events, close


def _sse_events(srv: Any, mission_id: str, headers: dict[str, str] | None = None) -> list[dict]:
    out: list[dict] = []
    h = {**srv.auth("viewer"), "Accept": "text/event-stream", **(headers or {})}
    with httpx.stream(
        "GET", f"{srv.url}/api/missions/{mission_id}/events", headers=h, timeout=30
    ) as resp:
        assert resp.status_code == 200
        assert resp.headers["content-type"].startswith("text/event-stream")
        ids = []
        for line in resp.iter_lines():
            if line.startswith("id: "):
                ids.append(int(line[4:]))
            if line.startswith("data: "):
                out.append(json.loads(line[6:]))
    assert ids == [e["seq"] for e in out]
    return out


def _start(srv: Any, site_id: int, **kw: Any) -> dict[str, Any]:
    body = {"site_id": site_id, "target": "fire extinguisher", "start": {"room": "r-hall"}, **kw}
    with srv.client("operator") as c:
        r = c.post("/api/missions", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def _check_stream(events: list[dict], mission_id: str) -> None:
    assert [e["seq"] for e in events] == list(range(1, len(events) + 1))
    assert all(e["mission_id"] == mission_id for e in events)
    assert all(set(e) == {"type", "mission_id", "seq", "t", "payload"} for e in events)
    assert events[0]["type"] == "state" and events[0]["payload"]["status"] == "queued"
    assert events[1]["payload"] == {"status": "running"}
    assert events[-1]["type"] == "result"
    assert events[-2]["type"] == "state"
    ts = [e["t"] for e in events]
    assert ts == sorted(ts)


def test_health_needs_no_token(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    r = httpx.get(srv.url + "/health")
    assert r.status_code == 200
    assert r.json()["status"] == "ok" and r.json()["database"] == "sqlite"


def test_auth_401_and_403(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = srv.add_site()
    assert httpx.get(srv.url + "/api/sites").status_code == 401
    r = httpx.get(srv.url + "/api/sites", headers={"Authorization": "Bearer seek_nope"})
    assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer")
    assert (
        httpx.get(srv.url + "/api/sites", headers={"Authorization": "Basic eDp5"}).status_code
        == 401
    )
    assert httpx.get(srv.url + "/metrics").status_code == 401
    with srv.client("viewer") as c:
        assert c.get("/api/sites").status_code == 200
        assert c.get("/metrics").status_code == 200
        r = c.post("/api/missions", json={"site_id": site_id, "target": "mug"})
        assert r.status_code == 403 and "operator" in r.json()["detail"]
    with srv.client("operator") as c:
        assert c.post("/api/sites", json=three_room_dict()).status_code == 403
        assert (
            c.post("/api/missions", json={"site_id": site_id, "target": "mug"}).status_code == 201
        )
    # ?token= is for the event streams only (tests/server/test_security.py)
    r = httpx.get(srv.url + "/api/sites", params={"token": srv.tokens["viewer"]})
    assert r.status_code == 401
    # revoked tokens stop working (cache is off in the test settings)
    store = srv.app.state.seek.store
    plain, rec = store.create_token("temp", "viewer")
    assert (
        httpx.get(srv.url + "/api/sites", headers={"Authorization": f"Bearer {plain}"}).status_code
        == 200
    )
    store.revoke_token(rec.id)
    assert (
        httpx.get(srv.url + "/api/sites", headers={"Authorization": f"Bearer {plain}"}).status_code
        == 401
    )


def test_websocket_refuses_bad_tokens_and_unknown_missions(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = srv.add_site()
    m = _start(srv, site_id)
    url = f"{srv.ws_url}/api/missions/{m['id']}/events"
    with pytest.raises(InvalidStatus) as e401:
        connect(url, open_timeout=5)
    assert e401.value.response.status_code == 401
    with pytest.raises(InvalidStatus) as e401b:
        connect(url, additional_headers={"Authorization": "Bearer seek_wrong"}, open_timeout=5)
    assert e401b.value.response.status_code == 401
    with pytest.raises(InvalidStatus) as e404:
        connect(
            f"{srv.ws_url}/api/missions/nope/events",
            additional_headers=srv.auth("viewer"),
            open_timeout=5,
        )
    assert e404.value.response.status_code == 404


def test_site_upload_validation_and_reads(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    with srv.client("admin") as c:
        bad = three_room_dict()
        bad["connections"][0]["rooms"] = ["r-kitchen", "r-nowhere"]
        r = c.post("/api/sites", json=bad)
        assert r.status_code == 422
        assert any("r-nowhere" in d["msg"] for d in r.json()["detail"])
        r = c.post("/api/sites", json={"schema": "seek.site/v1", "name": "x", "rooms": []})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "rooms"
        assert c.get("/api/sites").json() == []
        r = c.post("/api/sites", json=three_room_dict())
        assert r.status_code == 201
        site = r.json()
        assert site["rooms"] == 3 and site["revision"] == 1
        again = c.post("/api/sites", json=three_room_dict())
        assert again.status_code == 200 and again.json()["revision"] == 1
        changed = three_room_dict()
        changed["rooms"][2]["label"] = "open office"
        rev2 = c.post("/api/sites", json=changed)
        assert rev2.status_code == 200 and rev2.json()["revision"] == 2
        got = c.get(f"/api/sites/{site['id']}").json()
        assert got["site"]["rooms"][2]["label"] == "open office"
        dsg = c.get(f"/api/sites/{site['id']}/dsg").json()
        layers = {n["layer"] for n in dsg["nodes"]}
        assert {"building", "room", "location"} <= layers
        assert c.get("/api/sites/999").status_code == 404
        assert c.get("/api/sites/999/dsg").status_code == 404
        assert c.get("/api/sites/abc").status_code == 422


def test_bad_inputs_are_4xx_and_store_nothing(live: Any) -> None:
    srv = live(mission_body=scripted_body(), max_body_bytes=64 * 1024)
    site_id = srv.add_site()
    with srv.client("admin") as c:
        big = {"site_id": site_id, "target": "mug", "pad": "x" * 100_000}
        assert c.post("/api/missions", json=big).status_code == 413
        r = c.post(
            "/api/missions",
            content=b'{"site_id": 1, "target": ',
            headers={"Content-Type": "application/json"},
        )
        assert r.status_code == 422
        deep = b"[" * 20_000 + b"]" * 20_000
        r = c.post("/api/sites", content=deep, headers={"Content-Type": "application/json"})
        assert r.status_code == 422 and r.json()["detail"][0]["field"] == "body"
        cases = [
            ({"site_id": site_id, "target": ""}, "target"),
            ({"site_id": site_id, "target": "   "}, "target"),
            ({"site_id": site_id, "target": "!!!! ????"}, "target"),
            ({"site_id": site_id, "target": "x" * 300}, "target"),
            ({"site_id": site_id, "target": "a b c d e f g h"}, "target"),
            ({"site_id": site_id, "target": "mug\u0000"}, "target"),
            ({"site_id": site_id}, "target"),
            ({"site_id": "one", "target": "mug"}, "site_id"),
            ({"site_id": site_id, "target": "mug", "robot": "spot"}, "robot"),
            ({"site_id": site_id, "target": "mug", "colour": "red"}, "colour"),
            ({"site_id": site_id, "target": "mug", "start": {"room": "r-nowhere"}}, "start.room"),
            (
                {"site_id": site_id, "target": "mug", "start": {"pose": {"x": 500, "y": 2}}},
                "start.pose",
            ),
        ]
        for body, field in cases:
            r = c.post("/api/missions", json=body)
            assert r.status_code == 422, (body, r.text)
            fields = [d.get("field", "") for d in r.json()["detail"]]
            assert any(field in f for f in fields), (body, fields)
        assert c.post("/api/missions", json={"site_id": 999, "target": "mug"}).status_code == 404
        assert c.get("/api/missions/does-not-exist").status_code == 404
        assert c.post("/api/missions/does-not-exist/cancel").status_code == 404
        assert c.get("/api/missions/does-not-exist/events").status_code == 404
        assert c.get(f"/api/sites/{site_id}/belief", params={"target": ""}).status_code == 422
        assert c.get(f"/api/sites/{site_id}/belief", params={"target": "%%%"}).status_code == 422
        assert c.get("/api/missions").json() == []
        assert srv.app.state.seek.store.count("mission") == 0
        assert c.get("/health").status_code == 200


def test_full_mission_over_websocket_then_late_replay(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=3, poses_per_step=10))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    events, close = _ws_events(srv, m["id"])
    assert getattr(close, "rcvd", None) is not None and close.rcvd.code == 1000
    _check_stream(events, m["id"])
    types = [e["type"] for e in events]
    assert types.count("pose") == 30 and types.count("policy") == 3
    assert events[-2]["payload"]["status"] == "succeeded"
    assert events[-1]["payload"]["success"] is True
    final = srv.wait_status(m["id"], {"succeeded"})
    assert final["result"]["spl"] == 1.0
    # A subscriber after the end replays the same stream from storage, then it closes.
    replay, _ = _ws_events(srv, m["id"])
    assert replay == events
    tail, _ = _ws_events(srv, m["id"], after=len(events) - 2)
    assert [e["seq"] for e in tail] == [len(events) - 1, len(events)]
    with srv.client("viewer") as c:
        stored = c.get(f"/api/missions/{m['id']}/events").json()
    assert stored == events
    steps = srv.app.state.seek.store.list_steps(m["id"])
    assert [s.step for s in steps] == [0, 1, 2]


def test_full_mission_over_sse_with_resume(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=2, poses_per_step=20))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    events = _sse_events(srv, m["id"])
    _check_stream(events, m["id"])
    resumed = _sse_events(srv, m["id"], headers={"Last-Event-ID": str(events[-3]["seq"])})
    assert resumed == events[-2:]


def test_live_subscriber_sees_events_as_they_happen(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=2, poses_per_step=40, tick_s=0.5))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    arrivals: list[float] = []
    url = f"{srv.ws_url}/api/missions/{m['id']}/events"
    with connect(url, additional_headers=srv.auth("viewer")) as ws:
        while True:
            try:
                ev = json.loads(ws.recv(timeout=30))
            except Exception:
                break
            if ev["type"] == "pose":
                arrivals.append(time.monotonic())
    # pace 20 and 0.5 s of mission time per pose: 40 poses per second for 2 s, stored by the
    # worker in batches (event_flush_seconds 0.5) and streamed as they are stored
    assert len(arrivals) == 80
    span = arrivals[-1] - arrivals[0]
    assert 1.2 < span < 10, span


def test_cancel_running_mission_stops_within_a_second(live: Any) -> None:
    srv = live(
        mission_body=scripted_body(steps=50, poses_per_step=50, tick_s=0.5), mission_pace=1.0
    )
    site_id = srv.add_site()
    m = _start(srv, site_id)
    srv.wait_status(m["id"], {"running"})
    time.sleep(0.6)
    t0 = time.monotonic()
    with srv.client("operator") as c:
        r = c.post(f"/api/missions/{m['id']}/cancel")
    elapsed = time.monotonic() - t0
    assert r.status_code == 200, r.text
    assert r.json()["status"] == "cancelled" and elapsed < 1.0, (r.json(), elapsed)
    assert "cancel" in r.json()["reason"]
    events, _ = _ws_events(srv, m["id"])
    assert events[-2]["payload"]["status"] == "cancelled"
    assert events[-1]["type"] == "result" and events[-1]["payload"]["success"] is False
    with srv.client("operator") as c:
        assert c.post(f"/api/missions/{m['id']}/cancel").status_code == 409
        with srv.client("viewer") as v:
            assert v.post(f"/api/missions/{m['id']}/cancel").status_code == 403


def test_cancel_queued_mission(live: Any) -> None:
    srv = live(
        mission_body=scripted_body(steps=50, tick_s=0.5),
        mission_pace=1.0,
        max_concurrent_missions=1,
    )
    site_id = srv.add_site()
    first = _start(srv, site_id)
    second = _start(srv, site_id)
    srv.wait_status(first["id"], {"running"})
    with srv.client("operator") as c:
        assert c.get(f"/api/missions/{second['id']}").json()["status"] == "queued"
        r = c.post(f"/api/missions/{second['id']}/cancel")
        assert r.status_code == 200 and r.json()["status"] == "cancelled"
        assert c.post(f"/api/missions/{first['id']}/cancel").json()["status"] == "cancelled"
    events, _ = _ws_events(srv, second["id"])
    assert [e["type"] for e in events] == ["state", "state", "result"]


def test_exception_marks_failed_and_server_keeps_serving(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=2, poses_per_step=5, fail_at=7))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    events, _ = _ws_events(srv, m["id"])
    assert events[-2]["payload"]["status"] == "failed"
    assert "simulated motor fault" in events[-2]["payload"]["reason"]
    final = srv.wait_status(m["id"], {"failed"})
    assert "RuntimeError: simulated motor fault" in final["reason"]
    assert httpx.get(srv.url + "/health").status_code == 200


def test_idempotency_key(db_url: str, live: Any) -> None:
    srv = live(db_url=db_url, mission_body=scripted_body(steps=1))
    site_id = srv.add_site()
    body = {"site_id": site_id, "target": "fire extinguisher"}
    with srv.client("operator") as c:
        h = {"Idempotency-Key": "order-42"}
        a = c.post("/api/missions", json=body, headers=h)
        b = c.post("/api/missions", json=body, headers=h)
        assert (a.status_code, b.status_code) == (201, 200)
        assert a.json()["id"] == b.json()["id"]
        other = c.post("/api/missions", json={**body, "target": "coffee mug"}, headers=h)
        assert other.status_code == 422 and "Idempotency-Key" in other.text
        assert (
            c.post("/api/missions", json=body, headers={"Idempotency-Key": "bad key"}).status_code
            == 422
        )

    results: list[httpx.Response] = []

    def post() -> None:
        with srv.client("operator") as c:
            results.append(
                c.post("/api/missions", json=body, headers={"Idempotency-Key": "race-1"})
            )

    threads = [threading.Thread(target=post) for _ in range(10)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(r.status_code for r in results) == [200] * 9 + [201]
    assert len({r.json()["id"] for r in results}) == 1
    with srv.client("viewer") as c:
        assert len(c.get("/api/missions").json()) == 2


def test_shutdown_marks_running_missions_interrupted(live: Any, tmp_path: Any) -> None:
    db = f"sqlite:///{tmp_path / 'restart.db'}"
    srv = live(db_url=db, mission_body=scripted_body(steps=50, tick_s=0.5), mission_pace=1.0)
    site_id = srv.add_site()
    m = _start(srv, site_id)
    srv.wait_status(m["id"], {"running"})
    srv.stop()
    again = live(db_url=db, mission_body=scripted_body())
    final = again.wait_status(m["id"], {"interrupted"}, timeout=5)
    assert final["result"]["success"] is False
    events, _ = _ws_events(again, m["id"])
    assert events[-2]["payload"]["status"] == "interrupted" and events[-1]["type"] == "result"


def test_metrics_report_missions_and_latency(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=1))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    srv.wait_status(m["id"], {"succeeded"})
    with srv.client("viewer") as c:
        text = c.get("/metrics").text
    assert 'seek_missions{status="succeeded"} 1.0' in text
    assert "seek_planning_seconds_count 1.0" in text
    assert "seek_event_queue_depth" in text
    published = [ln for ln in text.splitlines() if ln.startswith("seek_events_published_total")]
    assert published and float(published[0].split()[-1]) >= 10
    latency = 'seek_http_request_duration_seconds_count{method="POST",route="/api/missions",'
    assert latency + 'status="201"} 1.0' in text


def test_mission_cancel_and_restart_on_both_backends(db_url: str, live: Any) -> None:
    """The same flow on SQLite and PostgreSQL: a full mission, a cancel, a restart."""
    srv = live(db_url=db_url, mission_body=scripted_body(steps=2, poses_per_step=5))
    site_id = srv.add_site()
    done = _start(srv, site_id)
    events, _ = _ws_events(srv, done["id"])
    _check_stream(events, done["id"])
    assert _sse_events(srv, done["id"]) == events
    srv.stop()
    slow = live(db_url=db_url, mission_body=scripted_body(steps=50, tick_s=0.5), mission_pace=1.0)
    a = _start(slow, site_id)
    b = _start(slow, site_id)
    slow.wait_status(a["id"], {"running"})
    with slow.client("operator") as c:
        assert c.post(f"/api/missions/{a['id']}/cancel").json()["status"] == "cancelled"
    slow.wait_status(b["id"], {"running"})
    slow.stop()
    again = live(db_url=db_url, mission_body=scripted_body())
    assert again.wait_status(b["id"], {"interrupted"}, timeout=5)["status"] == "interrupted"
    with again.client("viewer") as c:
        statuses = {m["id"]: m["status"] for m in c.get("/api/missions").json()}
    assert statuses == {done["id"]: "succeeded", a["id"]: "cancelled", b["id"]: "interrupted"}


def test_cors_is_off_by_default_and_configurable(live: Any) -> None:
    preflight = {
        "Origin": "https://ops.example",
        "Access-Control-Request-Method": "POST",
        "Access-Control-Request-Headers": "authorization,content-type",
    }
    off = live(mission_body=scripted_body())
    r = httpx.options(off.url + "/api/missions", headers=preflight)
    assert "access-control-allow-origin" not in r.headers
    on = live(mission_body=scripted_body(), cors_origins=["https://ops.example"])
    r = httpx.options(on.url + "/api/missions", headers=preflight)
    assert r.headers.get("access-control-allow-origin") == "https://ops.example"
    r = httpx.options(on.url + "/api/missions", headers={**preflight, "Origin": "https://evil"})
    assert r.headers.get("access-control-allow-origin") is None


def test_settings_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from server.settings import Settings

    monkeypatch.setenv("SEEK_PORT", "9001")
    monkeypatch.setenv("SEEK_CORS_ORIGINS", "https://a.example, https://b.example")
    monkeypatch.setenv("SEEK_MISSION_PACE", "4")
    monkeypatch.setenv("SEEK_ADMIN_TOKEN", "seek_env_admin")
    s = Settings()
    assert s.port == 9001 and s.mission_pace == 4.0
    assert s.cors_origins == ["https://a.example", "https://b.example"]
    assert s.admin_token is not None and s.admin_token.get_secret_value() == "seek_env_admin"
    assert "seek_env_admin" not in repr(s)
    monkeypatch.setenv("SEEK_MAX_CONCURRENT_MISSIONS", "0")
    with pytest.raises(ValueError):
        Settings()


def test_admin_token_from_settings_is_accepted(live: Any) -> None:
    srv = live(mission_body=scripted_body(), admin_token="seek_env_admin_token")
    h = {"Authorization": "Bearer seek_env_admin_token"}
    assert httpx.post(srv.url + "/api/sites", json=three_room_dict(), headers=h).status_code == 201
    h = {"Authorization": "Bearer seek_env_admin_tokeX"}
    assert httpx.get(srv.url + "/api/sites", headers=h).status_code == 401


def test_mission_bodies_are_the_response_models_json(db_url: str, live: Any) -> None:
    """POST and GET /api/missions/{id} encode their answer themselves (not through FastAPI's
    response model): each body is what the model gives, field for field, and the same as
    the list route's (which still goes through the model), queued, running and final."""
    from server.models import MissionOut

    srv = live(db_url=db_url, mission_body=scripted_body(steps=8, tick_s=0.1), mission_pace=1.0)
    site_id = srv.add_site()

    def check(r: httpx.Response, status: int) -> dict[str, Any]:
        assert r.status_code == status, r.text
        assert r.headers["content-type"] == "application/json"
        body = r.json()
        assert list(body) == list(MissionOut.model_fields)  # every field, in the model's order
        assert body == MissionOut.model_validate(body).model_dump(mode="json")
        return body

    with srv.client("operator") as c:
        h = {"Idempotency-Key": "model-1"}
        req = {"site_id": site_id, "target": "fire extinguisher", "start": {"room": "r-hall"}}
        made = check(c.post("/api/missions", json=req, headers=h), 201)
        assert made["status"] == "queued" and made["start"] == {"room": "r-hall"}
        assert made["target_resolved"]["class"] == "fire extinguisher"
        replay = check(c.post("/api/missions", json=req, headers=h), 200)
        assert replay["id"] == made["id"]
        seen: set[str] = set()
        deadline = time.monotonic() + 30
        while True:
            got = check(c.get(f"/api/missions/{made['id']}"), 200)
            listed = {m["id"]: m for m in c.get("/api/missions").json()}[made["id"]]
            if listed["status"] == got["status"] and got["status"] != "running":
                assert got == listed  # same answer as through the response model
            seen.add(got["status"])
            if got["status"] not in ("queued", "running"):
                break
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert got["status"] == "succeeded" and got["result"]["success"] is True
        assert "running" in seen
        assert c.get("/api/missions/nope").status_code == 404


def test_mission_body_with_nan_goes_through_the_model() -> None:
    """A document JSON cannot hold (NaN in a result) is answered as FastAPI's response model
    answers it (NaN as null), not refused."""
    from server.routes.missions import _respond

    doc = {"id": "m", "site_id": 1, "target": "mug", "status": "failed", "robot": "sim",
           "method": "seek", "prior": "rsn", "start": None, "reason": None, "created_at": 1.0,
           "started_at": None, "finished_at": None, "current_action": None,
           "target_resolved": None, "result": {"spl": float("nan"), "success": False}}  # fmt: skip
    r = _respond(doc, 200)
    assert r.status_code == 200
    assert json.loads(r.body)["result"] == {"spl": None, "success": False}
    doc["result"] = {"spl": 0.5, "success": True}
    assert json.loads(_respond(doc, 201).body) == doc


def test_running_mission_shows_its_current_action(live: Any) -> None:
    srv = live(mission_body=scripted_body(steps=20, tick_s=0.5), mission_pace=1.0)
    site_id = srv.add_site()
    m = _start(srv, site_id)
    srv.wait_status(m["id"], {"running"})
    deadline = time.monotonic() + 10
    with srv.client("viewer") as c:
        while True:
            got = c.get(f"/api/missions/{m['id']}").json()
            if got["current_action"] is not None:
                break
            assert time.monotonic() < deadline
            time.sleep(0.05)
        assert got["current_action"]["state"] == "navigate"
        assert got["current_action"]["action"]["kind"] == "move"
        assert got["started_at"] is not None and got["finished_at"] is None
    with srv.client("operator") as c:
        done = c.post(f"/api/missions/{m['id']}/cancel").json()
    assert done["current_action"] is None and done["finished_at"] is not None


def test_a_final_status_always_comes_with_its_result(live: Any) -> None:
    """The final status and the result are written together (`Store.finish`); readers
    never see one without the other, even while the write is slow."""
    srv = live(mission_body=scripted_body(steps=1, poses_per_step=2))
    store = srv.app.state.seek.store
    real = store.finish

    def slow_finish(*a: Any, **kw: Any) -> Any:
        time.sleep(0.5)
        return real(*a, **kw)

    store.finish = slow_finish
    site_id = srv.add_site()
    m = _start(srv, site_id)
    seen = []
    with srv.client("viewer") as c:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            got = c.get(f"/api/missions/{m['id']}").json()
            seen.append(got["status"])
            assert got["status"] in ("queued", "running") or got["result"] is not None, got
            if got["status"] == "succeeded":
                break
            time.sleep(0.02)
    assert seen[-1] == "succeeded" and seen.count("running") > 5


def test_rsn_predict_and_objects(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    with srv.client("viewer") as c:
        r = c.post(
            "/api/rsn/predict",
            json={"object": "fire extinguisher", "rooms": ["kitchen", "Corridor 2.01"]},
        )
        assert r.status_code == 200, r.text
        out = r.json()
        assert set(out["rooms"]) == {"kitchen", "Corridor 2.01"}
        assert all(0.0 <= p <= 1.0 for p in out["rooms"].values())
        assert 0.0 <= out["p_visible"] <= 1.0
        assert c.post("/api/rsn/predict", json={"object": "mug", "rooms": []}).status_code == 422
        assert c.post("/api/rsn/predict", json={"object": "", "rooms": ["x"]}).status_code == 422
        assert c.post("/api/rsn/predict", json={"object": "mug", "rooms": [" "]}).status_code == 422
        objects = c.get("/api/rsn/objects").json()
        assert len(objects) > 50 and "fire extinguisher" in objects
        by_type = {
            b: c.post(
                "/api/rsn/predict",
                json={"object": "fire extinguisher", "rooms": ["kitchen"], "building_type": b},
            ).json()["rooms"]["kitchen"]
            for b in ("home", "office")
        }
        assert by_type["office"] > by_type["home"]
        bad = {"object": "mug", "rooms": ["kitchen"], "building_type": ""}
        assert c.post("/api/rsn/predict", json=bad).status_code == 422


def _ending_body(result: dict[str, Any]) -> Any:
    def body(_ctx: Any) -> dict[str, Any]:
        return {"path_length": 3.0, **result}

    return body


@pytest.mark.parametrize(
    ("result", "status"),
    [
        ({"success": False, "status": "not_found", "outcome": "exhausted"}, "not_found"),
        ({"success": False, "status": "failed", "outcome": "distance_budget"}, "failed"),
        ({"success": True, "status": "succeeded", "outcome": "found"}, "succeeded"),
    ],
)
def test_mission_status_follows_the_result(live: Any, result: dict, status: str) -> None:
    """Every room searched without a sighting is `not_found`; a budget that ran out is
    still `failed`; the state event says the same, with the result's reason."""
    srv = live(mission_body=_ending_body({**result, "reason": "why it ended"}))
    site_id = srv.add_site()
    m = _start(srv, site_id)
    final = srv.wait_status(m["id"], {"succeeded", "not_found", "failed"})
    assert final["status"] == status
    events, _ = _ws_events(srv, m["id"])
    _check_stream(events, m["id"])
    assert events[-2]["payload"]["status"] == status
    with srv.client("viewer") as c:
        assert [x["id"] for x in c.get("/api/missions", params={"status": status}).json()] == [
            m["id"]
        ]
        assert c.get("/api/missions", params={"status": "bogus"}).status_code == 422


def test_terminal_statuses_agree_everywhere() -> None:
    """One list of mission statuses: storage, the API schema, metrics, event streams, the
    console (a status added in one place and not another would leave a stream open)."""
    from typing import get_args

    import console.state
    import server.event_watch
    import server.events
    import server.metrics
    import server.models
    import server.routes.missions
    import storage.models

    all_ = set(storage.models.MISSION_STATUSES)
    assert set(get_args(storage.models.MissionStatus)) == all_
    assert set(get_args(server.models.MissionStatus)) == all_
    assert set(server.metrics.MISSION_STATUSES) == all_
    final = storage.models.FINAL_STATUSES
    assert final == all_ - {"queued", "running"}
    assert "not_found" in final
    for other in (
        server.events.TERMINAL_STATUSES,
        server.event_watch.FINAL,
        server.routes.missions.FINAL,
        console.state.TERMINAL_STATUSES,
    ):
        assert other == final


def test_a_held_sqlite_write_lock_is_a_503_in_bounded_time(live: Any, tmp_path: Any) -> None:
    """Another process holds SQLite's write lock (a worker frozen inside a transaction): a
    POST answers 503 naming the busy database within the store's deadline, the server
    keeps answering reads, and once the lock is free missions are created again."""
    import sqlite3

    srv = live(worker=False)
    site_id = srv.add_site()
    srv.app.state.seek.store.write_deadline_s = 0.5
    holder = sqlite3.connect(str(tmp_path / "server.db"), isolation_level=None)
    body = {"site_id": site_id, "target": "fire extinguisher"}
    try:
        holder.execute("BEGIN IMMEDIATE")
        with srv.client("operator") as c:
            t0 = time.monotonic()
            r = c.post("/api/missions", json=body)
            waited = time.monotonic() - t0
            assert r.status_code == 503, r.text
            assert "database is busy" in r.json()["detail"] and r.headers["Retry-After"]
            assert waited < 12.0  # one 5 s busy wait of SQLite, then the 0.5 s deadline
            assert c.get("/health").status_code == 200
        holder.execute("ROLLBACK")
        with srv.client("operator") as c:
            assert c.post("/api/missions", json=body).status_code == 201
    finally:
        holder.close()
