"""What a database error means for the service: a fault with a name, and what to do with the connection.

- ``read_only``: the database refused a write (SQLite ``SQLITE_READONLY``: the file was
  not writable when the connection opened it; PostgreSQL 25006, e.g. a standby or
  ``default_transaction_read_only``). Such a connection stays read-only for its whole
  life, so it is thrown away together with every pooled connection opened before it.
- ``disk_full`` (``SQLITE_FULL``, PostgreSQL 53100), ``busy`` (locked beyond the busy
  timeout), ``io_error`` / ``cannot_open`` (file gone or unreadable: connection thrown
  away), ``no_schema`` (a table is missing: the database was replaced or never
  migrated), ``unreachable`` (connection lost / refused: thrown away).

The API answers these with 503 naming the fault (never 500): the service is fine, its
database is not.
"""
from __future__ import annotations

from sqlalchemy import event
from sqlalchemy.engine import Engine
from sqlalchemy.exc import DBAPIError, DisconnectionError
from sqlalchemy.exc import TimeoutError as PoolTimeout

_SQLITE = {8: "read_only", 13: "disk_full", 5: "busy", 6: "busy", 10: "io_error", 14: "cannot_open", 11: "corrupt",
           26: "corrupt"}
_PG = {"25006": "read_only", "53100": "disk_full", "42P01": "no_schema", "3F000": "no_schema", "55P03": "busy",
       "57014": "busy"}
#: faults after which a connection is not trusted again
DISCARD = {"read_only", "io_error", "cannot_open", "unreachable", "corrupt"}

MESSAGES = {
    "read_only": "the database is read-only (the file or its directory is not writable, or the server refuses "
                 "writes)",
    "disk_full": "the disk of the database is full",
    "busy": "the database is locked by another writer beyond the busy timeout",
    "io_error": "the database had an I/O error",
    "cannot_open": "the database file cannot be opened (deleted, or its directory is not accessible)",
    "no_schema": "the database has no schema (a table is missing: replaced by an empty database, or never migrated)",
    "unreachable": "the database server cannot be reached",
    "corrupt": "the database file is corrupt or not a database",
    "pool_timeout": "no database connection came free in time",
}


def fault_of(exc: BaseException) -> str | None:
    """The fault an exception from SQLAlchemy or a DBAPI driver stands for, or None."""
    if isinstance(exc, PoolTimeout):
        return "pool_timeout"
    if isinstance(exc, DisconnectionError):
        return "unreachable"
    orig = exc.orig if isinstance(exc, DBAPIError) else exc
    code = getattr(orig, "sqlite_errorcode", None)
    if code is not None:
        if code & 0xFF in _SQLITE:
            return _SQLITE[code & 0xFF]
        if "no such table" in str(orig):
            return "no_schema"
        return None
    state = getattr(orig, "sqlstate", None) or getattr(getattr(orig, "diag", None), "sqlstate", None)
    if state:
        if state in _PG:
            return _PG[state]
        if state.startswith("08") or state.startswith("57P"):
            return "unreachable"
        return None
    if isinstance(exc, DBAPIError) and exc.connection_invalidated:
        return "unreachable"
    return None


def describe(exc: BaseException) -> str:
    """One line for logs and 503 bodies: the fault, and the driver's own words."""
    fault = fault_of(exc)
    orig = exc.orig if isinstance(exc, DBAPIError) else exc
    words = str(orig).splitlines()[0] if str(orig) else type(orig).__name__
    return f"{MESSAGES.get(fault, 'database error')} ({words})"


def retry_on_fresh_connection(exc: BaseException) -> bool:
    """A read-only refusal happens before anything is written: the work may be redone on a new connection."""
    return fault_of(exc) == "read_only"


def install(engine: Engine) -> None:
    """Throw away connections that hit a fault they cannot recover from (and every older pooled one)."""

    @event.listens_for(engine, "handle_error")
    def _discard_bad_connections(context):
        if fault_of(context.original_exception) in DISCARD:
            context.is_disconnect = True
