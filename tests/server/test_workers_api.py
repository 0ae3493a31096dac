"""`GET /api/workers` and the `seek_worker_*` metrics over real HTTP: a worker's missions
running, steps per second, mean real-time factor and heartbeat, from its heartbeat row."""

from __future__ import annotations

import time
from typing import Any

from storage.repo import StepRecord, Store


def _paced_body(seconds: float, steps_every: int = 5) -> Any:
    """A mission that moves at the runner's pace (a pose each 0.1 s of mission time, with
    its mission time `t`) and writes a global step every `steps_every` poses."""

    def body(ctx: Any) -> dict[str, Any]:
        t, k = 0.0, 0
        while t < seconds:
            if ctx.sleep(0.1):
                break
            t += 0.1
            k += 1
            ctx.publish("pose", {"x": t, "y": 0.0, "z": 0.0, "yaw": 0.0, "room": "r-hall", "t": t})
            if k % steps_every == 0:
                ctx.on_step(StepRecord(step=k // steps_every - 1, room_id="r-hall"))
        return {"success": True, "path_length": t}

    return body


def test_workers_route_and_metrics_report_the_running_worker(live: Any, db_url: str) -> None:
    srv = live(db_url=db_url, mission_body=_paced_body(6.0), mission_pace=1.0)
    site_id = srv.add_site()
    with srv.client("operator") as c:
        r = c.post("/api/missions", json={"site_id": site_id, "target": "fire extinguisher"})
        assert r.status_code == 201, r.text
        mid = r.json()["id"]
        seen: dict[str, Any] = {}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            (w,) = c.get("/api/workers").json()
            if w["missions_running"] == 1 and w["real_time_factor_mean"] and w["steps_per_s"]:
                seen = w
                break
            time.sleep(0.2)
        assert seen, "the worker never reported its running mission"
        assert seen["alive"] is True and seen["heartbeat_age_s"] < 3.0
        assert seen["slots"] >= 1 and seen["pid"] > 0 and seen["id"].startswith(seen["host"])
        # a mission at pace 1 on an idle worker keeps about real time; 2 steps per second
        assert 0.5 < seen["real_time_factor_mean"] <= 1.1
        assert 0.5 < seen["steps_per_s"] < 4.0
        text = c.get("/metrics").text
        assert f'seek_worker_missions_running{{worker="{seen["id"]}"}} 1.0' in text
        assert f'seek_worker_slots{{worker="{seen["id"]}"}}' in text
        assert "seek_worker_real_time_factor_mean{" in text
        assert "seek_worker_heartbeat_age_seconds{" in text
        srv.wait_status(mid, {"succeeded"}, timeout=60)
        deadline = time.monotonic() + 10
        while c.get("/api/workers").json()[0]["missions_running"] != 0:
            assert time.monotonic() < deadline, "missions_running stayed above 0"
            time.sleep(0.2)
        (after,) = c.get("/api/workers").json()
        assert after["steps_total"] >= 10  # 6 s of mission, a step every 0.5 s
        assert after["real_time_factor_mean"] is None  # none running
    with srv.client(None) as anon:
        assert anon.get("/api/workers").status_code == 401
    srv.stop()
    store = Store.open(db_url)
    try:
        assert store.list_workers() == []  # a worker that stops removes its row
    finally:
        store.close()


def test_the_worker_starts_one_mission_at_a_time(live: Any, sqlite_url: str) -> None:
    """A mission is claimed only after the previous one published its first event (its
    start-up, e.g. building the pybullet world, never overlaps another's)."""

    def slow_start(ctx: Any) -> dict[str, Any]:
        time.sleep(0.4)  # the start-up: no event yet
        ctx.publish("policy", {"started": time.time()})
        ctx.sleep(0.2)
        return {"success": True, "path_length": 0.0}

    srv = live(db_url=sqlite_url, mission_body=slow_start, mission_pace=1.0)
    site_id = srv.add_site()
    with srv.client("operator") as c:
        ids = [
            c.post("/api/missions", json={"site_id": site_id, "target": "mug"}).json()["id"]
            for _ in range(3)
        ]
        for mid in ids:
            srv.wait_status(mid, {"succeeded"}, timeout=30)
        evs = {mid: c.get(f"/api/missions/{mid}/events").json() for mid in ids}
    running = sorted(
        (next(e["t"] for e in evs[m] if e["payload"].get("status") == "running"), m) for m in ids
    )
    first = {m: next(e["payload"]["started"] for e in evs[m] if e["type"] == "policy") for m in ids}
    # each claim comes after the previous mission's first event
    for (_, prev), (t_next, _) in zip(running, running[1:], strict=False):
        assert t_next >= first[prev], (t_next, first[prev])
