"""Store CRUD on both backends: sites and revisions, missions, events, steps, posterior, tokens."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mission.belief import RoomBelief, update_entered, update_searched
from mission.site import SiteError
from storage.models import DetectionCreate, MissionCreate, MissionEventCreate
from storage.repo import (
    P_CEILING,
    ConflictError,
    NotFoundError,
    ObjectSighting,
    PosteriorEvidence,
    StepRecord,
    Store,
    hash_token,
)


def _mission(store: Store, site_id: int, key: str | None = None, **kw: Any) -> str:
    m, _ = store.create_mission(
        MissionCreate(
            site_id=site_id,
            query="find a coffee mug",
            target="coffee mug",
            idempotency_key=key,
            **kw,
        )
    )
    return m.id


def test_site_revisions_keep_every_upload(store: Store, three_room_json: dict[str, Any]) -> None:
    site = store.create_site("hq", three_room_json, note="first plan")
    assert site.current_revision == 1
    changed = {**three_room_json, "name": "three rooms, renovated"}
    rev2 = store.add_revision(site.id, changed, note="renovation")
    assert rev2.number == 2
    assert store.get_site(site.id).current_revision == 2  # type: ignore[union-attr]
    assert [r.number for r in store.list_revisions(site.id)] == [1, 2]
    assert store.get_revision(site.id, 1).site_json == three_room_json  # type: ignore[union-attr]
    assert store.get_revision(site.id).site_json["name"] == "three rooms, renovated"  # type: ignore[union-attr]
    assert store.get_revision(site.id, 1).sha256 != rev2.sha256  # type: ignore[union-attr]
    assert store.get_site_by_name("hq").id == site.id  # type: ignore[union-attr]
    with pytest.raises(ConflictError, match="hq"):
        store.create_site("hq", three_room_json)


def test_invalid_site_file_is_refused_and_nothing_stored(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    bad = {**three_room_json, "connections": [{"rooms": ["r-kitchen", "r-nowhere"]}]}
    with pytest.raises(SiteError, match="r-nowhere"):
        store.create_site("bad", bad)
    assert store.list_sites() == []
    site = store.create_site("ok", three_room_json)
    with pytest.raises(SiteError):
        store.add_revision(site.id, bad)
    assert store.get_site(site.id).current_revision == 1  # type: ignore[union-attr]
    with pytest.raises(NotFoundError):
        store.add_revision(site.id + 100, three_room_json)


def test_dsg_snapshot_per_revision(
    store: Store, three_room_site: Any, three_room_json: dict
) -> None:
    from mission.scene_graph import SceneGraph

    graph = SceneGraph.from_site(three_room_site).to_dict()
    site = store.create_site("hq", three_room_json, dsg=graph)
    snap = store.latest_dsg(site.id)
    assert snap is not None and snap.node_count == len(graph["nodes"]) > 3
    assert SceneGraph.from_dict(snap.graph).room_ids() == ["r-kitchen", "r-hall", "r-office"]
    store.add_revision(site.id, three_room_json)
    assert store.latest_dsg(site.id) is None  # the new revision has no snapshot yet
    store.save_dsg(site.id, graph)
    again = store.save_dsg(site.id, graph)  # replacing is allowed
    assert store.latest_dsg(site.id).id == again.id  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="nodes"):
        store.save_dsg(site.id, {"edges": []})


def test_mission_create_is_idempotent_on_key(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    a, created_a = store.create_mission(
        MissionCreate(site_id=site.id, query="q", target="coffee mug", idempotency_key="k-1")
    )
    b, created_b = store.create_mission(
        MissionCreate(site_id=site.id, query="q", target="coffee mug", idempotency_key="k-1")
    )
    assert created_a and not created_b and a.id == b.id
    assert len(store.list_missions(site_id=site.id)) == 1
    with pytest.raises(ConflictError, match="k-1"):
        store.create_mission(
            MissionCreate(site_id=site.id, query="q", target="sink", idempotency_key="k-1")
        )
    c, created_c = store.create_mission(MissionCreate(site_id=site.id, query="q", target="sink"))
    assert created_c and c.status == "queued" and c.revision_id
    with pytest.raises(NotFoundError):
        store.create_mission(MissionCreate(site_id=999, query="q", target="sink"))
    assert [m.id for m in store.list_missions(status="queued")] == [c.id, a.id]


def test_get_missions_reads_many_as_get_mission_reads_one(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    ids = [_mission(store, site.id) for _ in range(3)]
    store.set_status(ids[1], "running")
    found = store.get_missions([*ids, "no-such-mission", ids[0]])
    assert sorted(found) == sorted(ids)  # unknown ids left out, duplicates read once
    for i in ids:
        assert found[i] == store.get_mission(i)
    assert found[ids[1]].status == "running"
    assert store.get_missions([]) == {}


def test_status_changes_write_state_events(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    m = store.set_status(mid, "running")
    assert m.status == "running" and m.started_at is not None
    result = {
        "success": True,
        "path_length": 12.0,
        "shortest_path_length": 9.0,
        "spl": 0.75,
        "rooms_visited": ["r-kitchen", "r-hall", "r-office"],
    }
    m = store.set_result(mid, result, status="succeeded")
    assert (m.status, m.spl, m.success, m.path_length) == ("succeeded", 0.75, True, 12.0)
    assert m.finished_at is not None and m.result == result
    events = store.events_after(mid)
    assert [(e.seq, e.type) for e in events] == [(1, "state"), (2, "result"), (3, "state")]
    assert events[0].payload == {"status": "running"}
    assert events[2].to_contract()["mission_id"] == mid
    with pytest.raises(ConflictError, match="succeeded"):
        store.set_status(mid, "running")
    with pytest.raises(ValueError, match="status must be"):
        store.set_status(mid, "paused")
    with pytest.raises(NotFoundError):
        store.set_status("nope", "running")
    with pytest.raises(ValueError, match="success"):
        store.set_result(mid, {"spl": 1.0})


def test_event_seq_is_monotonic_and_replayable(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    a, b = _mission(store, site.id), _mission(store, site.id)
    for i in range(5):
        store.append_event(a, "pose", {"x": float(i), "y": 0.0, "z": 0.0, "yaw": 0.0})
    store.append_event(b, "pose", {"x": 0.0})
    batch = store.append_events(
        a, [MissionEventCreate(type="belief", t=1.0, payload={"rooms": {}}) for _ in range(2)]
    )
    assert [e.seq for e in batch] == [6, 7]
    assert [e.seq for e in store.events_after(a)] == list(range(1, 8))
    assert [e.payload["x"] for e in store.events_after(a, 2, limit=2)] == [2.0, 3.0]
    assert [e.seq for e in store.events_after(b)] == [1]
    assert store.get_mission(a).last_seq == 7  # type: ignore[union-attr]
    assert store.events_after(a, 7) == []


def _ev(room: str, kind: str, p_detect: float | None = None) -> PosteriorEvidence:
    return PosteriorEvidence("Coffee  Mug", room, kind, 0.4, 0.3, p_detect)  # type: ignore[arg-type]


def test_record_step_writes_everything_the_step_learned(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    store.set_status(mid, "running")
    rec = StepRecord(
        step=0,
        action={"kind": "search", "room": "r-hall"},
        room_id="r-hall",
        evidence=[
            _ev("r-hall", "entered"),
            _ev("r-hall", "searched", 0.8),
            _ev("r-office", "seen"),
        ],
        objects=[ObjectSighting("obj:mug-7", "coffee mug", "r-office", (12.0, 3.0, 0.8), 0.9)],
        detections=[
            DetectionCreate(
                label="coffee mug",
                confidence=0.9,
                x=12.0,
                y=3.0,
                z=0.8,
                room_id="r-office",
                status="confirmed",
                object_id="mug-7",
                t=5.0,
            )
        ],
        events=[MissionEventCreate(type="belief", t=5.0, payload={"target": "coffee mug"})],
    )
    written = store.record_step(mid, rec)
    b = RoomBelief("coffee mug", ("r-hall",), (0.4,), (0.3,))
    expected_hall = update_searched(update_entered(b, "r-hall"), "r-hall", 0.8).p[0]
    assert written.posterior["coffee mug"]["r-hall"] == pytest.approx(expected_hall)
    post = store.get_posterior(site.id, "coffee mug")
    assert post["r-hall"].p == pytest.approx(expected_hall)
    assert (post["r-hall"].n_entered, post["r-hall"].n_searched, post["r-hall"].n_seen) == (1, 1, 0)
    assert post["r-office"].p == P_CEILING and post["r-office"].n_seen == 1
    assert post["r-hall"].p_prior == 0.4 and post["r-hall"].version == 2
    objs = store.list_objects(site.id, "COFFEE MUG")
    assert [(o.object_id, o.room_id, o.times_seen) for o in objs] == [("mug-7", "r-office", 1)]
    assert objs[0].first_seen == objs[0].last_seen
    assert [d.object_id for d in store.list_detections(mission_id=mid)] == ["mug-7"]
    assert store.list_steps(mid)[0].action == {"kind": "search", "room": "r-hall"}
    assert written.event_seqs == (2,)
    assert store.get_mission(mid).steps_completed == 1  # type: ignore[union-attr]

    # The same object seen again in a later step refreshes its node.
    store.record_step(
        mid,
        StepRecord(
            step=1,
            objects=[ObjectSighting("mug-7", "coffee mug", "r-office", (12.1, 3.0, 0.8), 0.7)],
        ),
    )
    (obj,) = store.list_objects(site.id)
    assert obj.times_seen == 2 and obj.x == 12.1 and obj.confidence == 0.9
    assert obj.last_seen > obj.first_seen


def test_record_step_is_all_or_nothing(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    store.set_status(mid, "running")
    store.record_step(mid, StepRecord(step=0, evidence=[_ev("r-hall", "searched", 0.8)]))
    before = store.get_posterior(site.id, "coffee mug")
    bad = StepRecord(
        step=1,
        evidence=[_ev("r-kitchen", "searched", 0.8), _ev("r-hall", "searched", 0.8)],
        objects=[ObjectSighting("x", "coffee mug", "r-hall", (8.0, 2.0, 0.5), 1.5)],
        events=[MissionEventCreate(type="belief", t=1.0, payload={})],
    )
    with pytest.raises(ValueError, match="confidence"):
        store.record_step(mid, bad)
    dup = StepRecord(step=0, evidence=[_ev("r-hall", "searched", 0.8)])
    with pytest.raises(ConflictError, match="step 0"):
        store.record_step(mid, dup)
    after = store.get_posterior(site.id, "coffee mug")
    assert {k: (v.p, v.version) for k, v in after.items()} == {
        k: (v.p, v.version) for k, v in before.items()
    }
    assert set(after) == {"r-hall"}
    assert [s.step for s in store.list_steps(mid)] == [0]
    assert store.list_objects(site.id) == []
    assert [e.type for e in store.events_after(mid)] == ["state"]
    store.set_status(mid, "cancelled")
    with pytest.raises(ConflictError, match="cancelled"):
        store.record_step(mid, StepRecord(step=1))


def test_posterior_is_clamped_so_memory_can_still_change(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    for _ in range(40):
        store.apply_evidence(site.id, [_ev("r-hall", "searched", 0.9)])
    low = store.get_posterior(site.id, "coffee mug")["r-hall"]
    assert low.p == pytest.approx(0.02) and low.n_searched == 40
    store.apply_evidence(site.id, [_ev("r-hall", "seen")])
    assert store.get_posterior(site.id, "coffee mug")["r-hall"].p == pytest.approx(0.98)
    store.apply_evidence(site.id, [_ev("r-hall", "searched", 0.9)])
    assert store.get_posterior(site.id, "coffee mug")["r-hall"].p < 0.9
    # A prior already below the floor is not raised by a miss.
    low_prior = PosteriorEvidence("coffee mug", "r-kitchen", "entered", 0.01, 0.3)
    store.apply_evidence(site.id, [low_prior])
    assert store.get_posterior(site.id, "coffee mug")["r-kitchen"].p == pytest.approx(0.01)
    with pytest.raises(NotFoundError):
        store.apply_evidence(site.id + 1, [_ev("r-hall", "seen")])
    with pytest.raises(ValueError, match="p_detect"):
        PosteriorEvidence("mug", "r-hall", "searched", 0.5, 0.5)


def test_mark_interrupted_keeps_events(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    running, queued, done = (_mission(store, site.id) for _ in range(3))
    store.set_status(running, "running")
    store.append_event(running, "pose", {"x": 1.0})
    store.set_status(done, "running")
    store.set_status(done, "failed", reason="no path")
    assert store.mark_interrupted() == [running]
    m = store.get_mission(running)
    assert m is not None and m.status == "interrupted" and m.finished_at is not None
    assert [e.type for e in store.events_after(running)] == ["state", "pose", "state"]
    assert store.events_after(running)[-1].payload["status"] == "interrupted"
    assert store.get_mission(queued).status == "queued"  # type: ignore[union-attr]
    assert store.get_mission(done).status == "failed"  # type: ignore[union-attr]
    assert store.mark_interrupted() == []


def test_tokens_are_stored_hashed(store: Store, db_url: str) -> None:
    plaintext, tok = store.create_token("ci", "operator")
    assert plaintext.startswith("seek_") and len(plaintext) > 40
    assert store.verify_token(plaintext) == tok and tok.role == "operator"
    assert store.verify_token(plaintext + "x") is None
    assert store.verify_token("") is None
    from sqlalchemy import text

    with store.engine.connect() as conn:
        stored = [tuple(r) for r in conn.execute(text("SELECT token_hash, prefix FROM api_token"))]
    assert stored == [(hash_token(plaintext), plaintext[:12])]
    assert plaintext not in str(stored[0][0])
    store.revoke_token(tok.id)
    assert store.verify_token(plaintext) is None
    with pytest.raises(ValueError, match="role"):
        store.create_token("x", "root")


def test_robots_and_deployments(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    r1 = store.get_or_create_robot("spot-1")
    assert store.get_or_create_robot("spot-1").id == r1.id
    dep = store.start_deployment(r1.id, site.id, note="night shift")
    mid = _mission(store, site.id, robot_id=r1.id, deployment_id=dep.id)
    assert store.get_mission(mid).deployment_id == dep.id  # type: ignore[union-attr]
    assert store.end_deployment(dep.id).ended_at is not None
    with pytest.raises(NotFoundError):
        store.start_deployment(999, site.id)


def test_deleting_a_site_deletes_its_memory(store: Store, three_room_json: dict) -> None:
    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    store.set_status(mid, "running")
    store.record_step(mid, StepRecord(step=0, evidence=[_ev("r-hall", "seen")]))
    store.delete_site(site.id)
    assert store.get_mission(mid) is None and store.get_posterior(site.id, "coffee mug") == {}


def test_object_classes_are_keyed_like_the_planner_keys_them(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    store.apply_evidence(site.id, [PosteriorEvidence("Coffee_Mug", "r-hall", "seen", 0.3, 0.3)])
    store.apply_evidence(site.id, [PosteriorEvidence("coffee-mug ", "r-hall", "seen", 0.3, 0.3)])
    post = store.get_posterior(site.id, "COFFEE  MUG")
    assert post["r-hall"].n_seen == 2 and post["r-hall"].object_class == "coffee mug"


def test_finish_writes_state_then_result_in_one_transaction(
    store: Store, three_room_json: dict
) -> None:
    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    store.set_status(mid, "running")
    result = {"success": False, "path_length": 3.0, "spl": 0.0, "reason": "budget"}
    with pytest.raises(ValueError, match="final status"):
        store.finish(mid, "running", result)
    with pytest.raises(ValueError, match="success"):
        store.finish(mid, "failed", {"path_length": 1.0})
    assert store.get_mission(mid).status == "running"  # type: ignore[union-attr]
    evs = store.finish(mid, "failed", result, reason="budget")
    assert [(e.type, e.seq) for e in evs] == [("state", 2), ("result", 3)]
    m = store.get_mission(mid)
    assert m is not None and (m.status, m.reason, m.spl, m.success) == (
        "failed",
        "budget",
        0.0,
        False,
    )
    with pytest.raises(ConflictError, match="failed already"):
        store.finish(mid, "succeeded", result)
    assert store.get_mission(mid).last_seq == 3  # type: ignore[union-attr]


@settings(max_examples=80, deadline=None)
@given(
    p0=st.floats(0.0, 1.0),
    misses=st.lists(
        st.tuples(st.sampled_from(["entered", "searched"]), st.floats(0.0, 1.0)), max_size=8
    ),
    data=st.data(),
)
def test_misses_commute_so_interleaved_robots_agree(p0: float, misses: list, data: Any) -> None:
    """Two robots' misses may reach the store in any order: the stored p is the same."""
    from storage.repo import apply_evidence_value

    evs = [PosteriorEvidence("mug", "r", k, p0, 0.4, d) for k, d in misses]  # type: ignore[arg-type]
    order = data.draw(st.permutations(evs))

    def run(seq: list[PosteriorEvidence]) -> float:
        p = p0
        for e in seq:
            p = apply_evidence_value(p, 0.4, e)
        return p

    assert run(list(order)) == pytest.approx(run(evs), abs=1e-12)


