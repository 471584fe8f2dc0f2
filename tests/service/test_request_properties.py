"""Property test over the request schema (hypothesis) against the real app (TestClient, real SQLite):
extreme finite floats, huge and negative integers, odd unicode, nested junk in any field.

- never a 500 (nor any status outside 202 / 4xx), every 4xx in the documented shape;
- an accepted request never fails later for a reason the door could have seen: its stored
  problem and frame are replayed through exactly what the worker does (Problem.from_dict,
  LocalFrame.from_dict, make_plan, plan_geojson, JSON without NaN) with a tiny budget.
"""
from __future__ import annotations

import json
import os

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from app.main import create_app
from app.models import PlanRow
from pde_search.geo import LocalFrame
from pde_search.geojson import plan_geojson
from pde_search.model.problem import Problem
from pde_search.planner import make_plan
from pde_search.presets import PRESETS

from .conftest import TestClient, settings_for
from .test_validation import valid_request

EDGE_FLOATS = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-6, 0.001, 0.1, 0.5, 1.0, 89.999999, 90.0, 179.9999, 180.0,
               -180.0, 1e4, 1e6, 1e7, 1e15, 1e300, 1.7976931348623157e308, -1e308]
ODD_TEXT = ["\ud800", "a\udfffb", "\x00", "nul\x00", "\u202eevil", "\U0001f681" * 50, "", " ", "é" * 201, "\ufeff"]

floats = st.one_of(st.sampled_from(EDGE_FLOATS), st.floats(allow_nan=False, allow_infinity=False),
                   st.floats(-200, 200), st.floats(0, 100))
ints = st.one_of(st.sampled_from([0, 1, -1, 3, 4, 2**31, 2**53 + 1, 2**63 - 1, 2**63, 2**64, -2**63]),
                 st.integers(-10, 3000))
text = st.one_of(st.sampled_from(ODD_TEXT), st.text(max_size=30),
                 st.text(alphabet=st.characters(codec="utf-8"), max_size=10))
junk = st.recursive(st.none() | st.booleans() | floats | ints | text,
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(text, inner, max_size=3),
                    max_leaves=8)
value = st.one_of(floats, floats, ints, text, junk)

CUSTOM_PATHS = ["last_known.lat", "last_known.lon", "search_area.center.lat", "search_area.center.lon",
                "search_area.width_m", "search_area.height_m", "search_area.bbox", "target.speed_mps",
                "target.course_deg", "target.sigma_m", "target.area_m2", "uav.start.lat", "uav.start.lon",
                "uav.altitude_m", "uav.max_speed_mps", "uav.min_speed_mps", "uav.max_turn_deg", "camera.hfov_deg",
                "camera.vfov_deg", "camera.tilt_deg", "camera.ttp", "camera.v50", "looks", "dt_s",
                "optimizer.algorithm", "optimizer.population", "optimizer.iterations", "optimizer.seed",
                "grid.cell_m", "name", "uav.start", "search_area", "target", "camera.extra"]
PRESET_PATHS = ["scenario", "sigma_fraction", "grid.cell_m", "optimizer.population", "optimizer.iterations",
                "optimizer.seed", "optimizer.algorithm", "name", "extra"]


#: schema ranges of the numeric fields (lo, hi, lo excluded): draws inside them, at their edges and next to them
RANGES = {
    "target.speed_mps": (0, 100, False), "target.course_deg": (-360, 360, False), "target.sigma_m": (0, 1e7, True),
    "target.area_m2": (0, 1e4, True), "uav.altitude_m": (0.5, 1e4, False), "uav.max_speed_mps": (0, 200, True),
    "uav.min_speed_mps": (0, 200, False), "uav.max_turn_deg": (0, 180, True), "camera.hfov_deg": (0.1, 179.999, False),
    "camera.vfov_deg": (0.1, 179.999, False), "camera.tilt_deg": (0, 89.999, False), "camera.ttp": (0, 1e4, True),
    "camera.v50": (1e-3, 1e3, False), "dt_s": (0, 3600, True), "grid.cell_m": (0, 1000, True),
    "search_area.width_m": (0, 1e5, True), "search_area.height_m": (0, 1e5, True),
}
INT_RANGES = {"looks": (1, 2000), "optimizer.population": (4, 10_000), "optimizer.iterations": (0, 10_000)}


