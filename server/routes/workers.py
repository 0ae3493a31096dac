"""`GET /api/workers`: each mission worker's figures from its heartbeat (viewer token).

Workers are separate processes (`seek worker`, or those `seek serve --workers N` starts, on
any host); each writes its `worker_status` row every `Worker.REPORT_S` (1 s), so every API
replica answers for every worker of the database."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from server.deps import StateDep, Viewer

router = APIRouter(prefix="/api/workers", tags=["workers"])


class WorkerOut(BaseModel):
    id: str = Field(description="`host:pid:nonce`, as in a mission's `worker_id`.")
    host: str
    pid: int
    slots: int = Field(description="Missions it runs at once.")
    missions_running: int
    steps_total: int = Field(description="Global steps its missions wrote since it started.")
    steps_per_s: float = Field(description="Steps written per second, last interval.")
    real_time_factor_mean: float | None = Field(
        description="Mean over its running missions of mission time / wall time since each "
        "started moving (1.0 = real time at pace 1); null when none has moved for 1 s."
    )
    started_at: float = Field(description="Unix time.")
    heartbeat_at: float = Field(description="Unix time of its last report.")
    heartbeat_age_s: float
    alive: bool = Field(description="Reported within the lease (`SEEK_LEASE_SECONDS`).")


def worker_out(w: Any, lease_s: float, now: datetime | None = None) -> dict[str, Any]:
    now = now or datetime.now(UTC)
    age = max(0.0, (now - w.heartbeat_at).total_seconds())
    return {
        "id": w.id,
        "host": w.host,
        "pid": w.pid,
        "slots": w.slots,
        "missions_running": w.missions_running,
        "steps_total": w.steps_total,
        "steps_per_s": w.steps_per_s,
        "real_time_factor_mean": w.real_time_factor_mean,
        "started_at": w.started_at.timestamp(),
        "heartbeat_at": w.heartbeat_at.timestamp(),
        "heartbeat_age_s": round(age, 3),
        "alive": age < lease_s,
    }


@router.get("", response_model=list[WorkerOut], summary="Mission workers and their figures")
async def list_workers(
    state: StateDep,
    _: Viewer,
    seen_within_s: Annotated[
        float, Query(gt=0, le=30 * 86400, description="Workers heard from this recently.")
    ] = 3600.0,
) -> list[dict[str, Any]]:
    rows = await run_in_threadpool(state.store.list_workers, seen_within_s=seen_within_s)
    lease = float(state.settings.lease_seconds)
    return [worker_out(w, lease) for w in rows]
