"""Searches, sorties and flown looks as the API sees them (no HTTP here; routes stay thin).

Flown looks are append-only: :func:`record_flown` inserts, nothing updates or deletes them; a
sortie's flown record is written once (a second one is a conflict)."""
from __future__ import annotations

import re
import uuid

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from pde_search.flight.logs.clock import iso_utc
from pde_search.model.looks import Looks
from pde_search.requests.search_planning import Flown, SearchSpec, SortieJobSpec

from . import store
from .models import CANCELLED, FAILED, PlanRow, utcnow
from .search_tables import FlownRow, SearchRow, SortieRow

_ID = re.compile(r"[0-9a-f]{32}")


class SearchNotFound(LookupError):
    def __init__(self, search_id: str):
        super().__init__(f"no search with id {search_id[:64]!r}")


class SortieNotFound(LookupError):
    def __init__(self, search_id: str, number: int):
        super().__init__(f"search {search_id} has no sortie {number}")


class Conflict(Exception):
    """The request does not fit the search's state (409)."""


def create_search(db: Session, spec: SearchSpec) -> SearchRow:
    row = SearchRow(id=uuid.uuid4().hex, name=spec.name, created_at=utcnow(), request=spec.request,
                    problem=spec.problem.to_dict(), frame=spec.frame.to_dict(), last_seen_utc=spec.last_seen_utc)
    db.add(row)
    db.commit()
    return row


def get_search(db: Session, search_id: str) -> SearchRow:
    row = db.get(SearchRow, search_id) if _ID.fullmatch(search_id) else None
    if row is None:
        raise SearchNotFound(search_id)
    return row


def sorties_of(db: Session, search_id: str) -> list[SortieRow]:
    return list(db.scalars(select(SortieRow).where(SortieRow.search_id == search_id).order_by(SortieRow.number)))


def flown_of(db: Session, search_id: str) -> dict[int, FlownRow]:
    """sortie id -> its flown record."""
    rows = db.scalars(select(FlownRow).where(FlownRow.search_id == search_id).order_by(FlownRow.id))
    return {r.sortie_id: r for r in rows}


def sortie_context(db: Session, search_id: str) -> dict:
    """What planning the next sortie needs: the search, the next number, the earlier sorties' flown looks in
    order (409 when one has no record of what it flew; a sortie whose plan failed or was cancelled and that
    has none was not flown: it adds no looks and does not block)."""
    search = get_search(db, search_id)
    every = sorties_of(db, search_id)  # one read: the next number and the blocking check see the same sorties
    flown = flown_of(db, search_id)
    status = dict(db.execute(select(PlanRow.id, PlanRow.status).where(PlanRow.id.in_([s.plan_id for s in every])))
                  .all())
    sorties = [s for s in every if s.id in flown or status.get(s.plan_id) not in (FAILED, CANCELLED)]
    missing = [s.number for s in sorties if s.id not in flown]
    if missing:
        raise Conflict(f"sortie {missing[0]} of search {search_id} has no record of what it flew: POST "
                       f"/searches/{search_id}/sorties/{missing[0]}/flown (as planned) or /log (its flight log) first")
    earlier = [{"sortie": s.number, "looks": flown[s.id].n_looks, "source": flown[s.id].source,
                "track": flown[s.id].track} for s in sorties]
    looks = Looks.concat([Looks.from_dict(flown[s.id].looks) for s in sorties])
    return {"search": {"id": search.id, "request": search.request}, "number": (every[-1].number if every else 0) + 1,
            "earlier": earlier, "fixed": looks}


def create_sortie(db: Session, search_id: str, number: int, spec: SortieJobSpec, request: dict, takeoff_utc: float,
                  *, max_attempts: int) -> SortieRow:
    """The sortie's plan (queued) and the sortie, in one transaction (409 if another sortie took the number: the
    unique (search, number) constraint decides a burst; ``number`` comes from the same read of the sorties as the
    check that every earlier one has its flight recorded, :func:`sortie_context`)."""
    plan = store.create_plan(db, spec, max_attempts=max_attempts, commit=False)
    row = SortieRow(search_id=search_id, number=number, created_at=utcnow(), plan_id=plan.id, request=request,
                    takeoff_utc=takeoff_utc, fixed_looks=len(spec.fixed))
    db.add(row)
    try:
        db.commit()
    except IntegrityError:
        db.rollback()
        raise Conflict(f"sortie {number} of search {search_id} was planned by another request meanwhile; "
                       "plan the next one after it") from None
    return row


def get_sortie(db: Session, search_id: str, number: int) -> SortieRow:
    get_search(db, search_id)
    row = db.scalar(select(SortieRow).where(SortieRow.search_id == search_id, SortieRow.number == number))
    if row is None:
        raise SortieNotFound(search_id, number)
    return row