@st.composite
def in_range(draw, lo, hi, open_lo):
    edge = [v for v in (5e-324, 1e-300, 1e-9, lo, hi, (lo + hi) / 2) if lo < v <= hi or (v == lo and not open_lo)]
    return draw(st.one_of(st.sampled_from(edge), st.floats(lo, hi, exclude_min=open_lo),
                          st.floats(lo, min(hi, lo + 10), exclude_min=open_lo)))


@st.composite
def valid_but_extreme(draw):
    """Custom requests with a few numeric fields anywhere in their schema range."""
    body = valid_request()
    body["optimizer"].update(population=8, iterations=1)
    for path in draw(st.lists(st.sampled_from(sorted(RANGES) + sorted(INT_RANGES)), min_size=1, max_size=5,
                              unique=True)):
        if path in RANGES:
            _put(body, path, draw(in_range(*RANGES[path])))
        else:
            lo, hi = INT_RANGES[path]
            _put(body, path, draw(st.one_of(st.sampled_from([lo, hi]), st.integers(lo, min(hi, lo + 50)))))
    return body


def _put(body: dict, path: str, v) -> None:
    keys = path.split(".")
    d = body
    for k in keys[:-1]:
        if not isinstance(d.get(k), dict):
            d[k] = {}
        d = d[k]
    d[keys[-1]] = v


@st.composite
def requests(draw):
    if draw(st.integers(0, 3)) == 0:
        body = {"scenario": draw(st.sampled_from(sorted(PRESETS))),
                "optimizer": {"population": 8, "iterations": 1}}
        paths = PRESET_PATHS
    else:
        body = valid_request()
        body["optimizer"].update(population=8, iterations=1)
        paths = CUSTOM_PATHS
    for path in draw(st.lists(st.sampled_from(paths), min_size=1, max_size=4, unique=True)):
        if path == "search_area.bbox" and draw(st.booleans()):
            body["search_area"] = {"bbox": draw(st.lists(floats, min_size=4, max_size=4))}
            continue
        _put(body, path, draw(value))
    return body


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('properties') / 'pde.db'}"
    app = create_app(settings_for(url))
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c, app


def _replay_as_the_worker_would(app, plan_id: str) -> None:
    with app.state.sessionmaker() as db:
        row = db.get(PlanRow, plan_id)
        problem_d, frame_d, algorithm, seed = row.problem, row.frame, row.algorithm, row.seed
    problem = Problem.from_dict(problem_d)
    frame = LocalFrame.from_dict(frame_d)
    plan = make_plan(problem, frame, algorithm=algorithm, population=4, iterations=1, seed=seed, threads=1)
    json.dumps(plan_geojson(plan), allow_nan=False)


@settings(max_examples=int(os.environ.get("PDE_PROPERTY_EXAMPLES", "300")), deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(body=st.one_of(requests(), valid_but_extreme()))
def test_no_500_and_nothing_accepted_that_the_worker_would_refuse(api, body):
    client, app = api
    content = json.dumps(body, allow_nan=False).encode()  # lone surrogates go out as \ud800 escapes
    r = client.post("/plans", content=content, headers={"Content-Type": "application/json"})
    assert r.status_code == 202 or 400 <= r.status_code < 500, (r.status_code, r.text, body)
    r.content.decode("utf-8")
    event(f"status {r.status_code}")
    if r.status_code == 202:
        _replay_as_the_worker_would(app, r.json()["id"])
    elif r.status_code == 422:
        detail = r.json()["detail"]
        assert isinstance(detail, list) and detail
        assert all({"loc", "msg", "type"} <= set(e) and e["loc"] and e["loc"][0] == "body" for e in detail), detail
