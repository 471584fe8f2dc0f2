"""Fixtures of the planning-service tests: real database files, real PostgreSQL schemas,
real worker and uvicorn processes.

PostgreSQL: the queue tests also run on PostgreSQL at ``PDE_TEST_POSTGRES_URL``
(default ``postgresql+psycopg://postgres@127.0.0.1:5432/test``), each test in a schema
of its own. With ``CI=true`` they are required and fail when the server is unreachable;
otherwise they are skipped with a message saying how to enable them.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import uuid
import warnings
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

# starlette's TestClient warns that it wants the httpx2 package; httpx is what the project installs
warnings.filterwarnings("ignore", message=r".*httpx2.*")

from fastapi.testclient import TestClient  # noqa: E402

from app.main import create_app  # noqa: E402
from app.settings import Settings  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
PG_DEFAULT = "postgresql+psycopg://postgres@127.0.0.1:5432/test"
EXPERIMENT_SMALL = {"scenario": "experiment", "optimizer": {"population": 40, "iterations": 10, "seed": 1}}


# ------------------------------------------------------------------ helpers
def wait_for(predicate, timeout: float, interval: float = 0.05, what: str = "condition"):
    """Poll ``predicate`` until it returns a truthy value; fail the test after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout} s waiting for {what}")
        time.sleep(interval)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def clean_env(**extra: str) -> dict[str, str]:
    """The test process's environment without any PDE_* / DATABASE_URL setting, plus ``extra``; also without
    the variables of an enclosing make (CI runs the suite under ``make test``, where a nested make would print
    "Entering directory" lines)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PDE_") and k != "DATABASE_URL"
           and k not in ("MAKELEVEL", "MAKEFLAGS", "MFLAGS", "MAKEOVERRIDES")}
    env["PYTHONUNBUFFERED"] = "1"
    env.update({k: str(v) for k, v in extra.items()})
    return env


def worker_env(url: str, **extra) -> dict[str, str]:
    base = dict(PDE_HEARTBEAT_S="0.5", PDE_POLL_S="0.1", PDE_PLANNER_THREADS="1", PDE_PROGRESS_INTERVAL_S="0.2",
                PDE_LOG_LEVEL="info")
    base.update(extra)
    return clean_env(DATABASE_URL=url, **base)


def settings_for(url: str, **kw) -> Settings:
    kw.setdefault("heartbeat_s", 0.5)
    return Settings(database_url=url, **kw)


class Proc:
    """A subprocess with its output in a log file."""

    def __init__(self, args: list[str], env: dict, log_path: Path, cwd: Path):
        self.args, self.log_path = args, log_path
        self._log = open(log_path, "wb")
        self.popen = subprocess.Popen(args, env=env, cwd=cwd, stdout=self._log, stderr=subprocess.STDOUT)
        self.pid = self.popen.pid

    def alive(self) -> bool:
        return self.popen.poll() is None

    def signal(self, sig) -> None:
        if self.alive():
            os.kill(self.pid, sig)

    def stop(self, timeout: float = 20.0) -> int:
        """SIGTERM, then wait; returns the exit code."""
        self.signal(signal.SIGTERM)
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
            pytest.fail(f"{self.args} did not stop within {timeout} s after SIGTERM:\n{self.output()}")

    def kill9(self) -> None:
        self.signal(signal.SIGKILL)
        self.popen.wait(10)

    def output(self) -> str:
        self._log.flush()
        return self.log_path.read_text(errors="replace")

    def close(self) -> None:
        if self.alive():
            self.popen.terminate()
            try:
                self.popen.wait(15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._log.close()


@pytest.fixture(scope="session", autouse=True)
def planner_kernels_cached():
    """The planner's numba kernels compiled once in this process, into numba's on-disk cache, before any test
    starts a worker: in a fresh checkout each worker would otherwise compile them itself (a minute or two)
    while the test waits for it under a timeout."""
    from worker.runner import warm_up_planner

    warm_up_planner(1)


@pytest.fixture
def spawn(tmp_path):
    """Start subprocesses that are stopped at the end of the test (even when it fails)."""
    procs: list[Proc] = []

    def start(args: list[str], env: dict, name: str) -> Proc:
        p = Proc(args, env, tmp_path / f"{name}-{len(procs)}.log", cwd=tmp_path)
        procs.append(p)
        return p

    yield start
    for p in reversed(procs):
        p.close()


@pytest.fixture
def start_worker(spawn):
    """``start_worker(url, **env)``: a real ``python -m worker`` process."""

    def start(url: str, *args: str, **env) -> Proc:
        return spawn([sys.executable, "-m", "worker", *args], worker_env(url, **env), "worker")

    return start


class Server:
    def __init__(self, proc: Proc, port: int):
        self.proc, self.port = proc, port
        self.url = f"http://127.0.0.1:{port}"
        self.client = httpx.Client(base_url=self.url, timeout=30)

    def close(self) -> None:
        self.client.close()


@pytest.fixture
def start_api(spawn):
    """``start_api(url, **env)``: uvicorn serving app.main:app on 127.0.0.1 on a free port."""
    servers: list[Server] = []

    def start(url: str, **env) -> Server:
        port = free_port()
        proc = spawn([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port", str(port),
                      "--log-level", "warning"], clean_env(DATABASE_URL=url, PDE_HEARTBEAT_S="0.5", **env), "api")
        server = Server(proc, port)
        servers.append(server)

        def up():
            if not proc.alive():
                pytest.fail(f"uvicorn exited:\n{proc.output()}")
            try:
                return server.client.get("/healthz").status_code in (200, 503)
            except httpx.TransportError:
                return False

        wait_for(up, 30, 0.1, "the API to answer")
        return server

    yield start
    for s in servers:
        s.close()


# ----------------------------------------------------------------- databases
@pytest.fixture(autouse=True)
def _no_service_env(monkeypatch):
    """Tests never pick up the developer's PDE_* settings or DATABASE_URL."""
    for k in list(os.environ):
        if k.startswith("PDE_") and k != "PDE_TEST_POSTGRES_URL" or k == "DATABASE_URL":
            monkeypatch.delenv(k)


