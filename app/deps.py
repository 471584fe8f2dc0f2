"""FastAPI dependencies shared by every router (including app/routes/mission.py).

Database work goes through :class:`app.db.Database` (``database: Database =
Depends(get_database)``, then ``await database.run(fn, ...)`` with ``fn(session, ...)``):
one thread call per piece of work, its own session, never a pooled connection held
across thread hops. The dependencies here are ``async``: they cost no thread.
"""
from __future__ import annotations

import json
import secrets

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from . import store
from .db import Database
from .settings import Settings, get_settings

_bearer = HTTPBearer(auto_error=False, description="PDE_API_TOKEN, when the server has one")


async def get_database(request: Request) -> Database:
    """The app's :class:`~app.db.Database` (its engine, pool and slots)."""
    return request.app.state.database


def check_token(credentials: HTTPAuthorizationCredentials | None, token: str) -> None:
    """401 without ``Authorization: Bearer``, 403 with a wrong token."""
    if credentials is None:
        raise HTTPException(401, "this server needs an API token: send Authorization: Bearer <token>",
                            headers={"WWW-Authenticate": "Bearer"})
    if not secrets.compare_digest(credentials.credentials.encode(), token.encode()):
        raise HTTPException(403, "invalid API token")


def token_ok(request: Request, settings: Settings) -> bool:
    """Whether the request carries the right bearer token (False when the server has none).

    For routes that stay open but show more to the token's holder (/healthz); it reads
    the header itself, so such a route is not listed as needing the token.
    """
    scheme, _, credentials = request.headers.get("authorization", "").partition(" ")
    token = settings.token
    return bool(token) and scheme.lower() == "bearer" and secrets.compare_digest(credentials.strip().encode(),
                                                                                 token.encode())


async def require_token(credentials: HTTPAuthorizationCredentials | None = Depends(_bearer),
                        settings: Settings = Depends(get_settings)) -> None:
    """Enforce ``Authorization: Bearer <PDE_API_TOKEN>`` when a token is set: 401 without it, 403 if wrong."""
    if settings.token:
        check_token(credentials, settings.token)


async def require_read_token(credentials: HTTPAuthorizationCredentials | None = Depends(_bearer),
                             settings: Settings = Depends(get_settings)) -> None:
    """The token check of every read route, when reads are protected (PDE_PROTECT_READS)."""
    if settings.reads_protected:
        check_token(credentials, settings.token)  # a token is set: create_app refuses to start otherwise


def plan_not_found(exc: store.PlanNotFound) -> HTTPException:
    return HTTPException(404, str(exc))


async def get_finished_plan_geojson_text(plan_id: str, database: Database = Depends(get_database)) -> str:
    try:
        return await database.run(store.finished_geojson, plan_id)
    except store.PlanNotFound as exc:
        raise plan_not_found(exc) from None
    except store.PlanNotFinished as exc:
        raise HTTPException(409, str(exc)) from None


async def get_finished_plan_geojson(text: str = Depends(get_finished_plan_geojson_text)) -> dict:
    """The plan GeoJSON (dict) of a succeeded plan: 404 for an unknown id, 409 while it has no result."""
    return await run_in_threadpool(json.loads, text)
