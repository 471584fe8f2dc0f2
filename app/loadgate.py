"""Admission under a burst: at most ``PDE_API_CONCURRENCY`` requests are worked on at once.

Every step of every request runs on the one event loop, and every piece of Python work of the
API (the loop's and its threads') takes turns on one interpreter lock. Under a burst of 350
requests, each step of a request, a /healthz probe's included, waited behind the steps of
all the others: the loop ran 350 requests' routing, validation and encoding in turn. With
:class:`RequestGate` a request beyond the limit waits for a slot as a coroutine before any of
its work starts (no thread, no connection, no step in the loop's queue), so the loop's queue
holds at most that many requests' steps and /healthz (answered before the gate, by
:class:`app.routes.system.HealthzFirst`) waits behind those only. Every request is still
answered: the throughput is the interpreter's either way; the order is first come, first served.

Requests that wait long on something outside the interpreter (a MAVLink upload, a flight log
parsed in a child process) do not take a slot: they would hold it for tens of seconds.
"""
from __future__ import annotations

import asyncio
import re
import weakref

#: requests that mostly wait for a vehicle or a child process, not for the interpreter
_UNGATED = re.compile(r"^/plans/[^/]+/(upload|fleet/upload|vehicles/\d+/upload)$|^/searches/[^/]+/sorties/\d+/log$")


class RequestGate:
    """Pure ASGI middleware: at most ``limit`` HTTP requests inside ``app`` at once (module doc)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, int(limit)
        self._slots: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # per event loop (TestClient's own)

    def _semaphore(self) -> asyncio.Semaphore:
        loop = asyncio.get_running_loop()
        sem = self._slots.get(loop)
        if sem is None:
            sem = self._slots[loop] = asyncio.Semaphore(self.limit)
        return sem

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or _UNGATED.match(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        async with self._semaphore():
            await self.app(scope, receive, send)
