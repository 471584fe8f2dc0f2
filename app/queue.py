"""The job queue in the plans table, as the workers use it.

States: queued -> running -> succeeded | failed | cancelled, and running -> queued
when a run fails with attempts left, loses its lease (worker killed) or is handed
back (worker stopping). Every transition out of ``running`` is one conditional UPDATE
that only matches while the worker still owns the lease, so a worker that lost its
lease can never overwrite the outcome of the run that replaced it.

Claiming is one statement, ``UPDATE plans SET status='running' ... WHERE id = (SELECT
id ... WHERE status='queued' ORDER BY created_at LIMIT 1 [FOR UPDATE SKIP LOCKED])``:
on SQLite the UPDATE takes the database's write lock before it evaluates the
subquery, so two workers cannot pick the same row; on PostgreSQL the subquery locks
the row and concurrent claimers skip it.
"""
from __future__ import annotations

import logging
import os
import socket
import uuid
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import cast

from sqlalchemy import Table, delete, insert, select, update
from sqlalchemy.orm import Session, aliased, sessionmaker

from .models import CANCELLED, FAILED, QUEUED, RUNNING, SUCCEEDED, AttemptRow, PlanRow, WorkerRow, utcnow

log = logging.getLogger(__name__)

plans = cast(Table, PlanRow.__table__)
attempts_t = cast(Table, AttemptRow.__table__)
workers_t = cast(Table, WorkerRow.__table__)


def new_worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"


@dataclass(frozen=True)
class ClaimedJob:
    id: str
    #: the job's kind (:mod:`pde_search.jobs`: plan, sortie, fleet), which decides how the worker plans it
    kind: str
    attempt: int
    failures: int
    max_attempts: int
    problem: dict
    frame: dict
    spec: dict | None
    algorithm: str
    population: int
    iterations: int
    seed: int


def _lease(now: datetime, lease_s: float) -> datetime:
    return now + timedelta(seconds=lease_s)


def claim(Session: sessionmaker[Session], worker_id: str, lease_s: float) -> ClaimedJob | None:
    """Atomically take the oldest queued plan, or return None when the queue is empty."""
    now = utcnow()
    other = aliased(PlanRow)
    oldest = (select(other.id).where(other.status == QUEUED).order_by(other.created_at, other.id).limit(1)
              .with_for_update(skip_locked=True).scalar_subquery())
    stmt = (update(plans).where(plans.c.id == oldest, plans.c.status == QUEUED)
            .values(status=RUNNING, attempts=plans.c.attempts + 1, lease_owner=worker_id,
                    lease_expires_at=_lease(now, lease_s), started_at=now, updated_at=now, finished_at=None,
                    progress_iteration=None, progress_best=None, progress_at=None)
            .returning(plans.c.id, plans.c.kind, plans.c.attempts, plans.c.failures, plans.c.max_attempts,
                       plans.c.problem, plans.c.frame, plans.c.spec, plans.c.algorithm, plans.c.population,
                       plans.c.iterations, plans.c.seed))
    with Session() as db:
        row = db.execute(stmt).first()
        if row is None:
            db.rollback()
            return None
        # the write lock is ours now: time the start from here, since `now` was taken before waiting for it (on a
        # busy SQLite file, long enough for a plan created meanwhile to look started before it was created)
        now = utcnow()
        db.execute(update(plans).where(plans.c.id == row.id)
                   .values(started_at=now, updated_at=now, lease_expires_at=_lease(now, lease_s)))
        db.execute(insert(attempts_t).values(plan_id=row.id, attempt=row.attempts, worker=worker_id, started_at=now,
                                             outcome="running"))
        db.commit()
    return ClaimedJob(row.id, row.kind, row.attempts, row.failures, row.max_attempts, row.problem, row.frame, row.spec,
                      row.algorithm, row.population, row.iterations, row.seed)


def _owned(plan_id: str, worker_id: str):
    return (plans.c.id == plan_id, plans.c.status == RUNNING, plans.c.lease_owner == worker_id)


