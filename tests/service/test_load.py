"""Concurrent load against a real `pde-search serve` (API + worker) on SQLite and on PostgreSQL:
300 GETs and 50 POSTs at once, each on its own loopback connection. Every request answers 2xx
within 10 s, /healthz answers within 1 s during and after (asked by a monitoring client in its
own process, with its connection open before the burst), and every accepted POST is exactly one
plan. (How far it holds and where it saturates is bench/load.py's job, not a timed test's.)"""
from __future__ import annotations

import asyncio
import multiprocessing
import time

import httpx
import pytest

from .conftest import clean_env, wait_for
from .test_serve import serve_healthy

# cheap (the paper's PDE, no seeding, a few evaluations): the API is under test, not the planner
TINY_PLAN = {"scenario": "experiment", "optimizer": {"algorithm": "pde", "population": 8, "iterations": 1, "seed": 1}}
GETS, POSTS = 300, 50


@pytest.fixture(params=["sqlite", "postgresql"])
def serve(request, spawn, tmp_path):
    env = clean_env(PDE_HEARTBEAT_S="1", PDE_LOG_LEVEL="warning")
    if request.param == "postgresql":
        env["DATABASE_URL"] = request.getfixturevalue("pg_url")
    proc, base = serve_healthy(spawn, env, timeout=90)
    yield base, proc


def _monitor(base: str, ready, burst, stop, results) -> None:
    """A monitoring client in its own process (so that the burst's client-side work on this
    2-core machine does not count as /healthz latency): one open connection, a probe every
    0.1 s until ``stop``, then five more; (status or error, seconds, asked during the burst) each."""
    out = []
    with httpx.Client(base_url=base, timeout=30) as h:
        h.get("/healthz")  # the connection is open before the burst, as a monitoring client's is
        ready.set()

        def probe(during: bool) -> None:
            t = time.perf_counter()
            try:
                status = h.get("/healthz").status_code
            except httpx.HTTPError as exc:
                status = repr(exc)
            out.append((status, time.perf_counter() - t, during))

        while not stop.is_set():
            probe(burst.is_set())
            stop.wait(0.1)
        for _ in range(5):
            probe(False)
            time.sleep(0.05)
    results.put(out)


async def _burst(base: str, plan_id: str) -> list[tuple]:
    limits = httpx.Limits(max_connections=GETS + POSTS, max_keepalive_connections=0)
    reads = [f"/plans/{plan_id}", "/plans?limit=20", f"/plans/{plan_id}.geojson"]
    jobs = [("POST", "/plans")] * POSTS + [("GET", reads[i % 3]) for i in range(GETS)]
    answers: list[tuple] = []
    async with httpx.AsyncClient(base_url=base, timeout=30, limits=limits) as c:

        async def one(method, path):
            t = time.perf_counter()
            try:
                r = await c.request(method, path, json=TINY_PLAN if method == "POST" else None)
                answers.append((method, path, r.status_code, time.perf_counter() - t,
                                r.json()["id"] if method == "POST" and r.status_code == 202 else None))
            except httpx.HTTPError as exc:
                answers.append((method, path, repr(exc), time.perf_counter() - t, None))

        await asyncio.gather(*(one(m, p) for m, p in jobs))
    return answers


def _load(base: str, plan_id: str) -> dict:
    ctx = multiprocessing.get_context("spawn")
    ready, burst, stop, results = ctx.Event(), ctx.Event(), ctx.Event(), ctx.Queue()
    monitor = ctx.Process(target=_monitor, args=(base, ready, burst, stop, results), daemon=True)
    monitor.start()
    try:
        assert ready.wait(60), "the /healthz monitor did not start"
        time.sleep(0.15)  # a probe or two before the burst
        burst.set()
        answers = asyncio.run(_burst(base, plan_id))
        stop.set()
        health = results.get(timeout=60)
    finally:
        stop.set()
        monitor.join(10)
        if monitor.is_alive():
            monitor.kill()
    return {"answers": answers, "health": [(s, t) for s, t, _ in health], "during": sum(d for _, _, d in health)}


def test_300_gets_and_50_posts_at_once(serve):
    base, proc = serve
    with httpx.Client(base_url=base, timeout=30) as c:
        seed = c.post("/plans", json=TINY_PLAN).json()["id"]
        wait_for(lambda: c.get(f"/plans/{seed}").json()["status"] == "succeeded", 60, 0.2, "the seed plan to run")
        total_before = c.get("/plans?limit=1").json()["total"]

    out = _load(base, seed)
    answers, health = out["answers"], out["health"]
    bad = [a for a in answers if not (isinstance(a[2], int) and 200 <= a[2] < 300)]
    assert not bad, f"{len(bad)} of {len(answers)} not 2xx, e.g. {bad[:3]}"
    slow = [a for a in answers if a[3] > 10.0]
    assert not slow, f"{len(slow)} answers slower than 10 s, e.g. {slow[:3]}"
    assert out["during"] >= 2, "/healthz was not polled during the load"
    assert all(isinstance(s, int) for s, _ in health), health
    assert max(t for _, t in health) < 1.0, f"/healthz latencies: {[round(t, 3) for _, t in health]}"
    assert health[-1][0] == 200

    accepted = [a[4] for a in answers if a[4]]
    assert len(accepted) == POSTS and len(set(accepted)) == POSTS
    with httpx.Client(base_url=base, timeout=30) as c:
        listed = c.get("/plans", params={"limit": 500}).json()
        assert listed["total"] == total_before + POSTS  # each 202 is one plan, no more, no less
        assert set(accepted) <= {p["id"] for p in listed["items"]}
    assert "unhandled error" not in proc.output()
