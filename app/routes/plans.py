"""/plans: create, list, read, cancel, GeoJSON."""
from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from pde_search.requests import planning
from pde_search.requests.schemas import MAX_OFFSET, PlanCreated, PlanList, PlanRequest, PlanView

from .. import store
from ..db import Database
from ..deps import get_database, get_finished_plan_geojson_text, plan_not_found, require_read_token, require_token
from ..models import FINISHED
from ..settings import Settings, get_settings

router = APIRouter(tags=["plans"])
_read = [Depends(require_read_token)]

Status = Literal["queued", "running", "succeeded", "failed", "cancelled"]


def _root(request: Request) -> str:
    return request.scope.get("root_path", "").rstrip("/")


def _as_json(model, fn):
    """``fn(db, ...)`` whose dict is validated by ``model`` and encoded in the database thread: the event
    loop, which every request and /healthz share, only sends the bytes."""
    def call(db, *args, **kwargs) -> Response:
        return Response(model.model_validate(fn(db, *args, **kwargs)).model_dump_json(), media_type="application/json")
    return call


_plan_view_json = _as_json(PlanView, store.plan_view_of)
_plan_list_json = _as_json(PlanList, store.plan_list_view)


@router.post("/plans", status_code=202, response_model=PlanCreated, dependencies=[Depends(require_token)],
             summary="Queue a plan", responses={401: {}, 403: {}, 413: {}, 503: {}})
async def create_plan(body: PlanRequest, request: Request, response: Response,
                      database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    """Validate the request, queue it, and return its id. A worker process runs it."""
    spec = await run_in_threadpool(planning.build_job, body, settings)
    if await request.is_disconnected():  # the client gave up while it waited: queue nothing it never hears of
        raise HTTPException(499, "client disconnected before the plan was queued")
    row = await database.run(store.create_plan, spec, max_attempts=settings.max_attempts)
    links = store.links(row.id, _root(request))
    response.headers["Location"] = links["self"]
    return {"id": row.id, "status": row.status, "links": links}


@router.get("/plans", response_model=PlanList, summary="List plans, newest first", dependencies=_read)
async def list_plans(request: Request, status: Status | None = Query(None, description="only plans in this state"),
                     limit: int = Query(50, ge=1, le=500), offset: int = Query(0, ge=0, le=MAX_OFFSET),
                     database: Database = Depends(get_database)):
    return await database.run(_plan_list_json, status=status, limit=limit, offset=offset, root=_root(request))


# declared before /plans/{plan_id}: a plan id never contains a dot
@router.get("/plans/{plan_id}.geojson", response_class=Response, summary="The plan's GeoJSON", dependencies=_read,
            responses={200: {"content": {"application/geo+json": {}},
                             "description": "RFC 7946 FeatureCollection written by pde_search.geojson"},
                       404: {}, 409: {"description": "the plan has not succeeded (yet)"}})
async def get_geojson(text: str = Depends(get_finished_plan_geojson_text)):
    return Response(content=text, media_type="application/geo+json")


@router.get("/plans/{plan_id}", response_model=PlanView, summary="A plan: status, progress, result",
            responses={404: {}}, dependencies=_read)
async def get_plan(plan_id: str, request: Request, database: Database = Depends(get_database),
                   settings: Settings = Depends(get_settings)):
    """A queued plan says, in ``waiting`` and ``note``, when no worker is ready to run it (one warming up, or none)."""
    try:
        return await database.run(_plan_view_json, plan_id, _root(request), settings.worker_timeout_s)
    except store.PlanNotFound as exc:
        raise plan_not_found(exc) from None


@router.post("/plans/{plan_id}/cancel", response_model=PlanView, dependencies=[Depends(require_token)],
             summary="Cancel a plan", responses={202: {"description": "running: its worker stops it within one "
                                                         "iteration"}, 404: {}, 409: {}, 401: {}, 403: {}})
async def cancel_plan(plan_id: str, request: Request, response: Response, database: Database = Depends(get_database)):
    """A queued plan is cancelled at once (200); a running one is flagged (202) and stops within an iteration."""
    try:
        view = await database.run(store.cancel_view, plan_id, _root(request))
    except store.PlanNotFound as exc:
        raise plan_not_found(exc) from None
    except store.PlanFinished as exc:
        raise HTTPException(409, str(exc)) from None
    if view["status"] not in FINISHED:
        response.status_code = 202
    return view
