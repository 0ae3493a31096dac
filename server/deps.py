"""FastAPI dependencies, all in one module: server state, settings, store, runner, auth.

Routes declare what they need with the `Annotated` aliases below (`StoreDep`, `Operator`,
...), so the wiring lives here and the routes stay about HTTP.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated

from fastapi import Depends, HTTPException, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.requests import HTTPConnection

from server.auth import Role, role_allows
from server.events import EventBus
from server.runner import MissionRunner
from server.settings import Settings

if TYPE_CHECKING:
    from server.app import ServerState
    from storage.repo import Store


def get_state(conn: HTTPConnection) -> ServerState:
    return conn.app.state.seek  # type: ignore[no-any-return]


StateDep = Annotated["ServerState", Depends(get_state)]


def get_settings(conn: HTTPConnection) -> Settings:
    return get_state(conn).settings


def get_store(conn: HTTPConnection) -> Store:
    return get_state(conn).store


def get_runner(conn: HTTPConnection) -> MissionRunner:
    return get_state(conn).runner


def get_bus(conn: HTTPConnection) -> EventBus:
    return get_state(conn).bus


SettingsDep = Annotated[Settings, Depends(get_settings)]
StoreDep = Annotated["Store", Depends(get_store)]
RunnerDep = Annotated[MissionRunner, Depends(get_runner)]
BusDep = Annotated[EventBus, Depends(get_bus)]

_bearer = HTTPBearer(
    auto_error=False,
    description="A token from `seek token create --role viewer|operator|admin`.",
)


class Principal:
    """The caller, as established from its bearer token."""

    def __init__(self, role: str) -> None:
        self.role = role

    def __repr__(self) -> str:
        return f"Principal(role={self.role!r})"


def authenticate(conn: HTTPConnection, token: str | None, need: Role) -> Principal:
    """The caller's principal, or 401 (no or unknown token) / 403 (role too low)."""
    if not token:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "missing bearer token (Authorization: Bearer <token>)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    role = get_state(conn).verifier.role_of(token)
    if role is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "unknown or revoked token",
            headers={"WWW-Authenticate": 'Bearer error="invalid_token"'},
        )
    if not role_allows(role, need):
        raise HTTPException(
            status.HTTP_403_FORBIDDEN, f"this needs the {need} role; the token is {role}"
        )
    return Principal(role)


def token_from(conn: HTTPConnection, creds: HTTPAuthorizationCredentials | None) -> str | None:
    """The bearer token from the header, else the `token` query parameter.

    Browsers cannot set headers on a WebSocket or an EventSource, hence the query form.
    """
    if creds is not None and creds.scheme.lower() == "bearer":
        return creds.credentials
    return conn.query_params.get("token") or None


def require(need: Role):  # noqa: ANN201 - returns a FastAPI dependency
    def dependency(
        conn: HTTPConnection,
        creds: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
    ) -> Principal:
        return authenticate(conn, token_from(conn, creds), need)

    dependency.__name__ = f"require_{need}"
    return dependency


Viewer = Annotated[Principal, Depends(require("viewer"))]
Operator = Annotated[Principal, Depends(require("operator"))]
Admin = Annotated[Principal, Depends(require("admin"))]
