"""The API token is checked before a request's body is read.

Pure ASGI middleware, outside :class:`app.errors.BodySizeLimit` (which buffers bodies up to
``PDE_MAX_LOG_BYTES``, 64 MiB): a write (POST, PUT, PATCH, DELETE) to a route that serves it,
on a server with ``PDE_API_TOKEN``, without ``Authorization: Bearer <token>`` is answered 401
(403 with a wrong token) at once, with the body unread and the connection closed, exactly as
:func:`app.deps.require_token` would answer it after reading. Four unauthenticated 60 MiB
uploads no longer cost the API 60 MiB each.
"""
from __future__ import annotations

import json
import secrets

from .options import allowed_methods

WRITES = ("POST", "PUT", "PATCH", "DELETE")


class TokenBeforeBody:
    def __init__(self, app, token: str, router_app):
        self.app = app
        self.token = token
        self.router_app = router_app  # whose routes decide whether the method is served at the path

    def _refusal(self, headers: dict) -> tuple[int, str] | None:
        scheme, _, credentials = headers.get(b"authorization", b"").decode("latin-1").partition(" ")
        if scheme.lower() != "bearer" or not credentials.strip():
            return 401, "this server needs an API token: send Authorization: Bearer <token>"
        if not secrets.compare_digest(credentials.strip().encode("latin-1"), self.token.encode()):
            return 403, "invalid API token"
        return None

    async def __call__(self, scope, receive, send):
        if self.token and scope["type"] == "http" and scope["method"] in WRITES:
            refusal = self._refusal(dict(scope.get("headers") or []))
            if refusal is not None and scope["method"] in allowed_methods(self.router_app, scope):
                status, detail = refusal
                payload = json.dumps({"detail": detail}).encode()
                headers = [(b"content-type", b"application/json"), (b"content-length", str(len(payload)).encode()),
                           (b"connection", b"close")]
                if status == 401:
                    headers.append((b"www-authenticate", b"Bearer"))
                await send({"type": "http.response.start", "status": status, "headers": headers})
                await send({"type": "http.response.body", "body": payload})
                return
        await self.app(scope, receive, send)
