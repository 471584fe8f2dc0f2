"""What /healthz checks, in order (each failure is a named fault; any fault makes it 503):

1. SQLite only: the file is the one the service started with, or was restored to it
   (:mod:`app.dbguard`: ``replaced``, ``no_schema``); the file, its WAL files and its
   directory are writable (``read_only``); its file system has at least
   ``PDE_MIN_FREE_DISK_MB`` free (``disk_full``).
2. A fresh connection (SQLite: not from the pool, so it sees the file as any new
   connection would) finds the schema at the newest migration (``no_schema``).
3. It can write: an UPDATE of the schema version row to itself, rolled back
   (``read_only``, ``disk_full``, ``busy`` when no write lock comes within a few seconds).
4. Workers: at least one heartbeat younger than ``PDE_WORKER_TIMEOUT_S`` of a worker that is
   ready (not ``starting``: loading or compiling the planner), otherwise 503: ``starting`` while
   a live worker warms up (plans are accepted and queued until it is ready), ``degraded`` with
   no live worker at all (plans are accepted but nobody runs them).

The checks run on an engine of their own, a fresh connection each time,
so a busy API answers /healthz without queueing it behind its requests; one check runs at
a time, and callers share it (:class:`HealthMonitor`).
"""
from __future__ import annotations

import os
import time

import anyio
from sqlalchemy import text
from sqlalchemy.orm import Session

from . import dbfaults, store
from .db import head_revision, sqlite_writable
from .dbguard import DatabaseFault, SqliteFileGuard
from .models import STARTING, utcnow
from .settings import Settings

#: SQLite busy timeout of the health check's write probe (s): longer means the database is stuck
PROBE_BUSY_TIMEOUT_S = 2.0


def _file_faults(path: str, settings: Settings) -> list[dict]:
    faults = []
    if not sqlite_writable(path):
        faults.append({"fault": "read_only", "detail": f"database file {path} (or its WAL files or directory) is not "
                                                       "writable: every write fails"})
    st = os.statvfs(os.path.dirname(path) or ".")
    free_mb = st.f_bavail * st.f_frsize / 2**20
    if free_mb < settings.min_free_disk_mb:
        faults.append({"fault": "disk_full", "detail": f"{free_mb:.1f} MiB free on the file system of {path}, less "
                                                       f"than PDE_MIN_FREE_DISK_MB={settings.min_free_disk_mb:g}"})
    return faults


def _schema_and_write(db: Session) -> None:
    version = db.execute(text("SELECT version_num FROM alembic_version")).scalar()
    head = head_revision()
    if version != head:
        raise DatabaseFault("no_schema", f"the database schema is at {version!r}, not at {head!r}: restart the "
                                         "service to migrate it")
    db.execute(text("UPDATE alembic_version SET version_num = version_num"))
    db.rollback()


def check(db: Session, *, settings: Settings, path: str | None, guard: SqliteFileGuard | None,
          show_ids: bool = True) -> tuple[int, dict]:
    """(HTTP status, body) of /healthz. Runs in a worker thread with a fresh session."""
    faults: list[dict] = []
    try:
        if guard is not None:
            guard.check()
        if path:
            faults += _file_faults(path, settings)
        _schema_and_write(db)
        workers = store.live_workers(db, settings.worker_timeout_s)
        counts = store.queue_counts(db)
    except DatabaseFault as exc:
        faults.append({"fault": exc.kind, "detail": exc.message})
        workers, counts = [], None
    except Exception as exc:  # the database is the thing being checked: report, don't raise
        kind = dbfaults.fault_of(exc) or "error"
        faults.append({"fault": kind, "detail": dbfaults.describe(exc)})
        workers, counts = [], None
    seen: set[str] = set()
    faults = [f for f in faults if not (f["fault"] in seen or seen.add(f["fault"]))]  # each fault once
    now = utcnow()
    ready = [w for w in workers if w.state != STARTING]
    body: dict = {
        "status": "unavailable" if faults else ("ok" if ready else STARTING if workers else "degraded"),
        "database": "ok" if not faults else "; ".join(f"{f['fault']}: {f['detail']}" for f in faults),
        "faults": faults,
        "workers": [{**({"id": w.id, "plan_id": w.plan_id} if show_ids else {}), "state": w.state,
                     "threads": w.threads, "heartbeat_age_s": round((now - w.heartbeat_at).total_seconds(), 3),
                     "started_at": w.started_at.isoformat()}
                    for w in workers],
        "queue": {s: counts.get(s, 0) for s in ("queued", "running", "succeeded", "failed", "cancelled")}
        if counts is not None else {},
    }
    if guard is not None and guard.note:
        body["note"] = guard.note
    if faults:
        body["detail"] = f"database fault: {body['database']}"
    elif not workers:
        body["detail"] = f"no worker heartbeat in the last {settings.worker_timeout_s:g} s: start `python -m worker`"
    elif not ready:
        body["detail"] = store.warming_up_note(workers, now)
    return (200 if body["status"] == "ok" else 503), body


