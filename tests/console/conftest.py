"""Console test fixtures: recorded Contract-4 events; the real server, console and Chromium."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.bench.console_latency import CHROMIUM, CHROMIUM_ARGS


def ev(seq: int, type_: str, payload: dict[str, Any], mission_id: str = "m-1") -> dict[str, Any]:
    return {
        "type": type_,
        "mission_id": mission_id,
        "seq": seq,
        "t": 1000.0 + seq * 0.1,
        "payload": payload,
    }


def three_room_mission() -> list[dict[str, Any]]:
    """Kitchen - hall - office: starts in the office, moves through the hall, finds it."""
    events = [
        ev(0, "state", {"status": "queued"}),
        ev(1, "state", {"status": "running"}),
        ev(
            2,
            "belief",
            {
                "target": "fire extinguisher",
                "rooms": {"r-kitchen": 0.7, "r-hall": 0.2, "r-office": 0.1},
            },
        ),
        ev(
            3,
            "policy",
            {
                "actions": {
                    "r-office": {"kind": "move", "room": "r-hall"},
                    "r-hall": {"kind": "move", "room": "r-kitchen"},
                    "r-kitchen": {"kind": "search", "room": "r-kitchen"},
                },
                "values": {"r-office": 9.0, "r-hall": 5.0, "r-kitchen": 1.0},
                "route": ["r-office", "r-hall", "r-kitchen"],
            },
        ),
        ev(4, "controller", {"state": "navigate", "action": {"kind": "move", "room": "r-hall"}}),
    ]
    seq = 5
    for k in range(20):
        x = 12.0 - k * 0.5
        room = "r-office" if x >= 10 else "r-hall" if x >= 6 else "r-kitchen"
        events.append(ev(seq, "pose", {"x": x, "y": 2.0, "z": 0.0, "yaw": 3.14159, "room": room}))
        seq += 1
    events += [
        ev(
            seq,
            "belief",
            {
                "target": "fire extinguisher",
                "rooms": {"r-kitchen": 0.85, "r-hall": 0.05, "r-office": 0.02},
            },
        ),
        ev(
            seq + 1,
            "controller",
            {"state": "search", "action": {"kind": "search", "room": "r-kitchen"}},
        ),
        ev(
            seq + 2,
            "detection",
            {
                "label": "fire extinguisher",
                "confidence": 0.55,
                "position": [5.6, 0.3, 0.4],
                "status": "candidate",
                "object_id": "det-1",
            },
        ),
        ev(
            seq + 3,
            "controller",
            {"state": "inspect", "action": {"kind": "search", "room": "r-kitchen"}},
        ),
        ev(
            seq + 4,
            "detection",
            {
                "label": "fire extinguisher",
                "confidence": 0.93,
                "position": [5.6, 0.3, 0.4],
                "status": "confirmed",
                "object_id": "det-1",
            },
        ),
        ev(seq + 5, "state", {"status": "succeeded"}),
        ev(
            seq + 6,
            "result",
            {
                "success": True,
                "path_length": 10.2,
                "shortest_path_length": 9.5,
                "spl": 0.93,
                "rooms_visited": ["r-office", "r-hall", "r-kitchen"],
            },
        ),
    ]
    return events


@pytest.fixture
def mission_events() -> list[dict[str, Any]]:
    return three_room_mission()


# --- end-to-end fixtures: the real server (uvicorn), the console, headless Chromium ----

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "console"
# the bench's own browser set-up (`seek bench console`), so tests and bench measure alike


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class ApiServer:
    """`create_app(settings)` under uvicorn in a thread on a fixed local port (restartable)."""

    def __init__(self, settings: Any, port: int, mission_body: Any = None) -> None:
        self.settings = settings
        self.port = port
        self.mission_body = mission_body
        self.url = f"http://127.0.0.1:{port}"
        self.tokens: dict[str, str] = {}
        self.app: Any = None
        self.server: Any = None
        self.thread: threading.Thread | None = None
        self.sock: socket.socket | None = None

    def start(self) -> ApiServer:
        import uvicorn

        from server.app import create_app

        # missions run in a worker thread beside the app (the API process runs none)
        self.app = create_app(self.settings, mission_body=self.mission_body, in_process_worker=True)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind(("127.0.0.1", self.port))
        config = uvicorn.Config(self.app, log_level="warning", lifespan="on")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )
        self.thread.start()
        deadline = time.monotonic() + 30
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        if not self.tokens:
            store = self.app.state.seek.store
            for role in ("viewer", "operator"):
                self.tokens[role], _ = store.create_token(f"console test {role}", role)
        return self

    def stop(self) -> None:
        if self.server is not None:
            self.server.should_exit = True
        if self.thread is not None:
            self.thread.join(timeout=30)
        if self.sock is not None:
            self.sock.close()
        self.server = self.thread = self.sock = None

    def client(self, role: str = "viewer") -> httpx.Client:
        return httpx.Client(
            base_url=self.url,
            headers={"Authorization": f"Bearer {self.tokens[role]}"},
            timeout=30.0,
        )


@pytest.fixture
def api_server(tmp_path: Path, target_resolver: Any) -> Iterator[Callable[..., ApiServer]]:
    """Factory: the real mission server with the demo office loaded, on a free port."""
    from server.settings import Settings

    servers: list[ApiServer] = []

    def start(mission_body: Any = None, **kw: Any) -> ApiServer:
        settings = Settings(
            database_url=f"sqlite:///{tmp_path / 'server.db'}",
            data_dir=tmp_path / "data",
            site_files=["demo"],
            **{"mission_pace": 4.0, "token_cache_seconds": 0.0, **kw},
        )
        srv = ApiServer(settings, free_port(), mission_body).start()
        servers.append(srv)
        return srv

    yield start
    for srv in servers:
        srv.stop()


@pytest.fixture
def console_app() -> Iterator[Callable[..., Any]]:
    """Factory: `run_console(server_url, token, port)` on a free port, stopped at the end."""
    from console.app import run_console

    handles: list[Any] = []

    def start(server_url: str, token: str | None, **kw: Any) -> Any:
        handle = run_console(server_url, token, port=free_port(), poll_s=0.5, **kw)
        handles.append(handle)
        return handle

    yield start
    for h in handles:
        h.stop()


@pytest.fixture
def browser_page() -> Iterator[Any]:
    """A page in Debian's headless Chromium (software WebGL), driven by playwright."""
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: run `make browser` (installs Debian chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        try:
            yield page
        finally:
            browser.close()


@pytest.fixture
def artifacts() -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return ARTIFACTS
