"""The DSG of a revision is built once: GET /dsg reads the cached document until the
revision or the site's remembered objects change."""

from __future__ import annotations

from typing import Any

from storage.repo import ObjectSighting, StepRecord
from tests.support import three_room_dict


def test_dsg_is_cached_per_revision_and_objects(live: Any, db_url: str) -> None:
    srv = live(db_url=db_url)
    site_id = srv.add_site()
    cache = srv.app.state.seek.dsg
    with srv.client("viewer") as c:
        first = c.get(f"/api/sites/{site_id}/dsg")
        assert first.status_code == 200, first.text
        again = c.get(f"/api/sites/{site_id}/dsg")
        assert again.content == first.content
        assert cache.documents_built == 1
        assert cache.builds == 0  # the upload stored the snapshot; nothing rebuilt it

        # a remembered object changes the document (and only then is it rebuilt)
        store = srv.app.state.seek.store
        from storage.models import MissionCreate

        m, _ = store.create_mission(
            MissionCreate(site_id=site_id, query="mug", target="mug", method="seek")
        )
        store.set_status(m.id, "running")
        store.record_step(
            m.id,
            StepRecord(
                step=0,
                objects=(ObjectSighting("mug-9", "mug", "r-office", (12.0, 2.0, 0.8), 0.9),),
            ),
        )
        after = c.get(f"/api/sites/{site_id}/dsg").json()
        assert any(n["id"] == "obj:mug-9" for n in after["nodes"])
        assert cache.documents_built == 2
        c.get(f"/api/sites/{site_id}/dsg")
        assert cache.documents_built == 2

        # a new revision is a new graph
        doc = three_room_dict()
        doc["rooms"][0]["label"] = "break room"
        with srv.client("admin") as a:
            assert a.post("/api/sites", json=doc).status_code == 200
        revised = c.get(f"/api/sites/{site_id}/dsg").json()
        assert any(n.get("label") == "break room" for n in revised["nodes"])
        assert c.get("/api/sites/999/dsg").status_code == 404
