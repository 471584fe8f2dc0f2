"""Real worker processes and a real uvicorn server: end to end, kill -9, SIGTERM, cancel, restart, 50 posts."""
from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime

import geojson
import httpx
import pytest
from shapely.geometry import shape

from app.main import create_app
from pde_search.geo import math_rad
from pde_search.geojson import plan_geojson
from pde_search.model.belief import Belief
from pde_search.model.looks import Looks
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve
from pde_search.planner import make_plan
from pde_search.presets import EXPERIMENT_LKP, get_preset

from .conftest import EXPERIMENT_SMALL, TestClient, settings_for, wait_for

#: a plan that runs for a few seconds on one thread: long enough to interrupt it
BIG = {"scenario": "experiment", "optimizer": {"population": 250, "iterations": 100, "seed": 3}}


def status_of(client, pid: str) -> dict:
    r = client.get(f"/plans/{pid}")
    assert r.status_code == 200, r.text
    return r.json()


def wait_status(client, pid: str, statuses: tuple[str, ...], timeout: float) -> dict:
    return wait_for(lambda: (p := status_of(client, pid))["status"] in statuses and p, timeout, 0.05,
                    f"plan {pid} to be {'/'.join(statuses)}")


def live_workers(client) -> list[dict]:
    return client.get("/healthz").json()["workers"]


def registered_workers(sqlite_url: str) -> list[str]:
    """Worker ids in the workers table, read from the database file itself: /healthz may answer from a check
    a few seconds old on a loaded machine, and a worker that stopped must have removed its row."""
    import sqlite3

    with sqlite3.connect(sqlite_url.removeprefix("sqlite:///")) as con:
        return [r[0] for r in con.execute("SELECT id FROM workers")]


def wait_workers(client, n: int, timeout: float = 60) -> list[dict]:
    """The live workers once ``n`` of them are ready (past their planner warm-up)."""
    def ready():
        w = live_workers(client)
        return len([x for x in w if x["state"] in ("idle", "busy")]) >= n and w
    return wait_for(ready, timeout, 0.1, f"{n} ready worker(s)")


def ts(s: str) -> datetime:
    return datetime.fromisoformat(s.replace("Z", "+00:00"))


