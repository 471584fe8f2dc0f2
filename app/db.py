"""Engine, sessions and schema migration.

SQLite (the default) runs in WAL mode with a busy timeout so the API and several
worker processes can share one file; PostgreSQL is used as is. The schema is owned by
the Alembic migrations in ``app/migrations`` and applied by :func:`migrate` at start
(API and worker both call it; a lock makes concurrent starts safe).

Pooled connections never outlive a fault (:mod:`app.dbfaults`): a connection that hit a
read-only database, or an I/O or connection error, is thrown away with every connection
opened before it; a SQLite connection opened while its file was not writable, or to a
file that has since been deleted or replaced, is replaced at its next checkout. At run
time a SQLite file is opened ``mode=rw``: a deleted database is never silently recreated
empty (only :func:`migrate`, at start, creates it).

The API runs every piece of database work through a :class:`Database`: one call in one
thread with a session of its own, so a pooled connection is never held while its
request waits for a thread, and at most ``pool_size`` calls run at once (the rest wait
as coroutines, holding neither a thread nor a connection).
"""
from __future__ import annotations

import contextlib
import fcntl
import logging
import os
import sqlite3
import urllib.parse
from functools import lru_cache, partial
from pathlib import Path
from typing import Any, Callable, TypeVar

import anyio
import anyio.to_thread
from sqlalchemy import create_engine, event, text
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.exc import DisconnectionError
from sqlalchemy.orm import Session, sessionmaker
from sqlalchemy.pool import NullPool, QueuePool

from . import dbfaults

log = logging.getLogger(__name__)

MIGRATIONS = Path(__file__).resolve().parent / "migrations"
_PG_MIGRATION_LOCK = 0x5044_4553  # "PDES": pg_advisory_xact_lock key
T = TypeVar("T")


def sqlite_path(url: str) -> str | None:
    """The file of a SQLite URL (None for other databases and in-memory SQLite)."""
    u = make_url(url)
    if u.get_backend_name() != "sqlite" or not u.database or u.database == ":memory:":
        return None
    return u.database


