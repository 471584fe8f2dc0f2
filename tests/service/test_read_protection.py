"""PDE_PROTECT_READS: every read behind the token (401 without, 403 wrong, 200 right), /healthz open;
"auto" protects whenever the server binds beyond loopback; no token then means no start."""
from __future__ import annotations

import subprocess
import sys

import pytest

from app import queue
from app.main import create_app
from app.settings import ConfigurationError, Settings
from worker.runner import Worker

from .conftest import EXPERIMENT_SMALL, TestClient, clean_env, free_port, settings_for
from .test_fleet_api import fleet_request
from .test_serve import pde_search_command

TOKEN = "s3cret-token"
GOOD = {"Authorization": f"Bearer {TOKEN}"}
#: GET routes that stay open whatever PDE_PROTECT_READS says (no plan data in them)
OPEN_READS = {"/healthz", "/scenarios", "/ui/config"}  # /ui/config: what the page needs before it has a token


@pytest.fixture(scope="module")
def protected(tmp_path_factory):
    """An API with protected reads and one succeeded plan (run by a real worker, in-process)."""
    url = f"sqlite:///{tmp_path_factory.mktemp('reads') / 'pde.db'}"
    app = create_app(Settings(database_url=url, api_token=TOKEN, protect_reads="on", heartbeat_s=60))
    with TestClient(app) as c:
        pid = c.post("/plans", json=EXPERIMENT_SMALL, headers=GOOD).json()["id"]
        fid = c.post("/plans", json=fleet_request(), headers=GOOD).json()["id"]  # a fleet (issue 12)
        w = Worker(Settings(database_url=url, planner_threads=1))
        for _ in range(2):
            assert w.run_job(queue.claim(w.Session, w.id, 60)) == "succeeded"
        w.ready = True  # its kernels are loaded: it ran the two plans
        w._beat()  # a ready worker's heartbeat, for /healthz
        w.engine.dispose()
        yield c, pid, fid


def read_routes(client) -> list[str]:
    """Every GET operation of the API's OpenAPI document (the page's assets are not in it)."""
    paths = client.get("/openapi.json").json()["paths"]
    return sorted(p for p, item in paths.items() if "get" in item)


def test_every_read_route_needs_the_token(protected):
    client, pid, fid = protected
    routes = [p for p in read_routes(client) if p not in OPEN_READS]
    search = client.post("/searches", json={"scenario": "experiment", "last_seen": "2024-05-01T09:59:50Z"},
                         headers=GOOD).json()["id"]
    assert "/searches/{search_id}" in routes
    assert {"/plans", "/plans/{plan_id}", "/plans/{plan_id}.geojson", "/plans/{plan_id}/mission.plan",
            "/plans/{plan_id}/mission.waypoints", "/plans/{plan_id}/path.gpx", "/plans/{plan_id}/path.kml",
            "/plans/{plan_id}/vehicles", "/plans/{plan_id}/vehicles/{index}/mission.plan"} <= set(routes)
    for route in routes:
        # a fleet plan's vehicle routes: the fleet plan and its vehicle 0; a search's routes: a real search
        url = (route.replace("{plan_id}", fid if "/vehicles" in route else pid).replace("{index}", "0")
               .replace("{search_id}", search))
        r = client.get(url)
        assert r.status_code == 401, (route, r.text)
        assert r.headers["www-authenticate"] == "Bearer" and pid not in r.text
        assert client.get(url, headers={"Authorization": "Bearer wrong"}).status_code == 403, route
        assert client.get(url, headers={"Authorization": f"Basic {TOKEN}"}).status_code == 401, route
        r = client.get(url, headers=GOOD)
        assert r.status_code == 200, (route, r.text)
    # an unknown plan is 401 too without the token: nobody learns which ids exist
    assert client.get("/plans/0123456789abcdef0123456789abcdef").status_code == 401


def test_healthz_stays_open_and_shows_ids_only_with_the_token(protected):
    client, pid, _fid = protected
    r = client.get("/healthz")
    assert r.status_code == 200, r.text
    workers = r.json()["workers"]
    assert workers and all("id" not in w and "plan_id" not in w for w in workers)
    assert all("id" in w for w in client.get("/healthz", headers=GOOD).json()["workers"])
    assert client.get("/scenarios").status_code == 200


def test_writes_still_need_the_token(protected):
    client, pid, _fid = protected
    assert client.post("/plans", json=EXPERIMENT_SMALL).status_code == 401
    assert client.post(f"/plans/{pid}/cancel").status_code == 401
    assert client.post("/searches", json={"scenario": "experiment", "last_seen": "2024-05-01T09:59:50Z"}).status_code \
        == 401


@pytest.mark.parametrize("host,setting,protected_", [
    ("127.0.0.1", "auto", False), ("localhost", "auto", False), ("::1", "auto", False),
    ("0.0.0.0", "auto", True), ("192.168.1.10", "auto", True), ("::", "auto", True), ("example.org", "auto", True),
    ("127.0.0.1", "on", True), ("0.0.0.0", "off", False),
])
def test_auto_protects_whenever_the_bind_address_is_not_loopback(host, setting, protected_):
    s = Settings(host=host, protect_reads=setting, api_token="t")
    assert s.reads_protected is protected_
    if protected_:
        with pytest.raises(ConfigurationError, match="PDE_API_TOKEN is not set"):
            Settings(host=host, protect_reads=setting).check_read_protection()
    else:
        Settings(host=host, protect_reads=setting).check_read_protection()


def test_loopback_default_keeps_reads_open(client):
    pid = client.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    assert client.get(f"/plans/{pid}").status_code == 200 and client.get("/plans").status_code == 200


def test_create_app_refuses_protected_reads_without_a_token(sqlite_url):
    with pytest.raises(ConfigurationError) as exc:
        create_app(settings_for(sqlite_url, host="0.0.0.0"))
    assert "0.0.0.0" in str(exc.value) and "PDE_PROTECT_READS=off" in str(exc.value)


def test_serve_and_uvicorn_refuse_to_start_with_a_clear_message(tmp_path):
    run = subprocess.run(pde_search_command() + ["serve", "--host", "0.0.0.0", "--port", str(free_port())],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60, env=clean_env())
    assert run.returncode == 2, run.stderr
    assert "PDE_API_TOKEN is not set" in run.stderr and "Traceback" not in run.stderr
    assert not (tmp_path / "data").exists()  # nothing was created, no worker started
    run = subprocess.run([sys.executable, "-m", "uvicorn", "app.main:app", "--port", str(free_port())],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60,
                         env=clean_env(PDE_HOST="0.0.0.0", DATABASE_URL=f"sqlite:///{tmp_path / 'x.db'}"))
    assert run.returncode != 0 and "PDE_API_TOKEN is not set" in run.stderr and "Traceback" not in run.stderr
    run = subprocess.run(pde_search_command() + ["serve", "--host", "0.0.0.0", "--port", str(free_port())],
                         cwd=tmp_path, capture_output=True, text=True, timeout=60,
                         env=clean_env(PDE_PROTECT_READS="sometimes"))
    assert run.returncode == 2 and "PDE_PROTECT_READS" in run.stderr
