"""Every registered optimiser plans through the API and a real worker process."""
from __future__ import annotations

from pde_search.optimizers import ALGORITHMS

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
