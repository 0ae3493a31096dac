"""`MissionRepo.write_batch`: many missions' event appends and steps in one transaction,
on both backends (the worker's `BatchWriter` writes through it)."""

from __future__ import annotations

from typing import Any

import pytest
from sqlalchemy import event

from storage.mission_repo import MissionWrite, MissionWritten
from storage.models import MissionEventCreate
from storage.repo import ConflictError, NotFoundError, PosteriorEvidence, StepRecord, Store
from tests.support import running_mission


def _ev(x: float) -> MissionEventCreate:
    return MissionEventCreate(type="pose", t=x, payload={"x": x})


def test_one_transaction_for_many_missions_and_refusals_stay_local(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    site = store.create_site("hq", three_room_json)
    a, b, done = (running_mission(store, site.id) for _ in range(3))
    store.finish(done, "succeeded", {"success": True, "path_length": 1.0})
    store.record_step(b, StepRecord(step=0))
    commits: list[int] = []

    def on_commit(_conn: Any) -> None:
        commits.append(1)

    event.listen(store.engine, "commit", on_commit)
    try:
        out = store.write_batch(
            [
                MissionWrite(a, [_ev(1.0), _ev(2.0)]),
                MissionWrite(done, [_ev(9.0)]),  # final: refused, the others stay
                MissionWrite(
                    a,
                    [_ev(3.0)],
                    StepRecord(
                        step=0,
                        room_id="r-hall",
                        evidence=[
                            PosteriorEvidence("coffee mug", "r-hall", "searched", 0.4, 0.3, 0.8)
                        ],
                    ),
                ),
                MissionWrite(b, [_ev(4.0)], StepRecord(step=0)),  # written before: refused
                MissionWrite(b, [_ev(5.0)], StepRecord(step=1)),
                MissionWrite("no-such-mission", [_ev(6.0)]),
            ]
        )
    finally:
        event.remove(store.engine, "commit", on_commit)
    assert len(commits) == 1  # one transaction for the whole batch
    assert isinstance(out[1], ConflictError) and "succeeded" in str(out[1])
    assert isinstance(out[3], ConflictError) and "step 0" in str(out[3])
    assert isinstance(out[5], NotFoundError)
    first, third, fifth = out[0], out[2], out[4]
    assert isinstance(first, MissionWritten) and isinstance(third, MissionWritten)
    assert isinstance(fifth, MissionWritten)
    # a's events: its `running` state event (1), then 2, 3 and the step's 4
    assert first.event_seqs == (2, 3) and third.event_seqs == (4,)
    assert third.step is not None and third.step.event_seqs == (4,)
    assert [e.payload.get("x") for e in store.events_after(a, 1)] == [1.0, 2.0, 3.0]
    assert [s.step for s in store.list_steps(a)] == [0]
    assert store.get_mission(a).steps_completed == 1  # type: ignore[union-attr]
    assert store.get_posterior(site.id, "coffee mug")["r-hall"].n_searched == 1
    assert [s.step for s in store.list_steps(b)] == [0, 1]
    assert [e.payload.get("x") for e in store.events_after(b, 1)] == [5.0]
    assert store.events_after(done, 0)[-1].type == "result"  # nothing after the result


def test_a_failing_write_writes_nothing_of_the_batch(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    site = store.create_site("hq", three_room_json)
    a, b = running_mission(store, site.id), running_mission(store, site.id)
    from storage.repo import ObjectSighting

    bad = StepRecord(step=0, objects=[ObjectSighting("x", "mug", "r-hall", (8.0, 2.0, 0.5), 1.5)])
    with pytest.raises(ValueError, match="confidence"):
        store.write_batch([MissionWrite(a, [_ev(1.0)]), MissionWrite(b, [], bad)])
    assert store.get_mission(a).last_seq == 1  # type: ignore[union-attr]
    assert store.list_steps(b) == []


def test_batched_writes_store_the_rows_append_events_and_record_step_store(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    """`write_batch` writes events and the missions' counters with SQLAlchemy Core,
    `append_events` / `record_step` through the ORM: the stored rows (every column, raw,
    e.g. a payload's JSON) agree but for ids."""
    from sqlalchemy import select

    from storage.models import Mission, MissionEvent

    site = store.create_site("hq", three_room_json)
    orm, core = running_mission(store, site.id), running_mission(store, site.id)
    payload = {"x": 1.5, "none": None, "list": [1, "a"], "nested": {"k": True}}
    evs = [MissionEventCreate(type="pose", t=3.25, payload=payload), _ev(4.0)]
    store.append_events(orm, evs)
    store.record_step(orm, StepRecord(step=0, room_id="r-hall", events=evs[1:]))
    out = store.write_batch(
        [MissionWrite(core, evs), MissionWrite(core, evs[1:], StepRecord(step=0, room_id="r-hall"))]
    )
    assert not any(isinstance(r, Exception) for r in out), out
    mt, et = Mission.__table__, MissionEvent.__table__  # type: ignore[attr-defined]
    with store.engine.connect() as c:

        def rows(table: Any, where: Any, order: Any) -> list[dict[str, Any]]:
            got = c.execute(select(table).where(where).order_by(order)).mappings().all()
            return [{k: v for k, v in r.items() if k not in ("id", "mission_id")} for r in got]

        def ours(mid: str) -> Any:  # seq 1 is the `running` state event (wall-clock t)
            return (et.c.mission_id == mid) & (et.c.seq > 1)

        assert rows(et, ours(core), et.c.seq) == rows(et, ours(orm), et.c.seq)
        assert len(rows(et, ours(core), et.c.seq)) == 3
        skip = {"created_at", "started_at"}
        m_core, m_orm = (
            {k: v for k, v in r[0].items() if k not in skip}
            for r in (rows(mt, mt.c.id == mid, mt.c.id) for mid in (core, orm))
        )
        assert m_core == m_orm and m_core["last_seq"] == 4 and m_core["steps_completed"] == 1
