"""The job queue on SQLite and PostgreSQL: atomic claims, leases, attempts, hand-back."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import pytest
from sqlalchemy import func, select

from app import queue, store
from app.db import make_engine, make_sessionmaker, migrate
from app.models import AttemptRow, PlanRow
from app.settings import Settings
from pde_search.requests import planning
from pde_search.requests.schemas import OptimizerSpec, PresetPlanRequest

from .conftest import clean_env


@pytest.fixture
def Session(db_url):
    engine = make_engine(db_url)
    migrate(engine)
    yield make_sessionmaker(engine)
    engine.dispose()


def add_plans(Session, n: int, max_attempts: int = 3) -> list[str]:
    spec = planning.build_job(PresetPlanRequest(scenario="experiment",
                                                optimizer=OptimizerSpec(population=8, iterations=1, seed=1)),
                              Settings())
    with Session() as db:
        return [store.create_plan(db, spec, max_attempts=max_attempts).id for _ in range(n)]


def plan(Session, plan_id) -> PlanRow:
    with Session() as db:
        return db.get(PlanRow, plan_id)


def attempt_log(Session, plan_id) -> list[tuple]:
    with Session() as db:
        return [(a.attempt, a.worker, a.outcome) for a in store.attempts_of(db, plan_id)]


def test_claim_is_atomic_across_processes(Session, db_url, tmp_path):
    ids = add_plans(Session, 120)
    start_at = time.time() + 2.5  # all four processes start claiming at the same moment
    outs = [tmp_path / f"claims{i}.json" for i in range(4)]
    import subprocess

    procs = [subprocess.Popen([sys.executable, str(Path(__file__).with_name("claim_race.py")), db_url,
                               str(start_at), str(o)], env=clean_env()) for o in outs]
    for p in procs:
        assert p.wait(60) == 0
    results = [json.loads(o.read_text()) for o in outs]
    claimed = [pid for r in results for pid, _ in r["claimed"]]
    assert len(claimed) == len(set(claimed)), "a plan was claimed twice"
    assert sorted(claimed) == sorted(ids)
    assert all(attempt == 1 for r in results for _, attempt in r["claimed"])
    assert sum(1 for r in results if r["claimed"]) >= 2, "the claimers did not overlap"
    with Session() as db:
        assert db.scalar(select(func.count()).select_from(AttemptRow)) == 120
        assert set(db.scalars(select(PlanRow.status))) == {"running"}
        owners = {r["worker"]: {pid for pid, _ in r["claimed"]} for r in results}
        for row in db.scalars(select(PlanRow)):
            assert row.id in owners[row.lease_owner] and row.attempts == 1


def test_oldest_plan_first_and_empty_queue(Session):
    ids = add_plans(Session, 3)
    got = [queue.claim(Session, "w", 60).id for _ in range(3)]
    assert got == ids
    assert queue.claim(Session, "w", 60) is None


def test_expired_lease_is_requeued_and_failed_after_max_attempts(Session):
    (pid,) = add_plans(Session, 1)
    for n in (1, 2, 3):
        # a 1 s lease leaves a loaded CI machine ample time between the claim and the first reap
        job = queue.claim(Session, f"w{n}", lease_s=1.0)
        assert job.id == pid and job.attempt == n
        assert queue.reap_expired(Session) == []  # lease still valid
        time.sleep(1.3)
        status = "failed" if n == 3 else "queued"
        assert queue.reap_expired(Session) == [(pid, status)]
        # the worker that lost its lease cannot renew it or overwrite the outcome
        assert not queue.renew(Session, job, f"w{n}", 60)
        assert not queue.succeed(Session, job, f"w{n}", "{}", {"detection_probability": 0.5})
        row = plan(Session, pid)
        assert row.status == status and row.failures == n and row.lease_owner is None
    assert "failed after 3 failed attempt(s)" in row.error and "killed or hung" in row.error
    assert row.finished_at is not None
    assert attempt_log(Session, pid) == [(1, "w1", "lost"), (2, "w2", "lost"), (3, "w3", "lost")]
    assert queue.claim(Session, "w4", 60) is None


def test_errors_are_retried_then_failed_with_the_reason(Session):
    (pid,) = add_plans(Session, 1)
    for n in (1, 2):
        job = queue.claim(Session, "w", 60)
        assert queue.fail(Session, job, "w", "MemoryError: out of memory", retry=True) == "queued"
        assert "re-queued" in plan(Session, pid).error
    job = queue.claim(Session, "w", 60)
    assert queue.fail(Session, job, "w", "MemoryError: out of memory", retry=True) == "failed"
    row = plan(Session, pid)
    assert row.status == "failed" and row.error == "failed after 3 failed attempt(s): MemoryError: out of memory"
    (other,) = add_plans(Session, 1)
    job = queue.claim(Session, "w", 60)
    assert queue.fail(Session, job, "w", "InvalidParameter: looks", retry=False) == "failed"
    assert plan(Session, other).attempts == 1


def test_hand_back_is_not_a_failure(Session):
    (pid,) = add_plans(Session, 1, max_attempts=1)
    job = queue.claim(Session, "a", 60)
    assert queue.hand_back(Session, job, "a") == "queued"
    row = plan(Session, pid)
    assert (row.status, row.attempts, row.failures, row.lease_owner) == ("queued", 1, 0, None)
    job = queue.claim(Session, "b", 60)
    assert job.attempt == 2
    assert queue.succeed(Session, job, "b", '{"type": "FeatureCollection"}',
                         {"detection_probability": 0.25, "cumulative_detection": []})
    row = plan(Session, pid)
    assert row.status == "succeeded" and row.progress_best == 0.25 and row.finished_at is not None
    assert attempt_log(Session, pid) == [(1, "a", "handed_back"), (2, "b", "succeeded")]


def test_cancel_of_a_running_plan(Session):
    (pid, pid2) = add_plans(Session, 2)
    job = queue.claim(Session, "a", 60)
    assert queue.poll(Session, job, "a") == (True, False)
    with Session() as db:
        assert store.cancel_plan(db, pid).status == "running"
    assert queue.poll(Session, job, "a") == (True, True)
    assert queue.write_progress(Session, job, "a", 3, 0.1, 60) == (True, True)
    assert queue.cancelled(Session, job, "a", "cancelled while running, after iteration 3")
    assert plan(Session, pid).status == "cancelled"
    # a cancel that arrives while the worker is stopping wins over the hand-back
    job2 = queue.claim(Session, "a", 60)
    with Session() as db:
        store.cancel_plan(db, pid2)
    assert queue.hand_back(Session, job2, "a") == "cancelled"


def test_progress_renews_the_lease(Session):
    add_plans(Session, 1)
    job = queue.claim(Session, "a", lease_s=1.0)
    for i in range(4):  # 2 s in all: only the renewals keep the 1 s lease alive
        time.sleep(0.5)
        assert queue.write_progress(Session, job, "a", i, 0.1 * i, 1.0) == (True, False)
        assert queue.reap_expired(Session) == []
    row = plan(Session, job.id)
    assert row.progress_iteration == 3 and row.progress_best == pytest.approx(0.3)
