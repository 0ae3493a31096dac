"""Cancel during a mission's start on the largest site the default limits allow, over real
HTTP (issue 16: "a cancelled mission stops within 1 s, whatever the site"), and the worker
reading the revision's stored scene graph instead of building it per mission.

The 500-room generated office (the generator's dev building, seed 0, 50 rooms per floor:
what `seek bench api --site generated-office-500` and `seek bench cancel` use) takes seconds
to start; its pybullet world alone took 3.4 s on a loaded host and never looked at the stop
flag, so a cancel then answered `running` and the mission ran on. Here the cancel is sent
while the world is being built: the build must be cut (it raises `PlanningStopped` instead
of finishing) and the mission end `cancelled`. The time bound is generous (the 1 s figure
is measured by `seek bench cancel`, not by a test on a shared host).
"""

from __future__ import annotations

import threading
import time
from typing import Any

import pytest

from mission.generate import GeneratorParams, generate_site

pytestmark = pytest.mark.slow

FINAL = {"succeeded", "not_found", "failed", "cancelled", "interrupted"}


def _office(n: int) -> dict[str, Any]:
    doc = generate_site(
        GeneratorParams(kind="office", n_rooms=n, floors=max(1, -(-n // 50)), seed=0)
    ).to_dict()
    doc["name"] = f"generated office, {n} rooms (dev seed 0)"
    return doc


def test_cancel_while_the_world_is_built_ends_the_mission_cancelled(
    live: Any, db_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sim.world import SimWorld

    build = SimWorld._build
    started = threading.Event()
    outcome: list[str] = []

    def watched_build(self: SimWorld, *a: Any, **kw: Any) -> None:
        started.set()
        try:
            build(self, *a, **kw)
        except BaseException as exc:
            outcome.append(type(exc).__name__)
            raise
        outcome.append("built")

    monkeypatch.setattr(SimWorld, "_build", watched_build)
    srv = live(db_url=db_url, mission_pace=1.0)
    site_id = srv.add_site(_office(500))
    srv.app.state.seek.rsn()  # loaded before the mission (`seek worker` preloads it)
    with srv.client("operator") as c:
        r = c.post("/api/missions", json={"site_id": site_id, "target": "fire extinguisher"})
        assert r.status_code == 201, r.text
        mid = r.json()["id"]
        assert started.wait(180), "the mission never started building its world"
        t0 = time.monotonic()
        r = c.post(f"/api/missions/{mid}/cancel")
        answered = time.monotonic() - t0
        assert r.status_code == 200, r.text
    m = srv.wait_status(mid, FINAL, timeout=60)
    final_s = time.monotonic() - t0
    assert m["status"] == "cancelled", m
    assert outcome == ["PlanningStopped"], outcome  # the build was cut, not finished
    # generous: well under the rest of the start (world, first solve) on this site; the
    # 1 s figure is `seek bench cancel`'s
    assert final_s < 10.0, (answered, final_s)
    with srv.client("viewer") as c:
        events = c.get(f"/api/missions/{mid}/events").json()
    assert events[-2]["payload"]["status"] == "cancelled" and events[-1]["type"] == "result"
    assert not any(e["type"] == "pose" for e in events)  # it never started moving


def test_the_worker_reads_the_stored_scene_graph(
    live: Any, db_url: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two missions on one revision: neither builds the scene graph from the site (the
    upload stored it); the worker reads the snapshot from the database once and gives each
    mission its own graph restored from it."""
    from mission.scene_graph import SceneGraph

    srv = live(db_url=db_url, mission_pace=0.0)
    site_id = srv.add_site()  # builds and stores the revision's DSG
    store = srv.app.state.seek.store
    calls = {"from_site": 0, "from_dict": 0, "dsg_of_revision": 0}
    from_site, from_dict = SceneGraph.from_site, SceneGraph.from_dict
    read = store.dsg_of_revision

    def count(name: str, fn: Any) -> Any:
        def wrapper(*a: Any, **kw: Any) -> Any:
            calls[name] += 1
            return fn(*a, **kw)

        return wrapper

    monkeypatch.setattr(SceneGraph, "from_site", staticmethod(count("from_site", from_site)))
    monkeypatch.setattr(SceneGraph, "from_dict", staticmethod(count("from_dict", from_dict)))
    monkeypatch.setattr(store, "dsg_of_revision", count("dsg_of_revision", read))
    body = {"site_id": site_id, "target": "fire extinguisher", "start": {"room": "r-office"}}
    for seed in (1, 2):
        with srv.client("operator") as c:
            r = c.post("/api/missions", json={**body, "seed": seed})
            assert r.status_code == 201, r.text
        m = srv.wait_status(r.json()["id"], FINAL, timeout=180)
        assert m["status"] == "succeeded", m
    assert calls == {"from_site": 0, "from_dict": 2, "dsg_of_revision": 1}, calls
