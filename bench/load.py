"""Load benchmark of the planning service; writes bench/results/load.md.

Starts a real ``pde-search serve`` (API + worker) on a fresh SQLite file and, if it is
reachable, on PostgreSQL, and fires bursts of concurrent requests at it from one asyncio
client on this machine, every request on its own TCP connection (no keep-alive), the
way many clients arriving at once look to the server. A burst of size n is 6/7 reads
(``GET /plans/{id}``, ``GET /plans``, ``GET /plans/{id}.geojson`` in turn) and 1/7
``POST /plans`` (a tiny plan the worker finishes in milliseconds). Meanwhile a
separate connection polls ``/healthz`` every 0.1 s.

Per burst it reports: answers by status, latency p50 / p95 / max, throughput (requests
/ wall time), the slowest /healthz, the most requests seen waiting for a database slot,
and whether every 202 became exactly one plan. "Holds" = every request 2xx within 10 s
and /healthz within 1 s (the service test's criterion, tests/service/test_load.py);
"saturates" = the burst size from which throughput stops growing (within 10% of the
best), so that larger bursts only queue longer.

Usage: python bench/load.py [--levels 50,100,...] [--backends sqlite,postgresql]
                            [--postgres-url URL] [--out bench/results/load.md]
The client shares the machine with the server: on 2 cores the figures are a lower bound.
"""
from __future__ import annotations

import argparse
import asyncio
import os
import platform
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
PG_DEFAULT = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
TINY_PLAN = {"scenario": "experiment", "optimizer": {"population": 8, "iterations": 1, "seed": 1}}
HOLD_LATENCY_S, HOLD_HEALTH_S = 10.0, 1.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pde_search() -> list[str]:
    script = Path(sys.executable).with_name("pde-search")
    return [str(script)] if script.exists() else [sys.executable, "-m", "pde_search.cli"]


class Service:
    """``pde-search serve`` in a temporary directory."""

    def __init__(self, database_url: str | None, extra_env: dict | None = None):
        self.dir = Path(tempfile.mkdtemp(prefix="pde-load-"))
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        env = {k: v for k, v in os.environ.items() if not k.startswith("PDE_") and k != "DATABASE_URL"}
        env.update(PDE_LOG_LEVEL="warning", PDE_HEARTBEAT_S="1")
        if database_url:
            env["DATABASE_URL"] = database_url
        env.update(extra_env or {})
        self.log = open(self.dir / "serve.log", "wb")
        self.proc = subprocess.Popen(pde_search() + ["serve", "--port", str(self.port)], cwd=self.dir, env=env,
                                     stdout=self.log, stderr=subprocess.STDOUT)
        started = time.monotonic()
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"pde-search serve exited: {(self.dir / 'serve.log').read_text()[-2000:]}")
            warming = False
            try:
                r = httpx.get(self.base + "/healthz", timeout=5)
                if r.status_code == 200:
                    break
                warming = r.json().get("status") == "starting"  # a worker compiling its kernels: wait for it
            except (httpx.TransportError, ValueError):
                pass
            if time.monotonic() - started > (900 if warming else 120):
                raise RuntimeError(f"pde-search serve did not become healthy in {time.monotonic() - started:.0f} s")
            time.sleep(0.3)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)


