"""Issue 14 over HTTP: targets and start rooms as operators write them.

Real server (uvicorn), real resolver (MiniLM + aliases); the mission body is the scripted
one (what the robot does is tested in tests/sim and tests/server/test_sim_missions.py).
"""

from __future__ import annotations

from typing import Any

from tests.server.conftest import scripted_body
from tests.support import three_room_dict


def _site(srv: Any) -> int:
    doc = three_room_dict()
    doc["objects"].append(
        {
            "id": "aed-1",
            "label": "defibrillator",
            "room": "r-hall",
            "position": [8.0, 1.0, 1.2],
            "size": [0.3, 0.15, 0.35],
        }
    )
    doc["objects"].append(
        {
            "id": "kit-1",
            "label": "spill kit",
            "room": "r-office",
            "position": [11.0, 1.0, 0.3],
            "size": [0.5, 0.4, 0.5],
        }
    )
    doc["objects"].append(
        {
            "id": "kit-2",
            "label": "first aid kit",
            "room": "r-kitchen",
            "position": [1.0, 1.0, 1.2],
            "size": [0.3, 0.1, 0.25],
        }
    )
    return srv.add_site(doc)


def _post(srv: Any, body: dict[str, Any]) -> Any:
    with srv.client("operator") as c:
        return c.post("/api/missions", json=body)


def test_a_synonym_resolves_and_the_mission_carries_it(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = _site(srv)
    r = _post(srv, {"site_id": site_id, "target": "AED", "start": {"room": "Corridor 2.01"}})
    assert r.status_code == 201, r.text
    m = r.json()
    assert m["start"] == {"room": "r-hall"}  # by name -> the id
    t = m["target_resolved"]
    assert t["class"] == "defibrillator" and t["matches"] == ["defibrillator"]
    assert t["known"] is True and 0.9 <= t["confidence"] <= 1.0 and t["query"] == "aed"
    with srv.client("viewer") as c:
        again = c.get(f"/api/missions/{m['id']}").json()
    assert again["target_resolved"] == t


def test_ambiguous_target_is_422_with_candidates_unless_the_class_is_given(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = _site(srv)
    r = _post(srv, {"site_id": site_id, "target": "kit"})
    assert r.status_code == 422, r.text
    detail = r.json()["detail"][0]
    assert detail["field"] == "target"
    names = {c["class"] for c in detail["candidates"]}
    assert {"first aid kit", "spill kit"} <= names
    ok = _post(srv, {"site_id": site_id, "target": "kit", "target_class": "spill kit"})
    assert ok.status_code == 201, ok.text
    assert ok.json()["target_resolved"]["matches"] == ["spill kit"]
    bad = _post(srv, {"site_id": site_id, "target": "kit", "target_class": "trombone stand"})
    assert bad.status_code == 422 and bad.json()["detail"][0]["field"] == "target_class"
    with srv.client("viewer") as c:
        assert len(c.get("/api/missions").json()) == 1  # the refused requests stored nothing


def test_unknown_target_runs_flagged(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = _site(srv)
    r = _post(srv, {"site_id": site_id, "target": "giraffe"})
    assert r.status_code == 201, r.text
    t = r.json()["target_resolved"]
    assert t["known"] is False and t["class"] == "giraffe"


def test_unknown_room_is_422_with_did_you_mean(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = _site(srv)
    r = _post(srv, {"site_id": site_id, "target": "AED", "start": {"room": "Kitchn"}})
    assert r.status_code == 201, r.text  # a typo of a room name is still that room
    assert r.json()["start"] == {"room": "r-kitchen"}
    r = _post(srv, {"site_id": site_id, "target": "AED", "start": {"room": "Basement"}})
    assert r.status_code == 422
    d = r.json()["detail"][0]
    assert d["field"] == "start.room" and "did you mean" in d["msg"]
    assert {c["id"] for c in d["candidates"]} <= {"r-kitchen", "r-hall", "r-office"}


def test_belief_preview_resolves_the_target(live: Any) -> None:
    srv = live(mission_body=scripted_body())
    site_id = _site(srv)
    with srv.client("viewer") as c:
        r = c.get(f"/api/sites/{site_id}/belief", params={"target": "fire extinguishers"})
    assert r.status_code == 200, r.text
    assert r.json()["target_resolved"]["class"] == "fire extinguisher"
