"""Every registered optimiser plans through the API and a real worker process."""
from __future__ import annotations

from pde_search.geojson import plan_geojson
from pde_search.optimizers import ALGORITHMS
from pde_search.planner import make_plan
from pde_search.presets import get_preset

from .test_workers import wait_status, wait_workers


def test_every_algorithm_plans_through_the_service(sqlite_url, start_api, start_worker):
    start_worker(sqlite_url)
    c = start_api(sqlite_url).client
    wait_workers(c, 1)
    ids = {}
    for name in sorted(ALGORITHMS):
        r = c.post("/plans", json={"scenario": "experiment",
                                   "optimizer": {"algorithm": name, "population": 12, "iterations": 2, "seed": 1}})
        assert r.status_code == 202, r.text
        ids[name] = r.json()["id"]
    for name, pid in ids.items():
        plan = wait_status(c, pid, ("succeeded", "failed"), 120)
        assert plan["status"] == "succeeded", (name, plan["error"])
        doc = c.get(f"/plans/{pid}.geojson").json()
        assert doc["plan"]["algorithm"] == name and doc["plan"]["seed"] == 1
        assert 0 < doc["plan"]["detection_probability"] < 1
        assert plan["result"]["detection_probability"] == doc["plan"]["detection_probability"]


def test_a_coarse_grid_plans_through_the_service(sqlite_url, start_api, start_worker):
    """optimizer.coarse_cell_m reaches the worker: its plan is the in-process plan with the option (the
    re-scoring at the switch counted in its evaluations), not the plan without it; the stored request
    records it."""
    start_worker(sqlite_url)
    c = start_api(sqlite_url).client
    wait_workers(c, 1)
    opt = {"algorithm": "pde", "population": 12, "iterations": 3, "seed": 1}
    body = {"scenario": "experiment", "grid": {"cell_m": 0.25}, "optimizer": {**opt, "coarse_cell_m": 1.0,
                                                                             "fine_iterations": 1}}
    r = c.post("/plans", json=body)
    assert r.status_code == 202, r.text
    plan = wait_status(c, r.json()["id"], ("succeeded", "failed"), 120)
    assert plan["status"] == "succeeded", plan["error"]
    assert plan["request"]["optimizer"]["coarse_cell_m"] == 1.0 and plan["request"]["optimizer"]["fine_iterations"] == 1
    doc = c.get(f"/plans/{plan['id']}.geojson").json()
    preset = get_preset("experiment")
    problem = preset.problem(cell_m=0.25)
    with_option = plan_geojson(make_plan(problem, preset.frame, coarse_cell_m=1.0, fine_iterations=1, **opt))
    without = plan_geojson(make_plan(problem, preset.frame, **opt))
    for key in ("detection_probability", "detection_probability_ideal", "evaluations"):
        assert doc["plan"][key] == with_option["plan"][key], key
    assert doc["plan"]["evaluations"] == without["plan"]["evaluations"] + 12  # the population, re-scored