def test_end_to_end_field_experiment(sqlite_url, start_api, start_worker):
    worker = start_worker(sqlite_url)  # (starts while the API starts)
    api = start_api(sqlite_url)
    c = api.client
    (w,) = wait_workers(c, 1)
    assert c.get("/healthz").status_code == 200 and w["threads"] == 1

    r = c.post("/plans", json=EXPERIMENT_SMALL)
    assert r.status_code == 202
    pid = r.json()["id"]
    plan = wait_status(c, pid, ("succeeded", "failed"), 60)
    assert plan["status"] == "succeeded", plan["error"]
    assert plan["attempts"] == 1 and [a["outcome"] for a in plan["attempt_log"]] == ["succeeded"]
    assert plan["attempt_log"][0]["worker"] == w["id"]
    assert plan["progress"]["iteration"] == plan["progress"]["iterations"] == 10
    assert ts(plan["created_at"]) <= ts(plan["started_at"]) <= ts(plan["finished_at"])

    r = c.get(f"/plans/{pid}.geojson")
    assert r.status_code == 200 and r.headers["content-type"] == "application/geo+json"
    gj = geojson.loads(r.text)  # (the geojson package rounds coordinates to 6 decimals: values from json)
    assert gj.is_valid, gj.errors()
    doc = r.json()
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    n = doc["plan"]["mission"]["looks"]
    assert kinds.count("waypoint") == doc["plan"]["mission"]["legs"] + 1 and "search_area" in kinds
    assert kinds.count("look") == kinds.count("footprint") == n and 25 <= n <= 30
    for f in doc["features"]:
        geom = f["geometry"]
        assert shape(geom).is_valid
        if geom["type"] == "Polygon":
            for ring in geom["coordinates"]:
                assert ring[0] == ring[-1] and len(ring) >= 4
    # lon, lat order: the last known position is at lon 105.776..., lat 21.05...
    lkp = next(f for f in doc["features"] if f["properties"]["kind"] == "last_known_position")
    assert lkp["geometry"]["coordinates"] == pytest.approx([EXPERIMENT_LKP[1], EXPERIMENT_LKP[0]], abs=1e-9)
    area = shape(next(f for f in doc["features"] if f["properties"]["kind"] == "search_area")["geometry"])
    assert area.bounds[0] == pytest.approx(105.7761, abs=2e-4) and area.bounds[1] == pytest.approx(21.0522, abs=2e-4)

    j = doc["plan"]["detection_probability"]
    assert 0 < j < 1
    assert j == plan["result"]["detection_probability"] == plan["detection_probability"]
    assert j == doc["plan"]["cumulative_detection"][-1] == plan["result"]["cumulative_detection"][-1]
    # J is the detection probability of the looks the plan says will be flown, by the slow reference
    # evaluator: their poses and times as the GeoJSON lists them
    problem = Problem.from_dict(doc["plan"]["problem"])
    looks = sorted((f["properties"] for f in doc["features"] if f["properties"]["kind"] == "look"),
                   key=lambda p: p["index"])
    flown = Looks.from_poses([p["x_m"] for p in looks], [p["y_m"] for p in looks],
                             [math_rad(p["heading_deg"]) for p in looks],
                             [problem.t_start_s + p["t_s"] for p in looks], camera=problem.camera,
                             altitude_m=problem.altitude_m)
    assert looks_curve(Belief(problem), flown)[-1] == pytest.approx(j, abs=1e-9)
    # and the service stored exactly the core's GeoJSON: same request + seed -> same document
    preset = get_preset("experiment")
    local = plan_geojson(make_plan(preset.problem(), preset.frame, population=40, iterations=10, seed=1))
    assert doc["features"] == json.loads(json.dumps(local["features"]))
    for key in ("detection_probability", "cumulative_detection", "convergence", "frame", "problem", "seed"):
        assert doc["plan"][key] == json.loads(json.dumps(local["plan"][key])), key
    assert worker.stop() == 0


def test_fifty_concurrent_posts_each_run_exactly_once(db_url, start_api, start_worker):
    start_worker(db_url)
    start_worker(db_url)
    api = start_api(db_url)
    c = api.client
    workers = {w["id"] for w in wait_workers(c, 2)}

    def post(i: int) -> str:
        with httpx.Client(base_url=api.url, timeout=60) as h:
            r = h.post("/plans", json={"scenario": "experiment", "name": f"p{i}",
                                       "optimizer": {"population": 16, "iterations": 5, "seed": i}})
            assert r.status_code == 202, r.text
            return r.json()["id"]

    with ThreadPoolExecutor(max_workers=50) as pool:
        ids = list(pool.map(post, range(50)))
    assert len(set(ids)) == 50
    assert c.get("/plans", params={"limit": 500}).json()["total"] == 50

    def all_done():
        page = c.get("/plans", params={"limit": 500}).json()["items"]
        return all(p["status"] in ("succeeded", "failed", "cancelled") for p in page) and page

    wait_for(all_done, 120, 0.25, "all 50 plans to finish")
    ran_by: dict[str, int] = {}
    for pid in ids:
        p = status_of(c, pid)
        assert p["status"] == "succeeded", p["error"]
        assert p["attempts"] == 1
        (a,) = p["attempt_log"]  # run exactly once, by one worker
        assert a["outcome"] == "succeeded" and a["worker"] in workers
        ran_by[a["worker"]] = ran_by.get(a["worker"], 0) + 1
        assert 0 < p["result"]["detection_probability"] < 1
    assert sum(ran_by.values()) == 50
    assert set(ran_by) == workers, f"both workers should have run plans: {ran_by}"


