"""Server client: the console's only way to the mission server (REST + event stream).

`ServerClient` wraps the REST API of Contract 4 with httpx (bearer token, clear errors).
`EventStream` follows one mission's events over the WebSocket
`/api/missions/{id}/events` (or server-sent events on the same path) in a background
thread. The server sends every event from the start to a late subscriber, then live, and
closes after the result; when the connection drops before that (server restart, network),
the stream reports `lost`, waits with back-off and reconnects, and the `MissionView`
drops the replayed events it already has by `seq`. Nothing here imports the server.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any, Literal
from urllib.parse import urlsplit, urlunsplit

import httpx

log = logging.getLogger(__name__)

Transport = Literal["ws", "sse"]
StreamState = Literal["connecting", "live", "lost", "closed"]


class ServerError(RuntimeError):
    """A REST call that failed; `status` is the HTTP status (0 when unreachable)."""

    def __init__(self, status: int, message: str):
        self.status = status
        super().__init__(f"HTTP {status}: {message}" if status else message)


def _detail(resp: httpx.Response) -> str:
    try:
        body = resp.json()
    except ValueError:
        return resp.text[:300] or resp.reason_phrase
    if isinstance(body, dict) and "detail" in body:
        detail = body["detail"]
        return detail if isinstance(detail, str) else json.dumps(detail)[:300]
    return json.dumps(body)[:300]


class ServerClient:
    """REST calls of Contract 4; every method raises `ServerError` on failure."""

    def __init__(self, base_url: str, token: str | None, timeout: float = 10.0):
        self.base_url = base_url.rstrip("/")
        self.token = token or None
        self._http = httpx.Client(base_url=self.base_url, timeout=timeout)

    def set_token(self, token: str | None) -> None:
        self.token = token or None

    def headers(self) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.token}"} if self.token else {}

    def close(self) -> None:
        self._http.close()

    def _request(
        self, method: str, path: str, headers: dict[str, str] | None = None, **kwargs: Any
    ) -> Any:
        try:
            resp = self._http.request(
                method, path, headers={**self.headers(), **(headers or {})}, **kwargs
            )
        except httpx.HTTPError as exc:
            raise ServerError(0, f"server {self.base_url} unreachable: {exc}") from exc
        if resp.status_code >= 400:
            raise ServerError(resp.status_code, f"{method} {path}: {_detail(resp)}")
        if not resp.content:
            return None
        return resp.json()

    # --- health, sites ------------------------------------------------------------------
    def health(self) -> dict[str, Any]:
        return self._request("GET", "/health")

    def sites(self) -> list[dict[str, Any]]:
        return _items(self._request("GET", "/api/sites"))

    def site(self, site_id: str) -> dict[str, Any]:
        return self._request("GET", f"/api/sites/{site_id}")

    def dsg(self, site_id: str) -> dict[str, Any]:
        return self._request("GET", f"/api/sites/{site_id}/dsg")

    def belief(self, site_id: str, target: str) -> dict[str, Any]:
        return self._request("GET", f"/api/sites/{site_id}/belief", params={"target": target})

    def known_objects(self) -> list[str]:
        """Object labels the RSN knows (for the target suggestions); [] when not offered."""
        try:
            data = self._request("GET", "/api/rsn/objects")
        except ServerError as exc:
            if exc.status in (404, 405):
                return []
            raise
        items = _items(data)
        return [str(i if isinstance(i, str) else i.get("label", "")) for i in items if i]

    # --- missions -----------------------------------------------------------------------
    def missions(self) -> list[dict[str, Any]]:
        return _items(self._request("GET", "/api/missions"))

    def mission(self, mission_id: str) -> dict[str, Any]:
        return self._request("GET", f"/api/missions/{mission_id}")

    def start_mission(
        self, site_id: str, target: str, start_room: str | None, idempotency_key: str | None = None
    ) -> dict[str, Any]:
        body: dict[str, Any] = {"site_id": site_id, "target": target, "robot": "sim"}
        if start_room:
            body["start"] = {"room": start_room}
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        return self._request("POST", "/api/missions", json=body, headers=headers)

    def cancel_mission(self, mission_id: str) -> dict[str, Any]:
        return self._request("POST", f"/api/missions/{mission_id}/cancel")

    def mission_events(self, mission_id: str, after: int = 0) -> list[dict[str, Any]]:
        """The events stored so far of a mission (a plain GET: JSON array, no waiting)."""
        data = self._request(
            "GET", f"/api/missions/{mission_id}/events", params={"after": after} if after else None
        )
        return [e for e in _items(data) if isinstance(e, dict)]

    # --- URLs for the stream ------------------------------------------------------------
    def events_url(self, mission_id: str, transport: Transport, after: int = 0) -> str:
        """The stream's URL; `after` resumes after that seq (events are numbered from 1)."""
        path = f"/api/missions/{mission_id}/events"
        query = f"after={after}" if after > 0 else ""
        parts = urlsplit(self.base_url)
        scheme = (
            parts.scheme if transport == "sse" else ("wss" if parts.scheme == "https" else "ws")
        )
        return urlunsplit((scheme, parts.netloc, parts.path.rstrip("/") + path, query, ""))


def _items(data: Any) -> list[Any]:
    """A list endpoint's items whether the server returns a list or `{"items": [...]}`."""
    if isinstance(data, list):
        return data
    if isinstance(data, dict):
        for key in ("items", "missions", "sites", "objects", "labels"):
            if isinstance(data.get(key), list):
                return data[key]
    return []


