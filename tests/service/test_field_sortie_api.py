"""Issue 21 through the API and the CLI: a take-off outside the search area, an endurance budget."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys

import pytest

from app.settings import Settings
from pde_search.geo import LocalFrame

from .conftest import TestClient  # noqa: F401  (the client fixture's type)

#: a hiker overdue in the Lauterbrunnen valley: a 300 m x 200 m area, the team at the road south of it
CENTRE = {"lat": 46.5935, "lon": 7.9087}
W, H = 300.0, 200.0
FRAME = LocalFrame.centred(CENTRE["lat"], CENTRE["lon"], W, H)


def start_south(metres: float) -> dict:
    """The point ``metres`` south of the area's southern edge, below its centre."""
    lon, lat = FRAME.to_lonlat(W / 2, -metres)
    return {"lat": float(lat), "lon": float(lon)}


def body(start: dict, **uav) -> dict:
    return {"name": "Lauterbrunnen", "last_known": dict(CENTRE),
            "search_area": {"center": dict(CENTRE), "width_m": W, "height_m": H},
            "target": {"speed_mps": 0.5, "course_deg": 20, "sigma_m": 60},
            "uav": {"start": start, "altitude_m": 30, "max_speed_mps": 8, **uav},
            "optimizer": {"population": 12, "iterations": 2, "seed": 5}, "grid": {"cell_m": 2.0}}


def _run_one(url: str) -> None:
    from app import queue
    from worker.runner import Worker

    w = Worker(Settings(database_url=url, planner_threads=1))
    try:
        job = queue.claim(w.Session, w.id, 60)
        assert w.run_job(job) == "succeeded"
    finally:
        w.engine.dispose()


@pytest.mark.parametrize("metres", [17.0, 800.0])
def test_a_take_off_outside_the_area_plans(client, sqlite_url, metres):
    b = body(start_south(metres))
    b["looks"] = 200  # the budget N dt holds the transit in (100 s from 800 m at 8 m/s)
    r = client.post("/plans", json=b)
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    assert plan["problem"]["start_xy"] == pytest.approx([W / 2, -metres], abs=1e-6)
    assert plan["request"]["looks"] == 200 and "endurance_s" not in plan["request"]["uav"]  # stored as before
    _run_one(sqlite_url)
    doc = client.get(r.headers["location"] + ".geojson").json()
    m = doc["plan"]["mission"]
    assert m["takeoff_outside_m"] == pytest.approx(metres, abs=1e-6)
    assert m["transit_s"] > 0 and metres - 1 <= m["transit_m"] <= math.hypot(metres, W / 2) + 1  # to the edge
    assert m["total_s"] == pytest.approx(m["climb_s"] + m["duration_s"] + m["return_s"] + m["descent_s"])
    first = next(f for f in doc["features"] if f["properties"]["kind"] == "waypoint")
    assert first["geometry"]["coordinates"] == pytest.approx([start_south(metres)["lon"],
                                                              start_south(metres)["lat"]], abs=1e-9)
    result = client.get(r.headers["location"]).json()["result"]
    assert result["mission"]["transit_s"] == pytest.approx(m["transit_s"])


def test_a_take_off_25_km_away_is_refused(client):
    r = client.post("/plans", json=body(start_south(25_000.0)))
    assert r.status_code == 422
    (e,) = r.json()["detail"]
    assert e["loc"] == ["body", "uav", "start"]
    assert "25.0 km" in e["msg"] and "20 km" in e["msg"] and "south" in e["msg"]


def test_the_papers_algorithms_say_which_one_takes_off_outside(client):
    b = body(start_south(17.0))
    b["optimizer"]["algorithm"] = "pde"
    r = client.post("/plans", json=b)
    assert r.status_code == 422
    (e,) = r.json()["detail"]
    assert e["loc"] == ["body", "uav", "start"] and "17 m south" in e["msg"] and "flyable_pde" in e["msg"]


def test_with_an_endurance_the_looks_are_the_time_left_and_the_sortie_fits(client, sqlite_url):
    r = client.post("/plans", json=body(start_south(800.0), endurance_s=600))
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    req = plan["request"]
    assert req["uav"]["endurance_s"] == 600 and req["uav"]["reserve_s"] == 120.0
    looks = plan["problem"]["looks"]
    assert req["looks"] == looks and 150 < looks < 480
    _run_one(sqlite_url)
    m = client.get(r.headers["location"] + ".geojson").json()["plan"]["mission"]
    assert m["total_s"] <= 600 - 120
    assert m["endurance_s"] == 600 and m["reserve_s"] == 120 and m["endurance_left_s"] >= 120
    assert m["budget_s"] == looks * 1.0
    # one look more than the battery allows is refused, naming both fields and the time missing
    b = body(start_south(800.0), endurance_s=600)
    b["looks"] = looks + 1
    r = client.post("/plans", json=b)
    assert r.status_code == 422
    errs = r.json()["detail"]
    assert [e["loc"] for e in errs] == [["body", "looks"], ["body", "uav", "endurance_s"]]
    missing = re.search(r"([\d.]+) s more than uav.endurance_s 600 s", errs[0]["msg"])
    assert missing and 0 < float(missing.group(1)) <= 1.0, errs[0]["msg"]  # less than the one look's dt
    assert f"at most {looks} looks" in errs[0]["msg"] and errs[1]["msg"] == errs[0]["msg"]
    b["looks"] = looks
    assert client.post("/plans", json=b).status_code == 202
    r = client.post("/plans", json=body(start_south(800.0), endurance_s=600, reserve_s=60))
    assert client.get(r.headers["location"]).json()["problem"]["looks"] == looks + 60