@pytest.fixture
def sqlite_url(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'pde.db'}"


_pg_probe: dict[str, str | None] = {}


def _pg_error(base: str) -> str | None:
    if base not in _pg_probe:
        try:
            eng = create_engine(base, connect_args={"connect_timeout": 3})
            with eng.connect() as conn:
                conn.execute(text("SELECT 1"))
            eng.dispose()
            _pg_probe[base] = None
        except Exception as exc:  # unreachable, auth, missing driver...
            _pg_probe[base] = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
    return _pg_probe[base]


@pytest.fixture
def pg_url():
    """A PostgreSQL URL whose search_path is a fresh schema, dropped after the test."""
    base = os.environ.get("PDE_TEST_POSTGRES_URL", PG_DEFAULT)
    err = _pg_error(base)
    if err:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"PostgreSQL is required in CI (CI=true) but {base} is unreachable: {err}")
        pytest.skip(f"PostgreSQL not reachable at {base} ({err}); start a server there or set "
                    "PDE_TEST_POSTGRES_URL=postgresql+psycopg://user@host:port/db to run the PostgreSQL queue tests")
    schema = "pde_test_" + uuid.uuid4().hex[:12]
    admin = create_engine(base)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    url = make_url(base).update_query_dict({"options": f"-csearch_path={schema}"}).render_as_string(
        hide_password=False)
    try:
        yield url
    finally:
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request) -> str:
    """The queue tests run on both backends."""
    return request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "pg_url")


@pytest.fixture
def client(sqlite_url):
    """httpx (TestClient) against the ASGI app on a fresh SQLite file."""
    app = create_app(settings_for(sqlite_url))
    with TestClient(app) as c:
        yield c
