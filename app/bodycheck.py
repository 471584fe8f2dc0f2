"""JSON bodies that cannot be text get the documented 422 before any route sees them.

Pure ASGI middleware (inside :class:`app.errors.BodySizeLimit`, so the body it buffers is
already bounded). A JSON body is refused, with the shape of every other 422
(``{"detail": [{"type", "loc", "msg"}]}``), when it

- is not valid UTF-8 (RFC 8259 section 8.1): ``loc`` ``["body"]``, type ``json_invalid``;
- nests arrays/objects deeper than ``max_depth`` (no request of this API nests more than
  4 levels): type ``json_too_deep``;
- holds a string, key or value, that is not Unicode text: a lone surrogate escape
  (``"\\ud800"``, which no UTF-8 response could echo) or a NUL character (which no
  database text column takes): ``loc`` the path of the string, type ``string_unicode``.

Syntax errors are left to FastAPI, which reports them as 422 ``json_invalid`` too.
"""
from __future__ import annotations

import json
import re

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)
_BRACKET = re.compile(r"[\[\]{}]")


def _is_json(headers: dict) -> bool:
    media = headers.get(b"content-type", b"").split(b";")[0].strip().lower()
    return media == b"application/json" or media.endswith(b"+json")


def _too_deep(text: str, max_depth: int) -> bool:
    depth = 0
    for ch in _BRACKET.findall(_STRING.sub('""', text)):
        if ch in "[{":
            depth += 1
            if depth > max_depth:
                return True
        else:
            depth -= 1
    return False


def _bad_string(s: str) -> str | None:
    if "\x00" in s:
        return f"must not contain the NUL character (U+0000, at index {s.index(chr(0))})"
    try:
        s.encode("utf-8")
    except UnicodeEncodeError as exc:
        return f"is not valid Unicode text: lone surrogate \\u{ord(s[exc.start]):04x} at index {exc.start}"
    return None


def _find_bad_string(doc) -> tuple[list, str] | None:
    """(path, reason) of the first string in ``doc`` that is not text, or None. Iterative: no recursion limit."""
    stack: list[tuple[list, object]] = [([], doc)]
    while stack:
        path, v = stack.pop()
        if isinstance(v, str):
            reason = _bad_string(v)
            if reason:
                return path, f"string {reason}"
        elif isinstance(v, dict):
            for k, x in v.items():
                reason = _bad_string(k)
                if reason:
                    return path, f"key {reason}"
                stack.append((path + [k], x))
        elif isinstance(v, list):
            stack.extend((path + [i], x) for i, x in enumerate(v))
    return None


def problem(body: bytes, max_depth: int) -> dict | None:
    """The 422 error entry for a JSON body that cannot be accepted, or None."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as exc:
        return {"type": "json_invalid", "loc": ["body"],
                "msg": f"the body is not valid UTF-8 (byte 0x{body[exc.start]:02x} at offset {exc.start})"}
    if _too_deep(text, max_depth):
        return {"type": "json_too_deep", "loc": ["body"],
                "msg": f"JSON nested deeper than {max_depth} arrays/objects; no request of this API needs that"}
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError):
        return None  # FastAPI parses it again and reports where
    bad = _find_bad_string(doc)
    if bad:
        path, reason = bad
        return {"type": "string_unicode", "loc": ["body"] + [p if isinstance(p, int) else
                                                             p.encode("utf-8", "backslashreplace").decode()
                                                             for p in path], "msg": reason}
    return None



def replaying(body: bytes, receive):
    """An ASGI ``receive`` that hands the app ``body`` (already read whole) once, then defers to ``receive``
    (for the disconnect message)."""
    replayed = False

    async def replay():
        nonlocal replayed
        if not replayed:
            replayed = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay

class JsonBodyCheck:
    def __init__(self, app, max_depth: int = 32):
        self.app = app
        self.max_depth = int(max_depth)

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] not in ("POST", "PUT", "PATCH") or not _is_json(
                dict(scope.get("headers") or [])):
            await self.app(scope, receive, send)
            return
        chunks = []
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        entry = problem(body, self.max_depth) if body else None
        if entry is not None:
            payload = json.dumps({"detail": [entry]}).encode()
            await send({"type": "http.response.start", "status": 422,
                        "headers": [(b"content-type", b"application/json"),
                                    (b"content-length", str(len(payload)).encode())]})
            await send({"type": "http.response.body", "body": payload})
            return
        await self.app(scope, replaying(body, receive), send)
