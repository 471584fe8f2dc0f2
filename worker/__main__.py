"""``python -m worker`` / ``pde-search-worker``: run queued plans until SIGTERM or SIGINT.

With ``--processes 1`` (the default) the worker loop runs in this process. With more,
this process supervises that many worker processes (multiprocessing, spawn): it
restarts one that dies, and on SIGTERM/SIGINT tells each to stop claiming and hand
its running plan back, then waits for them.
"""
from __future__ import annotations

import argparse
import logging
import multiprocessing as mp
import os
import signal
import sys
import time

from pydantic import ValidationError

from app.settings import settings_error
from worker.runner import child_main, run_one, settings_with, setup_logging

log = logging.getLogger("worker")


def supervise(overrides: dict, processes: int, level: str, parent_pid: int | None = None) -> int:
    ctx = mp.get_context("spawn")  # never fork a process that may hold numba's thread pool
    stopping = False

    def stop(signum, _frame):
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)

    def start(i: int):
        # the target lives in worker.runner: spawn cannot re-import a -m __main__ module
        p = ctx.Process(target=child_main, args=(overrides, os.getpid(), level), name=f"pde-worker-{i}")
        p.start()
        log.info("supervisor: started worker process %d (pid %d)", i, p.pid)
        return p, time.monotonic()

    children = [start(i) for i in range(processes)]
    try:
        while not stopping:
            if parent_pid is not None and os.getppid() != parent_pid:
                log.warning("supervisor: parent process %s is gone; stopping", parent_pid)
                break
            for i, (p, t_start) in enumerate(children):
                if p.is_alive() or stopping:
                    continue
                log.error("supervisor: worker process %d (pid %d) exited with code %s; restarting", i, p.pid,
                          p.exitcode)
                if time.monotonic() - t_start < 5.0:
                    time.sleep(5.0)  # crash loop: do not spin
                children[i] = start(i)
            time.sleep(0.2)
    finally:
        for p, _ in children:
            if p.is_alive():
                os.kill(p.pid, signal.SIGTERM)
        deadline = time.monotonic() + 60.0
        for p, _ in children:
            p.join(max(0.1, deadline - time.monotonic()))
            if p.is_alive():
                log.error("supervisor: worker pid %d did not stop; killing it", p.pid)
                p.kill()
                p.join(5)
    log.info("supervisor: all worker processes stopped")
    return 0


def check(settings) -> int:
    """``--check``: 0 when a worker process on this host has a fresh heartbeat (a container's health check)."""
    import socket

    from app import store
    from app.db import make_engine, make_sessionmaker

    host = socket.gethostname()
    engine = make_engine(settings.database_url, busy_timeout_s=min(5.0, settings.sqlite_busy_timeout_s))
    try:
        with make_sessionmaker(engine)() as db:
            mine = [w for w in store.live_workers(db, settings.worker_timeout_s) if w.hostname == host]
    except Exception as exc:  # no database, no table yet: not healthy
        print(f"pde-search-worker: unhealthy: cannot read the workers table: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return 1
    finally:
        engine.dispose()
    if not mine:
        print(f"pde-search-worker: unhealthy: no worker on {host} has a heartbeat in the last "
              f"{settings.worker_timeout_s:g} s", file=sys.stderr)
        return 1
    print(f"pde-search-worker: ok: {len(mine)} worker(s) on {host}: "
          + ", ".join(f"{w.id} {w.state}" for w in mine))
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="pde-search-worker", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--processes", type=int, default=None, help="worker processes (default PDE_WORKER_PROCESSES=1)")
    ap.add_argument("--threads", type=int, default=None,
                    help="planner threads per process (default PDE_PLANNER_THREADS, else cores // processes)")
    ap.add_argument("--parent-pid", type=int, default=None, help="stop when this parent process is gone")
    ap.add_argument("--log-level", default=None, help="default PDE_LOG_LEVEL (info)")
    ap.add_argument("--check", action="store_true",
                    help="health check: exit 0 when a worker on this host has a heartbeat younger than "
                         "PDE_WORKER_TIMEOUT_S, 1 otherwise (starts no worker)")
    args = ap.parse_args(argv)

    overrides: dict = {}
    if args.processes is not None:
        if args.processes < 1:
            ap.error("--processes must be >= 1")
        overrides["worker_processes"] = args.processes
    if args.threads is not None:
        if args.threads < 1:
            ap.error("--threads must be >= 1")
        overrides["planner_threads"] = args.threads
    try:
        settings = settings_with(overrides)
    except ValidationError as exc:
        print(f"pde-search-worker: {settings_error(exc)}", file=sys.stderr)
        return 2
    if args.check:
        return check(settings)
    level = args.log_level or settings.log_level
    setup_logging(level)

    from app.db import make_engine, migrate

    engine = make_engine(settings.database_url, busy_timeout_s=settings.sqlite_busy_timeout_s)
    migrate(engine)
    engine.dispose()
    if settings.worker_processes == 1:
        return run_one(overrides, args.parent_pid, level)
    return supervise(overrides, settings.worker_processes, level, args.parent_pid)


if __name__ == "__main__":
    sys.exit(main())