def _parse_sse(lines: Iterator[str]) -> Iterator[dict[str, Any]]:
    """Decode `data:` blocks of a text/event-stream into JSON objects."""
    data: list[str] = []
    for line in lines:
        if line == "":
            if data:
                text = "\n".join(data)
                data = []
                try:
                    obj = json.loads(text)
                except ValueError:
                    log.warning("skipping non-JSON SSE data: %.80s", text)
                    continue
                if isinstance(obj, dict):
                    yield obj
            continue
        if line.startswith(":"):
            continue
        field, _, value = line.partition(":")
        if field == "data":
            data.append(value[1:] if value.startswith(" ") else value)
    if data:
        try:
            obj = json.loads("\n".join(data))
            if isinstance(obj, dict):
                yield obj
        except ValueError:
            pass


def iter_sse(
    client: ServerClient, mission_id: str, after: int = 0, timeout: float = 30.0
) -> Iterator[dict]:
    """Events of one mission over SSE (after seq `after`) until the server ends the stream."""
    headers = {**client.headers(), "Accept": "text/event-stream"}
    url = client.events_url(mission_id, "sse", after)
    try:
        with httpx.stream(
            "GET", url, headers=headers, timeout=httpx.Timeout(timeout, read=timeout)
        ) as resp:
            if resp.status_code >= 400:
                resp.read()
                raise ServerError(resp.status_code, f"GET {url}: {_detail(resp)}")
            yield from _parse_sse(resp.iter_lines())
    except httpx.HTTPError as exc:
        raise ServerError(0, f"event stream {url}: {exc}") from exc


class EventStream:
    """Follows one mission's events in a thread; reconnects until the stream ends cleanly.

    `on_event(event)` is called for each event (possibly repeated after a reconnect; the
    caller dedupes by `seq`; a reconnect asks only for events after `last_seq()`);
    `on_state(state, detail)` reports `connecting`, `live`,
    `lost` (with the error, before each retry) and `closed` (the server ended the stream
    after the mission's result, or `stop()` was called).
    """

    def __init__(
        self,
        client: ServerClient,
        mission_id: str,
        on_event: Callable[[dict[str, Any]], None],
        on_state: Callable[[StreamState, str], None],
        transport: Transport = "ws",
        is_finished: Callable[[], bool] | None = None,
        last_seq: Callable[[], int] | None = None,
        max_backoff_s: float = 5.0,
    ):
        self.client = client
        self.mission_id = mission_id
        self.on_event = on_event
        self.on_state = on_state
        self.transport: Transport = transport
        self.is_finished = is_finished or (lambda: False)
        self.last_seq = last_seq or (lambda: 0)
        self.max_backoff_s = max_backoff_s
        self._stop = threading.Event()
        self._ws: Any = None
        self._thread = threading.Thread(
            target=self._run, name=f"seek-events-{mission_id}", daemon=True
        )

    def start(self) -> EventStream:
        self._thread.start()
        return self

    def stop(self, join: bool = True) -> None:
        self._stop.set()
        ws = self._ws
        if ws is not None:
            try:
                ws.close()
            except Exception:  # noqa: BLE001 - closing a dead socket
                pass
        if join and self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=3.0)

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def _run(self) -> None:
        backoff = 0.2
        while not self._stop.is_set():
            self.on_state("connecting", self.transport)
            try:
                if self.transport == "ws":
                    self._run_ws()
                else:
                    self._run_sse()
            except ServerError as exc:
                if exc.status in (401, 403, 404):
                    self.on_state("lost", str(exc))
                    # Not a transient fault: wait longer (token may be fixed in the GUI).
                    backoff = self.max_backoff_s
                else:
                    self.on_state("lost", str(exc))
            except Exception as exc:  # noqa: BLE001 - any socket error means "lost"
                if self._stop.is_set():
                    break
                self.on_state("lost", f"{type(exc).__name__}: {exc}")
            else:
                # The server closed the stream: normal end after the result.
                if self.is_finished() or self._stop.is_set():
                    break
                self.on_state("lost", "stream closed before the mission finished")
            if self._stop.wait(backoff):
                break
            backoff = min(self.max_backoff_s, backoff * 2)
        self.on_state("closed", "")

    def _run_ws(self) -> None:
        from websockets.exceptions import ConnectionClosedOK, InvalidStatus
        from websockets.sync.client import connect

        url = self.client.events_url(self.mission_id, "ws", max(0, self.last_seq()))
        try:
            ws = connect(url, additional_headers=self.client.headers(), open_timeout=5.0)
        except InvalidStatus as exc:
            raise ServerError(exc.response.status_code, f"WebSocket {url} refused") from exc
        self._ws = ws
        try:
            self.on_state("live", "ws")
            while not self._stop.is_set():
                try:
                    msg = ws.recv(timeout=1.0)
                except TimeoutError:
                    continue
                except ConnectionClosedOK:
                    return
                event = json.loads(msg)
                if isinstance(event, dict):
                    self.on_event(event)
        finally:
            self._ws = None
            ws.close()

    def _run_sse(self) -> None:
        first = True
        after = max(0, self.last_seq())
        for event in iter_sse(self.client, self.mission_id, after=after, timeout=30.0):
            if first:
                self.on_state("live", "sse")
                first = False
            if self._stop.is_set():
                return
            self.on_event(event)


def wait_for(predicate: Callable[[], bool], timeout: float, interval: float = 0.05) -> bool:
    """Poll `predicate` until true or `timeout` seconds pass (tests and the CLI use it)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()
