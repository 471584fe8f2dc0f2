"""A fleet through the service (issue 12): POST /plans with `fleet`, a real worker process plans
it, GET /plans/{id}.geojson is the fleet document, each vehicle has its document and mission
files; bad fleets are 422s naming the field and store nothing."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mavsdk.plugins.mission_raw_server import MissionRawServerResult

from pde_search.fleet import plan_fleet, spec_from_dict
from pde_search.flight.mission import build_mission
from pde_search.model.belief import Belief
from pde_search.model.looks import Looks
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve
from pde_search.presets import get_preset

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the MAVLink peers
from mavsdk_peer import MavsdkAutopilot, assert_same_items  # noqa: E402

FRAME = get_preset("experiment").frame


def latlon(x, y) -> dict:
    lon, lat = FRAME.to_lonlat(np.array([float(x)]), np.array([float(y)]))
    return {"lat": float(lat[0]), "lon": float(lon[0])}


def fleet_request(**fleet) -> dict:
    body = {"vehicles": [{"name": "north", "start": latlon(10, 10)},
                         {"name": "south", "start": latlon(70, 10), "altitude_m": 12.0,
                          "vehicle": {"autopilot": "px4", "params": {}}}],
            "deconfliction": {"min_separation_m": 8.0}, "rounds": 1}
    body.update(fleet)
    return {"scenario": "experiment", "optimizer": {"population": 12, "iterations": 3, "seed": 5}, "fleet": body}


def wait_succeeded(client, plan_id: str, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        view = client.get(f"/plans/{plan_id}").json()
        if view["status"] == "succeeded":
            return view
        assert view["status"] in ("queued", "running") and time.monotonic() < deadline, view
        time.sleep(0.1)


@pytest.fixture
def two_vehicles():
    vs = [MavsdkAutopilot(), MavsdkAutopilot()]
    yield vs
    for v in vs:
        v.close()


def test_fleet_plan_end_to_end(start_api, start_worker, sqlite_url, two_vehicles):
    a, b = two_vehicles
    api = start_api(sqlite_url, PDE_VEHICLES=f"alpha={a.url}; bravo={b.url}")
    start_worker(sqlite_url)
    r = api.client.post("/plans", json=fleet_request())
    assert r.status_code == 202, r.text
    plan_id = r.json()["id"]
    view = wait_succeeded(api.client, plan_id)
    assert view["request"]["fleet"]["vehicles"][1]["name"] == "south"
    doc = api.client.get(f"/plans/{plan_id}.geojson").json()
    plan = doc["plan"]
    assert len(plan["vehicles"]) == 2 and plan["fleet"]["vehicles"] == 2
    assert {f["properties"]["vehicle"] for f in doc["features"] if f["properties"]["kind"] == "path"} == {0, 1}
    assert view["result"]["detection_probability"] == plan["detection_probability"]
    # the worker's plan is the core's, bit for bit (same spec, same seed)
    row_spec = spec_from_dict(plan_spec(api, plan_id, doc))
    problem = Problem.from_dict(plan["problem"])
    local = plan_fleet(problem, row_spec, population=12, iterations=3, seed=5, rounds=1)
    assert local.detection_probability == plan["detection_probability"]
    ref = looks_curve(Belief(problem), Looks.concat([v.looks for v in local.vehicles]))
    assert abs(plan["detection_probability"] - ref[-1]) < 1e-9
    sep = plan["fleet"]["deconfliction"]
    assert sep["violations"] == [] and sep["min_horizontal_separation_m"] >= 8.0
    # every vehicle: its own document, files and mission
    vehicles = api.client.get(f"/plans/{plan_id}/vehicles").json()["vehicles"]
    assert [v["name"] for v in vehicles] == ["north", "south"]
    for i in range(2):
        vdoc = api.client.get(f"/plans/{plan_id}/vehicles/{i}.geojson").json()
        assert vdoc["plan"]["vehicle"]["autopilot"] == ("ardupilot", "px4")[i]
        assert all(f["properties"].get("vehicle", i) == i for f in vdoc["features"])
        qgc = api.client.get(f"/plans/{plan_id}/vehicles/{i}/mission.plan", params={"autopilot": "ardupilot"})
        assert qgc.status_code == 200, qgc.text
        items = json.loads(qgc.content)["mission"]["items"]
        assert len(items) == len(build_mission(vdoc, autopilot="ardupilot")) - 1  # the home item is apart
        assert api.client.get(f"/plans/{plan_id}/vehicles/{i}/path.gpx").status_code == 200
    assert api.client.get(f"/plans/{plan_id}/vehicles/2.geojson").status_code == 404
    single = api.client.get(f"/plans/{plan_id}/mission.plan")  # K missions in one document: refused
    assert single.status_code == 422 and "fleet plan" in single.text

    # one MAVLink upload per configured vehicle, each with its own vehicle's mission, each recorded
    r = api.client.post(f"/plans/{plan_id}/fleet/upload", json={"vehicles": ["bravo"]})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "vehicles"]
    assert api.client.post(f"/plans/{plan_id}/fleet/upload", json={"vehicles": ["alpha", "zulu"]}).status_code == 404
    r = api.client.post(f"/plans/{plan_id}/fleet/upload", json={"vehicles": ["bravo", "alpha"], "timeout_s": 10})
    assert r.status_code == 200, r.text
    ups = r.json()["uploads"]
    assert [(u["vehicle"], u["autopilot"], u["result"]) for u in ups] == [("bravo", "ardupilot", "accepted"),
                                                                        ("alpha", "px4", "accepted")]
    for i, peer in ((0, b), (1, a)):
        vdoc = api.client.get(f"/plans/{plan_id}/vehicles/{i}.geojson").json()
        result, got = peer.wait_mission()
        assert result == MissionRawServerResult.SUCCESS
        assert_same_items(got, build_mission(vdoc, autopilot=ups[i]["autopilot"]))
    recorded = api.client.get(f"/plans/{plan_id}").json()["uploads"]
    assert sorted((u["vehicle"], u["result"]) for u in recorded) == [("alpha", "accepted"), ("bravo", "accepted")]

    # a fleet the door cannot refuse (no check before planning proves it infeasible: a mission may last up to
    # its budget plus a 30 s tail) and the planner finds no plan for: the plan fails, saying why
    r = api.client.post("/plans", json=fleet_request(
        vehicles=[{"start": latlon(10, 10), "altitude_m": 30}, {"start": latlon(10, 10), "altitude_m": 30,
                                                                  "takeoff_delay_s": 30}],
        deconfliction={"min_separation_m": 20.0}))
    assert r.status_code == 202, r.text
    failed_id = r.json()["id"]
    deadline = time.monotonic() + 60
    while (view := api.client.get(f"/plans/{failed_id}").json())["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert view["status"] == "failed" and "found no plan that keeps the deconfliction" in view["error"], view
    assert api.client.get(f"/plans/{failed_id}.geojson").status_code == 409


def plan_spec(api, plan_id, doc) -> dict:
    """The stored fleet spec, read back from the database the worker used."""
    from sqlalchemy import create_engine, text

    engine = create_engine(api_db_url(api))
    with engine.connect() as c:
        spec = c.execute(text("select spec from plans where id = :i"), {"i": plan_id}).scalar_one()
    engine.dispose()
    spec = json.loads(spec) if isinstance(spec, str) else spec
    return spec["fleet"]["spec"]


def api_db_url(api) -> str:
    return api.db_url


@pytest.fixture
def start_api(start_api, sqlite_url):  # remember the database of each server (plan_spec reads it)
    def start(url, **env):
        server = start_api(url, **env)
        server.db_url = url
        return server
    return start


@pytest.mark.parametrize("fleet,loc,words", [
    ({"vehicles": [{"start": latlon(10, 10)}, {"start": latlon(10, 300)}]},
     ["body", "fleet", "vehicles", 1, "start"], "north of the search area"),
    ({"vehicles": [{"start": latlon(10, 10)}, {"start": latlon(11, 10)}]},
     ["body", "fleet", "vehicles", 1, "start"], "climb at the same time"),
    # conflicts every plan has, though the climbs do not overlap (pde_search.fleet.timeline.unavoidable_conflict):
    # one launch point at 60 m, take-offs 30 s apart: each descent takes 86 s, no order of landings fits
    ({"vehicles": [{"start": latlon(10, 10), "altitude_m": 60}, {"start": latlon(10, 10), "altitude_m": 60,
                                                                  "takeoff_delay_s": 30}]},
     ["body", "fleet", "vehicles", 1, "takeoff_delay_s"], "no order of their landings fits, whatever the plans"),
    # vehicle 1 climbs while vehicle 0 cannot be down yet, and nothing in the area is 300 m from vehicle 1's start
    ({"vehicles": [{"start": latlon(10, 10)}, {"start": latlon(70, 70), "takeoff_delay_s": 10}],
      "deconfliction": {"min_separation_m": 300.0}},
     ["body", "fleet", "vehicles", 1, "takeoff_delay_s"], "whatever the plan, they conflict"),
    ({"vehicles": [{"start": latlon(10, 10), "altitude_m": 10}, {"start": latlon(70, 10), "altitude_m": 13}],
      "deconfliction": {"mode": "altitude", "vertical_separation_m": 5}},
     ["body", "fleet", "vehicles", 1, "altitude_m"], "altitude bands"),
    ({"vehicles": [{"start": latlon(10, 10), "wingspan": 2}]},
     ["body", "fleet", "vehicles", 0, "wingspan"], "Extra inputs"),
    ({"vehicles": []}, ["body", "fleet", "vehicles"], "at least 1"),
    ({"vehicles": [{"start": latlon(10, 10), "vehicle": {"autopilot": "px4", "params": {"MPC_XY_CRUISE": -1}}}]},
     ["body", "fleet", "vehicles", 0, "vehicle", "params", "MPC_XY_CRUISE"], "negative"),
    ({"vehicles": [{"start": latlon(10, 10)}], "deconfliction": {"mode": "radio"}},
     ["body", "fleet", "deconfliction", "mode"], "separation"),
])
def test_bad_fleets_are_422_naming_the_field(client, fleet, loc, words):
    r = client.post("/plans", json={"scenario": "experiment", "fleet": fleet})
    assert r.status_code == 422, r.text
    errs = r.json()["detail"]
    assert any(e["loc"] == loc and words in e["msg"] for e in errs), errs
    assert client.get("/plans").json()["total"] == 0  # nothing stored


def test_one_launch_point_30_s_apart_is_decided_at_the_door(start_api, sqlite_url):
    """Two vehicles at one start, the second 30 s later (issue 9): at 60 m no plan can keep them apart (each
    descent takes 86 s), so the real server answers 422 naming vehicle 1's take-off delay and why, and stores
    nothing; at the preset's 6.5 m there is time between the flights, and the plan is accepted."""
    api = start_api(sqlite_url)
    same = latlon(10, 10)
    high = fleet_request(vehicles=[{"start": same, "altitude_m": 60}, {"start": same, "altitude_m": 60,
                                                                       "takeoff_delay_s": 30}],
                         deconfliction={"min_separation_m": 20.0})
    r = api.client.post("/plans", json=high)
    assert r.status_code == 422, r.text
    [err] = r.json()["detail"]
    assert err["loc"] == ["body", "fleet", "vehicles", 1, "takeoff_delay_s"], err
    assert "take off 0.0 m apart (they need 21.0 m)" in err["msg"] and "descents take 85.7 s" in err["msg"], err
    assert "no order of their landings fits" in err["msg"], err
    assert api.client.get("/plans").json()["total"] == 0
    low = fleet_request(vehicles=[{"start": same}, {"start": same, "takeoff_delay_s": 30}],
                        deconfliction={"min_separation_m": 20.0})
    assert api.client.post("/plans", json=low).status_code == 202


