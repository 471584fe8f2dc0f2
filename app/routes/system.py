"""/healthz and /scenarios."""
from __future__ import annotations

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session

from pde_search import optimizers
from pde_search.presets import PRESETS

from .. import store
from ..db import check_database
from ..deps import get_db
from ..models import utcnow
from ..settings import Settings, get_settings

router = APIRouter(tags=["system"])


@router.get("/healthz", summary="Database reachable and workers alive (503 otherwise)",
            responses={503: {"description": "database unreachable or no worker heartbeat"}})
def healthz(request: Request, settings: Settings = Depends(get_settings), db: Session = Depends(get_db)):
    try:
        check_database(request.app.state.engine)
        workers = store.live_workers(db, settings.worker_timeout_s)
        counts = store.queue_counts(db)
    except Exception as exc:  # the database is the thing being checked: report, don't raise
        return JSONResponse(status_code=503, content={
            "status": "unavailable", "database": f"error: {type(exc).__name__}", "workers": [], "queue": {}})
    now = utcnow()
    body = {
        "status": "ok" if workers else "degraded",
        "database": "ok",
        "workers": [{"id": w.id, "state": w.state, "plan_id": w.plan_id, "threads": w.threads,
                     "heartbeat_age_s": round((now - w.heartbeat_at).total_seconds(), 3)} for w in workers],
        "queue": {s: counts.get(s, 0) for s in ("queued", "running", "succeeded", "failed", "cancelled")},
    }
    if not workers:
        body["detail"] = f"no worker heartbeat in the last {settings.worker_timeout_s:g} s: start `python -m worker`"
    return JSONResponse(status_code=200 if workers else 503, content=body)


@router.get("/scenarios", summary="The paper's presets and the available algorithms")
def scenarios():
    return {"scenarios": [p.summary() for p in PRESETS.values()], "algorithms": sorted(optimizers.ALGORITHMS)}