def test_kill_9_mid_plan_is_run_again(db_url, start_worker):
    app = create_app(settings_for(db_url))
    with TestClient(app) as c:
        a = start_worker(db_url, PDE_LEASE_S="2")
        wait_workers(c, 1)
        pid = c.post("/plans", json=BIG).json()["id"]
        running = wait_for(lambda: (p := status_of(c, pid))["status"] == "running"
                           and (p["progress"]["iteration"] or 0) >= 1 and p, 30, 0.02, "the plan to be mid-run")
        assert running["progress"]["iteration"] < running["progress"]["iterations"]
        b = start_worker(db_url, PDE_LEASE_S="2")
        a.kill9()
        killed_at = time.monotonic()
        assert status_of(c, pid)["status"] == "running"  # nobody knows yet: the lease still runs
        plan = wait_status(c, pid, ("succeeded", "failed"), 60)
        assert plan["status"] == "succeeded", plan["error"]
        assert time.monotonic() - killed_at > 1.0  # picked up only after the lease expired
        log = plan["attempt_log"]
        assert [x["outcome"] for x in log] == ["lost", "succeeded"] and plan["attempts"] == 2
        assert log[0]["worker"] != log[1]["worker"]
        assert f":{a.pid}:" in log[0]["worker"] and f":{b.pid}:" in log[1]["worker"]
        assert "killed or hung" in log[0]["error"]
        assert ts(log[1]["started_at"]) >= ts(log[0]["ended_at"])  # never two runs at once
        assert plan["progress"]["iteration"] == 100 and 0 < plan["result"]["detection_probability"] < 1
        assert b.stop() == 0


def test_sigterm_hands_the_running_plan_back(sqlite_url, start_worker):
    app = create_app(settings_for(sqlite_url))
    with TestClient(app) as c:
        a = start_worker(sqlite_url)
        wait_workers(c, 1)
        pid = c.post("/plans", json=BIG).json()["id"]
        wait_for(lambda: (status_of(c, pid)["progress"]["iteration"] or 0) >= 1, 30, 0.02, "the plan to run")
        t0 = time.monotonic()
        assert a.stop(timeout=10) == 0
        assert time.monotonic() - t0 < 5
        plan = status_of(c, pid)
        assert plan["status"] == "queued" and plan["attempt_log"][0]["outcome"] == "handed_back"
        assert "stopping; plan" in a.output() and registered_workers(sqlite_url) == []
        b = start_worker(sqlite_url)
        plan = wait_status(c, pid, ("succeeded", "failed"), 60)
        assert plan["status"] == "succeeded" and plan["attempts"] == 2
        assert [x["outcome"] for x in plan["attempt_log"]] == ["handed_back", "succeeded"]
        assert b.stop() == 0


def test_cancel_stops_a_running_plan_within_an_iteration(sqlite_url, start_worker):
    app = create_app(settings_for(sqlite_url))
    with TestClient(app) as c:
        start_worker(sqlite_url)
        wait_workers(c, 1)
        # ~0.1 s per iteration on one thread, 40 iterations
        pid = c.post("/plans", json={"scenario": "experiment",
                                     "optimizer": {"population": 2000, "iterations": 40, "seed": 5}}).json()["id"]
        wait_for(lambda: (status_of(c, pid)["progress"]["iteration"] or 0) >= 2, 30, 0.02, "the plan to run")
        t0 = time.monotonic()
        r = c.post(f"/plans/{pid}/cancel")
        assert r.status_code == 202 and r.json()["cancel_requested"] is True
        plan = wait_status(c, pid, ("cancelled", "succeeded", "failed"), 30)
        took = time.monotonic() - t0
        assert plan["status"] == "cancelled"
        assert "cancelled while running, after iteration" in plan["error"]
        stopped_at = int(plan["error"].split("after iteration ")[1].split()[0])
        assert stopped_at < 40 and plan["attempt_log"][0]["outcome"] == "cancelled"
        assert took < 2.0, f"cancel took {took:.2f} s"
        assert c.get(f"/plans/{pid}.geojson").status_code == 409
        # a queued plan never runs
        c.post("/plans", json=BIG)  # keeps the worker busy
        queued = c.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
        assert c.post(f"/plans/{queued}/cancel").json()["status"] == "cancelled"
        time.sleep(0.5)
        assert status_of(c, queued)["attempt_log"] == [] and status_of(c, queued)["attempts"] == 0


