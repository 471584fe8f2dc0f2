"""The FastAPI application: ``create_app(settings)``; ``app.main:app`` for ``uvicorn app.main:app``.

Importing this module has no side effects: ``app`` is built on first access, and the
database schema is migrated when the app starts (lifespan).
"""
from __future__ import annotations

from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi_offline import FastAPIOffline
from starlette.concurrency import run_in_threadpool

from . import errors
from .db import make_engine, make_sessionmaker, migrate
from .routes import plans, system, ui
from .settings import Settings, get_settings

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
    settings = settings or get_settings()
    engine = make_engine(settings.database_url, busy_timeout_s=settings.sqlite_busy_timeout_s)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        await run_in_threadpool(migrate, engine)
        yield
        engine.dispose()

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
    app.state.sessionmaker = make_sessionmaker(engine)
    app.dependency_overrides[get_settings] = lambda: settings

    app.add_exception_handler(RequestValidationError, errors.request_validation_handler)
    app.add_exception_handler(errors.RequestInvalid, errors.request_invalid_handler)
    app.add_exception_handler(Exception, errors.unhandled_handler)
    app.add_middleware(errors.BodySizeLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(ui.ContentSecurityPolicy, policy=ui.content_security_policy(settings.tile_url))

    app.include_router(system.router)
    app.include_router(ui.router)
    ui.mount_static(app)
    app.include_router(plans.router)
    mission = _mission_router()
    if mission is not None:
        app.include_router(mission)
    return app


def __getattr__(name: str):
    if name == "app":  # `uvicorn app.main:app`: built from the environment's settings on first access
        globals()["app"] = create_app()
        return globals()["app"]
    raise AttributeError(name)
