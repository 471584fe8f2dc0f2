"""/healthz and /scenarios."""
from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from pde_search import optimizers
from pde_search.presets import PRESETS
from pde_search.requests.schemas import Health

from ..deps import token_ok

router = APIRouter(tags=["system"])


async def healthz_response(request: Request) -> JSONResponse:
    """/healthz's answer (the route's and :class:`HealthzFirst`'s): the monitor's freshest result within
    its 0.25 s wait (app.health), worker and plan ids hidden from a caller without the token when reads
    are protected, and the API's database load."""
    state = request.app.state
    settings = state.settings
    status, body = await state.health.report()  # never raises: a failed check is a 503 result
    if settings.reads_protected and not token_ok(request, settings):
        body["workers"] = [{k: v for k, v in w.items() if k not in ("id", "plan_id")} for w in body["workers"]]
    db = state.database
    body["load"] = {"database_slots": db.slots, "running": db.running, "waiting": db.waiting}
    return JSONResponse(status_code=status, content=body, headers={"Cache-Control": "no-store"})


@router.get("/healthz", summary="Database usable (writable, schema present, disk not full) and workers alive",
            response_model=Health, responses={503: {"model": Health, "description": "a database fault (named in "
                                                    "`faults` and `detail`) or no worker heartbeat"}})
async def healthz(request: Request):
    """Always open. With protected reads, worker ids and plan ids are shown only to a caller with the token.
    (``GET /healthz`` without a query string is answered by :class:`HealthzFirst` before FastAPI.)"""
    return await healthz_response(request)


class HealthzFirst:
    """Pure ASGI middleware, outside every other layer (app.main): ``GET``/``HEAD /healthz`` (no query
    string) is answered here, with no routing, dependency or middleware step in between. Under a burst the
    event loop runs every task's steps in turn; the fewer steps a probe needs, the fewer times it queues
    behind the burst's (docs/service.md, Under load)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope["method"] in ("GET", "HEAD") and not scope.get("query_string") and \
                scope["path"] in ("/healthz", scope.get("root_path", "") + "/healthz"):
            response = await healthz_response(Request(scope, receive))
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)


@router.get("/scenarios", summary="The paper's presets and the available algorithms")
async def scenarios():
    return {"scenarios": [p.summary() for p in PRESETS.values()], "algorithms": sorted(optimizers.ALGORITHMS)}
