"""``OPTIONS <path>`` answers 204 with ``Allow``: every method some route serves at that path.

Starlette answers OPTIONS (and 405s) from the first route whose path matches, so
``OPTIONS /plans`` said only ``POST``. This pure ASGI middleware asks every route.
CORS preflights (``Access-Control-Request-Method``) are passed on untouched.
"""
from __future__ import annotations

from starlette.routing import Match


def _routes(app) -> list:
    """Every route of ``app``, those of included routers too."""
    try:
        from fastapi.routing import iter_route_contexts  # FastAPI >= 0.16x includes routers lazily
    except ImportError:  # pragma: no cover - older FastAPI: app.routes is already flat
        return list(app.routes)
    return list(iter_route_contexts(app.routes))


def allowed_methods(app, scope) -> set[str]:
    """Methods of every route of ``app`` whose path matches ``scope['path']`` (HEAD with GET)."""
    methods: set[str] = set()
    probe = {**scope, "type": "http", "method": "\x00"}  # matches no route's methods: FULL never, PARTIAL on path
    for route in _routes(app):
        route_methods = getattr(route, "methods", None)
        if not route_methods:
            continue  # mounts, websockets
        match, _ = route.matches(probe)
        if match is not Match.NONE:
            methods |= set(route_methods)
    return methods


class AllowedMethods:
    def __init__(self, app, router_app):
        self.app = app
        self.router_app = router_app  # the FastAPI app whose routes are asked

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            headers = dict(scope.get("headers") or [])
            if scope["method"] == "OPTIONS" and b"access-control-request-method" not in headers:
                methods = allowed_methods(self.router_app, scope)
                if methods:
                    allow = ", ".join(sorted(methods | {"OPTIONS"})).encode()
                    await send({"type": "http.response.start", "status": 204,
                                "headers": [(b"allow", allow), (b"content-length", b"0")]})
                    await send({"type": "http.response.body", "body": b""})
                    return

            async def send_405_with_every_method(message):
                if message["type"] == "http.response.start" and message["status"] == 405:
                    allow = ", ".join(sorted(allowed_methods(self.router_app, scope) | {"OPTIONS"})).encode()
                    message = {**message, "headers": [(k, v) for k, v in message.get("headers", [])
                                                      if k.lower() != b"allow"] + [(b"allow", allow)]}
                await send(message)

            await self.app(scope, receive, send_405_with_every_method)
            return
        await self.app(scope, receive, send)
