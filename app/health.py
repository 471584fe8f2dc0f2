"""What /healthz checks, in order (each failure is a named fault; any fault makes it 503):

1. SQLite only: the file is the one the service started with, or was restored to it
   (:mod:`app.dbguard`: ``replaced``, ``no_schema``); the file, its WAL files and its
   directory are writable (``read_only``); its file system has at least
   ``PDE_MIN_FREE_DISK_MB`` free (``disk_full``).
2. A fresh connection (SQLite: not from the pool, so it sees the file as any new
   connection would) finds the schema at the newest migration (``no_schema``).
3. It can write: an UPDATE of the schema version row to itself, rolled back
   (``read_only``, ``disk_full``, ``busy`` when no write lock comes within a few seconds).
4. Workers: at least one heartbeat younger than ``PDE_WORKER_TIMEOUT_S``, otherwise 503
   ``degraded`` (plans are accepted but nobody runs them).

The checks run on an engine of their own (SQLite: no pool; PostgreSQL: two connections),
so a busy API answers /healthz without queueing it behind its requests, and at most once
per ``MAX_AGE_S``: calls within that time (or while a check runs) share its result, which
says how old it is (``checked_s_ago``). Probes hammering /healthz cost the database nothing more.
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
from .models import utcnow
from .settings import Settings

#: SQLite busy timeout of the health check's write probe (s): longer means the database is stuck
PROBE_BUSY_TIMEOUT_S = 2.0
#: a check result younger than this (s) answers /healthz without checking again
MAX_AGE_S = 0.5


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
    body: dict = {
        "status": "unavailable" if faults else ("ok" if workers else "degraded"),
        "database": "ok" if not faults else "; ".join(f"{f['fault']}: {f['detail']}" for f in faults),
        "faults": faults,
        "workers": [{**({"id": w.id, "plan_id": w.plan_id} if show_ids else {}), "state": w.state,
                     "threads": w.threads, "heartbeat_age_s": round((now - w.heartbeat_at).total_seconds(), 3)}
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
    return (200 if body["status"] == "ok" else 503), body


class HealthMonitor:
    """Runs /healthz's checks in the background, at most once per ``max_age_s``.

    /healthz answers from the latest result at once (saying how old it is), and starts a
    new check when that result is older than ``max_age_s``; the very first call, and any
    call once the latest result is older than ``stale_s``, waits for a check. So a burst
    of requests that keeps the database's write lock busy never delays /healthz, and
    probes hammering it cost the database at most one check per ``max_age_s``. A check
    that cannot finish (the database hangs) shows as a result growing old: after
    ``stale_s`` /healthz reports 503 ``busy``.
    """

    def __init__(self, database, *, settings: Settings, path: str | None, guard: SqliteFileGuard | None,
                 max_age_s: float = MAX_AGE_S, stale_s: float = 10.0):
        self.database, self.settings, self.path, self.guard = database, settings, path, guard
        self.max_age_s, self.stale_s = max_age_s, stale_s
        self._last: tuple[float, float, int, dict] | None = None  # (done at, took s, status, body)
        self._inflight: anyio.Event | None = None
        self._started_at = time.monotonic()

    async def refresh(self) -> None:
        """Run one check (or wait for the one in flight)."""
        if self._inflight is not None:
            await self._inflight.wait()
            return
        self._inflight = event = anyio.Event()
        self._started_at = time.monotonic()
        try:
            status, body = await self.database.run(check, settings=self.settings, path=self.path, guard=self.guard)
        except Exception as exc:  # e.g. no slot: keep the last result, say why
            status, body = 503, {"status": "unavailable", "database": f"error: {exc}", "workers": [], "queue": {},
                                 "faults": [{"fault": dbfaults.fault_of(exc) or "busy", "detail": str(exc)}],
                                 "detail": str(exc)}
        finally:
            self._inflight = None
            event.set()
        self._last = (time.monotonic(), time.monotonic() - self._started_at, status, body)

    async def report(self) -> tuple[int, dict]:
        """(status, body) of the latest check; the body is a copy."""
        now = time.monotonic()
        if self._last is None or now - self._last[0] > self.stale_s:
            if self._inflight is None or now - self._started_at < self.stale_s:
                with anyio.move_on_after(self.stale_s):
                    await self.refresh()
        elif now - self._last[0] > self.max_age_s and self._inflight is None:
            self._spawn()
        if self._last is None or time.monotonic() - self._last[0] > self.stale_s:
            detail = f"the health check has not finished for {time.monotonic() - self._started_at:.1f} s " \
                     "(the database does not answer)"
            return 503, {"status": "unavailable", "database": f"busy: {detail}", "workers": [], "queue": {},
                         "faults": [{"fault": "busy", "detail": detail}], "detail": detail}
        done, took, status, body = self._last
        return status, {**body, "checked_s_ago": round(time.monotonic() - done, 3), "check_s": round(took, 3)}

    async def run_forever(self, period_s: float = 1.0) -> None:
        """Keep the result fresh (the app's lifespan runs this): /healthz after a quiet spell answers at once."""
        while True:
            await self.refresh()
            await anyio.sleep(period_s)

    def _spawn(self) -> None:
        """Start a refresh without waiting for it (in the app's event loop)."""
        import asyncio

        task = asyncio.get_running_loop().create_task(self.refresh())
        self._tasks = getattr(self, "_tasks", set())
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)
