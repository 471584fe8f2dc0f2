"""``pde-search plan --request``: the JSON of ``POST /plans``, one schema and the same plan."""
from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from .conftest import REPO, wait_for
from .test_serve import curl_session
from .test_validation import mutated

CLI = [sys.executable, "-m", "pde_search.cli"]


def readme_request() -> dict:
    """The request of the README's curl session (step 6: a search described by coordinates)."""
    m = re.search(r"<<'JSON'.*?\n(\{.*?\n\})\nJSON", curl_session(), re.S)
    assert m, "the README's curl session has no request body"
    return json.loads(m.group(1))


def cli_plan(request: dict, tmp_path, *extra) -> subprocess.CompletedProcess:
    path = tmp_path / "request.json"
    path.write_text(json.dumps(request))
    return subprocess.run([*CLI, "plan", "--request", str(path), "--out", str(tmp_path / "cli.geojson"), "--quiet",
                           *extra], capture_output=True, text=True, timeout=300, cwd=REPO)


def test_readme_request_gives_the_api_plan(client, start_worker, sqlite_url, tmp_path):
    request = readme_request()
    assert request["optimizer"]["seed"] == 1 and "last_known" in request
    start_worker(sqlite_url)
    pid = client.post("/plans", json=request).json()["id"]
    r = cli_plan(request, tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stderr.startswith(f"plan {request['name']!r}: J=")
    wait_for(lambda: client.get(f"/plans/{pid}").json()["status"] == "succeeded", 120, 0.2, "the API's plan")
    api = client.get(f"/plans/{pid}.geojson").json()
    cli = json.loads((tmp_path / "cli.geojson").read_text())
    assert cli["features"] == api["features"]
    for key in ("detection_probability", "cumulative_detection", "problem", "frame", "seed", "evaluations", "belief"):
        assert cli["plan"][key] == api["plan"][key], key


BAD = [
    mutated(("uav.altitude_m", -1)),
    mutated(("camera.tilt_deg", 65)),
    mutated(("uav.start.lat", 21.06)),
    mutated(("optimizer.algorithm", "annealing"), ("looks", "30")),
    mutated(("last_seen", "2026-12-14T09:20:00")),
    {**mutated(), "altitude": 5},
    mutated(("vehicle", {"params": {"WPNAV_ACCEL": 0}})),
    mutated(("vehicle", {"autopilot": "px4", "params": {"NAV_ACC_RAD": -3}})),
]


@pytest.mark.parametrize("body", BAD, ids=range(len(BAD)))
def test_same_validation_and_messages_as_the_api(client, body, tmp_path):
    r = client.post("/plans", json=body)
    assert r.status_code == 422
    api = sorted(f"pde-search: invalid {'.'.join(map(str, e['loc'][1:]))}: {e['msg']}" for e in r.json()["detail"])
    cli = cli_plan(body, tmp_path)
    assert cli.returncode == 2
    assert sorted(cli.stderr.splitlines()) == api
    assert not (tmp_path / "cli.geojson").exists()
