"""What ``pde-search plan --request`` imports: the request layer (pde_search.requests), not the web service
(issue 19, item 2)."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

#: the web stack: the service's, never the command line's
WEB_STACK = ("fastapi", "sqlalchemy", "starlette", "uvicorn")
LKP = {"lat": 47.3769, "lon": 8.5417}
REQUESTS = {
    # a preset at the tiny budget (tests/service/conftest.py's EXPERIMENT_SMALL, smaller)
    "preset": {"scenario": "experiment", "optimizer": {"population": 4, "iterations": 0, "seed": 1}},
    # a custom search by coordinates, a target of two courses (a mixture) and wind
    "custom": {"last_known": LKP, "search_area": {"center": LKP, "width_m": 200.0, "height_m": 150.0},
               "target": {"speed_mps": 0.5, "course_spread_deg": 90.0, "course_count": 2, "course_deg": 45.0},
               "uav": {"start": {"lat": 47.3765, "lon": 8.5410}}, "wind": {"speed_mps": 3.0, "from_deg": 270.0},
               "optimizer": {"population": 4, "iterations": 0, "seed": 2}},
}


@pytest.mark.parametrize("kind", list(REQUESTS))
def test_plan_request_imports_no_web_stack(kind, tmp_path: Path):
    """The CLI validates a request with the service's schema, in a process that never imports FastAPI,
    SQLAlchemy, Starlette or uvicorn (checked in the process's sys.modules once the plan is written)."""
    req, out = tmp_path / "request.json", tmp_path / "plan.geojson"
    req.write_text(json.dumps(REQUESTS[kind]))
    code = ("import json, sys\n"
            "from pde_search import cli\n"
            f"rc = cli.main(['plan', '--request', {str(req)!r}, '--out', {str(out)!r}, '--quiet'])\n"
            "print(rc, json.dumps(sorted(sys.modules)))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
    rc, modules = r.stdout.split(" ", 1)
    loaded = {m.split(".")[0] for m in json.loads(modules)}
    assert rc == "0", r.stderr
    assert sorted(loaded & set(WEB_STACK)) == []
    assert "app" not in loaded  # the request layer is the core's (pde_search.requests), not the service's
    assert "pydantic" in loaded  # the request was validated by the schema (not skipped)
    assert json.loads(out.read_text())["plan"]["evaluations"] >= 4