class HealthMonitor:
    """Runs /healthz's checks, one at a time, and answers from the freshest result it can get quickly.

    A call starts a check (or joins the one in flight) and waits up to ``wait_s`` for it:
    on a quiet server that is a fresh result every time. When the check takes longer (the
    write probe queues behind a burst of writes, threads fight for the interpreter), the
    call answers from the previous result, which says how old it is (``checked_s_ago``),
    and the check finishes in the background. The app also runs a check every second
    (:meth:`run_forever`), so that result is never old unless the database hangs: once it
    is older than ``stale_s``, /healthz reports 503 ``busy``.
    """

    def __init__(self, database, *, settings: Settings, path: str | None, guard: SqliteFileGuard | None,
                 wait_s: float = 0.25, stale_s: float = 10.0):
        self.database, self.settings, self.path, self.guard = database, settings, path, guard
        self.wait_s, self.stale_s = wait_s, stale_s
        self._last: tuple[float, float, int, dict] | None = None  # (done at, took s, status, body)
        self._inflight: anyio.Event | None = None
        self._started_at = time.monotonic()
        self._tasks: set = set()

    async def _check(self, event: anyio.Event) -> None:
        try:
            status, body = await self.database.run(check, settings=self.settings, path=self.path, guard=self.guard)
        except Exception as exc:  # e.g. no slot: a result that says why
            status, body = 503, {"status": "unavailable", "database": f"error: {exc}", "workers": [], "queue": {},
                                 "faults": [{"fault": dbfaults.fault_of(exc) or "busy", "detail": str(exc)}],
                                 "detail": str(exc)}
        finally:
            self._inflight = None
            event.set()
        self._last = (time.monotonic(), time.monotonic() - self._started_at, status, body)

    def _start(self) -> anyio.Event:
        """The event of the check in flight, starting one if none is."""
        if self._inflight is None:
            import asyncio

            self._inflight = event = anyio.Event()
            self._started_at = time.monotonic()
            task = asyncio.get_running_loop().create_task(self._check(event))
            self._tasks.add(task)
            task.add_done_callback(self._tasks.discard)
        return self._inflight

    async def refresh(self) -> None:
        """Run one check (or wait for the one in flight) to its end."""
        await self._start().wait()

    async def run_forever(self, period_s: float = 1.0) -> None:
        """Keep a recent result ready (the app's lifespan runs this)."""
        while True:
            await self.refresh()
            await anyio.sleep(period_s)

    async def report(self) -> tuple[int, dict]:
        """(status, body) of the freshest result available within ``wait_s``; the body is a copy."""
        event = self._start()
        with anyio.move_on_after(self.wait_s if self._last is not None else self.stale_s):
            await event.wait()
        if self._last is None or time.monotonic() - self._last[0] > self.stale_s:
            detail = f"the health check has not finished for {time.monotonic() - self._started_at:.1f} s " \
                     "(the database does not answer)"
            return 503, {"status": "unavailable", "database": f"busy: {detail}", "workers": [], "queue": {},
                         "faults": [{"fault": "busy", "detail": detail}], "detail": detail}
        done, took, status, body = self._last
        return status, {**body, "checked_s_ago": round(time.monotonic() - done, 3), "check_s": round(took, 3)}
