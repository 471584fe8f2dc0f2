"""Headers every response gets, in one pure ASGI layer around the whole app (app.main).

- ``X-Content-Type-Options: nosniff`` on every response: a browser takes the declared type
  (a GeoJSON or a mission file is never run as a script or rendered as a page).
- ``Cache-Control: no-store`` on every response but the static assets (``/static/``,
  ``/vendor/``, ``/static-offline-docs/``) unless the route set its own: plans, their GeoJSON
  and mission files, searches and sorties hold a missing person's position and must stay out
  of browser and proxy caches; the error answers too (they can echo a request).
- ``Content-Security-Policy`` on every HTML page (:func:`app.routes.ui.content_security_policy`):
  the map page's policy allows scripts from this server only (``script-src 'self'``: the page
  has no inline script). Swagger UI at ``/docs`` (and its OAuth2 redirect page) starts from an
  inline script, so those pages and ``/redoc`` get their own policy
  (:func:`app.routes.ui.docs_content_security_policy`): the same, plus the SHA-256 of each inline
  script of that very response (fastapi-offline writes them; nothing from the request goes
  in), never ``'unsafe-inline'``.

The layer is outside Starlette's ServerErrorMiddleware (app.main wraps the built stack), so a 500
carries the headers too.
"""
from __future__ import annotations

import base64
import hashlib
import re

_STATIC_PREFIXES = ("/static/", "/vendor/", "/static-offline-docs/")
_INLINE_SCRIPT = re.compile(rb"<script(?![^>]*\bsrc\s*=)[^>]*>(.*?)</script>", re.S | re.I)


def inline_script_hashes(html: bytes) -> list[str]:
    """CSP sources (``'sha256-...'``) of the inline scripts of an HTML page, in page order."""
    return [f"'sha256-{base64.b64encode(hashlib.sha256(m.group(1)).digest()).decode()}'"
            for m in _INLINE_SCRIPT.finditer(html)]


class SecurityHeaders:
    """Pure ASGI middleware: the module doc's headers. policy: the map page's CSP; docs_policy(hashes):
    the CSP of a docs page given the hash sources of its inline scripts; docs_paths: those pages."""

    def __init__(self, app, *, policy: str, docs_policy, docs_paths):
        self.app, self.policy, self.docs_policy = app, policy.encode(), docs_policy
        self.docs_paths = frozenset(docs_paths)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        root = scope.get("root_path", "")
        if root and path.startswith(root):
            path = path[len(root):] or "/"
        static = path.startswith(_STATIC_PREFIXES)
        docs = path in self.docs_paths
        held: list = []  # a docs page's start message, held until its body is known

        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                headers = [(k, v) for k, v in message.get("headers") or []]
                names = {k.lower() for k, _ in headers}
                if b"x-content-type-options" not in names:
                    headers.append((b"x-content-type-options", b"nosniff"))
                if not static and b"cache-control" not in names:
                    headers.append((b"cache-control", b"no-store"))
                html = any(k.lower() == b"content-type" and v.startswith(b"text/html") for k, v in headers)
                message = {**message, "headers": headers}
                if html and docs:
                    held.append(message)
                    held.append(b"")
                    return
                if html:
                    headers.append((b"content-security-policy", self.policy))
                await send(message)
            elif message["type"] == "http.response.body" and held:
                held[1] += message.get("body", b"")
                if message.get("more_body", False):
                    return
                start, body = held
                held.clear()
                policy = self.docs_policy(inline_script_hashes(body)).encode()
                await send({**start, "headers": start["headers"] + [(b"content-security-policy", policy)]})
                await send({"type": "http.response.body", "body": body, "more_body": False})
            else:
                await send(message)

        await self.app(scope, receive, send_with_headers)

