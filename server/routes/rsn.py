"""`POST /api/rsn/predict`: where is an object likely to be, for given room labels."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from starlette.concurrency import run_in_threadpool

from server.deps import StateDep, Viewer
from server.models import ErrorOut, RsnPredictIn, RsnPredictOut
from server.routes.sites import _rsn_or_503

router = APIRouter(prefix="/api/rsn", tags=["rsn"])


@router.post(
    "/predict",
    response_model=RsnPredictOut,
    responses={422: {"model": ErrorOut}, 503: {"model": ErrorOut}},
    summary="RSN: P(room holds the object) for each room label, and P(seen on entry)",
)
async def predict(state: StateDep, _: Viewer, body: RsnPredictIn) -> Any:
    def work() -> Any:
        from mission.rsn import RsnInputError

        rsn = _rsn_or_503(state)
        try:
            pred = rsn.predict(body.object, body.rooms, body.building_type)
        except RsnInputError as exc:
            raise HTTPException(422, [{"field": "body", "msg": str(exc)}]) from None
        out = pred.to_dict()
        # Keyed by each input label exactly as given (Contract 3).
        return {"object": out["object"], "rooms": out["rooms"], "p_visible": out["p_visible"]}

    return await run_in_threadpool(work)


@router.get(
    "/objects",
    response_model=list[str],
    responses={503: {"model": ErrorOut}},
    summary="Object classes the RSN was trained on (target suggestions; others work too)",
)
async def objects(state: StateDep, _: Viewer) -> Any:
    def work() -> Any:
        rsn = _rsn_or_503(state)
        return sorted(set(getattr(rsn, "train_objects", ())))

    return await run_in_threadpool(work)