def test_create_missions_is_one_transaction_whose_refusals_undo_nothing(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    site = store.create_site("batch", three_room_json)
    ev = MissionEventCreate(type="state", t=1.0, payload={"status": "queued"})

    def req(key: str | None, target: str = "mug", site_id: int = site.id) -> MissionCreate:
        return MissionCreate(
            site_id=site_id, query=target, target=target, idempotency_key=key,
            request_sha256=None if key is None else f"sha-{target}",
        )  # fmt: skip

    out = store.create_missions(
        [(req("a"), ev), (req(None, site_id=999), ev), (req("a"), ev), (req("a", "cup"), ev),
         (req(None), ev)]
    )  # fmt: skip
    first, missing, replay, other, plain = out
    assert not isinstance(first, Exception) and first[1] is True
    assert isinstance(missing, NotFoundError)
    assert not isinstance(replay, Exception) and replay == (first[0], False)
    assert isinstance(other, ConflictError)
    assert not isinstance(plain, Exception) and plain[1] is True
    assert len(store.list_missions()) == 2
    assert [e.seq for e in store.events_after(first[0].id)] == [1]


def test_no_events_after_a_mission_is_final(store: Store, three_room_json: dict) -> None:
    """A worker that lost its lease must not append to a stream `finish` already closed."""
    from server.service import MissionService

    site = store.create_site("hq", three_room_json)
    mid = _mission(store, site.id)
    store.set_status(mid, "running")
    store.append_event(mid, "pose", {"x": 1.0})
    store.finish(mid, "interrupted", {"success": False, "path_length": 0.0}, reason="lease expired")
    before = [(e.seq, e.type) for e in store.events_after(mid)]
    assert before[-1][1] == "result"
    with pytest.raises(ConflictError, match="interrupted; no more events"):
        store.append_events(mid, [MissionEventCreate(type="pose", t=0.0, payload={"x": 2.0})])
    # The worker's bus drops them (logged) instead of failing the mission thread.
    event = {"type": "pose", "seq": before[-1][0] + 1, "t": 0.0, "payload": {"x": 3.0}}
    MissionService(store).persist_events(mid, [event])  # type: ignore[list-item]
    assert [(e.seq, e.type) for e in store.events_after(mid)] == before


def test_batched_create_stores_the_rows_create_mission_stores(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    """`create_missions` inserts with SQLAlchemy Core, `create_mission` through the ORM: the
    stored rows (every column, raw, e.g. JSON null vs SQL NULL) and what each returns agree."""
    from sqlalchemy import select, text

    from storage.models import Mission, MissionEvent

    site = store.create_site("rows", three_room_json)
    ev = MissionEventCreate(type="state", t=12.5, payload={"status": "queued", "request": {}})

    def data(key: str) -> MissionCreate:
        return MissionCreate(
            site_id=site.id, query="a mug", target="mug", method="seek", start_room="r1",
            idempotency_key=key, request_sha256="ab" * 32,
        )  # fmt: skip

    orm, created = store.create_mission(data("orm"), first_event=ev)
    assert created
    [core] = store.create_missions([(data("core"), ev)])
    assert not isinstance(core, Exception) and core[1] is True
    core_m = core[0]
    assert store.get_mission(core_m.id) == core_m  # what it returned is what is stored
    skip = {"id", "idempotency_key", "created_at"}
    assert {k: v for k, v in core_m.model_dump().items() if k not in skip} == {
        k: v for k, v in orm.model_dump().items() if k not in skip
    }

    def raw(table: Any, where: Any) -> dict[str, Any]:
        with store.engine.connect() as c:
            row = c.execute(select(table).where(where)).mappings().one()
        return {k: v for k, v in row.items() if k not in skip | {"mission_id"}}

    mt, et = Mission.__table__, MissionEvent.__table__  # type: ignore[attr-defined]
    assert raw(mt, mt.c.id == core_m.id) == raw(mt, mt.c.id == orm.id)
    core_ev, orm_ev = raw(et, et.c.mission_id == core_m.id), raw(et, et.c.mission_id == orm.id)
    assert {k: v for k, v in core_ev.items() if k != "id"} == {
        k: v for k, v in orm_ev.items() if k != "id"
    }
    with store.engine.connect() as c:  # `result` is JSON null in both, not SQL NULL
        nulls = c.execute(
            text("SELECT COUNT(*) FROM mission WHERE result IS NULL AND id IN (:a, :b)"),
            {"a": core_m.id, "b": orm.id},
        ).scalar_one()
    assert nulls == 0
