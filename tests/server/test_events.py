"""Event bus: sequencing, replay for late subscribers, live delivery across threads, closing."""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

import pytest

from server.events import EventBus


class _Log:
    """Storage side of the bus for these unit tests: events kept in a dict of lists."""

    def __init__(self) -> None:
        self.rows: dict[str, list[dict[str, Any]]] = {}
        self.final: set[str] = set()
        self.batches = 0

    def persist(self, mission_id: str, events: list[dict[str, Any]]) -> None:
        rows = self.rows.setdefault(mission_id, [])
        for ev in events:
            assert not rows or ev["seq"] == rows[-1]["seq"] + 1, "persisted out of order"
            rows.append(ev)
        self.batches += 1

    def read(self, mission_id: str, after_seq: int) -> list[dict[str, Any]]:
        return [e for e in self.rows.get(mission_id, []) if e["seq"] > after_seq]

    def is_final(self, mission_id: str) -> bool:
        return mission_id in self.final


def _bus(store: _Log, flush: float = 0.05) -> EventBus:
    return EventBus(
        store.persist, store.read, store.is_final, flush_seconds=flush, poll_seconds=0.05
    )


async def _collect(bus: EventBus, mission_id: str, after: int = 0) -> list[dict[str, Any]]:
    return [ev async for ev in bus.subscribe(mission_id, after)]


def test_seq_starts_at_one_and_result_closes_and_persists() -> None:
    store = _Log()
    bus = _bus(store)
    bus.open("m1")
    for k in range(5):
        bus.publish("m1", "pose", {"x": k})
    bus.publish("m1", "result", {"success": True})
    assert not bus.is_live("m1")
    assert [e["seq"] for e in store.rows["m1"]] == [1, 2, 3, 4, 5, 6]
    assert store.rows["m1"][-1]["type"] == "result"
    with pytest.raises(KeyError):
        bus.publish("m1", "pose", {})


def test_unknown_event_type_is_refused() -> None:
    bus = _bus(_Log())
    bus.open("m1")
    with pytest.raises(ValueError, match="unknown event type"):
        bus.publish("m1", "teleport", {})


def test_late_subscriber_replays_then_follows_live() -> None:
    store = _Log()
    bus = _bus(store)
    bus.open("m1")
    for k in range(3):
        bus.publish("m1", "pose", {"x": k})

    def producer() -> None:
        for k in range(3, 50):
            time.sleep(0.002)
            bus.publish("m1", "pose", {"x": k})
        bus.publish("m1", "result", {"success": False})

    async def main() -> list[dict[str, Any]]:
        t = threading.Thread(target=producer)
        task = asyncio.create_task(_collect(bus, "m1"))
        await asyncio.sleep(0.01)
        t.start()
        out = await asyncio.wait_for(task, 10)
        t.join()
        return out

    events = asyncio.run(main())
    assert [e["seq"] for e in events] == list(range(1, 52))
    assert [e["payload"].get("x") for e in events[:50]] == list(range(50))
    assert events[-1]["type"] == "result"


def test_subscriber_after_close_reads_storage() -> None:
    store = _Log()
    bus = _bus(store)
    bus.open("m1")
    bus.publish("m1", "state", {"status": "running"})
    bus.publish("m1", "result", {"success": True})
    events = asyncio.run(_collect(bus, "m1"))
    assert [e["type"] for e in events] == ["state", "result"]
    tail = asyncio.run(_collect(bus, "m1", after=1))
    assert [e["seq"] for e in tail] == [2]


def test_from_storage_stops_for_a_final_mission_without_result() -> None:
    store = _Log()
    store.rows["m2"] = [{"type": "state", "mission_id": "m2", "seq": 1, "t": 0.0, "payload": {}}]
    store.final.add("m2")
    events = asyncio.run(asyncio.wait_for(_collect(_bus(store), "m2"), 5))
    assert len(events) == 1


