"""Flight logs are parsed in a child process, with a time limit, never in the API's own process.

A log parser is pure Python (pymavlink, pyulog, gpxpy): a hostile file can keep it busy for
seconds to minutes (gpxpy's namespace regex is quadratic in runs of ``xmlns`` without ``=``),
and in a thread of the API it holds the GIL, so every other request, ``/healthz`` included,
waits as long. Here each upload is parsed by :func:`pde_search.requests.search_planning.flown_from_log` in a
process forked from a *forkserver* that has the log readers imported already (a fork costs
milliseconds, not the ~1 s of a fresh interpreter), at most ``PDE_LOG_PARSE_WORKERS`` at a time
(the others wait for a slot, without a thread), and killed after ``PDE_LOG_PARSE_TIMEOUT_S``:
the upload is then a 422 naming ``log`` and nothing is stored.

The child returns a :class:`~pde_search.requests.search_planning.Flown` or the 422 entries of
:class:`~pde_search.requests.request_errors.RequestInvalid`; anything else it raises is reported as the file's
fault too (the parsers' own failures on damaged input are, see :func:`pde_search.flight.logs.read_log`).
"""
from __future__ import annotations

import asyncio
import multiprocessing as mp
import time
from typing import Any

from starlette.concurrency import run_in_threadpool

from pde_search.requests.request_errors import RequestInvalid, error

#: modules the forkserver imports once, so that each parsing child starts with them loaded
PRELOAD = ["pde_search.requests.search_planning", "pde_search.flight.logs"]

_context = None
_slots: dict[int, asyncio.Semaphore] = {}


def _ctx():
    global _context
    if _context is None:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        _context = ctx
    return _context


def _child(conn, data: bytes, filename: str | None, problem: dict, frame: dict, last_seen_utc: float) -> None:
    """In the child: parse, send back ("ok", Flown) or ("invalid", errors)."""
    from pde_search.geo import LocalFrame
    from pde_search.model.problem import Problem
    from pde_search.requests.search_planning import flown_from_log

    try:
        flown = flown_from_log(data, filename, Problem.from_dict(problem), LocalFrame.from_dict(frame), last_seen_utc)
        conn.send(("ok", flown))
    except RequestInvalid as exc:
        conn.send(("invalid", exc.errors))
    except BaseException as exc:  # noqa: BLE001 - the parent turns it into a 422 naming the log
        conn.send(("failed", f"{type(exc).__name__}: {str(exc)[:300]}"))
    finally:
        conn.close()


def _run(data: bytes, filename: str | None, problem: dict, frame: dict, last_seen_utc: float,
         timeout_s: float) -> tuple[str, Any]:
    """Blocking: start the child, wait for its answer at most ``timeout_s``, kill it if it has none."""
    ctx = _ctx()
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, data, filename, problem, frame, last_seen_utc),
                       name="pde-log-parse", daemon=True)
    started = time.monotonic()
    proc.start()
    child.close()
    try:
        if parent.poll(timeout_s):
            try:
                return parent.recv()
            except EOFError:
                pass  # it died without an answer (killed, out of memory)
            proc.join(1.0)
            return "died", f"the parser stopped without an answer (exit code {proc.exitcode})"
        return "timeout", time.monotonic() - started
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(5.0)
        parent.close()


async def parse_log(data: bytes, filename: str | None, *, problem: dict, frame: dict, last_seen_utc: float,
                    timeout_s: float, workers: int):
    """The :class:`~pde_search.requests.search_planning.Flown` of a flight log, parsed in a child process (module doc).

    Raises :class:`RequestInvalid` (422 naming ``log``) for a file the readers refuse, one whose parsing
    takes longer than ``timeout_s``, or one that makes the parser die."""
    loop = asyncio.get_running_loop()
    slots = _slots.get(id(loop))
    if slots is None:
        slots = _slots[id(loop)] = asyncio.Semaphore(workers)
    async with slots:
        kind, value = await run_in_threadpool(_run, data, filename, problem, frame, last_seen_utc, timeout_s)
    if kind == "ok":
        return value
    if kind == "invalid":
        raise RequestInvalid(value)
    if kind == "timeout":
        reason = (f"took longer than {timeout_s:g} s to parse (PDE_LOG_PARSE_TIMEOUT_S) and was stopped: a flight "
                  "log of this size parses in well under that, so it is damaged or built to stall the parser")
    else:
        reason = f"could not be parsed ({value})"
    raise RequestInvalid([error(("body", "log"), reason, "invalid_log")])