def file_id(path: str) -> tuple[int, int] | None:
    """(device, inode) of ``path``, None when it does not exist: a replaced file has a new one."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    return st.st_dev, st.st_ino


def sqlite_writable(path: str) -> bool:
    """Whether this process may write the database file, its WAL files and (to create them) its directory."""
    files = [path] + [path + s for s in ("-wal", "-shm") if os.path.exists(path + s)]
    return all(os.access(f, os.W_OK) for f in files) and os.access(os.path.dirname(path) or ".", os.W_OK)


def sqlite_connect(path: str, busy_timeout_s: float) -> sqlite3.Connection:
    """A connection to an existing SQLite file (``mode=rw``: a missing file is an error, never created)."""
    uri = "file:" + urllib.parse.quote(os.path.abspath(path)) + "?mode=rw"
    return sqlite3.connect(uri, uri=True, timeout=busy_timeout_s, check_same_thread=False)


def make_engine(url: str, *, busy_timeout_s: float = 30.0, pool_size: int = 5, pool_timeout_s: float = 30.0,
                fresh_connections: bool = False) -> Engine:
    """An engine for ``url``.

    pool_size: connections kept open (SQLite and PostgreSQL alike), no overflow beyond it;
    pool_timeout_s: how long a checkout waits for one. fresh_connections: no pool at all,
    every checkout opens a new connection (the health check: it must see the database as
    a new connection would). Creates the directory of a SQLite file, never the file.
    """
    u = make_url(url)
    pool = dict(poolclass=NullPool) if fresh_connections else dict(
        poolclass=QueuePool, pool_size=max(1, int(pool_size)), max_overflow=0, pool_timeout=pool_timeout_s)
    if u.get_backend_name() == "sqlite":
        path = sqlite_path(url)
        if path is None:  # in-memory: one shared connection is the only way it is one database
            return create_engine(u, connect_args={"timeout": busy_timeout_s})
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(u, creator=partial(sqlite_connect, path, busy_timeout_s), **pool)

        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_conn, record):  # pragma: no cover - exercised by every test
            # what this connection is: which file (a replaced file has another inode), and whether
            # SQLite could open it for writing (if not, it silently opened it read-only)
            writable_before = sqlite_writable(path)
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute(f"PRAGMA busy_timeout={int(busy_timeout_s * 1000)}")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()
            record.info["file_id"] = file_id(path)
            record.info["read_only"] = not (writable_before and sqlite_writable(path))

        @event.listens_for(engine, "checkout")
        def _sqlite_still_good(dbapi_conn, record, proxy):
            if record.info.get("file_id") != file_id(path):
                raise DisconnectionError(f"database file {path} was deleted or replaced since this connection "
                                         "opened it")
            if record.info.get("read_only") and sqlite_writable(path):
                raise DisconnectionError("connection opened while the database was read-only; it is writable again")

    else:
        engine = create_engine(u, pool_pre_ping=True, **pool)
    dbfaults.install(engine)
    return engine


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


class DatabaseBusy(Exception):
    """No database slot became free within the wait limit (the API answers 503)."""

    def __init__(self, waited_s: float, slots: int):
        super().__init__(f"the server is busy: no database slot (of {slots}) came free within {waited_s:g} s "
                         "(PDE_DB_WAIT_S); retry shortly")
        self.waited_s = waited_s


class Database:
    """How the API uses its engine: ``await database.run(fn, *args)`` calls ``fn(session, *args)``.

    Each call runs in one worker thread with a session that is opened, used and closed
    there, so a request holds a pooled connection only while its own code runs. At most
    ``slots`` calls run at once (= the pool size: a checkout never waits); a request that
    cannot get a slot within ``wait_s`` seconds gets :class:`DatabaseBusy`. ``before``
    (if given) runs in the thread before each call: the SQLite file guard.
    """

    def __init__(self, engine: Engine, *, slots: int, wait_s: float, before: Callable[[], None] | None = None):
        self.engine = engine
        self.sessionmaker = make_sessionmaker(engine)
        self.slots = max(1, int(slots))
        self.wait_s = float(wait_s)
        self.before = before
        self._gate: anyio.CapacityLimiter | None = None
        self._threads: anyio.CapacityLimiter | None = None
        self._waiting = 0

    @property
    def waiting(self) -> int:
        """Calls waiting for a slot right now."""
        return self._waiting

    @property
    def running(self) -> int:
        return int(self._gate.borrowed_tokens) if self._gate is not None else 0

    def _limiters(self) -> tuple[anyio.CapacityLimiter, anyio.CapacityLimiter]:
        if self._gate is None:  # anyio limiters belong to the running event loop: made on first use
            self._gate, self._threads = anyio.CapacityLimiter(self.slots), anyio.CapacityLimiter(self.slots)
        assert self._threads is not None
        return self._gate, self._threads

    def call(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(session, *args, **kwargs)`` in this thread, with a session of its own."""
        if self.before is not None:
            self.before()
        for attempt in (1, 2):
            try:
                with self.sessionmaker() as db:
                    return fn(db, *args, **kwargs)
            except Exception as exc:
                # a connection that turned out read-only has been thrown away (app.dbfaults);
                # nothing was written, so the same work on a fresh connection is safe
                if attempt == 1 and dbfaults.retry_on_fresh_connection(exc):
                    log.warning("database: %s; retrying on a fresh connection", dbfaults.describe(exc))
                    continue
                raise
        raise AssertionError("unreachable")  # pragma: no cover

    async def run(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        gate, threads = self._limiters()
        self._waiting += 1
        try:
            with anyio.fail_after(self.wait_s):
                await gate.acquire()
        except TimeoutError:
            raise DatabaseBusy(self.wait_s, self.slots) from None
        finally:
            self._waiting -= 1
        try:
            return await anyio.to_thread.run_sync(partial(self.call, fn, *args, **kwargs), limiter=threads)
        finally:
            gate.release()

    def dispose(self) -> None:
        self.engine.dispose()


@contextlib.contextmanager
def _file_lock(path: str):
    with open(path, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _alembic_config(connection):
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    cfg.attributes["connection"] = connection
    return cfg


def migrate(engine: Engine) -> None:
    """Bring the database schema to the newest migration (idempotent, concurrency-safe).

    Creates a missing SQLite file: the only place that does (a service that is running
    never recreates a deleted database).
    """
    logging.getLogger("alembic").setLevel(logging.WARNING)  # (its INFO lines are noise at every start)
    from alembic import command

    path = sqlite_path(str(engine.url))
    lock = _file_lock(path + ".migrate.lock") if path else contextlib.nullcontext()
    with lock:
        if path and not os.path.exists(path):
            os.close(os.open(path, os.O_CREAT | os.O_WRONLY, 0o644))
        with engine.begin() as conn:
            if conn.dialect.name == "postgresql":
                conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_MIGRATION_LOCK})
            command.upgrade(_alembic_config(conn), "head")
    log.debug("database schema at head (%s)", engine.url.render_as_string(hide_password=True))


@lru_cache(maxsize=1)
def head_revision() -> str:
    """The newest migration's revision id (what ``alembic_version`` holds once migrated)."""
    from alembic.script import ScriptDirectory

    head = ScriptDirectory.from_config(_alembic_config(None)).get_current_head()
    assert head is not None, "app/migrations has no migration"
    return head


def database_label(url: str) -> str:
    u = make_url(url)
    return u.render_as_string(hide_password=True) if u.get_backend_name() != "sqlite" else \
        f"sqlite:///{os.path.abspath(u.database) if u.database else ':memory:'}"

