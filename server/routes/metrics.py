"""`GET /metrics`: Prometheus text exposition (viewer token)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from server.deps import StateDep, Viewer
from server.metrics import CONTENT_TYPE

router = APIRouter(tags=["health"])


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE: {"schema": {"type": "string"}}}}},
    summary="Prometheus metrics",
)
async def metrics(state: StateDep, _: Viewer) -> Response:
    body = await run_in_threadpool(state.metrics.exposition)
    return Response(body, media_type=CONTENT_TYPE)