def test_restarted_api_still_has_the_queued_plans(sqlite_url, start_api, start_worker):
    api = start_api(sqlite_url)
    ids = [api.client.post("/plans", json=EXPERIMENT_SMALL).json()["id"] for _ in range(3)]
    assert api.proc.stop() in (0, -15)  # uvicorn shuts down gracefully, then re-raises SIGTERM
    api2 = start_api(sqlite_url)
    page = api2.client.get("/plans", params={"status": "queued"}).json()
    assert sorted(p["id"] for p in page["items"]) == sorted(ids)
    start_worker(sqlite_url)
    for pid in ids:
        assert wait_status(api2.client, pid, ("succeeded", "failed"), 60)["status"] == "succeeded"


def test_supervised_worker_processes(sqlite_url, start_worker):
    app = create_app(settings_for(sqlite_url))
    with TestClient(app) as c:
        sup = start_worker(sqlite_url, "--processes", "2", PDE_PLANNER_THREADS="1")
        workers = wait_workers(c, 2)
        pids = {w["id"].split(":")[1] for w in workers}
        assert len(pids) == 2 and str(sup.pid) not in pids  # two child processes
        ids = [c.post("/plans", json=EXPERIMENT_SMALL).json()["id"] for _ in range(4)]
        for pid in ids:
            assert wait_status(c, pid, ("succeeded", "failed"), 60)["status"] == "succeeded"
        assert sup.stop() == 0
        assert registered_workers(sqlite_url) == []  # each child unregistered on its way out


def test_streamed_body_over_the_limit_is_413_on_a_real_server(sqlite_url, start_api):
    api = start_api(sqlite_url, PDE_MAX_BODY_BYTES="1000")

    def chunks():
        yield b'{"scenario": "experiment", "name": "'
        for _ in range(20):
            yield b"x" * 100
        yield b'"}'

    r = api.client.post("/plans", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    r = api.client.post("/plans", content=b"{" + b" " * 2000 + b"}", headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    assert api.client.get("/plans").json()["total"] == 0
    assert api.client.post("/plans", json=EXPERIMENT_SMALL).status_code == 202


def test_failures_are_retried_then_reported(sqlite_url, start_worker):
    """A run that raises is retried up to max_attempts, then failed with the reason; a bad input fails at once."""
    app = create_app(settings_for(sqlite_url))
    with TestClient(app) as c:
        oom = c.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
        bad = c.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
        # tamper with the stored jobs (no API accepts these): a population numpy cannot allocate
        # (10^9 x 60 genes, ~450 GiB -> MemoryError), and a problem the core refuses
        with app.state.sessionmaker() as db:
            from app.models import PlanRow

            db.get(PlanRow, oom).population = 10**9
            row = db.get(PlanRow, bad)
            row.problem = {**row.problem, "looks": 0}
            db.commit()
        start_worker(sqlite_url)
        p = wait_status(c, oom, ("failed", "succeeded"), 60)
        assert p["status"] == "failed" and p["attempts"] == 3
        assert p["error"].startswith("failed after 3 failed attempt(s): ") and "MemoryError" in p["error"]
        assert [a["outcome"] for a in p["attempt_log"]] == ["failed"] * 3
        p = wait_status(c, bad, ("failed", "succeeded"), 60)
        assert p["status"] == "failed" and p["attempts"] == 1
        assert "not retried" in p["error"] and "looks" in p["error"]