def test_fleet_needs_the_flyable_planner(client):
    body = fleet_request()
    body["optimizer"]["algorithm"] = "pde"
    r = client.post("/plans", json=body)
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", "optimizer", "algorithm"]


def test_fleet_refuses_a_coarse_grid(client):
    body = fleet_request()
    body["optimizer"]["coarse_cell_m"] = 2.0
    r = client.post("/plans", json=body)
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", "optimizer", "coarse_cell_m"]
    assert "fleet" in r.json()["detail"][0]["msg"]
    assert client.get("/plans").json()["total"] == 0


def test_the_documented_fleet_request_is_accepted(client):
    import re

    from .conftest import REPO

    doc = (REPO / "docs" / "fleet.md").read_text()
    body = json.loads(re.findall(r"```json\n(.*?)```", doc, re.S)[0])
    r = client.post("/plans", json=body)
    assert r.status_code == 202, r.text
    stored = client.get(f"/plans/{r.json()['id']}").json()["request"]["fleet"]
    assert [v["name"] for v in stored["vehicles"]] == ["north", "south"]


def test_fleet_budget_counts_every_pass(client):
    """Five passes (2 greedy, 2 ascent, 1 joint) exceed the default compute budget that one pass fits in."""
    body = fleet_request(joint=True)
    body["optimizer"] = {"population": 2000, "iterations": 7000, "seed": 1}  # one pass: 1e10 of 2e10
    one = client.post("/plans", json={"scenario": "experiment", "optimizer": body["optimizer"]})
    r = client.post("/plans", json=body)
    assert one.status_code == 202, one.text
    assert r.status_code == 422 and "compute budget" in r.text, r.text
