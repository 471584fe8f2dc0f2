"""/healthz and /scenarios."""
from __future__ import annotations

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse

from pde_search import optimizers
from pde_search.presets import PRESETS

from ..deps import token_ok
from ..schemas import Health
from ..settings import Settings, get_settings

router = APIRouter(tags=["system"])


@router.get("/healthz", summary="Database usable (writable, schema present, disk not full) and workers alive",
            response_model=Health, responses={503: {"model": Health, "description": "a database fault (named in "
                                                    "`faults` and `detail`) or no worker heartbeat"}})
async def healthz(request: Request, settings: Settings = Depends(get_settings)):
    """Always open. With protected reads, worker ids and plan ids are shown only to a caller with the token."""
    state = request.app.state
    status, body = await state.health.report()  # never raises: a failed check is a 503 result
    if settings.reads_protected and not token_ok(request, settings):
        body["workers"] = [{k: v for k, v in w.items() if k not in ("id", "plan_id")} for w in body["workers"]]
    db = state.database
    body["load"] = {"database_slots": db.slots, "running": db.running, "waiting": db.waiting}
    return JSONResponse(status_code=status, content=body, headers={"Cache-Control": "no-store"})


@router.get("/scenarios", summary="The paper's presets and the available algorithms")
async def scenarios():
    return {"scenarios": [p.summary() for p in PRESETS.values()], "algorithms": sorted(optimizers.ALGORITHMS)}
