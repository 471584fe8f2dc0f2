"""Database faults against a real API process (uvicorn) and a real worker on a real SQLite file:
a read-only spell, a deleted or replaced database file, a disk below the free-space floor.
Health names each fault (503) while it lasts, and the service recovers without a restart."""
from __future__ import annotations

import asyncio
import contextlib
import os
import shutil
import sqlite3
import subprocess

import httpx
import pytest

from app.main import create_app

from .conftest import EXPERIMENT_SMALL, TestClient, settings_for, wait_for
from .test_workers import status_of

# cheap (the paper's PDE, no seeding, a few evaluations): the service is under test, not the planner
TINY_PLAN = {"scenario": "experiment", "optimizer": {"algorithm": "pde", "population": 8, "iterations": 2, "seed": 3}}


@contextlib.contextmanager
def unwritable(path: str):
    """Make the database file unwritable for this user: chmod for a normal user; for root (whom
    permissions do not stop) the immutable attribute. New SQLite connections then open it read-only."""
    if os.geteuid() != 0:
        mode = os.stat(path).st_mode
        os.chmod(path, 0o444)
        undo = lambda: os.chmod(path, mode)  # noqa: E731
    else:
        if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", path], capture_output=True).returncode:
            pytest.skip("running as root without chattr +i (CAP_LINUX_IMMUTABLE): cannot make a file unwritable")
        undo = lambda: subprocess.run(["chattr", "-i", path], check=True)  # noqa: E731
    try:
        if os.access(path, os.W_OK):
            pytest.skip(f"could not make {path} unwritable on this file system")
        yield
    finally:
        undo()


def _burst(url: str, n: int, method: str, path: str, json=None) -> list[httpx.Response]:
    """``n`` requests at the same moment, each on its own connection."""
    async def main():
        limits = httpx.Limits(max_connections=n, max_keepalive_connections=0)
        async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as c:
            return await asyncio.gather(*(c.request(method, path, json=json) for _ in range(n)))
    return asyncio.run(main())


def _healthy(client) -> bool:
    return client.get("/healthz").status_code == 200


def test_a_read_only_spell_is_reported_and_leaves_no_read_only_connection_behind(tmp_path, start_api,
                                                                                 start_worker):
    db = tmp_path / "pde.db"
    url = f"sqlite:///{db}"
    api = start_api(url)
    worker = start_worker(url)
    c = api.client
    wait_for(lambda: _healthy(c), 60, 0.2, "the API and the worker to be healthy")
    # one request at a time: the API's pool holds a single connection when the spell begins
    before = [c.post("/plans", json=TINY_PLAN).json()["id"] for _ in range(5)]
    with unwritable(str(db)):
        r = wait_for(lambda: (h := c.get("/healthz")).status_code == 503 and h, 5, 0.1, "/healthz to say 503")
        (fault,) = [f for f in r.json()["faults"] if f["fault"] == "read_only"]
        assert str(db) in fault["detail"] and "not writable" in fault["detail"]
        # 40 requests at once: the pool opens connections now, which SQLite opens read-only
        reads = _burst(api.url, 40, "GET", f"/plans/{before[0]}")
        writes = _burst(api.url, 10, "POST", "/plans", TINY_PLAN)
        assert all(r.status_code == 200 for r in reads), [r.text for r in reads if r.status_code != 200]
        assert {r.status_code for r in writes} <= {202, 503}, [r.text for r in writes]
        for r in writes:
            if r.status_code == 503:
                assert r.json()["fault"] == "read_only" and "read-only" in r.json()["detail"]
        accepted_in_spell = [r.json()["id"] for r in writes if r.status_code == 202]
    # writable again: health says so and every write works, with no restart
    wait_for(lambda: _healthy(c), 10, 0.1, "/healthz to be 200 again")
    after = _burst(api.url, 20, "POST", "/plans", TINY_PLAN)
    assert [r.status_code for r in after] == [202] * 20, [r.text for r in after if r.status_code != 202]
    assert api.proc.alive() and worker.alive()
    # and the worker plans them all (its own pool recovered too); nothing accepted was lost
    ids = before + accepted_in_spell + [r.json()["id"] for r in after]
    wait_for(lambda: all(status_of(c, i)["status"] == "succeeded" for i in ids), 120, 0.5, "every plan to run")
    assert c.get("/plans", params={"limit": 500}).json()["total"] == len(ids)
    assert "unhandled error" not in api.proc.output()  # no 500 at any point


def _make_foreign(path):
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE photos (id INTEGER PRIMARY KEY, name TEXT)")
    conn.commit()
    conn.close()


def _remove_db(db) -> None:
    for suffix in ("", "-wal", "-shm"):
        with contextlib.suppress(FileNotFoundError):
            os.remove(f"{db}{suffix}")


