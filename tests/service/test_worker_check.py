"""``python -m worker --check``: the worker container's own health check."""
from __future__ import annotations

import subprocess
import sys

from .conftest import wait_for, worker_env


def check(url: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "worker", "--check"], capture_output=True, text=True, timeout=60,
                          env=worker_env(url, **env))


def test_check_follows_the_heartbeat_of_this_hosts_worker(start_worker, sqlite_url):
    r = check(sqlite_url)
    assert r.returncode == 1 and "unhealthy" in r.stderr  # no database yet: nothing has run here
    w = start_worker(sqlite_url)
    ok = wait_for(lambda: (r := check(sqlite_url)).returncode == 0 and r, 60, 0.3, "a healthy worker")
    assert ok.stdout.startswith("pde-search-worker: ok: 1 worker(s) on ")
    assert w.stop() == 0  # the worker unregisters on SIGTERM
    r = check(sqlite_url)
    assert r.returncode == 1 and "no worker on" in r.stderr


def test_a_stale_heartbeat_is_unhealthy(start_worker, sqlite_url):
    w = start_worker(sqlite_url, PDE_HEARTBEAT_S="0.5")
    wait_for(lambda: check(sqlite_url).returncode == 0, 60, 0.3, "a healthy worker")
    w.kill9()  # no goodbye: its row stays, its heartbeat ages
    wait_for(lambda: check(sqlite_url, PDE_WORKER_TIMEOUT_S="1").returncode == 1, 10, 0.3,
             "the check to notice the stale heartbeat")
