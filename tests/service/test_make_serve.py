"""``make serve`` once installed: no re-install when nothing changed, and it runs with no package index."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from .conftest import REPO, clean_env, free_port, wait_for

PIP_STUB = """#!/bin/sh
echo "pip $*" >> "$(dirname "$0")/../pip-calls"
exit {code}
"""


@pytest.fixture
def installed(tmp_path) -> Path:
    """The Makefile and pyproject.toml in a folder with a venv that ``make install-test`` installed: the real
    interpreter and ``pde-search`` linked in, and a pip that records its calls (and, once installed, fails)."""
    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    script = Path(sys.executable).with_name("pde-search")
    if not script.exists():
        pytest.skip(f"no pde-search script beside {sys.executable} (install with make install-test)")
    for name in ("Makefile", "pyproject.toml"):
        shutil.copy(REPO / name, tmp_path / name)
    bin_ = tmp_path / "venv" / "bin"
    bin_.mkdir(parents=True)
    (bin_ / "python").symlink_to(sys.executable)
    (bin_ / "pde-search").symlink_to(script)
    (bin_ / "pip").write_text(PIP_STUB.format(code=0))
    (bin_ / "pip").chmod(0o755)
    old = time.time() - 60
    os.utime(tmp_path / "pyproject.toml", (old, old))
    subprocess.run(["make", "VENV=venv", "install-test"], cwd=tmp_path, check=True, capture_output=True,
                   env=clean_env())
    calls = tmp_path / "venv" / "pip-calls"
    assert calls.read_text() == "pip install --quiet -e .[test,bench]\n"  # the real recipe ran, once
    calls.unlink()
    (bin_ / "pip").write_text(PIP_STUB.format(code=1))  # from now on any pip call fails
    return tmp_path


def make_n(folder: Path, target: str) -> str:
    return subprocess.run(["make", "-n", "VENV=venv", target], cwd=folder, check=True, capture_output=True,
                          text=True, env=clean_env()).stdout


def test_stamps_install_once_per_change_of_pyproject(installed):
    assert make_n(installed, "serve").split("\n")[0] == "venv/bin/pde-search serve"  # nothing to install
    assert "pip" not in make_n(installed, "serve") + make_n(installed, "test")
    (installed / "pyproject.toml").touch()  # a dependency changed: install again, once
    plan = make_n(installed, "serve")
    assert "venv/bin/pip install --quiet -e ." in plan and "touch venv/.installed" in plan
    assert "'.[test,bench]'" in make_n(installed, "test")


def test_make_serve_runs_with_the_package_index_unreachable(installed):
    port, closed = free_port(), free_port()  # nothing listens on `closed`
    env = clean_env(PDE_PORT=str(port), PIP_INDEX_URL=f"http://127.0.0.1:{closed}/simple",
                    PIP_EXTRA_INDEX_URL="", PIP_FIND_LINKS="", PIP_NO_INDEX="0")
    log = open(installed / "make.log", "wb")
    proc = subprocess.Popen(["make", "VENV=venv", "serve"], cwd=installed, env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        def up():
            assert proc.poll() is None, (installed / "make.log").read_text()
            try:
                return httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=2).status_code in (200, 503)
            except httpx.TransportError:
                return False

        wait_for(up, 60, 0.2, "make serve to answer")
        assert httpx.get(f"http://127.0.0.1:{port}/").status_code == 200
    finally:
        os.killpg(proc.pid, signal.SIGTERM)  # make and serve: the group this test started
        proc.wait(60)
        log.close()
    assert not (installed / "venv" / "pip-calls").exists(), (installed / "venv" / "pip-calls").read_text()
    assert (installed / "data" / "pde_search.db").exists()