def test_from_storage_reads_the_result_written_with_the_final_status() -> None:
    """The worker's `finish` commits the final status and the result event together, just
    after a subscriber's read found nothing new: the stream still ends with the result."""
    store = _Log()
    store.rows["m3"] = [{"type": "pose", "mission_id": "m3", "seq": 1, "t": 0.0, "payload": {}}]
    plain_read = store.read
    reads = {"n": 0}

    def read(mission_id: str, after_seq: int) -> list[dict[str, Any]]:
        out = plain_read(mission_id, after_seq)
        reads["n"] += 1
        if reads["n"] == 2:  # the read that finds nothing; finish commits right after it
            store.rows["m3"] += [
                {"type": "state", "mission_id": "m3", "seq": 2, "t": 1.0, "payload": {}},
                {"type": "result", "mission_id": "m3", "seq": 3, "t": 1.0, "payload": {}},
            ]
            store.final.add("m3")
        return out

    bus = EventBus(read=read, persist=store.persist, is_final=store.is_final, poll_seconds=0.05)
    events = asyncio.run(asyncio.wait_for(_collect(bus, "m3"), 5))
    assert [e["type"] for e in events] == ["pose", "state", "result"]


def test_many_subscribers_get_identical_streams_and_queue_drains() -> None:
    store = _Log()
    bus = _bus(store, flush=10.0)
    bus.open("m1")

    async def main() -> list[list[dict[str, Any]]]:
        tasks = [asyncio.create_task(_collect(bus, "m1")) for _ in range(20)]
        await asyncio.sleep(0.01)
        assert bus.subscriber_count() == 20

        def producer() -> None:
            for k in range(200):
                bus.publish("m1", "pose", {"x": k})
            bus.publish("m1", "result", {"success": True})

        await asyncio.to_thread(producer)
        return await asyncio.wait_for(asyncio.gather(*tasks), 10)

    streams = asyncio.run(main())
    assert all(s == streams[0] for s in streams)
    assert len(streams[0]) == 201
    assert bus.queue_depth() == 0 and bus.subscriber_count() == 0
    # flush_seconds=10 means nothing was written before the result closed the log.
    assert store.batches == 1 and len(store.rows["m1"]) == 201


def test_flush_with_a_writer_hands_over_pending_events_once() -> None:
    store = _Log()
    bus = _bus(store, flush=10.0)
    bus.open(
        "m1", existing=[{"type": "state", "mission_id": "m1", "seq": 1, "t": 0, "payload": {}}]
    )
    bus.publish("m1", "pose", {"x": 0})
    bus.publish("m1", "pose", {"x": 1})
    batches: list[list[dict[str, Any]]] = []
    bus.flush("m1", writer=batches.append)
    bus.flush("m1", writer=batches.append)
    assert [[e["seq"] for e in b] for b in batches] == [[2, 3], []]
    store.persist("m1", [{"type": "state", "mission_id": "m1", "seq": 1, "t": 0, "payload": {}}])
    store.persist("m1", batches[0])
    bus.publish("m1", "result", {})
    assert [e["seq"] for e in store.rows["m1"]] == [1, 2, 3, 4]


def test_subscribers_never_wait_for_a_slow_database() -> None:
    """A flush blocked in storage must not block the event loop (a subscriber joining)."""
    store = _Log()
    gate = threading.Event()
    entered = threading.Event()

    def slow_persist(mission_id: str, events: list[dict[str, Any]]) -> None:
        entered.set()
        gate.wait(5)
        store.persist(mission_id, events)

    bus = EventBus(slow_persist, store.read, store.is_final, flush_seconds=10.0)
    bus.open("m1")
    bus.publish("m1", "pose", {"x": 0})
    flusher = threading.Thread(target=bus.flush, args=("m1",))
    flusher.start()
    assert entered.wait(5)  # the flush is now stuck in storage, whatever the scheduler does

    async def join() -> list[dict[str, Any]]:
        it = bus.subscribe("m1").__aiter__()
        first = await asyncio.wait_for(it.__anext__(), 1.0)
        assert bus.snapshot("m1") is not None
        bus.publish("m1", "pose", {"x": 1})
        second = await asyncio.wait_for(it.__anext__(), 1.0)
        await it.aclose()
        return [first, second]

    t0 = time.monotonic()
    got = asyncio.run(join())
    assert time.monotonic() - t0 < 1.0
    assert [e["seq"] for e in got] == [1, 2]
    gate.set()
    flusher.join()
