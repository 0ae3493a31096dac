"""Missions: start (operator, idempotent with `Idempotency-Key`), list, read, cancel."""

from __future__ import annotations

import asyncio
import hashlib
import json
import time
from typing import Annotated, Any

from fastapi import APIRouter, Header, HTTPException, Path, Query, Response
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from server.deps import Operator, StateDep, Viewer
from server.models import ErrorOut, MissionCreate, MissionOut, MissionStatus

router = APIRouter(prefix="/api/missions", tags=["missions"])

MissionId = Annotated[str, Path(min_length=1, max_length=64, description="Mission id.")]
IdempotencyKey = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        min_length=1,
        max_length=200,
        pattern=r"^[\x21-\x7e]+$",
        description="Retrying with the same key returns the same mission, never a second one.",
    ),
]
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut}}


def _out(state: Any, m: Any) -> dict[str, Any]:
    return state.store_adapter.public(m, state.store_adapter.current_action(m))


def _get(state: Any, mission_id: str) -> Any:
    m = state.store_adapter.get(mission_id)
    if m is None:
        raise HTTPException(404, f"no mission {mission_id!r}")
    return m


@router.post(
    "",
    response_model=MissionOut,
    status_code=201,
    responses={
        200: {
            "model": MissionOut,
            "description": "Replay of an Idempotency-Key: the same mission.",
        },
        404: {"model": ErrorOut},
        422: {"model": ErrorOut},
        503: {"model": ErrorOut},
    },
    summary="Start a mission: find `target` on site `site_id` with the simulated robot",
)
async def create_mission(
    state: StateDep,
    who: Operator,
    body: MissionCreate,
    idempotency_key: IdempotencyKey = None,
) -> Any:
    return await start_mission(state, who, body, idempotency_key)


async def start_mission(
    state: Any, who: Any, body: MissionCreate, idempotency_key: str | None
) -> Response:
    """`POST /api/missions` once its request is checked (the route above, or
    `server.hot_path` for a request it validated itself): the mission as a response."""
    # One thread hop (the site read and the target's resolution, on the service's prepare
    # thread); the group commit is awaited on the event loop (`MissionService.create_async`).
    from storage.repo import ConflictError, NotFoundError

    args = await state.store_adapter.prepare_async(_create_args, state, who, body, idempotency_key)
    try:
        mission, created, _ = await state.store_adapter.create_async(**args)
    except ConflictError as exc:
        msg = str(exc)
        if "idempotency key" in msg:  # storage names the scoped hash; name the caller's key
            msg = (
                f"Idempotency-Key {idempotency_key!r} was used for another request "
                "(a different body); use a new key for a new mission"
            )
        raise HTTPException(422, [{"field": "Idempotency-Key", "msg": msg}]) from None
    except NotFoundError as exc:
        raise HTTPException(404, str(exc)) from None
    if created:
        state.wake_worker()  # workers elsewhere: NOTIFY (PostgreSQL) or their poll
        # a new mission is queued: its API form needs no database read (see `_out`)
        return _respond(_out(state, mission), 201)
    # an Idempotency-Key replay: the mission as it is now (a second hop, replays only)
    return await read_mission(state, mission.id)


def _create_args(
    state: Any, who: Any, body: MissionCreate, idempotency_key: str | None
) -> dict[str, Any]:
    """The checked request as `MissionService.create` arguments; 404 / 422 / 503 otherwise."""
    found = state.store_adapter.site_of(body.site_id)
    if found is None:
        raise HTTPException(404, f"no site {body.site_id}")
    revision, site = found
    start_room: str | None = None
    start: dict[str, Any] | None = None
    resolved = _resolve_target(site, body.target, body.target_class)
    if body.start is not None and hasattr(body.start, "room"):
        start_room = _resolve_room(site, body.start.room, body.site_id)
        start = {"room": start_room}
    elif body.start is not None:
        pose = body.start.pose  # type: ignore[union-attr]
        if not _inside_building(site, pose.x, pose.y):
            raise HTTPException(
                422,
                [
                    {
                        "field": "start.pose",
                        "msg": f"({pose.x}, {pose.y}) is inside no room of the site",
                    }
                ],
            )
        start = {"pose": pose.model_dump()}
    request = {
        "start": start,
        "robot": body.robot,
        "seed": body.seed,
        "revision": revision,
        "target_resolved": resolved.to_dict(),
        "prior": body.prior
        if isinstance(body.prior, str)
        else [r.model_dump() for r in body.prior],
    }
    return {
        "site_id": body.site_id,
        "query": body.target,
        "target": body.target,
        "method": body.method,
        "start_room": start_room,
        "request": request,
        "idempotency_key": _scoped_key(who, idempotency_key),
        "request_sha256": _request_sha256(body),
    }


