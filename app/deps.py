"""FastAPI dependencies shared by every router (including app/routes/mission.py)."""
from __future__ import annotations

import json
import secrets
from typing import Iterator

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from . import store
from .settings import Settings, get_settings

_bearer = HTTPBearer(auto_error=False, description="PDE_API_TOKEN, when the server has one")


def get_db(request: Request) -> Iterator[Session]:
    """A database session for one request (from the app's own engine)."""
    db = request.app.state.sessionmaker()
    try:
        yield db
    finally:
        db.close()


def require_token(credentials: HTTPAuthorizationCredentials | None = Depends(_bearer),
                  settings: Settings = Depends(get_settings)) -> None:
    """Enforce ``Authorization: Bearer <PDE_API_TOKEN>`` when a token is set: 401 without it, 403 if wrong."""
    token = settings.token
    if not token:
        return
    if credentials is None:
        raise HTTPException(401, "this server needs an API token: send Authorization: Bearer <token>",
                            headers={"WWW-Authenticate": "Bearer"})
    if not secrets.compare_digest(credentials.credentials.encode(), token.encode()):
        raise HTTPException(403, "invalid API token")


def plan_not_found(exc: store.PlanNotFound) -> HTTPException:
    return HTTPException(404, str(exc))


def get_plan_row(plan_id: str, db: Session = Depends(get_db)):
    try:
        return store.get_plan(db, plan_id)
    except store.PlanNotFound as exc:
        raise plan_not_found(exc) from None


def get_finished_plan_geojson_text(plan_id: str, db: Session = Depends(get_db)) -> str:
    try:
        return store.finished_geojson(db, plan_id)
    except store.PlanNotFound as exc:
        raise plan_not_found(exc) from None
    except store.PlanNotFinished as exc:
        raise HTTPException(409, str(exc)) from None


def get_finished_plan_geojson(plan_id: str, db: Session = Depends(get_db)) -> dict:
    """The plan GeoJSON (dict) of a succeeded plan: 404 for an unknown id, 409 while it has no result."""
    return json.loads(get_finished_plan_geojson_text(plan_id, db))
