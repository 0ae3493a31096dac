"""Server test fixtures: a real uvicorn server on a free local port, driven over HTTP.

- `live(...)`: starts `create_app(settings)` under uvicorn in a thread, on a socket bound to
  127.0.0.1:0, and returns a `LiveServer` with its URL, an httpx client and tokens of the
  three roles. Stopping it runs the app's shutdown (missions recorded `interrupted`).
- `scripted_body`: a mission body for the runner tests that behaves like a short mission
  (pose events at 20 Hz of mission time, a policy, controller states) and can be told to
  fail; the real simulated-robot missions use `server.mission_body`.
- The database fixtures (`db_url` over SQLite and PostgreSQL, `sqlite_url`) come from
  tests/db_fixtures.py (storage engineer).
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.db_fixtures import db_url, postgres_url, sqlite_url  # noqa: F401 (fixtures)
from tests.support import three_room_dict


class LiveServer:
    """A `create_app` app served by uvicorn in a background thread."""

    def __init__(self, app: Any) -> None:
        import uvicorn

        self.app = app
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        self.ws_url = f"ws://127.0.0.1:{self.port}"
        config = uvicorn.Config(app, log_level="warning", lifespan="on", ws="websockets-sansio")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )
        self.tokens: dict[str, str] = {}

    def start(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        store = self.app.state.seek.store
        for role in ("viewer", "operator", "admin"):
            self.tokens[role], _ = store.create_token(f"test {role}", role)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=20)
        self.sock.close()

    def client(self, role: str | None = "admin", **kw: Any) -> httpx.Client:
        headers = {"Authorization": f"Bearer {self.tokens[role]}"} if role else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=30.0, **kw)

    def auth(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[role]}"}

    def add_site(self, doc: dict[str, Any] | None = None) -> int:
        with self.client("admin") as c:
            r = c.post("/api/sites", json=doc or three_room_dict())
            assert r.status_code in (200, 201), r.text
            return int(r.json()["id"])

    def wait_status(self, mission_id: str, statuses: set[str], timeout: float = 30.0) -> dict:
        deadline = time.monotonic() + timeout
        with self.client("viewer") as c:
            while True:
                m = c.get(f"/api/missions/{mission_id}").json()
                if m["status"] in statuses:
                    return m
                if time.monotonic() > deadline:
                    raise AssertionError(f"mission {mission_id} stuck in {m['status']}")
                time.sleep(0.05)


def scripted_body(
    steps: int = 3, poses_per_step: int = 10, tick_s: float = 0.05, fail_at: int | None = None
) -> Callable[[Any], dict[str, Any]]:
    """A mission body for runner tests: moves through `steps` global steps of pose events."""
    from server.runner import MissionCancelled
    from storage.repo import StepRecord

    def body(ctx: Any) -> dict[str, Any]:
        rooms = ["r-kitchen", "r-hall", "r-office"]
        path = 0.0
        for k in range(steps):
            room = rooms[k % len(rooms)]
            ctx.publish(
                "policy",
                {
                    "actions": {room: {"kind": "move", "room": room}},
                    "values": {room: 1.0},
                    "route": [room],
                    "plan_ms": 2.0,
                },
            )
            ctx.publish(
                "controller", {"state": "navigate", "action": {"kind": "move", "room": room}}
            )
            for i in range(poses_per_step):
                if fail_at is not None and k * poses_per_step + i == fail_at:
                    raise RuntimeError("simulated motor fault")
                if ctx.sleep(tick_s):
                    raise MissionCancelled()
                path += 0.1
                ctx.publish("pose", {"x": path, "y": 0.0, "z": 0.0, "yaw": 0.0, "room": room})
            ctx.on_step(StepRecord(step=k, action={"kind": "move", "room": room}, room_id=room))
        return {
            "success": True,
            "path_length": path,
            "shortest_path_length": path,
            "spl": 1.0,
            "rooms_visited": rooms[:steps],
        }

    return body


@pytest.fixture
def live(tmp_path: Path, target_resolver: Any) -> Iterator[Callable[..., LiveServer]]:
    """Factory: `live(db_url=None, mission_body=None, worker=True, **settings)` -> started
    LiveServer; `worker` runs a `server.worker.Worker` (with `mission_body`, default the
    simulated robot) in a thread beside the app, claiming from the same database."""
    from server.app import create_app
    from server.settings import Settings

    servers: list[LiveServer] = []

    def start(
        db_url: str | None = None,  # noqa: F811
        mission_body: Any = None,
        worker: bool = True,
        **kw: Any,
    ) -> LiveServer:
        settings = Settings(
            database_url=db_url or f"sqlite:///{tmp_path / 'server.db'}",
            data_dir=tmp_path / "data",
            **{"mission_pace": 20.0, "token_cache_seconds": 0.0, **kw},
        )
        app = create_app(settings, mission_body=mission_body, in_process_worker=worker)
        srv = LiveServer(app).start()
        servers.append(srv)
        return srv

    yield start
    for srv in servers:
        srv.stop()
