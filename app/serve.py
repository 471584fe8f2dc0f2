"""``pde-search serve``: the API (uvicorn) and the worker process(es) together, on the embedded defaults.

SQLite file under ./data (``DATABASE_URL`` to change), 127.0.0.1:8000, one worker
process using every core. Ctrl-C or SIGTERM stops the API, then asks the worker to
hand back any running plan and waits for it.
"""
from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
from typing import Any

from pydantic import ValidationError
from sqlalchemy.engine import make_url

from .db import database_label, make_engine, migrate, sqlite_path
from .settings import ConfigurationError, Settings, settings_error

log = logging.getLogger("pde_search.serve")


def _absolute_url(url: str) -> str:
    """SQLite URLs with an absolute path, so the worker opens the same file whatever its cwd."""
    path = sqlite_path(url)
    if path and not os.path.isabs(path):
        return make_url(url).set(database=os.path.abspath(path)).render_as_string(hide_password=False)
    return url


def serve(host: str | None = None, port: int | None = None, workers: int | None = None) -> int:
    import uvicorn

    from .main import create_app

    given = (("host", host), ("port", port), ("worker_processes", workers))
    overrides: dict[str, Any] = {k: v for k, v in given if v is not None}
    try:
        settings = Settings(**overrides)
    except ValidationError as exc:
        print(f"pde-search serve: {settings_error(exc)}", file=sys.stderr)
        return 2
    try:
        settings.check_read_protection()
        settings.check_dem()
    except ConfigurationError as exc:
        print(f"pde-search serve: {exc}", file=sys.stderr)
        return 2
    settings.database_url = _absolute_url(settings.database_url)
    logging.basicConfig(level=settings.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s[%(process)d]: %(message)s")

    engine = make_engine(settings.database_url, busy_timeout_s=settings.sqlite_busy_timeout_s)
    migrate(engine)
    engine.dispose()

    env = dict(os.environ, DATABASE_URL=settings.database_url, PDE_WORKER_PROCESSES=str(settings.worker_processes))
    cmd = [sys.executable, "-m", "worker", "--parent-pid", str(os.getpid())]
    stopping = threading.Event()
    lock = threading.Lock()

    def start_worker() -> subprocess.Popen:
        # own session: a terminal's Ctrl-C reaches only this process, which stops the worker in order
        p = subprocess.Popen(cmd, env=env, start_new_session=True)
        log.info("serve: worker pid %d (%d process(es)), database %s", p.pid, settings.worker_processes,
                 database_label(settings.database_url))
        return p

    worker = start_worker()

    def watchdog() -> None:  # a worker that dies (OOM, kill -9) is started again
        nonlocal worker
        while not stopping.wait(1.0):
            with lock:
                if stopping.is_set() or worker.poll() is None:
                    continue
                log.error("serve: worker pid %d exited with code %s; starting a new one", worker.pid,
                          worker.returncode)
                worker = start_worker()
            stopping.wait(5.0)  # no tight restart loop

    threading.Thread(target=watchdog, name="worker-watchdog", daemon=True).start()

    received: list[int] = []

    def note(signum, _frame):  # uvicorn re-raises the signal it handled once it has shut down
        received.append(signum)

    previous = {s: signal.signal(s, note) for s in (signal.SIGINT, signal.SIGTERM)}
    server = uvicorn.Server(uvicorn.Config(create_app(settings), host=settings.host, port=settings.port,
                                           log_level=settings.log_level.lower()))
    code = 0
    try:
        server.run()
        if not server.started:
            code = 1
    except SystemExit as exc:  # uvicorn exits when it cannot bind
        code = int(exc.code or 1)
    finally:
        with lock:
            stopping.set()
        if worker.poll() is None:
            worker.send_signal(signal.SIGTERM)
        try:
            worker.wait(timeout=max(30.0, settings.lease_s))
        except subprocess.TimeoutExpired:
            log.error("serve: worker did not stop in time; killing it")
            worker.kill()
            worker.wait()
        for s, h in previous.items():
            signal.signal(s, h)
    log.info("serve: stopped")
    return code
