"""Site import (admin): a BIM model (IFC) or a Hydra scene graph uploaded as the request
body becomes a stored site.

`POST /api/sites/import?format=ifc` does what `seek site import --from ifc` does, and
`format=spark-dsg` what `--from spark-dsg` does (the binary encoding, or the JSON one);
then the site is stored like `POST /api/sites` (same name = new revision). The body is the
file itself (`Content-Type: application/x-step`, `application/octet-stream` or, for a
Spark-DSG JSON file, `application/json`), up to the server's body limit
(`--max-body-bytes`). The answer is the stored site, and for IFC the import's report:
storeys, spaces, doors, unreached spaces, what was left out; warnings for both.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from server.deps import Admin, StateDep
from server.models import ErrorOut, SiteImportOut

router = APIRouter(prefix="/api/sites", tags=["sites"])


@router.post(
    "/import",
    response_model=SiteImportOut,
    status_code=201,
    responses={
        200: {"model": SiteImportOut, "description": "A new revision of an existing site."},
        415: {"model": ErrorOut},
        422: {"model": ErrorOut},
        503: {"model": ErrorOut},
    },
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/x-step": {"schema": {"type": "string", "format": "binary"}},
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
                "application/json": {"schema": {"type": "object"}},
            },
        }
    },
    summary="Import a BIM model (IFC) or a Hydra scene graph (Spark-DSG) as a site",
)
async def import_site(
    state: StateDep,
    _: Admin,
    request: Request,
    response: Response,
    format: Annotated[Literal["ifc", "spark-dsg"], Query(description="The body's format.")],
    name: Annotated[
        str | None,
        Query(min_length=1, max_length=200, description="Site name (default: the building's)."),
    ] = None,
    building_type: Annotated[
        str | None,
        Query(
            min_length=1, max_length=200, description="Kind of building when the model is silent."
        ),
    ] = None,
    building: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=200,
            description="The IfcBuilding (Name or GlobalId) when the model holds several.",
        ),
    ] = None,
    recenter: Annotated[
        bool,
        Query(description="IFC: shift the plan so the building's south-west corner is at 0."),
    ] = False,
) -> Any:
    ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
    allowed = (
        ("application/x-step", "application/octet-stream", "application/ifc")
        if format == "ifc"
        else ("application/octet-stream", "application/json")
    )
    if ctype not in allowed:
        raise HTTPException(
            415, f"send the {format} file as the body with Content-Type {' or '.join(allowed)}"
        )
    body = await request.body()

    def work() -> Any:
        if format == "ifc":
            site, report, warnings = _from_ifc(body, name, building_type, building, recenter)
        else:
            site, report, warnings = _from_spark_dsg(body, name)
        return _store(state, site, report, warnings)

    out, created = await run_in_threadpool(work)
    if not created:
        response.status_code = 200
    return out


def _from_ifc(
    body: bytes,
    name: str | None,
    building_type: str | None,
    building: str | None,
    recenter: bool = False,
) -> tuple[Any, dict[str, Any], list[str]]:
    try:
        from mission.importers.ifc import IfcImportError, IfcImportParams, site_from_ifc
        from storage.bim import BimFileError, ifc_model_from_bytes
    except ImportError:  # pragma: no cover - the ifc extra is missing on this server
        raise HTTPException(503, "IFC import needs the server's ifc extra") from None
    from mission.site import SiteError

    try:
        model = ifc_model_from_bytes(body, "body")
    except BimFileError as exc:
        if "needs ifcopenshell" in str(exc):
            raise HTTPException(503, str(exc)) from None
        raise HTTPException(422, [{"field": "body", "msg": str(exc)}]) from None
    site_name = name
    if site_name is None:
        chosen = [b for b in model.by_type("IfcBuilding") if building in (None, b.Name, b.GlobalId)]
        one = chosen[0].Name if len(chosen) == 1 else None
        site_name = one or "IFC"
    params = IfcImportParams(building_type=building_type, building=building, recenter=recenter)
    try:
        res = site_from_ifc(model, site_name, params)
    except (IfcImportError, SiteError) as exc:
        raise HTTPException(422, [{"field": "body", "msg": str(exc)}]) from None
    report = {
        "schema": res.schema,
        "length_unit": res.length_unit,
        "storeys": res.storeys,
        "spaces": res.spaces,
        "doors": res.doors,
        "door_connections": res.door_connections,
        "openings": res.openings,
        "vertical_connections": res.vertical_connections,
        "unreached": list(res.unreached),
        "joined_by_boundary": list(res.joined_by_boundary),
        "left_out": list(res.left_out),
        "objects": res.objects,
        "building_type": res.building_type,
        "building_type_source": res.building_type_source,
        "shift": list(res.shift),
    }
    return res.site, report, list(res.warnings)


def _from_spark_dsg(body: bytes, name: str | None) -> tuple[Any, None, list[str]]:
    try:
        from mission.importers.hydra import HydraGraphError, site_from_spark_dsg
        from storage.scene_graph_files import SceneGraphFileError, spark_dsg_from_bytes
    except ImportError:  # pragma: no cover - the sparkdsg extra is missing on this server
        raise HTTPException(503, "Spark-DSG import needs the server's sparkdsg extra") from None
    try:
        site = site_from_spark_dsg(spark_dsg_from_bytes(body, "body"), name)
    except (SceneGraphFileError, HydraGraphError) as exc:
        if "needs spark-dsg" in str(exc):
            raise HTTPException(503, str(exc)) from None
        raise HTTPException(422, [{"field": "body", "msg": str(exc)}]) from None
    from server.sites import warnings_of

    return site, None, warnings_of(site)


def _store(
    state: Any, site: Any, report: dict[str, Any] | None, warnings: list[str]
) -> tuple[dict[str, Any], bool]:
    """Store the imported site like `POST /api/sites` and build the answer."""
    from server.site_limits import SiteLimitError, check_site_limits
    from server.sites import put_site
    from storage.site_repo import check_site_name

    limits = state.settings.site_limits()
    try:
        check_site_limits(site.to_dict(), limits)
        check_site_name(site.name)
        rec, created = put_site(state.store, site, limits)
    except SiteLimitError as exc:
        raise HTTPException(422, [exc.detail()]) from None
    except ValueError as exc:
        raise HTTPException(422, [{"field": "name", "msg": str(exc)}]) from None
    rev = state.store.get_revision(rec.id)
    doc = rev.site_json if rev is not None else site.to_dict()
    out = {
        "id": rec.id,
        "name": rec.name,
        "revision": rec.current_revision,
        "rooms": len(doc.get("rooms", [])),
        "connections": len(doc.get("connections", [])),
        "objects": len(doc.get("objects", [])),
        "site": doc,
        "warnings": warnings,
        "report": report,
    }
    return out, created
