"""Query strings get the string rules of JSON bodies (:mod:`app.bodycheck`) before any route sees them.

Pure ASGI middleware: a query parameter (name or value, after percent-decoding) that is not
UTF-8, or holds a lone surrogate or the NUL character, which no database text column takes
(PostgreSQL refuses it with an error, SQLite stores it as is), is a 422 of the usual shape,
``{"detail": [{"type": "string_unicode", "loc": ["query", NAME], "msg": ...}]}``.
"""
from __future__ import annotations

import json
from urllib.parse import unquote_to_bytes

from .bodycheck import _bad_string


def problem(query_string: bytes) -> dict | None:
    """The 422 entry for the first query parameter that is not text, or None."""
    for pair in query_string.split(b"&"):
        if not pair:
            continue
        raw_name, _, raw_value = pair.partition(b"=")
        reason: str | None = None
        texts: list[str] = []
        for raw in (raw_name, raw_value):
            try:
                texts.append(unquote_to_bytes(raw.replace(b"+", b" ")).decode("utf-8"))
            except UnicodeDecodeError as exc:
                reason = f"is not valid UTF-8 after percent-decoding (byte at offset {exc.start})"
                break
        name = texts[0] if texts else raw_name.decode("latin-1")
        if reason is None:
            for what, s in zip(("name", "value"), texts):
                bad = _bad_string(s)
                if bad:
                    reason = f"{what} {bad}"
                    break
        if reason is not None:
            loc_name = name.replace("\x00", "\\u0000").encode("utf-8", "backslashreplace").decode()
            return {"type": "string_unicode", "loc": ["query", loc_name], "msg": f"query parameter {reason}"}
    return None


class QueryStringCheck:
    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http" and scope.get("query_string"):
            entry = problem(scope["query_string"])
            if entry is not None:
                payload = json.dumps({"detail": [entry]}).encode()
                await send({"type": "http.response.start", "status": 422,
                            "headers": [(b"content-type", b"application/json"),
                                        (b"content-length", str(len(payload)).encode())]})
                await send({"type": "http.response.body", "body": payload})
                return
        await self.app(scope, receive, send)
