"""The mission queue's claim, lease and heartbeat (`MissionRepo.claim_next`,
`renew_leases`, `expire_leases`, `interrupt_queued`), on SQLite and PostgreSQL.

Workers on other hosts are named `<host>:<pid>:<nonce>` with a host that is not this one,
so `local_worker_gone` (the same-host dead-process shortcut) never applies to them: their
missions end only when their lease runs out.
"""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime
from typing import Any

from storage.mission_repo import local_worker_gone
from storage.models import MissionCreate
from storage.repo import Store

FOREIGN = "seek-test-other-host.invalid:4242:{}"
"""A worker on another host (never this one): only its lease tells whether it is alive."""


def _queue(store: Store, site_id: int, n: int) -> list[str]:
    out = store.create_missions(
        [(MissionCreate(site_id=site_id, query="q", target="coffee mug"), None) for _ in range(n)]
    )
    ids = []
    for item in out:
        assert not isinstance(item, Exception), item
        ids.append(item[0].id)
    return ids


def _lease(store: Store, mission_id: str) -> datetime:
    m = store.get_mission(mission_id)
    assert m is not None and m.lease_expires_at is not None
    lease = m.lease_expires_at
    return lease if lease.tzinfo is not None else lease.replace(tzinfo=UTC)


def test_two_concurrent_claimers_never_take_the_same_mission(
    store: Store, db_url: str, three_room_json: dict[str, Any]
) -> None:
    """Two workers (threads, each with its own `Store` and engine) claim 80 missions as fast
    as they can: every mission is claimed exactly once, by the worker the database names."""
    site = store.create_site("hq", three_room_json)
    ids = set(_queue(store, site.id, 80))
    stores = [Store.open(db_url, migrate=False) for _ in range(2)]
    claimed: list[list[str]] = [[], []]
    errors: list[BaseException] = []
    barrier = threading.Barrier(2)

    def claim(k: int) -> None:
        try:
            barrier.wait(timeout=30)
            while (got := stores[k].claim_next(FOREIGN.format(k), 60.0)) is not None:
                mission, event = got
                assert mission.status == "running" and event.payload["status"] == "running"
                claimed[k].append(mission.id)
        except BaseException as exc:  # reported below, in the test's thread
            errors.append(exc)

    threads = [threading.Thread(target=claim, args=(k,)) for k in range(2)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120)
    finally:
        for st in stores:
            st.close()
    assert not errors, errors
    a, b = set(claimed[0]), set(claimed[1])
    assert len(a) == len(claimed[0]) and len(b) == len(claimed[1])  # none twice by one
    assert not a & b, f"claimed by both workers: {sorted(a & b)}"
    assert a | b == ids
    for k, mine in enumerate((a, b)):
        for mid in mine:
            m = store.get_mission(mid)
            assert m is not None and m.status == "running" and m.worker_id == FOREIGN.format(k)
    assert store.claim_next("late", 60.0) is None


def test_a_foreign_workers_lease_that_is_not_renewed_expires(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    """A worker of another host claims a mission and dies (it never renews): the mission
    stays `running` while the lease holds and becomes `interrupted` (with its `state` and
    `result` events) once it ran out; the shortcut for dead local processes is not used."""
    site = store.create_site("hq", three_room_json)
    (mid,) = _queue(store, site.id, 1)
    worker = FOREIGN.format("dead")
    assert not local_worker_gone(worker)  # only the lease can end it
    got = store.claim_next(worker, 1.5)
    assert got is not None and got[0].id == mid
    assert store.expire_leases() == []  # the lease still holds
    assert store.get_mission(mid).status == "running"  # type: ignore[union-attr]
    time.sleep(max(0.0, (_lease(store, mid) - datetime.now(UTC)).total_seconds()) + 0.2)
    assert store.expire_leases() == [mid]
    m = store.get_mission(mid)
    assert m is not None and m.status == "interrupted"
    last = store.events_after(mid, 0)[-2:]
    assert [e.type for e in last] == ["state", "result"]
    assert last[0].payload["status"] == "interrupted"
    assert last[1].payload["success"] is False
    assert store.expire_leases() == []  # once


def test_renew_leases_extends_only_the_workers_own_leases(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    """Worker A renews with B's mission in its list: only A's lease moves; B's runs out and
    its mission (only it) is interrupted."""
    site = store.create_site("hq", three_room_json)
    first, second = _queue(store, site.id, 2)
    a, b = FOREIGN.format("a"), FOREIGN.format("b")
    assert store.claim_next(a, 1.5)[0].id == first  # type: ignore[index]
    assert store.claim_next(b, 1.5)[0].id == second  # type: ignore[index]
    b_lease = _lease(store, second)
    assert store.renew_leases(a, [first, second], 120.0) == 1
    assert (_lease(store, first) - datetime.now(UTC)).total_seconds() > 100
    assert _lease(store, second) == b_lease
    assert store.get_mission(second).worker_id == b  # type: ignore[union-attr]
    assert store.renew_leases(a, [], 120.0) == 0
    time.sleep(max(0.0, (b_lease - datetime.now(UTC)).total_seconds()) + 0.2)
    assert store.expire_leases() == [second]
    assert store.get_mission(first).status == "running"  # type: ignore[union-attr]
    # a lease is not renewed once its mission ended
    assert store.renew_leases(b, [second], 120.0) == 0


def test_interrupt_queued_marks_every_queued_mission_in_one_statement(
    store: Store, three_room_json: dict[str, Any]
) -> None:
    """1,200 queued missions (more than any chunk of ids a statement could take) become
    `interrupted` with one UPDATE of the mission table; each gets its `state` and `result`
    events at the next two sequence numbers; a running mission is left alone."""
    from sqlalchemy import event

    site = store.create_site("hq", three_room_json)
    (running,) = _queue(store, site.id, 1)
    assert store.claim_next(FOREIGN.format("r"), 120.0) is not None
    queued = _queue(store, site.id, 1200)
    before = {mid: store.get_mission(mid).last_seq for mid in queued[:3]}  # type: ignore[union-attr]
    statements: list[str] = []

    def seen(_conn: Any, _cursor: Any, statement: str, *_a: Any) -> None:
        statements.append(" ".join(statement.split()).lower())

    event.listen(store.engine, "before_cursor_execute", seen)
    try:
        assert store.interrupt_queued(reason="test shutdown") == 1200
    finally:
        event.remove(store.engine, "before_cursor_execute", seen)
    updates = [s for s in statements if s.startswith("update mission ")]
    assert len(updates) == 1, updates
    assert store.count_status("queued") == 0
    assert store.count_status("interrupted") == 1200
    assert store.get_mission(running).status == "running"  # type: ignore[union-attr]
    for mid, seq in before.items():
        m = store.get_mission(mid)
        assert m is not None and m.last_seq == seq + 2 and m.reason == "test shutdown"
        evs = store.events_after(mid, seq)
        assert [(e.seq, e.type) for e in evs] == [(seq + 1, "state"), (seq + 2, "result")]
        assert evs[0].payload == {"status": "interrupted", "reason": "test shutdown"}
    assert store.interrupt_queued() == 0
