"""/searches: an incident and its sorties, each planned against everything already flown.

- ``POST /searches``: the incident (last known position, time last seen, drift, area; or a preset).
- ``GET /searches/{id}``: the incident, its sorties and the search's standing.
- ``POST /searches/{id}/sorties``: plan the next sortie (vehicle, start, take-off time) through
  the queue, with the flown looks of the earlier sorties as its fixed prefix.
- ``POST /searches/{id}/sorties/{n}/flown`` ``{"as_planned": true}``: the sortie flew its plan.
- ``POST /searches/{id}/sorties/{n}/log?filename=NAME``: the sortie's flight log as the body
  (``.tlog``, ``.bin``, ``.ulg``, ``.gpx``; recognised by content).
"""
from __future__ import annotations

from fastapi import APIRouter, Depends, HTTPException, Path, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from pde_search.model.looks import Looks
from pde_search.model.problem import Problem
from pde_search.requests import search_planning
from pde_search.requests.search_schemas import (
    FlownAsPlanned,
    LogIngested,
    SearchCreated,
    SearchRequest,
    SearchView,
    SortieRequest,
    SortieView,
)

from .. import log_ingest, search_store
from ..db import Database
from ..deps import get_database, require_read_token, require_token
from ..errors import RequestInvalid, error
from ..settings import Settings, get_settings

router = APIRouter(tags=["searches"])
_read = [Depends(require_read_token)]
_write = [Depends(require_token)]
Number = Path(ge=1, le=100_000, description="the sortie's number in the search, from 1")


def _root(request: Request) -> str:
    return request.scope.get("root_path", "").rstrip("/")


def _http(exc: Exception) -> HTTPException:
    if isinstance(exc, (search_store.SearchNotFound, search_store.SortieNotFound)):
        return HTTPException(404, str(exc))
    return HTTPException(409, str(exc))


_MISSING = (search_store.SearchNotFound, search_store.SortieNotFound, search_store.Conflict)


@router.post("/searches", status_code=201, response_model=SearchCreated, dependencies=_write,
             summary="Create a search (the incident)", responses={401: {}, 403: {}, 413: {}})
async def create_search(body: SearchRequest, request: Request, response: Response,
                        database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    spec = await run_in_threadpool(search_planning.build_search, body, settings)
    row = await database.run(search_store.create_search, spec)
    links = search_store.links(row.id, _root(request))
    response.headers["Location"] = links["self"]
    return {"id": row.id, "links": links}


@router.get("/searches/{search_id}", response_model=SearchView, dependencies=_read, responses={404: {}},
            summary="A search: the incident, its sorties, its standing")
async def get_search(search_id: str, request: Request, database: Database = Depends(get_database)):
    try:
        return await database.run(search_store.search_view, search_id, _root(request))
    except _MISSING as exc:
        raise _http(exc) from None


@router.post("/searches/{search_id}/sorties", status_code=202, response_model=SortieView, dependencies=_write,
             summary="Plan the next sortie against everything flown", responses={404: {}, 409: {}})
async def create_sortie(search_id: str, body: SortieRequest, request: Request, response: Response,
                        database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    """Queued as a plan (the worker runs it, GET /plans/{plan_id} follows it) whose fixed prefix is the flown
    looks of every earlier sortie; 409 while an earlier sortie has no record of what it flew."""
    try:
        ctx = await database.run(search_store.sortie_context, search_id)
    except _MISSING as exc:
        raise _http(exc) from None
    spec = await run_in_threadpool(search_planning.build_sortie, ctx["search"], body, number=ctx["number"],
                                   fixed=ctx["fixed"], earlier=ctx["earlier"], settings=settings)
    takeoff = search_planning._utc(body.takeoff, "takeoff")
    try:
        await database.run(search_store.create_sortie, search_id, ctx["number"], spec, body.model_dump(mode="json"),
                           takeoff, max_attempts=settings.max_attempts)
        view = await database.run(search_store.search_view, search_id, _root(request))
    except _MISSING as exc:
        raise _http(exc) from None
    sortie = view["sorties"][ctx["number"] - 1]
    response.headers["Location"] = sortie["links"]["plan"]
    return sortie


async def _record(database: Database, search_id: str, number: int, make_flown, root: str) -> tuple[dict, dict]:
    """make_flown(ctx) -> Flown, awaited: the flight context's 409/404 come before any parsing."""
    try:
        ctx = await database.run(search_store.flight_context, search_id, number)
    except _MISSING as exc:
        raise _http(exc) from None
    flown = await make_flown(ctx)

    def work():
        everything = Looks.concat([ctx["earlier"], flown.looks])
        return search_planning.standing(Problem.from_dict(ctx["search_problem"]), everything)

    standing = await run_in_threadpool(work)
    try:
        row = await database.run(search_store.record_flown, search_id, ctx["sortie_id"], flown, standing)
    except _MISSING as exc:
        raise _http(exc) from None
    return search_store.flown_view(row), flown.report


@router.post("/searches/{search_id}/sorties/{number}/flown", status_code=201, response_model=LogIngested,
             dependencies=_write, summary="The sortie flew its plan", responses={404: {}, 409: {}})
async def flown_as_planned(search_id: str, body: FlownAsPlanned, request: Request, number: int = Number,
                           database: Database = Depends(get_database)):
    """Stores the plan's predicted flown looks (409 until the sortie's plan has succeeded)."""

    async def make(ctx):
        if ctx["plan_status"] != "succeeded" or ctx["plan_geojson"] is None:
            raise HTTPException(409, f"sortie {number}'s plan is {ctx['plan_status']}: it has no predicted flight to "
                                     "record yet (upload the flight log instead, or wait for the plan)")
        return await run_in_threadpool(search_planning.flown_as_planned, ctx["plan_geojson"])

    view, report = await _record(database, search_id, number, make, _root(request))
    return {"flown": view, "report": report}


@router.post("/searches/{search_id}/sorties/{number}/log", status_code=201, response_model=LogIngested,
             dependencies=_write, summary="The sortie's flight log: what was really flown",
             responses={404: {}, 409: {}, 413: {}, 422: {"description": "corrupt, truncated, no position, or does "
                                                                        "not overlap the sortie; nothing stored"}},
             openapi_extra={"requestBody": {"required": True, "content": {"application/octet-stream": {
                 "schema": {"type": "string", "format": "binary"}}}}})
async def upload_log(search_id: str, request: Request, number: int = Number,
                     filename: str | None = Query(None, max_length=255, description="the file's name (its extension "
                                                  "names the expected format in errors)"),
                     database: Database = Depends(get_database), settings: Settings = Depends(get_settings)):
    """The body is the log file itself. Looks come from its camera events, else from the track at the
    sortie's planned look times; the response reports samples, looks, gaps and the log's time span. The log
    is parsed in a child process killed after ``PDE_LOG_PARSE_TIMEOUT_S`` (:mod:`app.log_ingest`)."""
    data = await request.body()
    if not data:
        raise RequestInvalid([error(("body", "log"), "is empty (0 bytes): send the flight log file as the body",
                                    "invalid_log")])

    async def make(ctx):
        return await log_ingest.parse_log(data, filename, problem=ctx["problem"], frame=ctx["frame"],
                                          last_seen_utc=ctx["last_seen_utc"], timeout_s=settings.log_parse_timeout_s,
                                          workers=settings.log_parse_workers)

    view, report = await _record(database, search_id, number, make, _root(request))
    return {"flown": view, "report": report}