def _end_attempt(db: Session, job: ClaimedJob, outcome: str, now: datetime, error: str | None = None) -> None:
    db.execute(update(attempts_t).where(attempts_t.c.plan_id == job.id, attempts_t.c.attempt == job.attempt,
                                        attempts_t.c.outcome == "running")
               .values(outcome=outcome, ended_at=now, error=error))


def renew(Session, job: ClaimedJob, worker_id: str, lease_s: float) -> bool:
    """Extend the lease; False when this worker no longer owns the plan."""
    now = utcnow()
    with Session() as db:
        n = db.execute(update(plans).where(*_owned(job.id, worker_id))
                       .values(lease_expires_at=_lease(now, lease_s))).rowcount
        db.commit()
    return n == 1


def write_progress(Session, job: ClaimedJob, worker_id: str, iteration: int, best: float,
                   lease_s: float) -> tuple[bool, bool]:
    """Store progress (and renew the lease). Returns (still owned, cancel requested)."""
    now = utcnow()
    with Session() as db:
        row = db.execute(update(plans).where(*_owned(job.id, worker_id))
                         .values(progress_iteration=iteration, progress_best=best, progress_at=now,
                                 lease_expires_at=_lease(now, lease_s))
                         .returning(plans.c.cancel_requested)).first()
        db.commit()
    return (row is not None, bool(row and row.cancel_requested))


def poll(Session, job: ClaimedJob, worker_id: str) -> tuple[bool, bool]:
    """(still owned, cancel requested), one primary-key read."""
    with Session() as db:
        row = db.execute(select(plans.c.status, plans.c.lease_owner, plans.c.cancel_requested)
                         .where(plans.c.id == job.id)).first()
    if row is None:
        return False, False
    return (row.status == RUNNING and row.lease_owner == worker_id, bool(row.cancel_requested))


def succeed(Session, job: ClaimedJob, worker_id: str, geojson_text: str, summary: dict) -> bool:
    now = utcnow()
    with Session() as db:
        n = db.execute(update(plans).where(*_owned(job.id, worker_id))
                       .values(status=SUCCEEDED, result_geojson=geojson_text, result_summary=summary,
                               finished_at=now, updated_at=now, lease_owner=None, lease_expires_at=None,
                               progress_iteration=job.iterations, progress_best=summary["detection_probability"],
                               progress_at=now, error=None)).rowcount
        if n:
            _end_attempt(db, job, SUCCEEDED, now)
        db.commit()
    return n == 1


def cancelled(Session, job: ClaimedJob, worker_id: str, detail: str) -> bool:
    now = utcnow()
    with Session() as db:
        n = db.execute(update(plans).where(*_owned(job.id, worker_id))
                       .values(status=CANCELLED, finished_at=now, updated_at=now, lease_owner=None,
                               lease_expires_at=None, error=detail)).rowcount
        if n:
            _end_attempt(db, job, CANCELLED, now, detail)
        db.commit()
    return n == 1


def fail(Session, job: ClaimedJob, worker_id: str, reason: str, *, retry: bool) -> str | None:
    """Record a failed run: re-queue it while failures < max_attempts (and ``retry``), else fail the plan.

    Returns the plan's new status, or None when the worker no longer owned it.
    """
    now = utcnow()
    failures = job.failures + 1
    final = not retry or failures >= job.max_attempts
    if final:
        msg = (f"failed after {failures} failed attempt(s): {reason}" if retry
               else f"failed (not retried: the same input would fail again): {reason}")
        values = dict(status=FAILED, finished_at=now, error=msg)
    else:
        msg = f"attempt {job.attempt} failed ({failures} of {job.max_attempts} allowed failures): {reason}; re-queued"
        values = dict(status=QUEUED, error=msg)
    with Session() as db:
        n = db.execute(update(plans).where(*_owned(job.id, worker_id))
                       .values(failures=failures, updated_at=now, lease_owner=None, lease_expires_at=None,
                               **values)).rowcount
        if n:
            _end_attempt(db, job, FAILED, now, reason)
        db.commit()
    return str(values["status"]) if n else None


