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

    def ping() -> str:
        from sqlalchemy import text

        with state.store.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        return str(state.store.dialect)

    database = await run_in_threadpool(ping)
    return Health(
        status="ok",
        version=VERSION,
        database=database,
        missions_executing=state.runner.executing(),
    )