def test_a_deleted_or_emptied_database_is_restored_and_a_foreign_one_is_refused(tmp_path, start_api,
                                                                                start_worker):
    db = tmp_path / "pde.db"
    url = f"sqlite:///{db}"
    api = start_api(url)
    start_worker(url)
    c = api.client
    wait_for(lambda: _healthy(c), 60, 0.2, "the API and the worker to be healthy")
    first = c.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    wait_for(lambda: status_of(c, first)["status"] == "succeeded", 60, 0.2, "the first plan to run")
    geojson = c.get(f"/plans/{first}.geojson").text

    # 1. deleted and recreated empty (what `rm data/pde_search.db*; touch data/pde_search.db` does)
    _remove_db(db)
    sqlite3.connect(db).close()
    assert db.stat().st_size == 0
    assert c.get(f"/plans/{first}.geojson").text == geojson  # nothing lost
    r = wait_for(lambda: "restored" in (h := c.get("/healthz")).json().get("note", "") and h, 5, 0.1,
                 "/healthz to note the restore")
    assert r.status_code == 200 and str(db) in r.json()["note"], r.text
    second = c.post("/plans", json=TINY_PLAN).json()["id"]
    wait_for(lambda: status_of(c, second)["status"] == "succeeded", 60, 0.2, "the worker to plan on the restored file")

    # 2. replaced by another application's database: never touched, every request 503 naming it
    _remove_db(db)
    _make_foreign(db)
    r = wait_for(lambda: (h := c.get("/healthz")).status_code == 503 and h, 5, 0.1, "/healthz to say 503")
    assert r.json()["faults"][0]["fault"] == "replaced", r.text
    assert str(db) in r.json()["detail"] and "photos" in r.json()["detail"]
    for r in (c.get(f"/plans/{first}"), c.post("/plans", json=TINY_PLAN), c.get("/plans")):
        assert r.status_code == 503 and r.json()["fault"] == "replaced", r.text
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT name FROM sqlite_master").fetchall() == [("photos",)]  # untouched
    conn.close()
    # moved away: the service's data comes back
    os.rename(db, tmp_path / "photos.db")
    wait_for(lambda: _healthy(c), 10, 0.1, "the service to restore its data")
    assert c.get(f"/plans/{first}").json()["status"] == "succeeded"
    assert c.get("/plans").json()["total"] == 2

    # 3. deleted, nothing in its place
    _remove_db(db)
    assert c.get("/plans").json()["total"] == 2
    assert db.exists()


def test_health_reports_a_full_disk_and_a_missing_schema(tmp_path):
    url = f"sqlite:///{tmp_path / 'pde.db'}"
    with TestClient(create_app(settings_for(url, min_free_disk_mb=1e12))) as c:  # more than any disk has free
        r = c.get("/healthz")
        assert r.status_code == 503
        (f,) = [f for f in r.json()["faults"] if f["fault"] == "disk_full"]
        assert "MiB free" in f["detail"] and str(tmp_path) in f["detail"] and "PDE_MIN_FREE_DISK_MB" in f["detail"]
    with TestClient(create_app(settings_for(url))) as c:
        conn = sqlite3.connect(tmp_path / "pde.db")
        conn.execute("DROP TABLE alembic_version")
        conn.commit()
        conn.close()
        # the check runs in the background (every second): wait for one that ran after the drop
        r = wait_for(lambda: (h := c.get("/healthz")).json()["faults"] and h, 5, 0.1, "a fault in /healthz")
        assert r.status_code == 503 and r.json()["faults"][0]["fault"] == "no_schema", r.text


def test_postgresql_read_only_spell_leaves_no_read_only_connection_behind(pg_url, start_api, start_worker):
    """PostgreSQL applies default_transaction_read_only when a connection starts: connections opened in the
    spell stay read-only. The service runs as a role of its own, which the test turns read-only and back."""
    from sqlalchemy import create_engine, text
    from sqlalchemy.engine import make_url

    role = "pde_ro_" + os.urandom(4).hex()
    schema = make_url(pg_url).query["options"].split("=", 1)[1]
    admin = create_engine(pg_url)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE ROLE "{role}" LOGIN'))
        conn.execute(text(f'GRANT USAGE, CREATE ON SCHEMA "{schema}" TO "{role}"'))
    url = make_url(pg_url).set(username=role).render_as_string(hide_password=False)
    procs = []
    try:
        api = start_api(url)
        procs += [api.proc, start_worker(url)]
        c = api.client
        wait_for(lambda: _healthy(c), 60, 0.2, "the API and the worker to be healthy")
        before = [c.post("/plans", json=TINY_PLAN).json()["id"] for _ in range(3)]
        with admin.begin() as conn:
            conn.execute(text(f'ALTER ROLE "{role}" SET default_transaction_read_only = on'))
        r = wait_for(lambda: (h := c.get("/healthz")).status_code == 503 and h, 5, 0.1, "/healthz to say 503")
        assert r.json()["faults"][0]["fault"] == "read_only", r.text
        reads = _burst(api.url, 40, "GET", f"/plans/{before[0]}")
        writes = _burst(api.url, 10, "POST", "/plans", TINY_PLAN)
        assert all(r.status_code == 200 for r in reads)
        assert {r.status_code for r in writes} <= {202, 503}, [r.text for r in writes]
        accepted = [r.json()["id"] for r in writes if r.status_code == 202]
        with admin.begin() as conn:
            conn.execute(text(f'ALTER ROLE "{role}" RESET default_transaction_read_only'))
        wait_for(lambda: _healthy(c), 10, 0.1, "/healthz to be 200 again")
        after = _burst(api.url, 20, "POST", "/plans", TINY_PLAN)
        assert [r.status_code for r in after] == [202] * 20, [r.text for r in after if r.status_code != 202]
        ids = before + accepted + [r.json()["id"] for r in after]
        # (about 20 s on a quiet machine; the bound is generous for a loaded CI machine)
        wait_for(lambda: all(status_of(c, i)["status"] == "succeeded" for i in ids), 300, 0.5, "every plan to run")
        assert "unhandled error" not in api.proc.output()
    finally:
        for p in procs:
            p.close()
        with admin.begin() as conn:
            conn.execute(text(f'DROP OWNED BY "{role}"'))
            conn.execute(text(f'DROP ROLE "{role}"'))
        admin.dispose()
