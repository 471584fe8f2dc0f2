"""One error format for every client error, a 413 for large bodies, and no tracebacks out.

Every 422 has FastAPI's own shape, ``{"detail": [{"loc": [...], "msg": ..., "type": ...}]}``,
whether pydantic, the request checks in :mod:`pde_search.requests.planning` or the planner core
(:class:`pde_search.model.camera.InvalidParameter`) found the problem.
"""
from __future__ import annotations

import json
import logging
import math
import re
import uuid
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import SQLAlchemyError

from pde_search.requests.request_errors import REQUEST_TAGS, RequestInvalid, error, strip_tag  # noqa: F401 (re-exported)

from . import dbfaults
from .bodycheck import replaying
from .db import DatabaseBusy
from .dbguard import DatabaseFault

log = logging.getLogger(__name__)

#: how deep an echoed ``input`` is copied into an error entry (deeper parts are elided)
_ECHO_DEPTH = 8


def _text(s: str) -> str:
    """A string that can be sent as UTF-8: lone surrogates are written as their escape."""
    try:
        s.encode("utf-8")
        return s
    except UnicodeEncodeError:
        return s.encode("utf-8", "backslashreplace").decode("utf-8")


def _json_safe(v: Any, depth: int = 0) -> Any:
    """Make an error entry JSON-serialisable (NaN/inf inputs, unencodable text, exception objects in ctx)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else ("NaN" if math.isnan(v) else ("Infinity" if v > 0 else "-Infinity"))
    if isinstance(v, str):
        return _text(v)
    if isinstance(v, (int, bool)) or v is None:
        return v
    if depth >= _ECHO_DEPTH:
        return "..."
    if isinstance(v, dict):
        return {_text(str(k)): _json_safe(x, depth + 1) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x, depth + 1) for x in v]
    return _text(str(v))


def _unprocessable(errors: list[dict]) -> JSONResponse:
    return JSONResponse(status_code=422, content={"detail": _json_safe(errors)})


def _is_json(content_type: str | None) -> bool:
    media = (content_type or "").split(";")[0].strip().lower()
    return media == "application/json" or media.endswith("+json")


async def request_validation_handler(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = []
    for e in exc.errors():
        e = {k: v for k, v in dict(e).items() if k != "url"}
        e["loc"] = strip_tag(e.get("loc", ()))
        if e["loc"] == ["body"] and e.get("type") == "model_attributes_type" and not _is_json(
                request.headers.get("content-type")):
            # the body was not parsed as JSON at all (curl -d without -H 'Content-Type: application/json')
            e["msg"] = (f"the body must be a JSON object sent with Content-Type: application/json "
                        f"(got Content-Type: {request.headers.get('content-type') or 'none'})")
            e["type"] = "content_type"
            e.pop("input", None)
        errors.append(e)
    return _unprocessable(errors)


async def request_invalid_handler(request: Request, exc: RequestInvalid) -> JSONResponse:
    return _unprocessable(exc.errors)


async def unhandled_handler(request: Request, exc: Exception) -> JSONResponse:
    """Any unexpected error: log it with an id, tell the client only the id.

    ``Connection: close``: the server drops the connection after an unhandled error, and says so.
    """
    error_id = uuid.uuid4().hex[:12]
    log.error("unhandled error %s on %s %s", error_id, request.method, request.url.path, exc_info=exc)
    return JSONResponse(status_code=500, content={"detail": "internal server error", "error_id": error_id},
                        headers={"Connection": "close"})


def _unavailable(detail: str, fault: str, retry_after_s: int) -> JSONResponse:
    return JSONResponse(status_code=503, content={"detail": detail, "fault": fault},
                        headers={"Retry-After": str(retry_after_s)})


async def database_busy_handler(request: Request, exc: DatabaseBusy) -> JSONResponse:
    return _unavailable(str(exc), "busy", 1)


async def database_fault_handler(request: Request, exc: DatabaseFault) -> JSONResponse:
    log.error("database fault on %s %s: %s", request.method, request.url.path, exc.message)
    return _unavailable(f"database unavailable: {exc.message}", exc.kind, 5)


async def database_error_handler(request: Request, exc: SQLAlchemyError) -> JSONResponse:
    """A database fault (read-only, disk full, locked, gone...) is a 503 naming it; anything else a 500."""
    fault = dbfaults.fault_of(exc)
    if fault is None:
        return await unhandled_handler(request, exc)
    log.error("database fault on %s %s: %s", request.method, request.url.path, dbfaults.describe(exc))
    return _unavailable(f"database unavailable: {dbfaults.describe(exc)}", fault, 5)


#: the flight log upload route, whose bodies may be larger (``larger`` of :class:`BodySizeLimit`)
LOG_UPLOAD_PATH = re.compile(r"/searches/[^/]+/sorties/[^/]+/log$")


class BodySizeLimit:
    """Pure ASGI middleware: 413 for bodies over ``max_bytes`` (``larger``: path pattern -> a larger limit).

    Checks the Content-Length header first, then counts the streamed bytes (chunked
    uploads, lying headers) while buffering the body, which it replays to the app.
    """

    def __init__(self, app, max_bytes: int, larger: dict | None = None):
        self.app = app
        self.max_bytes = int(max_bytes)
        self.larger = dict(larger or {})

    def _limit(self, scope) -> tuple[int, str]:
        path = scope.get("path", "")
        for pattern, limit in self.larger.items():
            if pattern.search(path):  # (behind a proxy prefix too)
                return int(limit), "PDE_MAX_LOG_BYTES"
        return self.max_bytes, "PDE_MAX_BODY_BYTES"

    async def _reject(self, send, size_hint: str, limit: tuple[int, str] | None = None) -> None:
        limit = limit or (self.max_bytes, "PDE_MAX_BODY_BYTES")
        body = json.dumps({"detail": f"request body too large: {size_hint} exceeds the limit of "
                                     f"{limit[0]} bytes ({limit[1]})"}).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        limit = self._limit(scope)
        if length is not None:
            try:
                n = int(length)
            except ValueError:
                n = -1
            if n > limit[0]:
                await self._reject(send, f"Content-Length {n}", limit)
                return
        elif b"transfer-encoding" not in headers:
            await self.app(scope, receive, send)  # no body
            return
        chunks, total = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunk = message.get("body", b"")
            total += len(chunk)
            if total > limit[0]:
                await self._reject(send, f"more than {limit[0]} bytes received", limit)
                return
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        await self.app(scope, replaying(body, receive), send)
