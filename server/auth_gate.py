"""Authentication before the request body is read: an ASGI middleware in front of the routes.

FastAPI parses and validates a request's body before it runs the route's dependencies, so
a malformed body without a token would get a 422 (and an anonymous caller could make the
server parse 8 MiB of JSON). `AuthGate` finds the route a request is for, reads the role its
`server.deps.require(...)` dependency needs, and answers 401 / 403 itself before anything
reads the body; the principal it established is handed to the dependency in the ASGI scope
(`PRINCIPAL_KEY`), so the token is verified once per request.

Only routes declared with `require(..., query_token=True)` (the event streams: a browser's
EventSource cannot send headers) accept `?token=`; every other route takes the
`Authorization: Bearer` header only.
"""

from __future__ import annotations

import json
from typing import Any

import anyio
from starlette._utils import get_route_path
from starlette.routing import Match
from starlette.types import ASGIApp, Receive, Scope, Send

from server.auth import TokenVerifier, parse_bearer, role_allows

PRINCIPAL_KEY = "seek.principal"


class Principal:
    """The caller, as established from its bearer token."""

    def __init__(self, role: str, token: str) -> None:
        self.role = role
        self._token = token

    @property
    def scope_key(self) -> str:
        """A stable value per token that does not reveal it (idempotency keys are per token)."""
        import hashlib

        return hashlib.sha256(self._token.encode("utf-8")).hexdigest()[:32]

    def __repr__(self) -> str:
        return f"Principal(role={self.role!r})"


class AuthError(Exception):
    def __init__(self, status: int, detail: str, headers: dict[str, str]) -> None:
        self.status = status
        self.detail = detail
        self.headers = headers


def _requirement(dependant: Any) -> tuple[str, bool] | None:
    """`(role, query_token)` of the first `require` dependency in a dependant tree."""
    for dep in getattr(dependant, "dependencies", ()):
        call = getattr(dep, "call", None)
        role = getattr(call, "seek_role", None)
        if role is not None:
            return str(role), bool(getattr(call, "seek_query_token", False))
        found = _requirement(dep)
        if found is not None:
            return found
    return None


def token_of(scope: Scope, query_token: bool) -> str | None:
    """The bearer token of a request: the header, else (stream routes only) `?token=`."""
    header = None
    for k, v in scope.get("headers", ()):
        if k == b"authorization":
            header = v.decode("latin-1")
            break
    token = parse_bearer(header)
    if token is None and query_token:
        from urllib.parse import parse_qs

        qs = parse_qs(scope.get("query_string", b"").decode("latin-1"))
        values = qs.get("token")
        token = values[0] if values else None
    return token or None


async def authenticate(verifier: TokenVerifier, token: str | None, need: str) -> Principal:
    """The caller's principal, or `AuthError` 401 (no or unknown token) / 403 (role too low).

    A token the verifier has not cached is looked up in a worker thread (a database read).
    """
    if not token:
        raise AuthError(
            401,
            "missing bearer token (Authorization: Bearer <token>)",
            {"WWW-Authenticate": "Bearer"},
        )
    known, role = verifier.cached_role(token)
    if not known:
        role = await anyio.to_thread.run_sync(verifier.role_of, token)
    if role is None:
        raise AuthError(
            401, "unknown or revoked token", {"WWW-Authenticate": 'Bearer error="invalid_token"'}
        )
    if not role_allows(role, need):  # type: ignore[arg-type]
        raise AuthError(403, f"this needs the {need} role; the token is {role}", {})
    return Principal(role, token)


class AuthGate:
    """Pure ASGI middleware: authenticate HTTP requests to routes that need a role."""

    def __init__(self, app: ASGIApp, verifier: TokenVerifier, routes: Any) -> None:
        """`routes()`: the resource routers' own `APIRoute`s (paths include the router
        prefixes; the app's included-router wrappers do not expose their dependants)."""
        self.app = app
        self.verifier = verifier
        self.routes = routes
        self._needs: dict[int, tuple[str, bool] | None] = {}
        self._prefixed: tuple[int, list[tuple[str, Any]]] | None = None

    def _candidates(self) -> list[tuple[str, Any]]:
        """`(literal prefix, route)` of every route: a route can only match a path that
        starts with the part of its template before the first `{` (checking that first
        skips the regex of almost every route; the gate ran all of them per request)."""
        routes = list(self.routes())
        if self._prefixed is None or self._prefixed[0] != len(routes):
            pairs = [(str(getattr(r, "path", "")).split("{", 1)[0], r) for r in routes]
            self._prefixed = (len(routes), pairs)
        return self._prefixed[1]

    def _need_of(self, scope: Scope) -> tuple[str, bool] | None:
        path = get_route_path(scope)  # what `route.matches` matches (root_path removed)
        for prefix, route in self._candidates():
            if not path.startswith(prefix):
                continue
            match, _ = route.matches(scope)
            if match == Match.FULL:
                key = id(route)
                if key not in self._needs:
                    self._needs[key] = _requirement(getattr(route, "dependant", None))
                return self._needs[key]
        return None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        need = self._need_of(scope)
        if need is not None:
            role, query_token = need
            try:
                principal = await authenticate(self.verifier, token_of(scope, query_token), role)
            except AuthError as exc:
                body = json.dumps({"detail": exc.detail}).encode("utf-8")
                headers = [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ] + [(k.lower().encode(), v.encode()) for k, v in exc.headers.items()]
                await send(
                    {"type": "http.response.start", "status": exc.status, "headers": headers}
                )
                await send({"type": "http.response.body", "body": body})
                return
            scope[PRINCIPAL_KEY] = principal
        await self.app(scope, receive, send)
