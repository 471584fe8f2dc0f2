"""/plans: create, list, read, cancel, GeoJSON."""
from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Depends, HTTPException, Query, Request, Response
from sqlalchemy.orm import Session

from .. import planning, store
from ..deps import get_db, get_finished_plan_geojson_text, get_plan_row, require_token
from ..models import FINISHED, SUCCEEDED
from ..schemas import PlanCreated, PlanList, PlanRequest, PlanView
from ..settings import Settings, get_settings

router = APIRouter(tags=["plans"])

Status = Literal["queued", "running", "succeeded", "failed", "cancelled"]


def _root(request: Request) -> str:
    return request.scope.get("root_path", "").rstrip("/")


@router.post("/plans", status_code=202, response_model=PlanCreated, dependencies=[Depends(require_token)],
             summary="Queue a plan", responses={401: {}, 403: {}, 413: {}, 422: {}})
def create_plan(body: PlanRequest, request: Request, response: Response, db: Session = Depends(get_db),
                settings: Settings = Depends(get_settings)):
    """Validate the request, queue it, and return its id. A worker process runs it."""
    spec = planning.build_job(body, settings)
    row = store.create_plan(db, spec, max_attempts=settings.max_attempts)
    links = store.links(row.id, _root(request))
    response.headers["Location"] = links["self"]
    return {"id": row.id, "status": row.status, "links": links}


@router.get("/plans", response_model=PlanList, summary="List plans, newest first")
def list_plans(request: Request, status: Status | None = Query(None, description="only plans in this state"),
               limit: int = Query(50, ge=1, le=500), offset: int = Query(0, ge=0), db: Session = Depends(get_db)):
    rows, total = store.list_plans(db, status=status, limit=limit, offset=offset)
    return {"items": [store.plan_summary(r, _root(request)) for r in rows], "total": total, "limit": limit,
            "offset": offset}


# declared before /plans/{plan_id}: a plan id never contains a dot
@router.get("/plans/{plan_id}.geojson", response_class=Response, summary="The plan's GeoJSON",
            responses={200: {"content": {"application/geo+json": {}},
                             "description": "RFC 7946 FeatureCollection written by pde_search.geojson"},
                       404: {}, 409: {"description": "the plan has not succeeded (yet)"}})
def get_geojson(text: str = Depends(get_finished_plan_geojson_text)):
    return Response(content=text, media_type="application/geo+json")


@router.get("/plans/{plan_id}", response_model=PlanView, summary="A plan: status, progress, result",
            responses={404: {}})
def get_plan(request: Request, row=Depends(get_plan_row), db: Session = Depends(get_db)):
    return store.plan_view(db, row, _root(request))


@router.post("/plans/{plan_id}/cancel", response_model=PlanView, dependencies=[Depends(require_token)],
             summary="Cancel a plan", responses={202: {"description": "running: its worker stops it within one "
                                                         "iteration"}, 404: {}, 409: {}, 401: {}, 403: {}})
def cancel_plan(plan_id: str, request: Request, response: Response, db: Session = Depends(get_db)):
    """A queued plan is cancelled at once (200); a running one is flagged (202) and stops within an iteration."""
    try:
        before = store.get_plan(db, plan_id).status
        if before in (SUCCEEDED, "failed"):
            raise HTTPException(409, f"plan {plan_id} already {before}; nothing to cancel")
        row = store.cancel_plan(db, plan_id)
    except store.PlanNotFound as exc:
        raise HTTPException(404, str(exc)) from None
    if row.status not in FINISHED:
        response.status_code = 202
    return store.plan_view(db, row, _root(request))
