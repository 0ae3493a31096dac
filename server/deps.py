"""FastAPI dependencies, all in one module: server state, settings, store, runner, auth.

Routes declare what they need with the `Annotated` aliases below (`StoreDep`, `Operator`,
...), so the wiring lives here and the routes stay about HTTP. Every dependency is a
coroutine (FastAPI runs a plain `def` dependency in the thread pool, one hop per
dependency); authentication has already happened in `server.auth_gate.AuthGate`, before the
body was read, and `require` only picks up its principal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from fastapi import Depends, HTTPException
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.requests import HTTPConnection

from server.auth import Role
from server.auth_gate import PRINCIPAL_KEY, AuthError, Principal, token_of
from server.auth_gate import authenticate as _authenticate
from server.events import EventBus
from server.settings import Settings

if TYPE_CHECKING:
    from server.app import ServerState
    from storage.repo import Store

__all__ = ["Principal", "authenticate", "require"]


async def get_state(conn: HTTPConnection) -> ServerState:
    return conn.app.state.seek  # type: ignore[no-any-return]


StateDep = Annotated["ServerState", Depends(get_state)]


async def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.seek.settings  # type: ignore[no-any-return]


async def get_store(conn: HTTPConnection) -> Store:
    return conn.app.state.seek.store  # type: ignore[no-any-return]


async def get_bus(conn: HTTPConnection) -> EventBus:
    return conn.app.state.seek.bus  # type: ignore[no-any-return]


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated["Store", Depends(get_store)]
BusDep = Annotated[EventBus, Depends(get_bus)]


async def authenticate(conn: HTTPConnection, token: str | None, need: Role) -> Principal:
    """The caller's principal, or HTTP 401 (no or unknown token) / 403 (role too low)."""
    try:
        return await _authenticate(conn.app.state.seek.verifier, token, need)
    except AuthError as exc:
        raise HTTPException(exc.status, exc.detail, headers=exc.headers or None) from None


_bearer = HTTPBearer(
    auto_error=False,
    description="A token from `seek token create --role viewer|operator|admin`.",
)
"""Declares the bearer scheme in the OpenAPI (the /docs "Authorize" button)."""


def require(need: Role, *, query_token: bool = False):  # noqa: ANN201 - a FastAPI dependency
    """A dependency that needs role `need`; `query_token` also accepts `?token=` (only for
    the event streams, which browsers open without headers)."""

    async def dependency(
        conn: HTTPConnection,
        _creds: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
    ) -> Principal:
        found = conn.scope.get(PRINCIPAL_KEY)
        if isinstance(found, Principal):
            return found
        # Not through the gate (e.g. an app built without it): authenticate here.
        return await authenticate(conn, token_of(conn.scope, query_token), need)

    dependency.__name__ = f"require_{need}"
    dependency.seek_role = need  # type: ignore[attr-defined]
    dependency.seek_query_token = query_token  # type: ignore[attr-defined]
    return dependency


Viewer = Annotated[Principal, Depends(require("viewer"))]
StreamViewer = Annotated[Principal, Depends(require("viewer", query_token=True))]
Operator = Annotated[Principal, Depends(require("operator"))]
Admin = Annotated[Principal, Depends(require("admin"))]
