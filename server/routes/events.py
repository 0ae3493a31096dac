"""Mission event stream: WebSocket and server-sent events on `/api/missions/{id}/events`.

- WebSocket: one JSON text message per event, in `seq` order, from the first event (or after
  `?after=N`), then live; the server closes with 1000 after the `result` event. Auth by the
  `Authorization: Bearer` header or `?token=`; a refused handshake is an HTTP 401/403/404.
- `GET` with `Accept: text/event-stream`: the same events as SSE (`id:` = seq, `event:` =
  type, `data:` = the JSON event); `Last-Event-ID` resumes; idle streams get a comment line
  every `sse_keepalive_seconds`; the response ends after the result.
- `GET` otherwise: the events stored so far as a JSON array (no waiting).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Request, WebSocket
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from server.auth import parse_bearer
from server.deps import StateDep, StreamViewer, authenticate
from server.models import ErrorOut, EventOut

log = logging.getLogger(__name__)
router = APIRouter(tags=["events"])

AfterSeq = Annotated[
    int, Query(ge=0, le=2**31 - 1, description="Only events with seq greater than this.")
]


def dumps(event: dict[str, Any]) -> str:
    """Compact JSON of one event (numpy scalars and tuples become plain JSON)."""
    return json.dumps(event, separators=(",", ":"), default=_plain, allow_nan=False)


def _plain(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, set | frozenset):
        return sorted(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _sse(event: dict[str, Any]) -> str:
    return f"id: {event['seq']}\nevent: {event['type']}\ndata: {dumps(event)}\n\n"


async def _sse_stream(
    events: AsyncIterator[dict[str, Any]], keepalive_s: float
) -> AsyncIterator[str]:
    it = events.__aiter__()
    pending: asyncio.Task[dict[str, Any]] | None = None
    try:
        yield ": stream of mission events\n\n"
        while True:
            if pending is None:
                pending = asyncio.ensure_future(it.__anext__())
            done, _ = await asyncio.wait({pending}, timeout=keepalive_s)
            if not done:
                yield ": keepalive\n\n"
                continue
            try:
                event = pending.result()
            except StopAsyncIteration:
                return
            finally:
                if done:
                    pending = None
            yield _sse(event)
    finally:
        if pending is not None:
            pending.cancel()
            with contextlib.suppress(BaseException):
                await pending
        aclose = getattr(it, "aclose", None)
        if aclose is not None:
            with contextlib.suppress(BaseException):
                await aclose()


def _exists(state: Any, mission_id: str) -> bool:
    return state.store_adapter.mission_exists(mission_id)


@router.get(
    "/api/missions/{mission_id}/events",
    response_model=list[EventOut],
    responses={
        200: {
            "description": "The events as JSON, or as a live `text/event-stream` when asked.",
            "content": {"text/event-stream": {"schema": {"type": "string"}}},
        },
        404: {"model": ErrorOut},
    },
    summary="Events of a mission (JSON, or live server-sent events)",
)
async def mission_events(
    mission_id: str,
    request: Request,
    state: StateDep,
    _: StreamViewer,
    after: AfterSeq = 0,
) -> Any:
    if len(mission_id) > 64 or not await run_in_threadpool(_exists, state, mission_id):
        raise HTTPException(404, f"no mission {mission_id!r}")
    accept = request.headers.get("accept", "")
    if "text/event-stream" in accept:
        last = request.headers.get("last-event-id", "").strip()
        if last.isdigit():
            after = max(after, int(last))
        stream = _sse_stream(
            state.bus.subscribe(mission_id, after), state.settings.sse_keepalive_seconds
        )
        return StreamingResponse(
            stream,
            media_type="text/event-stream",
            headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
        )
    events = await run_in_threadpool(state.store_adapter.events_after, mission_id, after)
    live = state.bus.snapshot(mission_id, after)
    if live is not None and (not events or live and live[-1]["seq"] > events[-1]["seq"]):
        events = live
    return JSONResponse([json.loads(dumps(e)) for e in events])


@router.websocket("/api/missions/{mission_id}/events")
async def mission_events_ws(websocket: WebSocket, mission_id: str, after: int = 0) -> None:
    state = websocket.app.state.seek
    token = parse_bearer(websocket.headers.get("authorization")) or websocket.query_params.get(
        "token"
    )
    try:
        await authenticate(websocket, token, "viewer")
        if after < 0:
            raise HTTPException(422, "after must be >= 0")
        if len(mission_id) > 64 or not await run_in_threadpool(_exists, state, mission_id):
            raise HTTPException(404, f"no mission {mission_id!r}")
    except HTTPException as exc:
        await websocket.send_denial_response(
            JSONResponse({"detail": exc.detail}, status_code=exc.status_code, headers=exc.headers)
        )
        return
    await websocket.accept()

    async def pump() -> None:
        async for event in state.bus.subscribe(mission_id, after):
            await websocket.send_text(dumps(event))

    async def until_disconnect() -> None:
        while True:
            msg = await websocket.receive()
            if msg["type"] == "websocket.disconnect":
                return

    sender = asyncio.create_task(pump())
    receiver = asyncio.create_task(until_disconnect())
    try:
        done, _ = await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for task in (sender, receiver):
            if not task.done():
                task.cancel()
                with contextlib.suppress(BaseException):
                    await task
    if sender in done:
        err = sender.exception()
        if err is None:
            with contextlib.suppress(Exception):
                await websocket.close(code=1000, reason="mission finished")
        elif not isinstance(err, WebSocketDisconnect):
            log.warning("event stream of %s failed: %s", mission_id, err)
            with contextlib.suppress(Exception):
                await websocket.close(code=1011, reason="stream error")
