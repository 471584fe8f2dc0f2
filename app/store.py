"""Plans, uploads and workers as the API sees them (no HTTP here; routes stay thin)."""
from __future__ import annotations

import re
import uuid
from datetime import timedelta

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from pde_search.requests.planning import JobSpec

from .models import (
    CANCELLED,
    FAILED,
    FINISHED,
    QUEUED,
    RUNNING,
    STARTING,
    SUCCEEDED,
    AttemptRow,
    PlanRow,
    UploadRow,
    WorkerRow,
    utcnow,
)

plans = PlanRow.__table__


class PlanNotFound(LookupError):
    def __init__(self, plan_id: str):
        super().__init__(f"no plan with id {plan_id!r}")
        self.plan_id = plan_id


class PlanFinished(Exception):
    def __init__(self, plan_id: str, status: str):
        super().__init__(f"plan {plan_id} already {status}; nothing to cancel")
        self.plan_id, self.status = plan_id, status


class PlanNotFinished(Exception):
    def __init__(self, plan_id: str, status: str):
        what = "has no result yet" if status not in FINISHED else "has no result"
        super().__init__(f"plan {plan_id} is {status} and {what}; its GeoJSON exists once it has succeeded")
        self.plan_id, self.status = plan_id, status


def new_plan_id() -> str:
    return uuid.uuid4().hex


_PLAN_ID = re.compile(r"[0-9a-f]{32}")


def _check_id(plan_id: str) -> None:
    """Only ids of the form :func:`new_plan_id` makes can exist: anything else is not looked up at all
    (no NUL bytes or megabyte strings sent to the database)."""
    if not _PLAN_ID.fullmatch(plan_id):
        raise PlanNotFound(plan_id if len(plan_id) <= 64 else plan_id[:64] + "...")


def create_plan(db: Session, spec: JobSpec, *, max_attempts: int, commit: bool = True) -> PlanRow:
    """Queue a plan; ``commit=False`` leaves the transaction open (a sortie is written with its plan)."""
    now = utcnow()
    row = PlanRow(
        id=new_plan_id(), kind=spec.kind, name=spec.name, status=QUEUED, created_at=now, updated_at=now,
        request=spec.request, problem=spec.problem.to_dict(), frame=spec.frame.to_dict(), spec=spec.context(),
        algorithm=spec.algorithm, population=spec.population, iterations=spec.iterations, seed=spec.seed,
        attempts=0, failures=0, max_attempts=max_attempts, cancel_requested=False,
    )
    db.add(row)
    if commit:
        db.commit()
    else:
        db.flush()
    return row


def get_plan(db: Session, plan_id: str) -> PlanRow:
    _check_id(plan_id)
    row = db.get(PlanRow, plan_id)
    if row is None:
        raise PlanNotFound(plan_id)
    return row


def list_plans(db: Session, *, status: str | None, limit: int, offset: int) -> tuple[list[PlanRow], int]:
    q = select(PlanRow)
    n = select(func.count()).select_from(PlanRow)
    if status:
        q, n = q.where(PlanRow.status == status), n.where(PlanRow.status == status)
    rows = db.scalars(q.order_by(PlanRow.created_at.desc(), PlanRow.id.desc()).limit(limit).offset(offset)).all()
    return list(rows), int(db.scalar(n))


def cancel_plan(db: Session, plan_id: str) -> PlanRow:
    """A queued plan is cancelled at once; a running one is flagged and its worker stops it.

    Raises :class:`PlanFinished` for a plan that already succeeded or failed.
    """
    before = get_plan(db, plan_id).status
    if before in (SUCCEEDED, FAILED):
        raise PlanFinished(plan_id, before)
    now = utcnow()
    done = db.execute(
        update(plans).where(plans.c.id == plan_id, plans.c.status == QUEUED)
        .values(status=CANCELLED, finished_at=now, updated_at=now, error="cancelled before it ran")
    ).rowcount
    if not done:
        db.execute(update(plans).where(plans.c.id == plan_id, plans.c.status == RUNNING)
                   .values(cancel_requested=True, updated_at=now))
    db.commit()
    db.expire_all()
    return get_plan(db, plan_id)


def finished_geojson(db: Session, plan_id: str) -> str:
    """The stored GeoJSON text of a succeeded plan."""
    _check_id(plan_id)
    row = db.execute(select(PlanRow.status, PlanRow.result_geojson).where(PlanRow.id == plan_id)).first()
    if row is None:
        raise PlanNotFound(plan_id)
    if row.status != SUCCEEDED or row.result_geojson is None:
        raise PlanNotFinished(plan_id, row.status)
    return row.result_geojson


def record_upload(db: Session, plan_id: str, *, vehicle: str, autopilot: str, items: int, result: str,
                  detail: str | None) -> UploadRow:
    """Record a mission upload of ``plan_id`` (listed by GET /plans/{id} under ``uploads``)."""
    get_plan(db, plan_id)
    row = UploadRow(plan_id=plan_id, created_at=utcnow(), vehicle=vehicle, autopilot=autopilot, items=int(items),
                    result=result, detail=detail)
    db.add(row)
    db.commit()
    return row


