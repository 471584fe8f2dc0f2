"""The target as a mixture of scenarios through the API (docs/service.md, docs/model.md section 9): the
shorthands expanded into scenarios and shown back, explicit weighted scenarios, the one-scenario case as
today's request bit for bit, bad input a 422 naming the field, the OpenAPI documentation, and a mixture
planned by a real worker with its per-scenario table in the result and the GeoJSON."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pde_search.geojson import plan_geojson, plan_summary
from pde_search.planner import make_plan
from pde_search.requests.planning import build_job
from pde_search.requests.request_checks import Budgets
from pde_search.requests.schemas import CustomPlanRequest, ResultSummary

from .test_validation import LKP, valid_request
from .test_workers import wait_status, wait_workers


def _with_target(**target) -> dict:
    body = valid_request()
    body["target"] = {"sigma_m": 20, **target}
    body["optimizer"] = {"algorithm": "flyable_pde", "population": 12, "iterations": 2, "seed": 5}
    return body


def test_an_unknown_course_is_expanded_and_shown_back(client):
    r = client.post("/plans", json=_with_target(speed_mps=1.0, stationary_fraction=0.2))
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    target = plan["request"]["target"]
    assert target["course_deg"] is None and target["course_count"] == 8 and target["stationary_fraction"] == 0.2
    scenarios = plan["problem"]["scenarios"]
    assert len(scenarios) == 9 and scenarios[-1] == {"weight": 0.2, "sigma_m": 20.0, "velocity_xy_mps": [0.0, 0.0]}
    assert sum(s["weight"] for s in scenarios) == pytest.approx(1.0)
    # posting the stored request again gives the same problem
    again = client.post("/plans", json=plan["request"])
    assert again.status_code == 202, again.text
    assert client.get(again.headers["location"]).json()["problem"] == plan["problem"]


def test_explicit_scenarios_are_normalised(client):
    body = _with_target(scenarios=[{"weight": 50, "speed_mps": 1.2, "course_deg": 200},
                                   {"weight": 30, "speed_mps": 0.6, "course_deg": 90, "sigma_m": 30},
                                   {"weight": 20}], diffusion_m2ps=0.5)
    r = client.post("/plans", json=body)
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    stored = plan["request"]["target"]["scenarios"]
    assert [s["weight"] for s in stored] == pytest.approx([0.5, 0.3, 0.2])
    assert [s["sigma_m"] for s in stored] == [20.0, 30.0, 20.0]  # target.sigma_m as the default
    t_ref = plan["problem"]["t_start_s"] + 0.5 * (30 + 1) * 1.0  # the mean look time
    sig = [s["sigma_m"] for s in plan["problem"]["scenarios"]]
    assert sig == pytest.approx([(400 + t_ref) ** 0.5, (900 + t_ref) ** 0.5, (400 + t_ref) ** 0.5])


def test_one_scenario_is_todays_request_bit_for_bit():
    today = CustomPlanRequest.model_validate(valid_request())
    one = valid_request()
    one["target"] = {"scenarios": [{"weight": 1, "speed_mps": 1.5, "course_deg": 180, "sigma_m": 20}],
                     "area_m2": 0.25}
    a, b = build_job(today, Budgets()), build_job(CustomPlanRequest.model_validate(one), Budgets())
    assert a.problem == b.problem and not b.problem.scenarios
    assert a.request["target"] == {"speed_mps": 1.5, "course_deg": 180.0, "sigma_m": 20.0, "area_m2": 0.25}
    pa = make_plan(a.problem, a.frame, algorithm=a.algorithm, population=12, iterations=2, seed=a.seed)
    pb = make_plan(b.problem, b.frame, algorithm=b.algorithm, population=12, iterations=2, seed=b.seed)
    assert np.array_equal(pa.result.genes, pb.result.genes) and pa.detection_probability == pb.detection_probability
    assert plan_geojson(pa)["features"] == plan_geojson(pb)["features"]


BAD = [
    ("negative weight", _with_target(scenarios=[{"weight": -1}, {"weight": 1}]), "target.scenarios.0.weight"),
    ("zero weight", _with_target(scenarios=[{"weight": 0}, {"weight": 1}]), "target.scenarios.0.weight"),
    ("moving scenario without a course", _with_target(scenarios=[{"weight": 1, "speed_mps": 1}]),
     "target.scenarios.0.course_deg"),
    ("scenarios and shorthands", _with_target(speed_mps=1.0, scenarios=[{"weight": 1}]), "target.speed_mps"),
    ("speed range decreasing", _with_target(speed_mps=[1.5, 0.5]), "target.speed_mps"),
    ("speed range of equal ends", _with_target(speed_mps=[1.0, 1.0]), "target.speed_mps"),
    ("speed range of three", _with_target(speed_mps=[0.5, 1.0, 1.5]), "target.speed_mps"),
    ("speed range negative", _with_target(speed_mps=[-0.5, 1.0]), "target.speed_mps"),
    ("speed as a string", _with_target(speed_mps="1.0"), "target.speed_mps"),
    ("speed count without a range", _with_target(speed_mps=1.0, course_deg=0, speed_count=3), "target.speed_count"),
    ("fan without a centre", _with_target(speed_mps=1.0, course_spread_deg=90), "target.course_spread_deg"),
    ("fan wider than a circle", _with_target(speed_mps=1.0, course_deg=0, course_spread_deg=400),
     "target.course_spread_deg"),
    ("course count of a known course", _with_target(speed_mps=1.0, course_deg=10, course_count=4),
     "target.course_count"),
    ("no course", _with_target(speed_mps=1.0, course_count=0), "target.course_count"),
    ("everyone stays put", _with_target(speed_mps=1.0, stationary_fraction=1.0), "target.stationary_fraction"),
    ("stationary share of a stationary target", _with_target(stationary_fraction=0.3), "target.stationary_fraction"),
    ("negative diffusion", _with_target(speed_mps=1.0, course_deg=0, diffusion_m2ps=-1), "target.diffusion_m2ps"),
    ("too many scenarios", _with_target(speed_mps=[0.1, 2.0], speed_count=16, course_count=36), "target"),
    ("a mixture for a fleet", {**_with_target(speed_mps=1.0), "fleet": {"vehicles": [
        {"start": {"lat": 21.0525621, "lon": 105.7761691}}, {"start": {"lat": 21.0525621, "lon": 105.7767491}}]}},
     "target"),
]


@pytest.mark.parametrize("case,body,field", BAD, ids=[c[0] for c in BAD])
def test_bad_mixtures_name_the_field(client, case, body, field):
    r = client.post("/plans", content=json.dumps(body), headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    named = [".".join(str(p) for p in e["loc"][1:]) for e in r.json()["detail"]]
    assert field in named, f"{case}: expected {field!r} in {named}"


def test_a_search_refuses_a_mixture_for_now(client):
    body = {"last_seen": "2024-05-01T09:59:50Z", "last_known": dict(LKP),
            "search_area": {"center": dict(LKP), "width_m": 100, "height_m": 100}, "target": {"speed_mps": 0.5}}
    r = client.post("/searches", json=body)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "target"], r.text
    assert "one known drift" in r.json()["detail"][0]["msg"]


def test_openapi_documents_every_target_field(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    for name in ("Target", "ScenarioSpec", "ScenarioResult"):
        for field, spec in schemas[name]["properties"].items():
            assert spec.get("description"), f"{name}.{field} has no description"
    target = schemas["Target"]["properties"]
    for field, unit in (("speed_mps", "m/s"), ("course_deg", "degrees"), ("course_spread_deg", "degrees"),
                        ("sigma_m", "(m)"), ("diffusion_m2ps", "m^2/s"), ("area_m2", "m^2")):
        assert unit in target[field]["description"], field
    assert {"type": "array"}.items() <= target["speed_mps"]["anyOf"][1].items()
    assert "scenarios" in schemas["ResultSummary"]["properties"]


def test_the_result_carries_the_table():
    job = build_job(CustomPlanRequest.model_validate(_with_target(speed_mps=1.0, stationary_fraction=0.2)), Budgets())
    plan = make_plan(job.problem, job.frame, algorithm=job.algorithm, population=8, iterations=1, seed=job.seed)
    summary = ResultSummary.model_validate(plan_summary(plan_geojson(plan))).model_dump()
    rows = summary["scenarios"]
    assert len(rows) == 9 and set(rows[0]) == {"index", "weight", "speed_mps", "course_deg", "sigma_m", "pod",
                                               "posterior_weight"}
    assert sum(r["weight"] * r["pod"] for r in rows) == pytest.approx(summary["detection_probability"])


def test_a_mixture_plans_through_a_worker(sqlite_url, start_api, start_worker):
    start_worker(sqlite_url)
    c = start_api(sqlite_url).client
    wait_workers(c, 1)
    r = c.post("/plans", json=_with_target(speed_mps=[0.5, 1.5], course_deg=180, course_spread_deg=90))
    assert r.status_code == 202, r.text
    plan = wait_status(c, r.json()["id"], ("succeeded", "failed"), 300)
    assert plan["status"] == "succeeded", plan["error"]
    doc = c.get(f"/plans/{plan['id']}.geojson").json()
    rows = plan["result"]["scenarios"]
    assert len(rows) == 9 and rows == [{k: v for k, v in row.items() if k != "velocity_xy_mps"}
                                       for row in doc["plan"]["scenarios"]]
    assert plan["result"]["detection_probability"] == pytest.approx(sum(r["weight"] * r["pod"] for r in rows))
    assert sum(1 for f in doc["features"] if f["properties"]["kind"] == "scenario_track") == 9