def flight_context(db: Session, search_id: str, number: int) -> dict:
    """What recording sortie ``number``'s flight needs: its plan (problem, frame, status, GeoJSON), the search's
    last-seen time, and every other recorded flight's looks (409 if this sortie's flight is already recorded)."""
    search = get_search(db, search_id)
    sortie = get_sortie(db, search_id, number)
    flown = flown_of(db, search_id)
    if sortie.id in flown:
        raise Conflict(f"sortie {number} of search {search_id} already has its flight recorded "
                       f"({flown[sortie.id].source}, sha256 {flown[sortie.id].sha256}); flown looks are append-only")
    plan = db.get(PlanRow, sortie.plan_id)
    # every other recorded flight, in sortie order: a cancelled sortie that flew after all may be recorded after
    # a later one, and the standing stored with it counts both (the search's standing is the newest record's)
    earlier = Looks.concat([Looks.from_dict(flown[s.id].looks) for s in sorties_of(db, search_id)
                            if s.id != sortie.id and s.id in flown])
    return {"search_problem": search.problem, "last_seen_utc": search.last_seen_utc, "sortie_id": sortie.id,
            "plan_status": plan.status, "plan_geojson": plan.result_geojson, "problem": plan.problem,
            "frame": plan.frame, "earlier": earlier}


def record_flown(db: Session, search_id: str, sortie_id: int, flown: Flown, standing: dict) -> FlownRow:
    row = FlownRow(search_id=search_id, sortie_id=sortie_id, created_at=utcnow(), source=flown.source,
                   filename=flown.filename, sha256=flown.sha256, n_looks=len(flown.looks), looks=flown.looks.to_dict(),
                   track=flown.track, report=flown.report, standing=standing)
    db.add(row)
    try:
        db.commit()
    except IntegrityError:
        db.rollback()
        raise Conflict("this sortie's flight was recorded by another request meanwhile; flown looks are "
                       "append-only") from None
    return row


# ------------------------------------------------------------------- views
def links(search_id: str, root: str = "") -> dict:
    base = f"{root}/searches/{search_id}"
    return {"self": base, "sorties": f"{base}/sorties"}


def flown_view(row: FlownRow) -> dict:
    return {"id": row.id, "created_at": row.created_at, "source": row.source, "filename": row.filename,
            "sha256": row.sha256, "looks": row.n_looks, "report": row.report, "standing": row.standing}


def sortie_view(row: SortieRow, plan: PlanRow, flown: FlownRow | None, root: str = "") -> dict:
    base = f"{root}/searches/{row.search_id}/sorties/{row.number}"
    return {"number": row.number, "name": plan.name, "created_at": row.created_at, "plan_id": row.plan_id,
            "status": plan.status, "takeoff": iso_utc(row.takeoff_utc), "fixed_looks": row.fixed_looks,
            "request": row.request, "result": (plan.result_summary or {}).get("search"),
            "flown": flown_view(flown) if flown is not None else None,
            "links": {"plan": f"{root}/plans/{row.plan_id}", "geojson": f"{root}/plans/{row.plan_id}.geojson",
                      "flown": f"{base}/flown", "log": f"{base}/log"}}


def search_view(db: Session, search_id: str, root: str = "") -> dict:
    """GET /searches/{id}: the incident, its sorties (with their plans' status and results, what they flew) and
    the search's standing after every flight recorded so far."""
    row = get_search(db, search_id)
    sorties, flown = sorties_of(db, search_id), flown_of(db, search_id)
    plans = {p.id: p for p in db.scalars(select(PlanRow).where(PlanRow.id.in_([s.plan_id for s in sorties])))}
    recorded = sorted((flown[s.id] for s in sorties if s.id in flown), key=lambda r: r.id)
    # the newest record's standing counts every flight recorded before it, whichever sortie it is
    now = recorded[-1].standing if recorded else {"cumulative_detection_probability": 0.0, "p_undetected": 1.0,
                                                  "p_undetected_in_area": None, "at_s": 0.0, "flown_looks": 0}
    if now["p_undetected_in_area"] is None:
        now = {**now, "p_undetected_in_area": 1.0}  # nothing flown: the prior lies in the area at t = 0
    return {"id": row.id, "name": row.name, "created_at": row.created_at, "last_seen": iso_utc(row.last_seen_utc),
            "request": row.request, "problem": row.problem,
            "sorties": [sortie_view(s, plans[s.plan_id], flown.get(s.id), root) for s in sorties],
            "standing": now, "links": links(row.id, root)}
