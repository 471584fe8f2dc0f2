"""The 422 entries of a request that parsed but cannot be planned, without the web stack.

:class:`RequestInvalid` and :func:`error` are what :mod:`pde_search.requests.planning` raises; the CLI
(``pde-search plan --request``) uses them too, so this module imports nothing of the web
stack: no FastAPI, no SQLAlchemy (~0.5 s of start-up a plan on the command line
does not need). :mod:`app.errors` turns them into responses.
"""
from __future__ import annotations

from typing import Any

from .tags import CUSTOM_TAG, PRESET_TAG, SEARCH_CUSTOM_TAG, SEARCH_PRESET_TAG

#: the union tags FastAPI puts into error locations (plan and search requests), stripped from them
REQUEST_TAGS = (PRESET_TAG, CUSTOM_TAG, SEARCH_PRESET_TAG, SEARCH_CUSTOM_TAG)


class RequestInvalid(Exception):
    """A request that parsed but cannot be planned; ``errors`` are FastAPI-style entries."""

    def __init__(self, errors: list[dict]):
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))
        self.errors = errors


def error(loc: tuple | list, msg: str, type_: str = "value_error", input_: Any = None) -> dict:
    """One FastAPI-style error entry: ``{"type", "loc", "msg"[, "input"]}``."""
    e = {"type": type_, "loc": list(loc), "msg": msg}
    if input_ is not None:
        e["input"] = input_
    return e


def strip_tag(loc) -> list:
    """An error location without the request union's tag (``body.<tag>.field`` -> ``body.field``)."""
    loc = list(loc)
    if len(loc) >= 2 and loc[0] == "body" and loc[1] in REQUEST_TAGS:
        del loc[1]
    return loc
