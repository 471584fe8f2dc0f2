"""All service settings in one pydantic-settings class (environment prefix ``PDE_``).

``DATABASE_URL`` (no prefix) selects the database; everything else is ``PDE_<NAME>``,
e.g. ``PDE_API_TOKEN``, ``PDE_PORT``, ``PDE_WORKER_PROCESSES``.
"""
from __future__ import annotations

import ipaddress
import os
from functools import lru_cache
from typing import Literal

from pydantic import AliasChoices, Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

DEFAULT_DATABASE_URL = "sqlite:///./data/pde_search.db"


def available_cores() -> int:
    """CPU cores this process may run on (affinity-aware)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="PDE_", extra="ignore", populate_by_name=True)

    # --- storage
    database_url: str = Field(
        DEFAULT_DATABASE_URL,
        validation_alias=AliasChoices("DATABASE_URL", "PDE_DATABASE_URL", "database_url"),
        description="SQLAlchemy URL; default a SQLite file under ./data. "
        "PostgreSQL: postgresql+psycopg://user@host:5432/db",
    )
    sqlite_busy_timeout_s: float = Field(30.0, gt=0, description="SQLite busy timeout (s)")
    db_pool_size: int = Field(4, ge=1, le=1000, description="database connections the API keeps open; also how "
                              "many pieces of database work run at once (the rest wait without a thread)")
    db_wait_s: float = Field(10.0, gt=0, description="how long a request waits for a database slot before it "
                             "gets 503 (server busy)")
    min_free_disk_mb: float = Field(64.0, ge=0, description="/healthz reports 503 (disk full) when the SQLite "
                                    "database's file system has less free space than this (MiB)")

    # --- API
    host: str = Field("127.0.0.1", description="bind address of `pde-search serve`")
    port: int = Field(8000, ge=0, le=65535)
    api_token: SecretStr = Field(SecretStr(""), description="when set, creating/cancelling/uploading "
                                 "needs `Authorization: Bearer <token>` (and reading, see protect_reads)")
    protect_reads: Literal["auto", "on", "off"] = Field(
        "auto", description="reads (plans, GeoJSON, mission files, plan lists) need the token too: on, off, or "
        "auto = on whenever the server binds to anything but loopback (PDE_HOST); /healthz stays open")
    api_concurrency: int = Field(16, ge=1, le=100_000, description="requests the API works on at once; more "
                                 "wait for a slot before any of their work starts (answered in arrival order), so "
                                 "that /healthz does not queue behind a whole burst's work (MAVLink uploads and "
                                 "flight logs take no slot)")
    api_threads: int = Field(4, ge=1, le=1000, description="threads of the API's request work besides the "
                             "database's (checking and building a plan request, mission files); more such work "
                             "waits without a thread, so that the event loop, /healthz's included, keeps its "
                             "share of the interpreter under a burst")
    max_body_bytes: int = Field(64 * 1024, ge=1, description="largest accepted request body (bytes) -> 413")
    max_log_bytes: int = Field(64 * 1024 * 1024, ge=1, description="largest flight log accepted by POST "
                               "/searches/{id}/sorties/{n}/log (bytes) -> 413")
    log_parse_timeout_s: float = Field(60.0, gt=0, le=3600, description="a flight log is parsed in a child process "
                                       "killed after this long (s) -> 422 naming log")
    log_parse_workers: int = Field(2, ge=1, le=64, description="flight logs parsed at once (child processes); "
                                   "more uploads wait for a slot")
    compute_budget: float = Field(
        2.0e10, gt=0,
        description="largest looks x population x (iterations + 1) x runs per look accepted (-> 422); a run is "
        "a look's covered cells on one grid row, about (footprint extent across rows) / cell per look",
    )
    iteration_budget: float = Field(
        2.0e9, gt=0,
        description="largest looks x population x runs per look of one iteration (-> 422); keeps "
        "every iteration far shorter than the lease",
    )
    log_level: str = "info"

    # --- worker / queue
    worker_processes: int = Field(1, ge=1, description="worker processes started by `python -m worker`")
    worker_nice: int = Field(10, ge=0, le=19, description="CPU priority a worker process lowers itself by (Unix "
                             "nice): planning is batch work, so the API and /healthz stay responsive on the same "
                             "machine; 0 keeps the priority")
    planner_threads: int | None = Field(
        None, ge=1, description="numba threads per worker process; default cores // worker_processes")
    lease_s: float = Field(60.0, gt=0, description="job lease (s); renewed every lease_s/3 while running")
    max_attempts: int = Field(3, ge=1, description="failed runs (error or lost lease) after which a plan is failed")
    heartbeat_s: float = Field(5.0, gt=0, description="worker heartbeat period (s)")
    worker_timeout_s: float | None = Field(
        None, gt=0, description="a worker is alive when its heartbeat is younger than this; default 3 x heartbeat_s")
    poll_s: float = Field(0.5, gt=0, description="idle worker's queue poll period (s)")
    progress_interval_s: float = Field(1.0, ge=0, description="progress is written at most this often (s)")
    cancel_poll_s: float = Field(0.1, ge=0, description="a running plan checks for cancellation at most this often")

    # --- the map page at /
    tile_url: str = Field("", description="background map tiles for the page, a Leaflet URL template such as "
                          "http://tiles.local/{z}/{x}/{y}.png (a tile server on the team's network); empty: no tiles, "
                          "a plain background with a metre grid, so the page needs no network")
    tile_attribution: str = Field("", description="attribution shown with the tiles")

    # --- terrain (issue 24)
    dem_path: str = Field("", description="a DEM the plans are checked against: a GeoTIFF (elevations in metres, any "
                          "CRS pyproj can transform WGS84 into) or a folder of SRTM .hgt tiles, read from local files "
                          "(no network; files up to 512 MB). With it every plan keeps uav.min_clearance_m above the "
                          "highest ground under its area (422 otherwise) and reports the clearance along its flown "
                          "track; empty: flat ground at the take-off height (docs/service.md, Terrain)")

    # --- vehicles (MAVLink upload, issue 4)
    vehicles: str = Field("", description="vehicles the server may talk to: `name=connection;name2=connection2`")

    @model_validator(mode="after")
    def _derived(self) -> "Settings":
        if self.planner_threads is None:
            self.planner_threads = max(1, available_cores() // self.worker_processes)
        if self.worker_timeout_s is None:
            self.worker_timeout_s = 3.0 * self.heartbeat_s
        return self

    @property
    def token(self) -> str:
        return self.api_token.get_secret_value()

    @property
    def loopback_only(self) -> bool:
        """Whether ``host`` is a loopback address (only this machine can connect)."""
        if self.host.strip().lower() == "localhost":
            return True
        try:
            return ipaddress.ip_address(self.host.strip().strip("[]")).is_loopback
        except ValueError:  # a host name other than localhost, or "" (every interface)
            return False

    @property
    def reads_protected(self) -> bool:
        """Whether every read route needs the token (PDE_PROTECT_READS, auto: unless bound to loopback)."""
        return self.protect_reads == "on" or (self.protect_reads == "auto" and not self.loopback_only)

    def check_read_protection(self) -> None:
        """Refuse a configuration that would serve protected reads without a token to check them against."""
        if self.reads_protected and not self.token:
            why = ("PDE_PROTECT_READS=on" if self.protect_reads == "on" else
                   f"the server binds to {self.host!r}, not loopback (PDE_PROTECT_READS=auto)")
            raise ConfigurationError(
                f"reads must be protected ({why}) but PDE_API_TOKEN is not set: set PDE_API_TOKEN to a secret, "
                "or PDE_PROTECT_READS=off to let anyone who can reach the server read every plan")

    def check_dem(self) -> None:
        """Refuse a PDE_DEM_PATH that points at nothing readable (missing, not a raster, a CRS it cannot use,
        too large): the server would otherwise refuse every plan."""
        if not self.dem_path:
            return
        from pde_search.errors import InvalidParameter
        from pde_search.terrain import Dem

        try:
            Dem(self.dem_path, field="PDE_DEM_PATH")
        except InvalidParameter as exc:
            raise ConfigurationError(f"PDE_DEM_PATH: {exc.reason}") from None

    def vehicle_map(self) -> dict[str, str]:
        """``PDE_VEHICLES`` parsed: ``{"solo": "udpout:192.168.1.10:14550", ...}``.

        Entries are separated by ``;`` and split at the first ``=``; blank entries are
        ignored. Raises ValueError on an entry without a name or a connection.
        """
        out: dict[str, str] = {}
        for entry in self.vehicles.split(";"):
            entry = entry.strip()
            if not entry:
                continue
            name, sep, conn = entry.partition("=")
            name, conn = name.strip(), conn.strip()
            if not sep or not name or not conn:
                raise ValueError(f"PDE_VEHICLES entry {entry!r} must look like name=connection")
            out[name] = conn
        return out


class ConfigurationError(ValueError):
    """Settings that parse but cannot be served safely (a clear message, no traceback)."""


def settings_error(exc) -> str:
    """A one-line description of a pydantic ValidationError of the settings (for command lines)."""
    parts = []
    for e in exc.errors():
        name = ".".join(str(p) for p in e.get("loc", ()))
        env = "DATABASE_URL" if name == "database_url" else f"PDE_{name.upper()}"
        parts.append(f"{env}: {e.get('msg')} (got {e.get('input')!r})")
    return "invalid setting: " + "; ".join(parts)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """The process's settings, read once from the environment.

    Use it as a FastAPI dependency (``Depends(get_settings)``): ``create_app(settings)``
    overrides it so every route of that app sees the app's own settings.
    """
    return Settings()
