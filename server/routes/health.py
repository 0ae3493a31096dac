"""`GET /health`: liveness and the database in use (no authentication)."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from server.deps import StateDep
from server.models import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, summary="Liveness (no token needed)")
async def health(state: StateDep) -> Health:
    from server.app import VERSION

    def ping() -> int:
        return int(state.store.count_status("running"))  # also proves the database answers

    running = await run_in_threadpool(ping)
    return Health(
        status="ok",
        version=VERSION,
        database=str(state.store.dialect),
        missions_executing=running,
    )