@pytest.mark.parametrize("uav,field", [
    ({"endurance_s": 0}, "endurance_s"),
    ({"endurance_s": -60}, "endurance_s"),
    ({"endurance_s": 1e6}, "endurance_s"),
    ({"endurance_s": "600"}, "endurance_s"),
    ({"endurance_s": 90}, "endurance_s"),  # the climb, the return and the landing alone take longer
    ({"endurance_s": 600, "reserve_s": 600}, "reserve_s"),
    ({"endurance_s": 600, "reserve_s": -1}, "reserve_s"),
    ({"reserve_s": 60}, "reserve_s"),  # a reserve of no battery
    ({"endurance_s": 600, "px4": True}, "endurance_s"),  # no bound on PX4's mission end yet
])
def test_bad_endurance_and_reserve_are_422s_naming_the_field(client, uav, field):
    px4 = uav.pop("px4", False)
    b = body(start_south(17.0), **uav)
    if px4:
        b["vehicle"] = {"autopilot": "px4", "params": {}}
    r = client.post("/plans", json=b)
    assert r.status_code == 422, r.text
    assert [e["loc"] for e in r.json()["detail"]] == [["body", "uav", field]]


CLI = [sys.executable, "-m", "pde_search.cli"]


def test_the_cli_plans_a_take_off_outside_with_a_battery(tmp_path):
    for metres in (17.0, 800.0):
        s = start_south(metres)
        out = tmp_path / f"{metres:g}.geojson"
        r = subprocess.run([*CLI, "plan", "--lat", str(CENTRE["lat"]), "--lon", str(CENTRE["lon"]),
                            "--start-lat", repr(s["lat"]), "--start-lon", repr(s["lon"]), "--area-m", "200",
                            "--altitude", "30", "--uav-speed", "8", "--target-speed", "0.5", "--target-course", "20",
                            "--endurance", "600", "--reserve", "90", "--population", "8", "--iterations", "1",
                            "--seed", "3", "--cell-m", "2", "--threads", "1", "--quiet", "--out", str(out)],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stderr
        m = json.loads(out.read_text())["plan"]["mission"]
        assert m["total_s"] <= 600 - 90 and m["reserve_s"] == 90
        assert "sortie" in r.stderr and "endurance 600 s" in r.stderr and "transit" in r.stderr
    s = start_south(25_000.0)
    r = subprocess.run([*CLI, "plan", "--lat", str(CENTRE["lat"]), "--lon", str(CENTRE["lon"]),
                        "--start-lat", repr(s["lat"]), "--start-lon", repr(s["lon"]), "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "invalid uav.start" in r.stderr and "20 km" in r.stderr
    r = subprocess.run([*CLI, "plan", "--scenario", "1", "--endurance", "600", "--out", str(tmp_path / "y")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "--endurance" in r.stderr


def test_a_search_sortie_takes_off_outside_the_area_with_its_own_battery(client, sqlite_url):
    r = client.post("/searches", json={"last_seen": "2024-05-01T09:40:00Z", "last_known": dict(CENTRE),
                                       "search_area": {"center": dict(CENTRE), "width_m": W, "height_m": H},
                                       "target": {"speed_mps": 0.5, "course_deg": 20, "sigma_m": 60}})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    uav = {"start": start_south(800.0), "altitude_m": 30, "max_speed_mps": 8, "endurance_s": 420}
    r = client.post(f"/searches/{sid}/sorties", json={"takeoff": "2024-05-01T10:00:00Z", "uav": uav,
                                                      "optimizer": {"population": 12, "iterations": 2, "seed": 1}})
    assert r.status_code == 202, r.text
    plan = client.get(r.json()["links"]["plan"]).json()
    assert plan["problem"]["start_xy"] == pytest.approx([W / 2, -800.0], abs=1e-6)
    assert 50 < plan["problem"]["looks"] < 300 and plan["request"]["uav"]["reserve_s"] == 84.0
    _run_one(sqlite_url)
    doc = client.get(r.json()["links"]["plan"] + ".geojson").json()
    m = doc["plan"]["mission"]
    assert m["total_s"] <= 420 - 84 and m["transit_s"] > 0 and doc["plan"]["search"]["sortie"] == 1


def test_the_worked_field_example_of_the_docs_is_what_the_server_answers(client):
    from .test_docs_samples import json_blocks

    (req,) = [b for b in json_blocks() if b.get("name") == "hiker overdue, Lauterbrunnen"]
    r = client.post("/plans", json=req)
    assert r.status_code == 202, r.text
    assert client.get(r.headers["location"]).json()["problem"]["looks"] == 574
    r = client.post("/plans", json={**req, "looks": 600})
    assert r.status_code == 422
    assert [e["loc"] for e in r.json()["detail"]] == [["body", "looks"], ["body", "uav", "endurance_s"]]
    assert "25.5 s more than uav.endurance_s 900 s; at most 574 looks fit" in r.json()["detail"][0]["msg"]


def test_a_fleet_with_a_battery_is_refused_for_now(client):
    b = body(start_south(17.0), endurance_s=600)
    lon, lat = FRAME.to_lonlat(20.0, 20.0)
    b["fleet"] = {"vehicles": [{"name": "a", "start": {"lat": float(lat), "lon": float(lon)}}]}
    r = client.post("/plans", json=b)
    assert r.status_code == 422
    assert [e["loc"] for e in r.json()["detail"]] == [["body", "uav", "endurance_s"]]
