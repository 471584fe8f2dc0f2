"""The plans table's ``kind`` column (migration 0004, issue 19): set where a plan is created (POST
/plans, a fleet, a sortie of a search), backfilled from the spec for the rows already there, and
what the worker dispatches on (:mod:`pde_search.jobs`), never the spec."""
from __future__ import annotations

import json

import pytest
import sqlalchemy as sa

from app import queue, store
from app.db import _alembic_config, make_engine, make_sessionmaker, migrate, sqlite_path
from app.models import PlanRow
from app.settings import Settings
from pde_search import jobs
from pde_search.requests import planning
from pde_search.requests.schemas import OptimizerSpec, PresetPlanRequest

from .conftest import TestClient, create_app, settings_for
from .test_fleet_api import fleet_request
from .test_searches import SMALL, new_search, new_sortie

SPECS = {  # spec as stored before migration 0004 -> the kind it is backfilled with
    "old": (None, "plan"),
    "vehicle": ({"vehicle": {"autopilot": "px4", "params": {}}}, "plan"),
    "options": ({"vehicle": {"autopilot": "ardupilot", "params": {}}, "optimizer_options": {"coarse_cell_m": 4}},
                "plan"),
    "sortie": ({"vehicle": {"autopilot": "ardupilot", "params": {}}, "fixed": {"t_s": []},
                "search": {"sortie": 1, "earlier": []}}, "sortie"),
    "fleet": ({"vehicle": {"autopilot": "ardupilot", "params": {}}, "fleet": {"spec": {}, "rounds": 1}}, "fleet"),
    "fleet_none": ({"fleet": None, "vehicle": None}, "plan"),
}


def _kinds(engine) -> dict[str, str]:
    with engine.connect() as conn:
        return {r.name: r.kind for r in conn.execute(sa.text("SELECT name, kind FROM plans"))}


def test_the_migration_backfills_the_kind_of_old_rows(db_url):
    path = sqlite_path(db_url)
    if path:
        open(path, "a").close()  # only migrate creates a file; here the schema of 0003 comes first
    engine = make_engine(db_url)
    try:
        from alembic import command

        with engine.begin() as conn:
            command.upgrade(_alembic_config(conn), "0003_searches")
        now = store.utcnow()
        ts, js = sa.DateTime(timezone=True), sa.JSON
        old = sa.table("plans", *(sa.column(c) for c in ("id", "name", "status", "algorithm", "population",
                                                         "iterations", "seed", "attempts", "failures",
                                                         "max_attempts")),
                       *(sa.column(c, ts) for c in ("created_at", "updated_at")),
                       *(sa.column(c, js) for c in ("request", "problem", "frame", "spec")),
                       sa.column("cancel_requested", sa.Boolean))
        attempts = sa.table("plan_attempts", *(sa.column(c) for c in ("plan_id", "attempt", "worker", "outcome")),
                            sa.column("started_at", ts))
        with engine.begin() as conn:
            for i, (name, (spec, _kind)) in enumerate(SPECS.items()):
                plan_id = f"{i:032x}"
                conn.execute(sa.insert(old).values(
                    id=plan_id, name=name, status="succeeded", created_at=now, updated_at=now, request={},
                    problem={}, frame={}, algorithm="pde", population=4, iterations=0, seed=0, attempts=1,
                    failures=0, max_attempts=3, cancel_requested=False, spec=spec))
                conn.execute(sa.insert(attempts).values(plan_id=plan_id, attempt=1, worker="w", started_at=now,
                                                        outcome="succeeded"))
        migrate(engine)
        assert _kinds(engine) == {name: kind for name, (_spec, kind) in SPECS.items()}
        with engine.connect() as conn:  # the rows' other data and their attempts are all still there
            assert conn.execute(sa.text("SELECT count(*) FROM plan_attempts")).scalar() == len(SPECS)
            spec = conn.execute(sa.text("SELECT spec FROM plans WHERE name = 'sortie'")).scalar()
            assert (json.loads(spec) if isinstance(spec, str) else spec) == SPECS["sortie"][0]
        migrate(engine)  # idempotent
        assert len(_kinds(engine)) == len(SPECS)
    finally:
        engine.dispose()


def test_every_create_path_sets_the_kind(sqlite_url):
    with TestClient(create_app(settings_for(sqlite_url))) as client:
        r = client.post("/plans", json={"scenario": "experiment", "optimizer": SMALL})
        assert r.status_code == 202, r.text
        plain = r.json()["id"]
        r = client.post("/plans", json=fleet_request())
        assert r.status_code == 202, r.text
        fleet = r.json()["id"]
        r = new_sortie(client, new_search(client))
        assert r.status_code == 202, r.text
        sortie = r.json()["plan_id"]
    engine = make_engine(sqlite_url)
    try:
        with make_sessionmaker(engine)() as db:
            assert {pid: db.get(PlanRow, pid).kind for pid in (plain, fleet, sortie)} == \
                {plain: "plan", fleet: "fleet", sortie: "sortie"}
    finally:
        engine.dispose()


@pytest.fixture
def echo_kind():
    """A fourth kind, registered like the others: what the worker runs is the column's kind."""
    seen = []

    @jobs.register("echo", warm_up=(), summarise=lambda doc: {"detection_probability": doc["j"]})
    def echo(job: jobs.Job, ctx: jobs.Context) -> dict:
        seen.append(job)
        return {"type": "FeatureCollection", "features": [], "j": 0.25, "kind": job.kind,
                "looks": job.problem.looks}

    yield seen
    jobs.unregister("echo")


def _worker_and_plan(url: str, kind: str):
    from worker.runner import Worker

    engine = make_engine(url)
    migrate(engine)
    engine.dispose()
    spec = planning.build_job(PresetPlanRequest(scenario="experiment",
                                                optimizer=OptimizerSpec(population=8, iterations=1, seed=1)),
                              Settings())
    w = Worker(Settings(database_url=url, planner_threads=1))
    with w.Session() as db:
        plan_id = store.create_plan(db, spec, max_attempts=3).id
        db.execute(sa.update(PlanRow).where(PlanRow.id == plan_id).values(kind=kind))
        db.commit()
    return w, plan_id


def test_the_worker_dispatches_by_the_kind_column(sqlite_url, echo_kind):
    w, plan_id = _worker_and_plan(sqlite_url, "echo")  # a plain plan's spec, the kind "echo"
    try:
        job = queue.claim(w.Session, w.id, 60)
        assert job is not None and job.kind == "echo"
        assert w.run_job(job) == "succeeded"
        with w.Session() as db:
            row = db.get(PlanRow, plan_id)
            assert json.loads(row.result_geojson)["kind"] == "echo" and row.result_summary == \
                {"detection_probability": 0.25}
    finally:
        w.engine.dispose()
    (got,) = echo_kind
    assert got.kind == "echo" and got.algorithm == job.algorithm and got.iterations == 1 and "vehicle" in got.spec


def test_an_unknown_kind_fails_without_a_retry(sqlite_url):
    w, plan_id = _worker_and_plan(sqlite_url, "teleport")
    try:
        assert w.run_job(queue.claim(w.Session, w.id, 60)) == "failed"
        with w.Session() as db:
            row = db.get(PlanRow, plan_id)
            assert row.attempts == 1 and "not retried" in row.error and "no job kind 'teleport'" in row.error
    finally:
        w.engine.dispose()