def uploads_of(db: Session, plan_id: str) -> list[UploadRow]:
    return list(db.scalars(select(UploadRow).where(UploadRow.plan_id == plan_id).order_by(UploadRow.id)))


def attempts_of(db: Session, plan_id: str) -> list[AttemptRow]:
    return list(db.scalars(select(AttemptRow).where(AttemptRow.plan_id == plan_id).order_by(AttemptRow.attempt)))


def live_workers(db: Session, timeout_s: float) -> list[WorkerRow]:
    since = utcnow() - timedelta(seconds=timeout_s)
    return list(db.scalars(select(WorkerRow).where(WorkerRow.heartbeat_at >= since).order_by(WorkerRow.id)))


def warming_up_note(workers, now) -> str:
    """What /healthz and a queued plan say while every live worker is ``starting`` (``workers``: them;
    which they are, /healthz's ``workers`` says, with their ids where reads are not protected)."""
    first = min(workers, key=lambda w: w.started_at)
    who = "1 worker is" if len(workers) == 1 else f"{len(workers)} workers are"
    return (f"planner warming up: no worker is ready yet; {who} starting, since {first.started_at.isoformat()} "
            f"({(now - first.started_at).total_seconds():.0f} s): loading the planner's compiled kernels, or "
            "compiling them on a fresh install (`pde-search warm-up` does that ahead: about a minute); plans are "
            "accepted and queued until a worker is ready")


def waiting_for(db: Session, timeout_s: float) -> tuple[str, str] | None:
    """Why a queued plan is not claimed, when no live worker is ready: ("worker_warming_up" | "no_worker", note)."""
    workers = live_workers(db, timeout_s)
    if any(w.state != STARTING for w in workers):
        return None
    if workers:
        return "worker_warming_up", warming_up_note(workers, utcnow()) + "; this plan starts then"
    return "no_worker", (f"no worker heartbeat in the last {timeout_s:g} s: this plan starts once a worker runs "
                         "(`python -m worker`, or `pde-search serve`)")


def queue_counts(db: Session) -> dict[str, int]:
    rows = db.execute(select(PlanRow.status, func.count()).group_by(PlanRow.status)).all()
    return {status: int(n) for status, n in rows}


# ------------------------------------------------------------------- views
def links(plan_id: str, root: str = "") -> dict:
    base = f"{root}/plans/{plan_id}"
    return {"self": base, "geojson": f"{base}.geojson", "cancel": f"{base}/cancel"}


def _progress(row: PlanRow) -> dict:
    return {"iteration": row.progress_iteration, "iterations": row.iterations,
            "best_detection_probability": row.progress_best, "updated_at": row.progress_at}


def plan_summary(row: PlanRow, root: str = "") -> dict:
    return {
        "id": row.id, "name": row.name, "status": row.status, "created_at": row.created_at,
        "started_at": row.started_at, "finished_at": row.finished_at, "attempts": row.attempts,
        "progress": _progress(row),
        "detection_probability": (row.result_summary or {}).get("detection_probability"),
        "links": links(row.id, root),
    }


def plan_view(db: Session, row: PlanRow, root: str = "") -> dict:
    view = plan_summary(row, root)
    view.update(
        max_attempts=row.max_attempts, cancel_requested=row.cancel_requested, request=row.request,
        problem=row.problem, result=row.result_summary, error=row.error,
        uploads=[{"id": u.id, "created_at": u.created_at, "vehicle": u.vehicle, "autopilot": u.autopilot,
                  "items": u.items, "result": u.result, "detail": u.detail} for u in uploads_of(db, row.id)],
        attempt_log=[{"attempt": a.attempt, "worker": a.worker, "started_at": a.started_at, "ended_at": a.ended_at,
                      "outcome": a.outcome, "error": a.error} for a in attempts_of(db, row.id)],
    )
    return view


# ------------------------------------------------------- one call per request
def plan_view_of(db: Session, plan_id: str, root: str = "", worker_timeout_s: float | None = None) -> dict:
    """GET /plans/{id}: the view of one plan (raises PlanNotFound); a queued one says what it waits for when
    no worker is ready (``worker_timeout_s``: the heartbeat age of a live worker)."""
    view = plan_view(db, get_plan(db, plan_id), root)
    if view["status"] == QUEUED and worker_timeout_s is not None:
        why = waiting_for(db, worker_timeout_s)
        if why is not None:
            view["waiting"], view["note"] = why
    return view


def plan_list_view(db: Session, *, status: str | None, limit: int, offset: int, root: str = "") -> dict:
    """GET /plans: one page of plan summaries, newest first."""
    rows, total = list_plans(db, status=status, limit=limit, offset=offset)
    return {"items": [plan_summary(r, root) for r in rows], "total": total, "limit": limit, "offset": offset}


def cancel_view(db: Session, plan_id: str, root: str = "") -> dict:
    """POST /plans/{id}/cancel: cancel, then the plan's view (raises PlanNotFound, PlanFinished)."""
    return plan_view(db, cancel_plan(db, plan_id), root)
