"""`pde-search serve` (the README's run command) and the curl session of the README, as written."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import geojson
import httpx
import pytest

from app.main import create_app

from .conftest import REPO, TestClient, clean_env, free_port, settings_for, wait_for
from .test_workers import status_of

DOC = REPO / "README.md"


def pde_search_command() -> list[str]:
    script = Path(sys.executable).with_name("pde-search")
    return [str(script)] if script.exists() else [sys.executable, "-m", "pde_search.cli"]


def serve_healthy(spawn, env: dict, *args: str, timeout: float = 60):
    """A real ``pde-search serve`` on a free loopback port, once /healthz says 200 (API + worker):
    (process, base URL)."""
    port = free_port()
    proc = spawn(pde_search_command() + ["serve", "--port", str(port), *args], env, "serve")
    url = f"http://127.0.0.1:{port}"

    def healthy():
        if not proc.alive():
            pytest.fail(f"pde-search serve exited:\n{proc.output()}")
        try:
            return httpx.get(url + "/healthz", timeout=5).status_code == 200
        except httpx.TransportError:
            return False

    wait_for(healthy, timeout, 0.2, "pde-search serve to be healthy (API + worker)")
    return proc, url


def start_serve(spawn, *args: str):
    proc, url = serve_healthy(spawn, clean_env(), *args)
    return proc, url, httpx.Client(base_url=url, timeout=30)


def worker_pids(client) -> set[int]:
    return {int(w["id"].split(":")[1]) for w in client.get("/healthz").json()["workers"]}


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def curl_session() -> str:
    text = DOC.read_text()
    m = re.search(r"<!-- curl-session:start -->\s*```sh\n(.*?)```\s*<!-- curl-session:end -->", text, re.S)
    assert m, "README.md has no curl session block"
    return m.group(1)


def test_docs_curl_session_works_against_serve(spawn, tmp_path):
    proc, url, client = start_serve(spawn)
    # the embedded default: a SQLite file under ./data of the working directory
    assert (tmp_path / "data" / "pde_search.db").exists()
    script = curl_session()
    assert script.count("http://127.0.0.1:8000") >= 10
    script = script.replace("http://127.0.0.1:8000", url)
    work = tmp_path / "session"
    work.mkdir()
    run = subprocess.run(["bash", "-e", "-u", "-c", script], cwd=work, capture_output=True, text=True, timeout=120,
                         env=clean_env())
    out = run.stdout
    assert run.returncode == 0, f"{out}\n{run.stderr}"
    assert '"status":"ok"' in out and '"database":"ok"' in out
    assert '"scenarios"' in out and '"experiment"' in json.dumps(client.get("/scenarios").json())
    assert "200 application/geo+json" in out
    j = float(re.search(r"J = ([0-9.e-]+)", out).group(1))
    assert 0 < j < 1
    doc = json.loads((work / "plan.geojson").read_text())
    assert geojson.loads(json.dumps(doc)).is_valid and doc["plan"]["detection_probability"] == j
    created = json.loads((work / "created.json").read_text())
    assert status_of(client, created["id"])["result"]["detection_probability"] == j
    custom = json.loads((work / "custom.json").read_text())
    assert status_of(client, custom["id"])["status"] in ("cancelled", "succeeded")  # the race of step 7
    assert re.search(r"^(200|202)$", out, re.M)
    assert '"loc":["body","optimizer","population"]' in out
    assert '"loc":["body","optimizer","algorithm"]' in out and "annealing" in out
    # step 9 shows the newest succeeded plan: step 4's, or step 7's when that one won the race with its cancel
    shown = out.split('"items"')[-1]
    assert created["id"] in shown or (custom["id"] in shown
                                      and status_of(client, custom["id"])["status"] == "succeeded")
    assert run.stderr.strip() == "", run.stderr

    pids = worker_pids(client)
    assert len(pids) == 1
    # a worker that dies is replaced
    os.kill(next(iter(pids)), signal.SIGKILL)
    new = wait_for(lambda: worker_pids(client) - pids, 30, 0.2, "serve to start a new worker")
    proc.signal(signal.SIGTERM)
    assert proc.popen.wait(30) == 0, proc.output()
    assert all(gone(p) for p in pids | new)
    client.close()


def test_ctrl_c_hands_the_running_plan_back(spawn, tmp_path):
    proc, url, client = start_serve(spawn, "--workers", "2")
    pids = wait_for(lambda: len(p := worker_pids(client)) == 2 and p, 30, 0.2, "two worker processes")
    # several seconds of work; serve writes progress once a second, the first at iteration 0
    pid = client.post("/plans", json={"scenario": "experiment",
                                      "optimizer": {"population": 500, "iterations": 200, "seed": 2}}).json()["id"]
    wait_for(lambda: status_of(client, pid)["progress"]["iteration"] is not None, 30, 0.02, "the plan to run")
    proc.signal(signal.SIGINT)  # what Ctrl-C sends
    assert proc.popen.wait(30) == 0, proc.output()
    assert all(gone(p) for p in pids)
    client.close()
    # the database (default ./data) has the plan back in the queue
    app = create_app(settings_for(f"sqlite:///{tmp_path / 'data' / 'pde_search.db'}"))
    with TestClient(app) as c:
        plan = status_of(c, pid)
        assert plan["status"] == "queued"
        assert [a["outcome"] for a in plan["attempt_log"]] == ["handed_back"]
        assert c.get("/healthz").json()["workers"] == []


def test_bad_settings_are_a_clear_error_not_a_traceback(tmp_path):
    run = subprocess.run(pde_search_command() + ["serve", "--workers", "0"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=60, env=clean_env())
    assert run.returncode == 2
    assert "PDE_WORKER_PROCESSES" in run.stderr and "Traceback" not in run.stderr
    run = subprocess.run([sys.executable, "-m", "worker"], cwd=tmp_path, capture_output=True, text=True, timeout=60,
                         env=clean_env(PDE_LEASE_S="-1"))
    assert run.returncode == 2 and "PDE_LEASE_S" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "data").exists()  # nothing was created
