"""The simulated mission's camera images: the first frame always, the next ones only while
someone streams the mission (`MissionContext.watched`); the mission itself is the same."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from server.mission_body import make_sim_mission_body
from server.runner import MissionContext
from server.settings import Settings
from storage.repo import Store
from tests.support import three_room_dict


class _FlatRsn:
    """A stand-in RSN: the same prior for every room (no checkpoint to load)."""

    @staticmethod
    def prior_fn(_obj: str, _room: str) -> tuple[float, float]:
        return 0.3, 0.6

    @staticmethod
    def semantic_distance(_obj: str, _room: str) -> float:
        return 0.5


def _run(store: Store, site_id: int, tmp: Path, watched: bool) -> list[tuple[str, Any]]:
    settings = Settings(database_url="sqlite://", data_dir=tmp, camera_fps=10.0)
    body = make_sim_mission_body(store, settings, rsn=lambda: _FlatRsn())
    events: list[tuple[str, Any]] = []
    record = {
        "id": "m1",
        "site_id": site_id,
        "target": "fire extinguisher",
        "method": "seek",
        "start_room": "r-office",
        "request": {"seed": 3},
    }
    ctx = MissionContext(
        "m1",
        record,
        4.0,  # 4x real time: the mission lasts seconds, so a 10 fps feed has frames to send
        lambda t, p: events.append((t, p)),
        lambda _step: None,
        threading.Event(),
        watched=lambda: watched,
    )
    result = body(ctx)
    events.append(("result", result))
    return events


def test_camera_images_follow_the_watch_hint(tmp_path: Path) -> None:
    store = Store.open(f"sqlite:///{tmp_path / 'seek.db'}")
    try:
        site = store.create_site("three rooms", three_room_dict())
        unwatched = _run(store, site.id, tmp_path, watched=False)
        watched = _run(store, site.id, tmp_path, watched=True)
    finally:
        store.close()
    cams = [sum(t == "camera" for t, _ in evs) for evs in (unwatched, watched)]
    assert cams[0] == 1  # the first frame only
    types = [t for t, _ in unwatched]
    assert types[types.index("pose") + 1] == "camera"
    assert cams[1] >= 5  # 10 per wall-clock second of a mission of seconds
    # everything but the images and the wall clock is the same mission

    def mission(evs: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
        wall = {"wall_time_s", "real_time_factor", "plan_ms"}  # wall-clock measurements
        return [(t, {k: v for k, v in p.items() if k not in wall}) for t, p in evs if t != "camera"]

    assert mission(unwatched) == mission(watched)
    assert unwatched[-1][1]["success"] is True
