"""A worker that is not ready yet (it loads, or on a fresh install compiles, the planner) is reported as
such: /healthz says ``starting`` (503, which worker, since when, plans queued until it is ready) and a
queued plan says what it waits for; once a worker is ready, /healthz is 200 ``ok`` and the plan runs.

Real uvicorn, real worker processes, a real SQLite file. The warming worker is real too: its numba
cache is an empty folder, so it compiles the planner from scratch (minutes) for as long as the test
looks at it, and is killed after."""
from __future__ import annotations

import time
from datetime import datetime, timezone

from .conftest import EXPERIMENT_SMALL, wait_for
from .test_page import browser  # noqa: F401  (the fixture: Playwright's Chromium)


def _health(client):
    r = client.get("/healthz")
    return r.status_code, r.json()


def test_a_warming_worker_is_reported_until_a_worker_is_ready(start_api, start_worker, sqlite_url, tmp_path):
    # heartbeats every 0.5 s; a compiling worker's can come late on a loaded machine: a lenient timeout
    api = start_api(sqlite_url, PDE_WORKER_TIMEOUT_S="10")
    c = api.client
    status, body = _health(c)
    assert status == 503 and body["status"] == "degraded" and body["workers"] == []
    plan_id = c.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    view = c.get(f"/plans/{plan_id}").json()
    assert view["status"] == "queued" and view["waiting"] == "no_worker" and "python -m worker" in view["note"]

    # a worker on a fresh install: compiling, not ready
    t_start = datetime.now(timezone.utc)
    cold = start_worker(sqlite_url, NUMBA_CACHE_DIR=str(tmp_path / "empty-numba-cache"))
    status, body = wait_for(lambda: (h := _health(c))[1]["status"] == "starting" and h, 60, 0.2,
                            "/healthz to report the starting worker")
    assert status == 503
    (w,) = body["workers"]
    assert w["state"] == "starting" and w["id"].split(":")[1] == str(cold.pid)
    since = datetime.fromisoformat(w["started_at"])
    assert abs((since - t_start).total_seconds()) < 60
    assert body["detail"].startswith("planner warming up: no worker is ready yet; 1 worker is starting, since ")
    assert "queued until a worker is ready" in body["detail"] and w["started_at"] in body["detail"]
    view = c.get(f"/plans/{plan_id}").json()
    assert view["status"] == "queued" and view["waiting"] == "worker_warming_up"
    assert view["note"].startswith("planner warming up") and view["note"].endswith("this plan starts then")
    assert c.get("/plans").json()["items"][0]["status"] == "queued"  # the list is unchanged
    assert "compiling the planner" in wait_for(lambda: "compiling the planner" in (o := cold.output()) and o, 60,
                                               0.5, "the worker to log that it compiles")
    cold.kill9()  # (it would compile for minutes)

    # a worker with the install's compiled planner: ready in seconds, the plan runs
    t0 = time.monotonic()
    warm = start_worker(sqlite_url)
    status, body = wait_for(lambda: (h := _health(c))[0] == 200 and h, 60, 0.1, "/healthz to be 200")
    ready_s = time.monotonic() - t0
    assert body["status"] == "ok" and "detail" not in body
    assert any(w["state"] in ("idle", "busy") for w in body["workers"])
    view = wait_for(lambda: (v := c.get(f"/plans/{plan_id}").json())["status"] == "succeeded" and v, 120, 0.2,
                    "the plan to run")
    assert view["waiting"] is None and view["note"] is None
    assert "planner ready in" in warm.output() and "0 compiled" in warm.output()
    assert ready_s < 30, f"a worker with a warm cache took {ready_s:.1f} s to be ready"


def test_the_map_page_says_the_planner_warms_up(browser, start_api, start_worker, sqlite_url, tmp_path):  # noqa: F811
    """The page in a real browser (tests/service/test_page.py's Chromium): the header badge and a queued plan's
    progress line say "planner warming up" while the only worker compiles; once a worker is ready the plan runs."""
    from .test_page import VIEWPORT, fill, place_search

    api = start_api(sqlite_url, PDE_WORKER_TIMEOUT_S="10")
    cold = start_worker(sqlite_url, NUMBA_CACHE_DIR=str(tmp_path / "empty-numba-cache"))
    wait_for(lambda: _health(api.client)[1]["status"] == "starting", 60, 0.2, "/healthz to report the starting worker")
    page = browser.new_context(viewport=VIEWPORT).new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(api.url + "/")
    page.wait_for_function("() => window.pde && window.pde.ready")
    page.wait_for_function("() => document.querySelector('#health').textContent === 'planner warming up'")
    assert "queued until a worker is ready" in page.get_attribute("#health", "title")

    place_search(page)
    fill(page, looks=10, optimizer__population=10, optimizer__iterations=2, optimizer__seed=1)
    page.click("#plan-button")
    page.wait_for_function("() => document.querySelector('#progress-text').textContent.startsWith("
                           "'planner warming up')", timeout=30000)
    assert page.inner_text("#result-status") == "queued"
    cold.kill9()

    start_worker(sqlite_url)  # the install's compiled planner: ready in seconds
    page.wait_for_selector("#result-status.succeeded", timeout=120000)
    page.wait_for_function("() => /^worker (ready|busy)$/.test(document.querySelector('#health').textContent)",
                           timeout=30000)
    assert errors == []
    page.context.close()
