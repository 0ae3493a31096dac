"""Real missions: the server runs the pybullet robot with the real RSN and planner.

A full mission over the WebSocket and SSE, site memory after it, cancel within a second,
eight concurrent missions without starving the API, and a `seek serve` process killed
with SIGKILL while a mission runs (restart marks it `interrupted`).
"""

from __future__ import annotations

import base64
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.exceptions import ConnectionClosedOK
from websockets.sync.client import connect

from tests.support import three_room_dict

pytestmark = pytest.mark.slow


def _ws(srv: Any, mission_id: str) -> list[dict[str, Any]]:
    out = []
    url = f"{srv.ws_url}/api/missions/{mission_id}/events"
    with connect(url, additional_headers=srv.auth("viewer"), open_timeout=10) as ws:
        while True:
            try:
                out.append(json.loads(ws.recv(timeout=120)))
            except ConnectionClosedOK:  # the server closes the stream after `result`
                return out


def _post(srv: Any, site_id: int, **kw: Any) -> dict[str, Any]:
    body = {"site_id": site_id, "target": "fire extinguisher", "start": {"room": "r-office"}, **kw}
    with srv.client("operator") as c:
        r = c.post("/api/missions", json=body)
    assert r.status_code == 201, r.text
    return r.json()


def test_sim_mission_streams_every_event_and_updates_memory(live: Any, db_url: str) -> None:
    srv = live(db_url=db_url, mission_pace=0.0)
    site_id = srv.add_site()
    m = _post(srv, site_id)
    events = _ws(srv, m["id"])
    seqs = [e["seq"] for e in events]
    assert seqs == list(range(1, len(events) + 1))
    types = [e["type"] for e in events]
    assert {"state", "pose", "policy", "belief", "controller", "detection", "result"} <= set(types)
    assert types[-1] == "result" and events[-2]["payload"]["status"] == "succeeded"
    # The robot's camera: the first pose is followed by an image (then at most camera_fps
    # per wall-clock second), a JPEG of the stated size.
    first_pose = types.index("pose")
    assert types[first_pose + 1] == "camera"
    cam = events[first_pose + 1]["payload"]
    jpeg = base64.b64decode(cam["rgb"])
    assert jpeg[:2] == b"\xff\xd8" and cam["width"] > 0 and cam["height"] > 0
    assert base64.b64decode(cam["semantic"])[:2] == b"\xff\xd8"
    result = events[-1]["payload"]
    assert result["success"] is True and 0 < result["spl"] <= 1.0
    assert result["rooms_visited"][0] == "r-office"
    # pose at >= 10 Hz of mission time while moving
    poses = [e["payload"] for e in events if e["type"] == "pose"]
    ts = [p["t"] for p in poses]
    gaps = [b - a for a, b in zip(ts, ts[1:], strict=False) if b > a]
    assert gaps and max(gaps) <= 0.1 + 1e-6
    # the SSE stream of the finished mission is the same
    with httpx.stream(
        "GET",
        f"{srv.url}/api/missions/{m['id']}/events",
        headers={**srv.auth("viewer"), "Accept": "text/event-stream"},
        timeout=60,
    ) as resp:
        sse = [json.loads(line[6:]) for line in resp.iter_lines() if line.startswith("data: ")]
    assert sse == events
    # what it learned is stored: steps, the posterior, the object it found
    store = srv.app.state.seek.store
    assert len(store.list_steps(m["id"])) == result["steps"]
    post = store.get_posterior(site_id, "fire extinguisher")
    assert post["r-kitchen"].n_seen == 1
    with srv.client("viewer") as c:
        belief = c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"})
    assert belief.status_code == 200
    b = belief.json()
    assert b["rooms"]["r-kitchen"] > 0.9 and "memory" in b["source"]
    # the DSG the console draws shows the remembered object
    with srv.client("viewer") as c:
        dsg = c.get(f"/api/sites/{site_id}/dsg").json()
    remembered = [n for n in dsg["nodes"] if n["layer"] == "object"]
    assert [n["label"] for n in remembered] == ["fire extinguisher"]
    assert remembered[0]["room"] == "r-kitchen" and remembered[0]["remembered"] is True