def _respond(doc: dict[str, Any], status: int) -> Response:
    """`doc` (a `MissionOut` as `MissionService.public` builds it: the model's fields and
    types) encoded once, without FastAPI validating and re-serialising it through the
    response model. A document JSON cannot hold (NaN in a result) goes the usual way."""
    try:
        content = json.dumps(doc, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    except ValueError:
        checked = MissionOut.model_validate(doc).model_dump(mode="json")  # NaN -> null
        return JSONResponse(checked, status_code=status)
    return Response(content.encode("utf-8"), status_code=status, media_type="application/json")


def _scoped_key(who: Any, key: str | None) -> str | None:
    """Idempotency keys are per token: the same key from two tokens is two missions."""
    if key is None:
        return None
    return hashlib.sha256(f"{who.scope_key}\n{key}".encode()).hexdigest()


def _request_sha256(body: MissionCreate) -> str:
    """Hash of the whole normalised request (every field, defaults filled in): a key
    replayed with any other field, e.g. another seed or start pose, is a 422."""
    doc = json.dumps(body.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(doc.encode("utf-8")).hexdigest()


def _resolve_target(site: Any, target: str, target_class: str | None) -> Any:
    """The target resolved for the site's detector; 422 when ambiguous, 503 without encoder."""
    from mission.vocabulary import AmbiguousTarget, UnknownClass
    from server.targets import resolve_target
    from storage.rsn_store import RsnUnavailable

    try:
        return resolve_target(site, target, target_class)
    except AmbiguousTarget as exc:
        cands = [c.to_dict() for c in exc.candidates]
        msg = f"{exc}; say which with target_class"
        raise HTTPException(422, [{"field": "target", "msg": msg, "candidates": cands}]) from None
    except UnknownClass as exc:
        raise HTTPException(422, [{"field": "target_class", "msg": str(exc)}]) from None
    except RsnUnavailable as exc:
        raise HTTPException(503, f"the target resolver is not available: {exc}") from None


def _resolve_room(site: Any, room: str, site_id: int) -> str:
    """A start room by id or name; 422 with "did you mean" when it is neither."""
    from mission.vocabulary import UnknownRoom
    from server.targets import resolve_room

    try:
        return resolve_room(site, room, f"start room (site {site_id})")
    except UnknownRoom as exc:
        cands = [{"id": rid, "label": lbl} for rid, lbl, _ in exc.resolution.candidates]
        raise HTTPException(
            422, [{"field": "start.room", "msg": str(exc), "candidates": cands}]
        ) from None


def _inside_building(site: Any, x: float, y: float) -> bool:
    from shapely.geometry import Point

    pt = Point(x, y)
    return any(r.footprint().buffer(0.05).contains(pt) for r in site.rooms)


@router.get("", response_model=list[MissionOut], summary="Missions, newest first")
def list_missions(
    state: StateDep,
    _: Viewer,
    site_id: Annotated[int | None, Query(ge=1, le=2**31 - 1)] = None,
    status: MissionStatus | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    offset: Annotated[int, Query(ge=0, le=10**9)] = 0,
) -> Any:
    rows = state.store.list_missions(site_id=site_id, status=status, limit=limit, offset=offset)
    return [_out(state, m) for m in rows]


@router.get("/{mission_id}", response_model=MissionOut, responses=NOT_FOUND, summary="One mission")
async def get_mission(state: StateDep, _: Viewer, mission_id: MissionId) -> Any:
    return await read_mission(state, mission_id)


async def read_mission(state: Any, mission_id: str) -> Response:
    """`GET /api/missions/{mission_id}` once its request is checked (the route above, or
    `server.hot_path`): one hop to the read thread, which reads the missions of every GET
    waiting with one SELECT (`MissionService.public_async`)."""
    doc = await state.store_adapter.public_async(mission_id)
    if doc is None:
        raise HTTPException(404, f"no mission {mission_id!r}")
    return _respond(doc, 200)


@router.post(
    "/{mission_id}/cancel",
    response_model=MissionOut,
    responses={**NOT_FOUND, 409: {"model": ErrorOut}},
    summary="Cancel a queued or running mission (stops within a second)",
)
async def cancel_mission(state: StateDep, _: Operator, mission_id: MissionId) -> Any:
    """A queued mission is cancelled at once; a running one gets its cancel flag, which its
    worker reads within a heartbeat. Waits up to `CANCEL_WAIT_S` for the final state."""
    from storage.repo import ConflictError, NotFoundError

    def request() -> Any:
        try:
            return state.store.request_cancel(mission_id)[0]
        except NotFoundError:
            raise HTTPException(404, f"no mission {mission_id!r}") from None
        except ConflictError as exc:
            raise HTTPException(409, str(exc)) from None

    m = await run_in_threadpool(request)
    deadline = time.monotonic() + CANCEL_WAIT_S
    while m.status not in FINAL and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
        m = await run_in_threadpool(_get, state, mission_id)
    return await run_in_threadpool(_out, state, m)


CANCEL_WAIT_S = 2.0
FINAL = frozenset({"succeeded", "not_found", "failed", "cancelled", "interrupted"})
