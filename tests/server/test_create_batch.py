"""`CreateBatcher`: concurrent creates share one transaction; coroutines await its answer."""

from __future__ import annotations

import asyncio
from typing import Any

from server.create_batch import CreateBatcher
from storage.models import MissionCreate, MissionEventCreate
from storage.repo import NotFoundError, Store
from tests.db_fixtures import store  # noqa: F401 (fixture, on db_url)
from tests.support import three_room_dict


def test_submit_async_answers_every_waiter_of_a_batch(store: Store) -> None:  # noqa: F811
    """From one event loop: 30 creates (one for an unknown site) are stored in fewer
    transactions than requests, each waiter gets its own answer, a cancelled waiter does not
    stop the others, and every mission is stored with its first event."""
    site = store.create_site("batch-async", three_room_dict())
    batcher = CreateBatcher(store)

    def item(k: int, site_id: int = site.id) -> tuple[MissionCreate, MissionEventCreate]:
        data = MissionCreate(site_id=site_id, query=f"mug {k}", target="mug")
        return data, MissionEventCreate(type="state", t=float(k), payload={"status": "queued"})

    async def run() -> list[Any]:
        futs = [batcher.submit_async(*item(k)) for k in range(30)]
        futs.append(batcher.submit_async(*item(99, site_id=10**6)))
        futs[3].cancel()  # a request that went away: the rest are still answered
        return await asyncio.gather(*futs, return_exceptions=True)

    try:
        out = asyncio.run(run())
    finally:
        batcher.close()
    assert isinstance(out[3], asyncio.CancelledError)
    assert isinstance(out[-1], NotFoundError)
    made = [o for k, o in enumerate(out[:-1]) if k != 3]
    assert all(created for _, created in made)
    assert [m.query for m, _ in made] == [f"mug {k}" for k in range(30) if k != 3]
    assert batcher.created == 30 and 1 <= batcher.batches < 30  # grouped, all stored
    stored = {m.id for m in store.list_missions(limit=500)}
    assert {m.id for m, _ in made} <= stored and len(stored) == 30  # the cancelled one too
    for m, _ in made:
        assert [e.payload for e in store.events_after(m.id)] == [{"status": "queued"}]