def test_paper_mdp_mission_with_an_uploaded_prior(live: Any) -> None:
    """`method: seek_paper` and a `prior` table: the mission starts from the table's numbers."""
    srv = live(mission_pace=0.0)
    site_id = srv.add_site()
    table = [
        {"object": "Fire Extinguisher", "room": "kitchen", "p": 0.8, "p_visible": 0.9},
        {"object": "fire extinguisher", "room": "corridor 2.01", "p": 0.05},
    ]
    m = _post(srv, site_id, method="seek_paper", prior=table)
    assert m["method"] == "seek_paper" and m["prior"] == "uploaded table (2 rows)"
    events = _ws(srv, m["id"])
    first = next(e["payload"] for e in events if e["type"] == "belief")
    assert first["rooms"]["r-kitchen"] == pytest.approx(0.8)
    assert first["rooms"]["r-hall"] <= 0.05  # the table's 0.05 (less once the hall is seen)
    assert events[-1]["type"] == "result" and events[-1]["payload"]["success"] is True
    with srv.client("operator") as c:
        bad = c.post(
            "/api/missions",
            json={"site_id": site_id, "target": "mug", "prior": [{"object": "mug", "p": 0.2}]},
        )
        assert bad.status_code == 422 and "room" in bad.text
        dup = c.post(
            "/api/missions",
            json={"site_id": site_id, "target": "mug", "prior": [table[0], table[0]]},
        )
        assert dup.status_code == 422 and "duplicate" in dup.text
        unknown = c.post(
            "/api/missions", json={"site_id": site_id, "target": "mug", "method": "room_visit"}
        )
        assert unknown.status_code == 422


def test_sim_mission_cancel_within_a_second(live: Any) -> None:
    srv = live(mission_pace=1.0)
    site_id = srv.add_site()
    m = _post(srv, site_id)
    with srv.client("viewer") as c:
        deadline = time.monotonic() + 120
        while True:  # wait until the robot moves (the RSN loads first)
            evs = c.get(f"/api/missions/{m['id']}/events").json()
            if sum(e["type"] == "pose" for e in evs) >= 5:
                break
            assert time.monotonic() < deadline
            time.sleep(0.1)
    t0 = time.monotonic()
    with srv.client("operator") as c:
        r = c.post(f"/api/missions/{m['id']}/cancel")
    elapsed = time.monotonic() - t0
    assert r.json()["status"] == "cancelled", r.json()
    assert elapsed < 1.0, elapsed
    events = _ws(srv, m["id"])
    assert events[-2]["payload"]["status"] == "cancelled" and events[-1]["type"] == "result"
    assert events[-1]["payload"]["success"] is False


def test_eight_concurrent_sim_missions_and_a_responsive_api(live: Any) -> None:
    srv = live(mission_pace=2.0, max_concurrent_missions=8)
    site_id = srv.add_site()
    with srv.client("viewer") as c:  # load the RSN before timing anything
        r = c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"})
        assert r.status_code == 200
    ids = [_post(srv, site_id, seed=k)["id"] for k in range(8)]
    latencies: list[float] = []
    most = 0
    with srv.client("viewer") as c:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            t = time.perf_counter()
            h = c.get("/health").json()
            latencies.append(time.perf_counter() - t)
            t = time.perf_counter()
            statuses = [c.get(f"/api/missions/{i}").json()["status"] for i in ids]
            latencies.append((time.perf_counter() - t) / len(ids))
            most = max(most, h["missions_executing"])
            if all(s not in ("queued", "running") for s in statuses):
                break
            time.sleep(0.05)
        results = [c.get(f"/api/missions/{i}").json() for i in ids]
    assert most == 8
    assert [r["status"] for r in results] == ["succeeded"] * 8
    # each mission kept close to its pace: the API and the other missions did not starve it
    factors = [r["result"]["real_time_factor"] for r in results]
    assert min(factors) > 1.5, factors
    latencies.sort()
    p99 = latencies[int(0.99 * (len(latencies) - 1))]
    assert statistics.median(latencies) < 0.05 and p99 < 0.5, (statistics.median(latencies), p99)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _serve(db: str, port: int, site: Path, token: str, data: Path) -> subprocess.Popen[bytes]:
    env = {
        **os.environ,
        "SEEK_ADMIN_TOKEN": token,
        "SEEK_DATA_DIR": str(data),
        "HF_HUB_OFFLINE": "1",
    }
    cmd = [
        sys.executable,
        "-m",
        "server.cli.main",
        "serve",
        "--db",
        db,
        "--port",
        str(port),
        "--site",
        str(site),
        "--pace",
        "1",
    ]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"seek serve exited: {proc.stderr.read().decode()[-2000:]}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise AssertionError("seek serve did not come up")


