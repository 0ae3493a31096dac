"""Sites: upload (admin), list, read, DSG snapshot, and the belief a mission would start from."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, HTTPException, Path, Query, Response
from starlette.concurrency import run_in_threadpool

from server.deps import Admin, StateDep, Viewer
from server.models import BeliefOut, ErrorOut, SiteOut, SiteSummary, check_target

router = APIRouter(prefix="/api/sites", tags=["sites"])

SiteId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Site id.")]
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": ErrorOut}}


def _summary(rec: Any, rev: Any) -> dict[str, Any]:
    doc = rev.site_json if rev is not None else {}
    return {
        "id": rec.id,
        "name": rec.name,
        "revision": rec.current_revision,
        "rooms": len(doc.get("rooms", [])),
        "connections": len(doc.get("connections", [])),
        "objects": len(doc.get("objects", [])),
    }


def _load(state: Any, site_id: int) -> tuple[Any, Any]:
    rec = state.store.get_site(site_id)
    rev = None if rec is None else state.store.get_revision(site_id)
    if rec is None or rev is None:
        raise HTTPException(404, f"no site {site_id}")
    return rec, rev


@router.post(
    "",
    response_model=SiteOut,
    status_code=201,
    responses={
        200: {"model": SiteOut, "description": "A new revision of an existing site."},
        422: {"model": ErrorOut},
    },
    summary="Upload a site file (seek.site/v1); same name = new revision",
)
def upload_site(
    state: StateDep,
    _: Admin,
    response: Response,
    doc: Annotated[dict[str, Any], Body(description="A seek.site/v1 document.")],
) -> Any:
    from mission.site import SiteError, site_from_dict
    from server.site_limits import SiteLimitError, check_site_limits
    from server.sites import put_site, warnings_of
    from storage.site_repo import check_site_name

    limits = state.settings.site_limits()
    try:  # before any work on the document: its size alone may be the problem
        check_site_limits(doc, limits)
    except SiteLimitError as exc:
        raise HTTPException(422, [exc.detail()]) from None
    try:
        site = site_from_dict(doc)
    except SiteError as exc:
        raise HTTPException(
            422,
            [
                {"field": i.where, "level": i.level, "msg": i.message}
                for i in exc.issues
                if i.level == "error"
            ],
        ) from None
    try:
        check_site_name(site.name)
    except ValueError as exc:
        raise HTTPException(422, [{"field": "name", "msg": str(exc)}]) from None
    try:
        rec, created = put_site(state.store, site, limits)
    except SiteLimitError as exc:
        raise HTTPException(422, [exc.detail()]) from None
    except ValueError as exc:  # e.g. the scene graph cannot be built from this geometry
        raise HTTPException(422, f"site cannot be used: {exc}") from None
    if not created:
        response.status_code = 200
    rec, rev = _load(state, rec.id)
    return {**_summary(rec, rev), "site": rev.site_json, "warnings": warnings_of(site)}


@router.get("", response_model=list[SiteSummary], summary="All sites")
def list_sites(state: StateDep, _: Viewer) -> Any:
    return [_summary(rec, state.store.get_revision(rec.id)) for rec in state.store.list_sites()]


@router.get("/{site_id}", response_model=SiteOut, responses=NOT_FOUND, summary="One site")
def get_site(state: StateDep, _: Viewer, site_id: SiteId) -> Any:
    rec, rev = _load(state, site_id)
    return {**_summary(rec, rev), "site": rev.site_json, "warnings": []}


@router.get(
    "/{site_id}/dsg",
    response_class=Response,
    responses={
        **NOT_FOUND,
        200: {"content": {"application/json": {"schema": {"type": "object"}}}},
    },
    summary="Dynamic Scene Graph of the site's current revision with remembered objects",
)
def get_dsg(state: StateDep, _: Viewer, site_id: SiteId) -> Response:
    """The DSG as the next mission sees it: with every object the site remembers. Built once
    per revision and cached (`server.dsg_cache`); rebuilt only when the objects change."""
    from storage.repo import NotFoundError

    try:
        body = state.dsg.remembered_json(site_id)
    except NotFoundError:
        raise HTTPException(404, f"no site {site_id}") from None
    return Response(body, media_type="application/json")


@router.get(
    "/{site_id}/belief",
    response_model=BeliefOut,
    responses={**NOT_FOUND, 422: {"model": ErrorOut}, 503: {"model": ErrorOut}},
    summary="The room probabilities the next mission for this target would start from",
)
async def get_belief(
    state: StateDep,
    _: Viewer,
    site_id: SiteId,
    target: Annotated[str, Query(min_length=1, max_length=256, examples=["fire extinguisher"])],
) -> Any:
    try:
        target = check_target(target)
    except ValueError as exc:
        raise HTTPException(422, [{"field": "target", "msg": str(exc)}]) from None

    def work() -> Any:
        from types import SimpleNamespace

        from mission.site import site_from_dict
        from server.routes.missions import _resolve_target
        from server.sites import initial_belief

        _, rev = _load(state, site_id)
        site = site_from_dict(rev.site_json)
        rsn = _rsn_or_503(state)
        resolved = _resolve_target(site, target, None)
        # the memory is kept per class, the RSN asked under its own name for the class
        asked = SimpleNamespace(prior_fn=lambda _o, room: rsn.prior_fn(resolved.prior_class, room))
        belief, source = initial_belief(state.store, asked, site_id, site, resolved.cls)
        return {
            "site_id": site_id,
            "target": target,
            "target_resolved": resolved.to_dict(),
            "rooms": belief.as_dict(),
            "p_visible": dict(zip(belief.rooms, belief.p_visible, strict=True)),
            "labels": {r.id: r.label for r in site.rooms},
            "source": source,
        }

    return await run_in_threadpool(work)


def _rsn_or_503(state: Any) -> Any:
    try:
        return state.rsn()
    except Exception as exc:  # RsnUnavailable, or the encoder failing to load
        raise HTTPException(503, f"the RSN is not available: {exc}") from None
