"""The OpenAPI document says which operations need the token, as this server is configured.

FastAPI lists bearer security on every operation that has the token dependency, set or
not. Here: no token set -> no security scheme at all; a token -> the writes (POST) and,
when reads are protected (PDE_PROTECT_READS), the reads too, each with its 401/403.
"""
from __future__ import annotations

from fastapi import FastAPI

from .settings import Settings

_SCHEME = "HTTPBearer"
_METHODS = ("get", "put", "post", "delete", "patch", "head", "options")


def advertise_security(app: FastAPI, settings: Settings) -> None:
    build = app.openapi

    def openapi() -> dict:
        if app.openapi_schema:
            return app.openapi_schema
        schema = build()
        schemes = schema.get("components", {}).get("securitySchemes", {})
        for item in schema.get("paths", {}).values():
            for method, op in item.items():
                if method not in _METHODS or "security" not in op:
                    continue
                protected = bool(settings.token) and (method != "get" or settings.reads_protected)
                if protected:
                    op.setdefault("responses", {}).setdefault("401", {"description": "no token: send "
                                                                                     "Authorization: Bearer <token>"})
                    op["responses"].setdefault("403", {"description": "wrong token"})
                else:
                    del op["security"]
                    for code in ("401", "403"):  # nobody is ever refused a token here
                        op.get("responses", {}).pop(code, None)
        if not settings.token:
            schemes.pop(_SCHEME, None)
            if "components" in schema and not schemes:
                schema["components"].pop("securitySchemes", None)
        return schema

    app.openapi = openapi