def test_seek_serve_killed_mid_mission_restarts_with_it_interrupted(tmp_path: Path) -> None:
    site = tmp_path / "three.json"
    site.write_text(json.dumps(three_room_dict()))
    db = f"sqlite:///{tmp_path / 'serve.db'}"
    token = "seek_test_admin_token_for_restart"
    h = {"Authorization": f"Bearer {token}"}
    port = _free_port()
    proc = _serve(db, port, site, token, tmp_path)
    try:
        base = f"http://127.0.0.1:{port}"
        sites = httpx.get(f"{base}/api/sites", headers=h).json()
        assert [s["name"] for s in sites] == ["three rooms"]
        r = httpx.post(
            f"{base}/api/missions",
            headers=h,
            json={
                "site_id": sites[0]["id"],
                "target": "fire extinguisher",
                "start": {"room": "r-office"},
            },
            timeout=120,  # the first POST of a process may wait for the target vocabulary
        )
        mid = r.json()["id"]
        deadline = time.monotonic() + 120
        while True:
            evs = httpx.get(f"{base}/api/missions/{mid}/events", headers=h).json()
            if sum(e["type"] == "pose" for e in evs) >= 3:
                break
            assert time.monotonic() < deadline, "the mission never moved"
            time.sleep(0.2)
        assert httpx.get(f"{base}/api/missions/{mid}", headers=h).json()["status"] == "running"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    proc = _serve(db, port, site, token, tmp_path)
    try:
        m = httpx.get(f"{base}/api/missions/{mid}", headers=h).json()
        assert m["status"] == "interrupted" and m["result"]["success"] is False
        with httpx.stream(
            "GET",
            f"{base}/api/missions/{mid}/events",
            headers={**h, "Accept": "text/event-stream"},
            timeout=30,
        ) as resp:
            evs = [json.loads(x[6:]) for x in resp.iter_lines() if x.startswith("data: ")]
        assert evs[-2]["payload"]["status"] == "interrupted" and evs[-1]["type"] == "result"
        assert [e["seq"] for e in evs] == list(range(1, len(evs) + 1))
        # the restarted server runs new missions normally
        r = httpx.post(
            f"{base}/api/missions",
            headers=h,
            json={"site_id": m["site_id"], "target": "coffee mug", "start": {"room": "r-hall"}},
            timeout=120,  # a new process: the first POST may wait for the target vocabulary
        )
        assert r.status_code == 201
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)


def test_every_planner_method_runs_through_the_server(live: Any) -> None:
    srv = live(mission_pace=0.0)
    site_id = srv.add_site()
    methods = ["seek", "room_coverage", "random", "semantic_utility"]
    ids = {m: _post(srv, site_id, method=m)["id"] for m in methods}
    for method, mid in ids.items():
        final = srv.wait_status(mid, {"succeeded", "not_found", "failed", "cancelled"}, timeout=180)
        assert final["status"] == "succeeded", (method, final["reason"])
        assert final["method"] == method


def test_next_mission_starts_from_the_site_memory(live: Any) -> None:
    """What a mission learned is the next mission's prior: its first `belief` event equals
    `GET /api/sites/{id}/belief` (RSN prior plus site memory), not the bare RSN prior."""
    srv = live(mission_pace=0.0)
    site_id = srv.add_site()
    with srv.client("viewer") as c:
        before = c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"})
    first = _post(srv, site_id)
    assert srv.wait_status(first["id"], {"succeeded"}, timeout=120)["status"] == "succeeded"
    with srv.client("viewer") as c:
        after = c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguisher"})
    assert after.json()["rooms"]["r-kitchen"] > before.json()["rooms"]["r-kitchen"]
    second = _post(srv, site_id)
    events = _ws(srv, second["id"])
    belief0 = next(e for e in events if e["type"] == "belief")["payload"]["rooms"]
    for room, p in after.json()["rooms"].items():
        assert belief0[room] == pytest.approx(p, abs=1e-9), room


def test_giraffe_mission_ends_not_found_exhausted(live: Any, db_url: str) -> None:
    """Issue 14: a target the site does not have ends as soon as every room was searched,
    with the mission status `not_found` (not `failed`), the reason in its `state` event,
    `outcome: exhausted`, and it is listed, filtered and counted by that status."""
    srv = live(db_url=db_url, mission_pace=0.0)
    site_id = srv.add_site()
    m = _post(srv, site_id, target="giraffe")
    assert m["target_resolved"]["known"] is False
    events = _ws(srv, m["id"])
    state, result = events[-2], events[-1]
    assert state["type"] == "state" and state["payload"]["status"] == "not_found"
    assert "searched all 3 rooms" in state["payload"]["reason"]
    assert result["type"] == "result"
    r = result["payload"]
    assert (r["status"], r["outcome"], r["success"]) == ("not_found", "exhausted", False)
    assert r["path_length"] < r["max_distance_m"]
    assert set(r["progress"]["rooms_searched"]) == {"r-kitchen", "r-hall", "r-office"}
    found = _post(srv, site_id)  # a mission that succeeds, for the filter below
    assert srv.wait_status(found["id"], {"succeeded"}, timeout=120)["status"] == "succeeded"
    with srv.client("viewer") as c:
        got = c.get(f"/api/missions/{m['id']}").json()
        assert got["status"] == "not_found" and got["reason"] == state["payload"]["reason"]
        assert got["result"]["outcome"] == "exhausted"
        listed = c.get("/api/missions", params={"status": "not_found"}).json()
        assert [x["id"] for x in listed] == [m["id"]]
        assert c.get("/api/missions", params={"status": "failed"}).json() == []
        metrics = c.get("/metrics").text
    assert 'seek_missions{status="not_found"} 1.0' in metrics
    assert 'seek_missions{status="failed"} 0.0' in metrics
