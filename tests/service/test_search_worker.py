"""A search of two sorties end to end: real uvicorn, a real worker process, a real SQLite file.
Sortie 2 is planned against what sortie 1 flew; its GeoJSON's conditional J is checked against the
explicit renormalised posterior on the full grid (the reference oracle)."""
from __future__ import annotations

import numpy as np
import pytest

from pde_search.geo import math_rad
from pde_search.model.belief import Belief
from pde_search.model.looks import Looks
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve, looks_survival

from .conftest import wait_for
from .test_workers import wait_status, wait_workers

LAST_SEEN = "2024-05-01T09:59:50Z"
OPT = {"population": 40, "iterations": 10, "seed": 1}
LKP = {"lat": 21.0528321, "lon": 105.7764591}
#: a person walking slowly north-east from the library: still in the area for both sorties
INCIDENT = {"last_seen": LAST_SEEN, "last_known": LKP, "search_area": {"center": LKP, "width_m": 120, "height_m": 120},
            "target": {"speed_mps": 0.3, "course_deg": 45, "sigma_m": 25}}
UAV = {"start": {"lat": 21.0524, "lon": 105.7760}, "altitude_m": 8, "max_speed_mps": 5}


def looks_of(doc) -> Looks:
    """The looks a plan GeoJSON says its sortie flies."""
    problem = Problem.from_dict(doc["plan"]["problem"])
    feats = sorted((f["properties"] for f in doc["features"] if f["properties"]["kind"] == "look"),
                   key=lambda p: p["index"])
    return Looks.from_poses([p["x_m"] for p in feats], [p["y_m"] for p in feats],
                            [math_rad(p["heading_deg"]) for p in feats], [problem.t_start_s + p["t_s"] for p in feats],
                            camera=problem.camera, altitude_m=problem.altitude_m)


def test_two_sorties_the_second_planned_against_the_first(sqlite_url, start_api, start_worker):
    worker = start_worker(sqlite_url)
    api = start_api(sqlite_url)
    c = api.client
    wait_workers(c, 1)
    r = c.post("/searches", json=INCIDENT)
    assert r.status_code == 201, r.text
    sid = r.json()["id"]

    s1 = c.post(f"/searches/{sid}/sorties", json={"takeoff": "2024-05-01T09:59:55Z", "optimizer": OPT,
                                                  "uav": UAV, "looks": 40}).json()
    plan1 = wait_status(c, s1["plan_id"], ("succeeded", "failed"), 90)
    assert plan1["status"] == "succeeded", plan1["error"]
    doc1 = c.get(f"/plans/{s1['plan_id']}.geojson").json()
    j1 = doc1["plan"]["detection_probability"]
    search1 = doc1["plan"]["search"]
    assert search1["sortie"] == 1 and search1["detection_probability_before"] == 0
    assert search1["flown_looks_before"] == 0
    assert search1["conditional_detection_probability"] == pytest.approx(j1, abs=1e-9)
    assert search1["cumulative_by_sortie"] == [pytest.approx(j1, abs=1e-9)]
    assert plan1["result"]["search"]["sortie"] == 1 and "posterior" not in plan1["result"]["search"]

    r = c.post(f"/searches/{sid}/sorties/1/flown", json={"as_planned": True})
    assert r.status_code == 201, r.text
    assert r.json()["flown"]["source"] == "as_planned"
    assert r.json()["flown"]["looks"] == doc1["plan"]["mission"]["looks"]
    assert r.json()["flown"]["standing"]["cumulative_detection_probability"] == pytest.approx(j1, abs=1e-9)

    # sortie 2 scores its early iterations on 2 m cells (with sortie 1's looks fixed there too); what its
    # plan reports is still the 1 m grid's, checked against the oracle below
    s2 = c.post(f"/searches/{sid}/sorties", json={"takeoff": "2024-05-01T10:01:00Z", "uav": UAV, "looks": 40,
                                                  "optimizer": {**OPT, "coarse_cell_m": 2.0, "fine_iterations": 3}})
    s2 = s2.json()
    assert s2["fixed_looks"] == r.json()["flown"]["looks"]
    plan2 = wait_status(c, s2["plan_id"], ("succeeded", "failed"), 90)
    assert plan2["status"] == "succeeded", plan2["error"]
    assert plan2["request"]["optimizer"]["coarse_cell_m"] == 2.0
    doc2 = c.get(f"/plans/{s2['plan_id']}.geojson").json()
    search2 = doc2["plan"]["search"]

    # the oracle: the prior x survival under sortie 1's looks, renormalised over the whole grid
    problem = Problem.from_dict(doc2["plan"]["problem"])
    belief = Belief(problem)
    a, b = looks_of(doc1), looks_of(doc2)
    posterior = belief.grid() * looks_survival(belief, a)
    posterior /= posterior.sum()
    conditional = float(np.sum(posterior * (1 - looks_survival(belief, b))))
    j_ab = looks_curve(belief, Looks.concat([a, b]))[-1]
    assert search2["conditional_detection_probability"] == pytest.approx(conditional, abs=1e-9)
    assert search2["cumulative_detection_probability"] == pytest.approx(j_ab, abs=1e-9)
    assert doc2["plan"]["detection_probability"] == pytest.approx(j_ab, abs=1e-9)  # planned on J(A + B)
    assert search2["detection_probability_before"] == pytest.approx(j1, abs=1e-9)
    assert search2["cumulative_by_sortie"] == pytest.approx([j1, j_ab], abs=1e-9)
    assert search2["p_undetected"] == pytest.approx(1 - j_ab, abs=1e-12)
    assert 0 < search2["p_undetected_in_area"] < search2["p_undetected"]
    heat = search2["posterior"]
    assert heat["t_since_last_seen_s"] == pytest.approx(problem.t_start_s) and heat["looks"] == len(a)
    assert np.sum(heat["mass"]) == pytest.approx(heat["mass_in_area"], abs=1e-12)
    assert heat["p_undetected"] == pytest.approx(1 - j1, abs=1e-9)
    assert np.min(heat["cooled"]) < 0 < np.max(heat["cooled"])  # searched cells cooled, the rest warmed
    kinds = [f["properties"]["kind"] for f in doc2["features"]]
    assert kinds.count("earlier_footprint") == len(a) and kinds.count("earlier_track") == 1
    track = next(f for f in doc2["features"] if f["properties"]["kind"] == "earlier_track")
    assert track["properties"]["sortie"] == 1 and track["properties"]["source"] == "as_planned"

    view = c.get(f"/searches/{sid}").json()
    assert [s["status"] for s in view["sorties"]] == ["succeeded", "succeeded"]
    assert view["sorties"][1]["result"]["conditional_detection_probability"] == \
        search2["conditional_detection_probability"]
    wait_for(lambda: worker.alive(), 1)
    assert worker.stop() == 0