async def burst(base: str, n: int, plan_id: str) -> dict:
    """n concurrent requests (each its own connection) while /healthz is polled; the figures."""
    reads = [f"/plans/{plan_id}", "/plans?limit=20", f"/plans/{plan_id}.geojson"]
    n_post = max(1, n // 7)
    jobs = [("POST", "/plans") for _ in range(n_post)] + [("GET", reads[i % 3]) for i in range(n - n_post)]
    limits = httpx.Limits(max_connections=n, max_keepalive_connections=0)
    results: list[tuple] = []
    health: list[float] = []
    waiting: list[int] = []
    done = asyncio.Event()

    async with httpx.AsyncClient(base_url=base, timeout=60, limits=limits) as c, \
            httpx.AsyncClient(base_url=base, timeout=30) as h:
        before = (await c.get("/plans?limit=1")).json()["total"]

        async def one(method, path):
            t = time.perf_counter()
            try:
                r = await c.request(method, path, json=TINY_PLAN if method == "POST" else None)
                results.append((method, r.status_code, time.perf_counter() - t,
                                r.json().get("id") if method == "POST" and r.status_code == 202 else None))
            except httpx.HTTPError as exc:
                results.append((method, type(exc).__name__, time.perf_counter() - t, None))

        async def poll_health():
            while True:
                t = time.perf_counter()
                try:
                    r = await h.get("/healthz")
                    health.append(time.perf_counter() - t)
                    waiting.append(int(r.json().get("load", {}).get("waiting", 0)))
                except httpx.HTTPError:
                    health.append(float("inf"))
                if done.is_set():
                    return
                await asyncio.sleep(0.1)

        poller = asyncio.create_task(poll_health())
        t0 = time.perf_counter()
        await asyncio.gather(*(one(m, p) for m, p in jobs))
        wall = time.perf_counter() - t0
        done.set()
        await poller
        for _ in range(3):  # and after
            t = time.perf_counter()
            await h.get("/healthz")
            health.append(time.perf_counter() - t)
        after = (await c.get("/plans?limit=1")).json()["total"]
    lat = sorted(r[2] for r in results)
    statuses: dict = {}
    for r in results:
        statuses[r[1]] = statuses.get(r[1], 0) + 1
    accepted = [r[3] for r in results if r[3]]
    ok = all(isinstance(r[1], int) and 200 <= r[1] < 300 for r in results)
    return {
        "n": n, "posts": n_post, "statuses": statuses, "ok": ok,
        "p50": statistics.median(lat), "p95": lat[int(0.95 * (len(lat) - 1))], "max": lat[-1], "wall": wall,
        "throughput": n / wall, "health_max": max(health), "waiting_max": max(waiting, default=0),
        "one_plan_each": len(set(accepted)) == len(accepted) == after - before,
    }


def _health_monitor(base: str, fresh: bool, ready, stop, out) -> None:
    """/healthz every 0.1 s from a process of its own (the burst's client work is not counted): over one
    kept-alive connection opened before the burst (fresh=False), or a new connection each time, as a load
    balancer's probe (fresh=True); puts [(status or error, seconds)] on ``out``."""
    probes = []
    with httpx.Client(base_url=base, timeout=30) as h:
        h.get("/healthz")
        ready.set()
        while not stop.is_set():
            t = time.perf_counter()
            try:
                if fresh:
                    status = httpx.get(base + "/healthz", timeout=30).status_code
                else:
                    status = h.get("/healthz").status_code
            except httpx.HTTPError as exc:
                status = type(exc).__name__
            probes.append((status, time.perf_counter() - t))
            stop.wait(0.1)
    out.put(probes)


async def _mixed_requests(base: str, gets: int, posts: int, plan_id: str) -> list[tuple]:
    limits = httpx.Limits(max_connections=gets + posts, max_keepalive_connections=0)
    reads = [f"/plans/{plan_id}", "/plans?limit=20", f"/plans/{plan_id}.geojson"]
    jobs = [("POST", "/plans")] * posts + [("GET", reads[i % 3]) for i in range(gets)]
    answers: list[tuple] = []
    async with httpx.AsyncClient(base_url=base, timeout=60, limits=limits) as c:
        async def one(method, path):
            t = time.perf_counter()
            try:
                r = await c.request(method, path, json=TINY_PLAN if method == "POST" else None)
                answers.append((method, r.status_code, time.perf_counter() - t))
            except httpx.HTTPError as exc:
                answers.append((method, type(exc).__name__, time.perf_counter() - t))

        await asyncio.gather(*(one(m, p) for m, p in jobs))
    return answers


def mixed_burst(base: str, gets: int, posts: int, plan_id: str) -> dict:
    """``gets`` GETs and ``posts`` POSTs at once (each its own connection) while two monitor processes ask
    /healthz every 0.1 s, one on a kept-alive connection and one on a new connection per probe."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    stop, monitors = ctx.Event(), []
    for fresh in (False, True):
        ready, out = ctx.Event(), ctx.Queue()
        proc = ctx.Process(target=_health_monitor, args=(base, fresh, ready, stop, out), daemon=True)
        proc.start()
        monitors.append((fresh, ready, out, proc))
    try:
        for _, ready, _, _ in monitors:
            if not ready.wait(60):
                raise RuntimeError("a /healthz monitor did not start")
        time.sleep(0.3)
        t0 = time.perf_counter()
        answers = asyncio.run(_mixed_requests(base, gets, posts, plan_id))
        wall = time.perf_counter() - t0
        time.sleep(0.3)
        stop.set()
        health = {fresh: out.get(timeout=60) for fresh, _, out, _ in monitors}
    finally:
        stop.set()
        for *_, proc in monitors:
            proc.join(10)
            if proc.is_alive():
                proc.kill()
    lat = sorted(a[2] for a in answers)
    statuses: dict = {}
    for a in answers:
        statuses[a[1]] = statuses.get(a[1], 0) + 1

    def pct(xs, q):
        xs = sorted(xs)
        return xs[min(len(xs) - 1, int(q * len(xs)))]

    row = {"gets": gets, "posts": posts, "statuses": statuses, "p50": pct(lat, 0.5), "p99": pct(lat, 0.99),
           "max": lat[-1], "wall": wall}
    for fresh, probes in health.items():
        times = [t for _, t in probes]
        key = "fresh" if fresh else "kept"
        row[key] = {"n": len(probes), "p50": pct(times, 0.5), "max": max(times),
                    "statuses": sorted({str(s) for s, _ in probes})}
    return row


def run_mixed(gets: int, posts: int, rounds: int, extra_env: dict | None) -> list[dict]:
    svc = Service(None, extra_env)
    try:
        pid = httpx.post(svc.base + "/plans", json=TINY_PLAN, timeout=30).json()["id"]
        deadline = time.monotonic() + 600  # the worker may compile its kernels first
        while httpx.get(f"{svc.base}/plans/{pid}", timeout=30).json()["status"] != "succeeded":
            if time.monotonic() > deadline:
                raise RuntimeError("the seed plan did not finish")
            time.sleep(0.2)
        rows = []
        for i in range(rounds):
            row = mixed_burst(svc.base, gets, posts, pid)
            rows.append(row)
            print(f"round {i + 1}: {row['statuses']} p50 {row['p50']:.2f}s p99 {row['p99']:.2f}s; /healthz max "
                  f"{row['kept']['max']:.3f}s (kept-alive), {row['fresh']['max']:.3f}s (new connection)",
                  file=sys.stderr)
            time.sleep(2.0)
        return rows
    finally:
        svc.stop()


def mixed_table(rows: list[dict]) -> str:
    out = ["| round | answers | p50 s | p99 s | max s | /healthz kept-alive p50 / max s (probes) | "
           "/healthz new connection p50 / max s (probes) |", "|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        st = ", ".join(f"{k}: {v}" for k, v in sorted(r["statuses"].items(), key=str))
        k, f = r["kept"], r["fresh"]
        out.append(f"| {i} | {st} | {r['p50']:.2f} | {r['p99']:.2f} | {r['max']:.2f} | {k['p50']:.3f} / "
                   f"{k['max']:.3f} ({k['n']}) | {f['p50']:.3f} / {f['max']:.3f} ({f['n']}) |")
    return "\n".join(out)


def run_backend(name: str, url: str | None, levels: list[int], extra_env: dict | None = None) -> list[dict]:
    svc = Service(url, extra_env)
    try:
        pid = httpx.post(svc.base + "/plans", json=TINY_PLAN, timeout=30).json()["id"]
        deadline = time.monotonic() + 60
        while httpx.get(f"{svc.base}/plans/{pid}", timeout=30).json()["status"] != "succeeded":
            if time.monotonic() > deadline:
                raise RuntimeError("the seed plan did not finish")
            time.sleep(0.2)
        rows = []
        for n in levels:
            row = asyncio.run(burst(svc.base, n, pid))
            row["holds"] = row["ok"] and row["max"] <= HOLD_LATENCY_S and row["health_max"] <= HOLD_HEALTH_S
            rows.append(row)
            print(f"{name} n={n}: {row['statuses']} p50 {row['p50']:.2f}s max {row['max']:.2f}s "
                  f"{row['throughput']:.0f} req/s health max {row['health_max']:.2f}s", file=sys.stderr)
            time.sleep(1.0)
        return rows
    finally:
        svc.stop()


def pg_url(base: str) -> tuple[str, callable] | None:
    """A fresh schema on the PostgreSQL server at ``base`` (None if unreachable) and its cleanup."""
    try:
        from sqlalchemy import create_engine, text
        from sqlalchemy.engine import make_url

        admin = create_engine(base, connect_args={"connect_timeout": 3})
        schema = "pde_load_" + uuid.uuid4().hex[:10]
        with admin.begin() as conn:
            conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    except Exception as exc:  # unreachable, no driver
        print(f"PostgreSQL at {base} not used: {type(exc).__name__}: {exc}", file=sys.stderr)
        return None

    def drop():
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()

    url = make_url(base).update_query_dict({"options": f"-csearch_path={schema}"}).render_as_string(
        hide_password=False)
    return url, drop


def summary(rows: list[dict]) -> str:
    """What the rows say: how far every answer is 2xx within 10 s, /healthz within 1 s, and the plateau."""
    def largest(pred) -> str:
        sizes = [r["n"] for r in rows if pred(r)]
        if not sizes:
            return "none of the bursts tried"
        return f"{max(sizes)}" + (" (the largest tried)" if max(sizes) == rows[-1]["n"] else "")

    best = max(r["throughput"] for r in rows)
    sat = next(r["n"] for r in rows if r["throughput"] >= 0.9 * best)
    return (f"Every answer 2xx within {HOLD_LATENCY_S:g} s up to bursts of "
            f"**{largest(lambda r: r['ok'] and r['max'] <= HOLD_LATENCY_S)}**; /healthz within {HOLD_HEALTH_S:g} s up "
            f"to **{largest(lambda r: r['health_max'] <= HOLD_HEALTH_S)}**; both (\"holds\"): "
            f"**{largest(lambda r: r['holds'])}**. Throughput reaches its plateau, about **{best:.0f} requests/s**, "
            f"from bursts of ~{sat} on: beyond that requests queue for a database slot and latency grows in "
            "proportion to the burst.")


def _seconds(v: float) -> str:
    return "no answer" if v == float("inf") else f"{v:.2f}"


def table(rows: list[dict]) -> str:
    out = ["| burst (GET + POST) | answers | p50 s | p95 s | max s | req/s | slowest /healthz s | waiting for a DB slot "
           "(max) | 202 = one plan each | holds |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = ", ".join(f"{k}: {v}" for k, v in sorted(r["statuses"].items(), key=str))
        out.append(f"| {r['n'] - r['posts']} + {r['posts']} | {st} | {r['p50']:.2f} | {r['p95']:.2f} | {r['max']:.2f} "
                   f"| {r['throughput']:.0f} | {_seconds(r['health_max'])} | {r['waiting_max']} | "
                   f"{'yes' if r['one_plan_each'] else 'NO'} | {'yes' if r['holds'] else 'no'} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", default="50,100,200,350,700,1400,2800")
    ap.add_argument("--backends", default="sqlite,postgresql")
    ap.add_argument("--postgres-url", default=os.environ.get("PDE_TEST_POSTGRES_URL", PG_DEFAULT))
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "load.md"))
    ap.add_argument("--env", action="append", default=[], metavar="NAME=VALUE",
                    help="a setting for the server, e.g. --env PDE_DB_POOL_SIZE=4 (repeatable)")
    ap.add_argument("--mixed", metavar="GETS,POSTS",
                    help="instead: one server on SQLite, --rounds bursts of GETS GETs and POSTS POSTs at once, "
                         "/healthz asked every 0.1 s by two monitor processes (a kept-alive connection, a new "
                         "connection per probe); prints a markdown table (to --out only if given)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    extra_env = dict(e.split("=", 1) for e in args.env)
    if args.mixed:
        gets, posts = (int(v) for v in args.mixed.split(","))
        table_md = mixed_table(run_mixed(gets, posts, args.rounds, extra_env))
        print(table_md)
        if "--out" in (argv if argv is not None else sys.argv):
            Path(args.out).write_text(table_md + "\n")
        return 0
    levels = [int(v) for v in args.levels.split(",")]
    sections = []
    for backend in args.backends.split(","):
        if backend == "sqlite":
            rows = run_backend("sqlite", None, levels, extra_env)
            label = "SQLite (the default: a file under ./data, WAL)"
        else:
            pg = pg_url(args.postgres_url)
            if pg is None:
                sections.append("### PostgreSQL\n\nnot measured: server unreachable\n")
                continue
            url, drop = pg
            try:
                rows = run_backend("postgresql", url, levels, extra_env)
            finally:
                drop()
            label = "PostgreSQL (127.0.0.1, a fresh schema)"
        sections.append(f"### {label}\n\n{summary(rows)}\n\n{table(rows)}\n")
    try:
        import numba

        cores = numba.config.NUMBA_NUM_THREADS
    except Exception:  # pragma: no cover
        cores = os.cpu_count()
    from app.settings import Settings

    defaults = Settings()
    pool = extra_env.get("PDE_DB_POOL_SIZE", defaults.db_pool_size)
    wait = float(extra_env.get("PDE_DB_WAIT_S", defaults.db_wait_s))
    text = f"""# Load benchmark: `pde-search serve` under bursts of concurrent requests

Command: `python bench/load.py --levels {args.levels} --backends {args.backends}{''.join(' --env ' + e for e in args.env)}`
Machine: {platform.processor() or platform.machine()}, {cores} cores, Python {platform.python_version()};
client and server on the same machine (the client's CPU use lowers the figures). Settings
`PDE_DB_POOL_SIZE={pool}`, `PDE_DB_WAIT_S={wait:g}`; one worker process planning the POSTs.

Each burst: n requests at once, each on its own connection: 6/7 reads (`GET /plans/{{id}}`,
`GET /plans?limit=20`, `GET /plans/{{id}}.geojson`), 1/7 `POST /plans` (a tiny plan);
`/healthz` polled every 0.1 s on another connection during and after the burst. "Holds":
every answer 2xx within {HOLD_LATENCY_S:g} s and every /healthz within {HOLD_HEALTH_S:g} s.

{chr(10).join(sections)}
Before the fix (commit e345859, measured by hand the same way, SQLite): a single burst of
200 `GET /plans/{{id}}` gave 80 x 500 (`QueuePool limit of size 5 overflow 10 reached`)
after 30 s and 120 client timeouts at 40-70 s, and /healthz took 44 s to answer after it:
every one of anyio's 40 worker threads was blocked in the pool's checkout while the 15
checked-out connections belonged to requests waiting for a thread to run their next step.
"""
    Path(args.out).write_text(text)
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
