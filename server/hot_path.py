"""The two hot routes, `POST /api/missions` and `GET /api/missions/{mission_id}`, without
FastAPI's per-request machinery for the requests that need none of it.

`HotPath` is a pure ASGI middleware just inside `server.auth_gate.AuthGate` (so the caller
is already authenticated, with the role the route needs, and CORS and the latency metric
are the outer middlewares' as for any request). A request it recognises as plainly valid
goes straight to the route's own code (`server.routes.missions.start_mission` /
`read_mission`): the body validated with the route's own body field (the same pydantic
validation FastAPI runs), no dependency resolution, no router walk, no exit stacks. A
`seek bench api` profile had FastAPI's request handling, its dependencies and the
middleware layers between the gate and the endpoint at about a fifth of the API's CPU.

Everything else goes on to the app unchanged, so its answer is the app's: a body that is
not valid JSON or fails validation (the 422 FastAPI builds), another content type, a body
larger than the limit or without a Content-Length, an `Idempotency-Key` that is not one
plain header, a path the route would not match, or no principal from the gate. A body
already read is handed on as it was received. The routes stay declared on their
`APIRouter` (OpenAPI, `/docs`, and the fall-back), and errors the route's code raises
(`HTTPException`, `DatabaseBusyError`) are answered by the app's own exception handlers.
"""

from __future__ import annotations

import json
from typing import Any

from starlette._utils import is_async_callable
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.auth_gate import PRINCIPAL_KEY, Principal

MISSIONS = "/api/missions"
_ONE = MISSIONS + "/"
MAX_ID_CHARS = 64  # `server.routes.missions.MissionId`
MAX_KEY_CHARS = 200  # `server.routes.missions.IdempotencyKey`


class HotPath:
    """Pure ASGI middleware: serve the hot mission routes directly when a request is
    plainly valid, hand everything else on to `app`."""

    def __init__(
        self,
        app: ASGIApp,
        state: Any,
        routes: Any,
        exception_handlers: Any,
        max_body_bytes: int,
    ) -> None:
        """`routes()`: the missions router's routes (the create route's body field and
        both routes' templates, for the latency metric, are taken from them);
        `exception_handlers()`: the app's handlers by exception class."""
        self.app = app
        self.state = state
        self._routes = routes
        self._handlers = exception_handlers
        self.max_body_bytes = max_body_bytes
        self._found: tuple[Any, Any] | None = None

    def _hot_routes(self) -> tuple[Any, Any]:
        """`(create route, read route)` of the missions router."""
        if self._found is None:
            by_key = {
                (getattr(r, "path", None), m): r for r in self._routes() for m in r.methods or ()
            }
            self._found = (by_key[(MISSIONS, "POST")], by_key[(_ONE + "{mission_id}", "GET")])
        return self._found

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and not scope.get("root_path"):
            method = scope["method"]
            path = scope["path"]
            principal = scope.get(PRINCIPAL_KEY)
            if isinstance(principal, Principal):
                if method == "GET" and path.startswith(_ONE):
                    mission_id = path[len(_ONE) :]
                    if 0 < len(mission_id) <= MAX_ID_CHARS and "/" not in mission_id:
                        await self._get(scope, receive, send, mission_id)
                        return
                elif method == "POST" and path == MISSIONS:
                    await self._post(scope, receive, send, principal)
                    return
        await self.app(scope, receive, send)

    async def _get(self, scope: Scope, receive: Receive, send: Send, mission_id: str) -> None:
        from server.routes.missions import read_mission

        scope["route"] = self._hot_routes()[1]  # the latency metric's route template
        self.state.hot_path_served["GET"] += 1
        await self._answer(scope, receive, send, read_mission(self.state, mission_id))

    async def _post(self, scope: Scope, receive: Receive, send: Send, who: Principal) -> None:
        key, ok = _headers_of(scope, self.max_body_bytes)
        if not ok:
            await self.app(scope, receive, send)
            return
        messages: list[Message] = []
        chunks: list[bytes] = []
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":  # e.g. the client went away: the app's
                await self.app(scope, _replay(messages, receive), send)
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = _checked_body(self._hot_routes()[0], b"".join(chunks))
        if body is None:  # the app answers (with FastAPI's 422)
            await self.app(scope, _replay(messages, receive), send)
            return
        from server.routes.missions import start_mission

        scope["route"] = self._hot_routes()[0]
        self.state.hot_path_served["POST"] += 1
        done = _replay(messages, receive)
        await self._answer(scope, done, send, start_mission(self.state, who, body, key))

    async def _answer(self, scope: Scope, receive: Receive, send: Send, call: Any) -> None:
        """Await the route's coroutine and send its response; an exception the app has a
        handler for is answered by that handler, as the app would."""
        try:
            response = await call
        except Exception as exc:
            handler = _handler_for(self._handlers(), exc)
            if handler is None:
                raise
            request = Request(scope, receive, send)
            if is_async_callable(handler):
                response = await handler(request, exc)
            else:
                response = await run_in_threadpool(handler, request, exc)
        await response(scope, receive, send)


def _headers_of(scope: Scope, max_body_bytes: int) -> tuple[str | None, bool]:
    """`(Idempotency-Key, plain)`: `plain` when the request has a JSON content type, one
    Content-Length within the body limit, no Transfer-Encoding and at most one valid
    `Idempotency-Key` (1-200 printable ASCII characters, no spaces)."""
    key: str | None = None
    keys = lengths = 0
    json_type = False
    for name, value in scope["headers"]:
        if name == b"content-type":
            json_type = value.lower() in (b"application/json", b"application/json; charset=utf-8")
        elif name == b"content-length":
            lengths += 1
            if not value.isdigit() or int(value) > max_body_bytes:
                return None, False
        elif name == b"idempotency-key":
            keys += 1
            if not 0 < len(value) <= MAX_KEY_CHARS or any(b < 0x21 or b > 0x7E for b in value):
                return None, False
            key = value.decode("ascii")
        elif name == b"transfer-encoding":
            return None, False
    return key, json_type and lengths == 1 and keys <= 1


def _checked_body(route: Any, raw: bytes) -> Any:
    """The body validated as the route's FastAPI body field validates it (the field of
    its one body parameter, at location `body`), or None when FastAPI would answer 422."""
    if not raw:
        return None
    try:
        value = json.loads(raw)  # what `starlette.requests.Request.json` does
    except ValueError:
        return None
    body, errors = route.dependant.body_params[0].validate(value, {}, loc=("body",))
    return None if errors else body


def _replay(messages: list[Message], receive: Receive) -> Receive:
    """`receive` that first hands out the messages already read."""
    pending = list(messages)

    async def replay() -> Message:
        if pending:
            return pending.pop(0)
        return await receive()

    return replay


def _handler_for(handlers: dict[Any, Any], exc: Exception) -> Any:
    """The app's exception handler for `exc` as Starlette's `ExceptionMiddleware` looks it
    up (an HTTP exception's status code first, then by class, nearest first; the 500 /
    `Exception` handlers belong to `ServerErrorMiddleware`); None when there is none."""
    if isinstance(exc, HTTPException) and exc.status_code in handlers:
        return handlers[exc.status_code]
    for cls in type(exc).__mro__:
        if cls is Exception:
            break
        if cls in handlers:
            return handlers[cls]
    return None
