"""The FastAPI application: ``create_app(settings)``; ``app.main:app`` for ``uvicorn app.main:app``.

Importing this module has no side effects: ``app`` is built on first access, and the
database schema is migrated when the app starts (lifespan).
"""
from __future__ import annotations

import asyncio
import contextlib
from contextlib import asynccontextmanager
from functools import partial

import anyio.to_thread
from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi_offline import FastAPIOffline
from sqlalchemy.exc import SQLAlchemyError
from starlette.concurrency import run_in_threadpool

from . import errors, headers
from .bodycheck import JsonBodyCheck
from .db import Database, DatabaseBusy, make_engine, migrate, sqlite_path
from .dbguard import DatabaseFault, SqliteFileGuard
from .early_auth import TokenBeforeBody
from .health import PROBE_BUSY_TIMEOUT_S, HealthMonitor
from .loadgate import RequestGate
from .openapi import advertise_security
from .options import AllowedMethods
from .querycheck import QueryStringCheck
from .routes import plans, searches, system, ui
from .settings import ConfigurationError, Settings, get_settings

DESCRIPTION = """Search-and-rescue UAV path planning (Polar-coordinate Differential Evolution).

POST a search request to `/plans`; a worker process plans it; poll `/plans/{id}` and
download `/plans/{id}.geojson`. See docs/service.md.
"""


def _mission_router():
    """The mission export/upload router (app/routes/mission.py), when that module exists."""
    import importlib

    try:
        mission = importlib.import_module(f"{__package__}.routes.mission")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__package__}.routes.mission":
            raise  # the module exists but one of its imports is missing: say so
        return None
    return mission.router


def create_app(settings: Settings | None = None) -> FastAPI:
    """The API for ``settings``; raises :class:`~app.settings.ConfigurationError` for an unsafe configuration."""
    settings = settings or get_settings()
    settings.check_read_protection()
    settings.check_dem()
    url = settings.database_url
    engine = make_engine(url, busy_timeout_s=settings.sqlite_busy_timeout_s, pool_size=settings.db_pool_size)
    path = sqlite_path(url)
    guard = SqliteFileGuard(path, settings.sqlite_busy_timeout_s) if path else None
    database = Database(engine, slots=settings.db_pool_size, wait_s=settings.db_wait_s,
                        before=guard.check if guard else None)
    # /healthz has connections of its own, each fresh: it answers while the API is busy, and sees the
    # database as a new connection would (a read-only spell opens read-only connections)
    health_db = Database(make_engine(url, busy_timeout_s=min(settings.sqlite_busy_timeout_s, PROBE_BUSY_TIMEOUT_S),
                                     pool_size=2, pool_timeout_s=PROBE_BUSY_TIMEOUT_S, fresh_connections=True),
                         slots=2, wait_s=PROBE_BUSY_TIMEOUT_S)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # the default thread pool (run_in_threadpool, sync routes and dependencies): at most api_threads at once
        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.api_threads
        await run_in_threadpool(migrate, engine)
        if guard:
            await run_in_threadpool(guard.start)
        health_checks = asyncio.get_running_loop().create_task(app.state.health.run_forever())
        yield
        health_checks.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await health_checks
        database.dispose()
        health_db.dispose()
        if guard:
            guard.close()

    from importlib import metadata

    try:
        version = metadata.version("pde-search")
    except metadata.PackageNotFoundError:  # pragma: no cover
        version = "unknown"
    # /docs and /redoc with Swagger UI and ReDoc from the installed fastapi-offline package: no CDN
    app: FastAPI = FastAPIOffline(title="pde-search planning service", version=version, description=DESCRIPTION,
                                  lifespan=lifespan)
    app.state.settings = settings
    app.state.engine = engine
    app.state.database, app.state.guard = database, guard
    app.state.health = HealthMonitor(health_db, settings=settings, path=path, guard=guard)
    app.state.sessionmaker = database.sessionmaker

    async def _settings() -> Settings:  # async: resolving it costs no thread
        return settings

    app.dependency_overrides[get_settings] = _settings

    app.add_exception_handler(RequestValidationError, errors.request_validation_handler)
    app.add_exception_handler(errors.RequestInvalid, errors.request_invalid_handler)
    app.add_exception_handler(DatabaseBusy, errors.database_busy_handler)
    app.add_exception_handler(DatabaseFault, errors.database_fault_handler)
    app.add_exception_handler(SQLAlchemyError, errors.database_error_handler)
    app.add_exception_handler(Exception, errors.unhandled_handler)
    app.add_middleware(JsonBodyCheck)
    app.add_middleware(errors.BodySizeLimit, max_bytes=settings.max_body_bytes,
                       larger={errors.LOG_UPLOAD_PATH: settings.max_log_bytes})
    app.add_middleware(TokenBeforeBody, token=settings.token, router_app=app)  # outside the body's buffering
    app.add_middleware(QueryStringCheck)
    app.add_middleware(AllowedMethods, router_app=app)
    # outside the whole stack (Starlette's error middleware included): nosniff, no-store and the pages' CSPs on
    # every response, 500s included; /healthz answered first; then at most api_concurrency requests at once
    build_stack = app.build_middleware_stack

    def build_middleware_stack():
        return headers.SecurityHeaders(
            system.HealthzFirst(RequestGate(build_stack(), settings.api_concurrency)),
            policy=ui.content_security_policy(settings.tile_url),
            docs_policy=partial(ui.docs_content_security_policy, tile_url=settings.tile_url),
            docs_paths=("/docs", app.swagger_ui_oauth2_redirect_url, "/redoc"))

    app.build_middleware_stack = build_middleware_stack
    advertise_security(app, settings)

    app.include_router(system.router)
    app.include_router(ui.router)
    ui.mount_static(app)
    app.include_router(plans.router)
    app.include_router(searches.router)
    mission = _mission_router()
    if mission is not None:
        app.include_router(mission)
        from .routes import fleet  # a fleet plan's vehicles (issue 12); builds on the mission routes

        app.include_router(fleet.router)
    return app


def __getattr__(name: str):
    if name == "app":  # `uvicorn app.main:app`: built from the environment's settings on first access
        try:
            globals()["app"] = create_app()
        except ConfigurationError as exc:
            raise SystemExit(f"pde-search API: {exc}") from None
        return globals()["app"]
    raise AttributeError(name)