def hand_back(Session, job: ClaimedJob, worker_id: str) -> str | None:
    """The worker is stopping: put the plan back in the queue (or cancel it, if that was asked)."""
    now = utcnow()
    with Session() as db:
        status = None
        if db.execute(update(plans).where(*_owned(job.id, worker_id), plans.c.cancel_requested.is_(True))
                      .values(status=CANCELLED, finished_at=now, updated_at=now, lease_owner=None,
                              lease_expires_at=None, error="cancelled while running")).rowcount:
            status = CANCELLED
        elif db.execute(update(plans).where(*_owned(job.id, worker_id))
                        .values(status=QUEUED, updated_at=now, lease_owner=None, lease_expires_at=None)).rowcount:
            status = QUEUED
        if status:
            _end_attempt(db, job, "handed_back" if status == QUEUED else CANCELLED, now,
                         "worker stopped (SIGTERM); plan handed back to the queue" if status == QUEUED else None)
        db.commit()
    return status


def reap_expired(Session) -> list[tuple[str, str]]:
    """Re-queue (or fail, after max_attempts failures) running plans whose lease has expired."""
    now = utcnow()
    out = []
    with Session() as db:
        rows = db.execute(select(plans.c.id, plans.c.attempts, plans.c.failures, plans.c.max_attempts,
                                 plans.c.lease_owner, plans.c.cancel_requested)
                          .where(plans.c.status == RUNNING, plans.c.lease_expires_at < now)).all()
        db.rollback()
        for r in rows:
            failures = r.failures + 1
            reason = (f"worker {r.lease_owner} stopped renewing its lease during attempt {r.attempts} "
                      "(killed or hung)")
            if r.cancel_requested:
                values = dict(status=CANCELLED, finished_at=now, error="cancelled while running; " + reason)
            elif failures >= r.max_attempts:
                values = dict(status=FAILED, finished_at=now,
                              error=f"failed after {failures} failed attempt(s): {reason}")
            else:
                values = dict(status=QUEUED, error=f"{reason}; re-queued ({failures} of {r.max_attempts} "
                                                   "allowed failures)")
            n = db.execute(update(plans).where(plans.c.id == r.id, plans.c.status == RUNNING,
                                               plans.c.lease_owner == r.lease_owner, plans.c.lease_expires_at < now)
                           .values(failures=failures, updated_at=now, lease_owner=None, lease_expires_at=None,
                                   **values)).rowcount
            if n:
                db.execute(update(attempts_t).where(attempts_t.c.plan_id == r.id, attempts_t.c.attempt == r.attempts,
                                                    attempts_t.c.outcome == "running")
                           .values(outcome="lost", ended_at=now, error=reason))
                out.append((r.id, str(values["status"])))
            db.commit()
    for plan_id, status in out:
        log.warning("plan %s: lease expired -> %s", plan_id, status)
    return out


# ------------------------------------------------------------------ workers
def heartbeat(Session, worker_id: str, *, threads: int, state: str, plan_id: str | None,
              started_at: datetime) -> None:
    now = utcnow()
    with Session() as db:
        n = db.execute(update(workers_t).where(workers_t.c.id == worker_id)
                       .values(heartbeat_at=now, state=state, plan_id=plan_id, threads=threads)).rowcount
        if not n:
            db.execute(insert(workers_t).values(id=worker_id, hostname=socket.gethostname(), pid=os.getpid(),
                                                threads=threads, started_at=started_at, heartbeat_at=now, state=state,
                                                plan_id=plan_id))
        db.commit()


def unregister(Session, worker_id: str) -> None:
    with Session() as db:
        db.execute(delete(workers_t).where(workers_t.c.id == worker_id))
        db.commit()


def prune_workers(Session, older_than_s: float) -> int:
    """Forget workers whose last heartbeat is older than ``older_than_s`` (killed without unregistering)."""
    with Session() as db:
        n = db.execute(delete(workers_t).where(workers_t.c.heartbeat_at < utcnow() - timedelta(seconds=older_than_s))
                       ).rowcount
        db.commit()
    return n
