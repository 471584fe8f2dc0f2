"""The SQLite file guard: the API never silently serves a deleted or replaced database as an empty one.

At start (after the migration) the guard opens the database file and keeps that
connection, the *anchor*, for the life of the API. Before every piece of database work
it compares the file at the database path with the one it anchored (device and inode,
one ``stat``). When they differ:

- the path is missing, or holds an empty database (no tables, or the service's schema
  without a single plan) while the anchored file has plans: the anchored file's
  content, still readable through the open anchor, is copied back to the path (SQLite's
  online backup) and the service carries on with nothing lost;
- the path holds the service's schema with plans (an operator restored a backup): it
  is adopted;
- the path holds some other database: the guard does not touch it and every request
  answers 503 naming it, until the file is moved away (then the data is restored) or
  the service is restarted.

Pooled connections to the old file are replaced at their next checkout (:mod:`app.db`),
workers included, so no process keeps writing into a file nobody can open any more.
"""
from __future__ import annotations

import logging
import os
import sqlite3
import threading
import urllib.parse
from datetime import datetime, timezone

from .db import file_id, sqlite_connect

log = logging.getLogger(__name__)

SERVICE_TABLES = {"plans", "plan_attempts", "uploads", "workers", "alembic_version"}


class DatabaseFault(Exception):
    """The database cannot be used as it is; ``kind`` names the fault (the API answers 503)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind, self.message = kind, message


def _contents(conn: sqlite3.Connection) -> tuple[set[str], int | None]:
    """(user tables, number of plans or None without a plans table) of a database."""
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table' "
                                         "AND name NOT LIKE 'sqlite_%'")}
    plans = conn.execute("SELECT count(*) FROM plans").fetchone()[0] if "plans" in tables else None
    return tables, plans


class SqliteFileGuard:
    def __init__(self, path: str, busy_timeout_s: float = 30.0):
        self.path = os.path.abspath(path)
        self.busy_timeout_s = busy_timeout_s
        self._lock = threading.Lock()
        self._anchor: sqlite3.Connection | None = None
        self._file_id: tuple[int, int] | None = None
        self.fault: DatabaseFault | None = None
        #: what the guard last did (a restore or an adoption), for /healthz
        self.note: str | None = None

    # ------------------------------------------------------------ life
    def start(self) -> None:
        """Anchor the file now at the path (call after the migration created it)."""
        with self._lock:
            self._anchor_path()

    def close(self) -> None:
        with self._lock:
            if self._anchor is not None:
                self._anchor.close()
                self._anchor = None

    def _anchor_path(self) -> None:
        if self._anchor is not None:
            self._anchor.close()
        self._anchor = sqlite_connect(self.path, self.busy_timeout_s)
        _contents(self._anchor)  # opens the WAL: the anchor can read every committed transaction from now on
        self._file_id = file_id(self.path)
        self.fault = None

    # ------------------------------------------------------------ check
    def check(self) -> None:
        """Raise :class:`DatabaseFault` while the path does not lead to usable service data."""
        if self._anchor is None or (self.fault is None and file_id(self.path) == self._file_id):
            return  # fast path: one stat
        with self._lock:
            if file_id(self.path) != self._file_id or self.fault is not None:
                self._resolve()
            if self.fault is not None:
                raise self.fault

    def _resolve(self) -> None:
        now = datetime.now(timezone.utc).isoformat(timespec="seconds")
        anchor = self._anchor
        assert anchor is not None  # _resolve runs only while the guard holds its copy open
        try:
            old_tables, old_plans = _contents(anchor)
        except sqlite3.Error as exc:  # pragma: no cover - the open file itself failed
            self.fault = DatabaseFault("replaced", f"database file {self.path} was deleted or replaced, and the "
                                                   f"copy this server had open cannot be read ({exc})")
            return
        if not os.path.exists(self.path):
            what, tables, plans = "deleted", set[str](), None
        else:
            try:
                probe = sqlite_connect(self.path, self.busy_timeout_s)
                try:
                    tables, plans = _contents(probe)
                finally:
                    probe.close()
            except sqlite3.DatabaseError as exc:
                self.fault = DatabaseFault("replaced", f"database file {self.path} was replaced by a file that is "
                                                       f"not a readable SQLite database ({exc}); move it away to "
                                                       "restore the service's data")
                return
            what = "replaced by an empty database"
        foreign = tables - SERVICE_TABLES
        if foreign:
            self.fault = DatabaseFault(
                "replaced", f"database file {self.path} was replaced by another database (tables: "
                            f"{', '.join(sorted(foreign))}); the server does not touch it: move it away to restore "
                            f"the service's {old_plans or 0} plan(s), or restart to use it")
            return
        if plans:  # the service's schema with plans: an operator put a database there on purpose
            log.warning("database file %s was replaced by another service database (%d plans); using it",
                        self.path, plans)
            self._anchor_path()
            self.note = f"{now}: {self.path} was replaced by a database with {plans} plan(s); now serving it"
            return
        if old_plans is None and not tables:
            self.fault = DatabaseFault("no_schema", f"database file {self.path} has no schema; restart the "
                                                    "service to create it")
            return
        # empty (or missing): nothing there can be lost; put the service's data back
        dest = sqlite3.connect("file:" + urllib.parse.quote(self.path) + "?mode=rwc", uri=True,
                               timeout=self.busy_timeout_s)
        try:
            anchor.backup(dest)
        finally:
            dest.close()
        log.warning("database file %s was %s; restored %s plan(s) from the file this server had open",
                    self.path, what, old_plans or 0)
        self._anchor_path()
        self.note = f"{now}: {self.path} was {what}; restored its {old_plans or 0} plan(s) from the copy this " \
                    "server had open"
