"""DJI WPML, Litchi and CalTopo through the running service (real uvicorn, worker, SQLite file): a
CalTopo map becomes a request (POST /caltopo/request) that plans as it is, and its files read back
with the independent parsers of tests/flight/test_dji_litchi.py and tests/test_caltopo.py."""
from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import pytest
import xmlschema

from tests.flight.test_dji_litchi import check_litchi, check_wpml  # noqa: E402

MAP = Path(__file__).resolve().parents[1] / "data" / "caltopo_three_segments.json"
TOKEN = "s3cret-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SMALL = {"population": 16, "iterations": 2, "seed": 4}


@pytest.fixture(scope="module")
def schemas():
    here = Path(__file__).resolve().parents[1] / "wpml"
    return xmlschema.XMLSchema11(str(here / "template.xsd")), xmlschema.XMLSchema11(str(here / "waylines.xsd"))


def wait_finished(client, plan_id: str) -> None:
    deadline = time.monotonic() + 90
    while True:
        status = client.get(f"/plans/{plan_id}", headers=AUTH).json()["status"]
        if status == "succeeded":
            return
        assert status in ("queued", "running") and time.monotonic() < deadline, status
        time.sleep(0.1)


def test_caltopo_map_to_plan_to_dji_litchi_and_back(start_api, start_worker, sqlite_url, schemas):
    api = start_api(sqlite_url, PDE_API_TOKEN=TOKEN)
    start_worker(sqlite_url)
    client = api.client
    caltopo = json.loads(MAP.read_text())

    assert client.post("/caltopo/request", json=caltopo).status_code == 401  # a write: the token
    r = client.post("/caltopo/request", json=caltopo, headers=AUTH)
    assert r.status_code == 200, r.text
    body = r.json()
    assert [s["title"] for s in body["caltopo"]["segments"]] == ["A 101", "A 102", "B 201"]
    assert body["caltopo"]["last_known"]["title"] == "LKP" and body["caltopo"]["launch"]["title"] == "UAV launch"
    r = client.post("/plans", json={**body["request"], "optimizer": SMALL}, headers=AUTH)  # as it is
    assert r.status_code == 202, r.text
    plan_id = r.json()["id"]
    wait_finished(client, plan_id)
    doc = client.get(f"/plans/{plan_id}.geojson", headers=AUTH).json()

    r = client.get(f"/plans/{plan_id}/mission.kmz", params={"drone": "m3t"}, headers=AUTH)
    assert r.status_code == 200 and r.headers["content-type"] == "application/vnd.google-earth.kmz"
    assert r.headers["content-disposition"] == f'attachment; filename="pde-{plan_id}-mission.kmz"'
    check_wpml(doc, r.content, schemas, drone="m3t")
    r = client.get(f"/plans/{plan_id}/mission.kmz", params={"rtl": "false"}, headers=AUTH)
    check_wpml(doc, r.content, schemas, drone="m30t", rtl=False)

    r = client.get(f"/plans/{plan_id}/mission.litchi.csv", headers=AUTH)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
    assert r.headers["content-disposition"].endswith('-mission.litchi.csv"')
    check_litchi(doc, r.text)
    assert len(list(csv.reader(io.StringIO(r.text)))) >= 3

    r = client.get(f"/plans/{plan_id}/sortie.caltopo.json", headers=AUTH)
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/geo+json")
    assert r.json()["features"][-1]["properties"]["segment"] == "search area"
    r = client.post(f"/plans/{plan_id}/sortie.caltopo.json", json=caltopo, headers=AUTH)
    assert r.status_code == 200, r.text
    segs = [f["properties"] for f in r.json()["features"] if "segment" in f["properties"]]
    assert [s["segment"] for s in segs] == ["A 101", "A 102", "B 201"]
    assert all(0 <= s["pod"] <= 1 and "POD of this UAV sortie" in s["description"] for s in segs)

    # --- bad input: a 4xx naming what is wrong
    for bad, loc in (({**caltopo, "crs": {"type": "name", "properties": {"name": "EPSG:32648"}}}, ["body", "crs"]),
                     ({**caltopo, "features": [f for f in caltopo["features"]
                                               if (f["geometry"] or {}).get("type") != "Polygon"]},
                      ["body", "features"])):
        for path in ("/caltopo/request", f"/plans/{plan_id}/sortie.caltopo.json"):
            r = client.post(path, json=bad, headers=AUTH)
            assert r.status_code == 422 and r.json()["detail"][0]["loc"] == loc, r.text
    r = client.get(f"/plans/{plan_id}/mission.kmz", params={"drone": "m300"}, headers=AUTH)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "drone"], r.text
    assert "m30t" in r.json()["detail"][0]["msg"]
    r = client.post("/caltopo/request", params={"start_lat": 21.05}, json=caltopo, headers=AUTH)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "start_lon"]
    far = client.post("/caltopo/request", params={"start_lat": 22.0, "start_lon": 105.7}, json=caltopo,
                      headers=AUTH)  # 100 km away: the area would be too large to plan
    assert far.status_code == 422 and "search_area" in far.json()["detail"][0]["msg"], far.text

    # --- documented
    spec = client.get("/openapi.json", headers=AUTH).json()
    for path, method in (("/plans/{plan_id}/mission.kmz", "get"), ("/plans/{plan_id}/mission.litchi.csv", "get"),
                         ("/plans/{plan_id}/sortie.caltopo.json", "get"), ("/plans/{plan_id}/sortie.caltopo.json",
                                                                          "post"), ("/caltopo/request", "post")):
        assert method in spec["paths"][path], path
    drone = next(p for p in spec["paths"]["/plans/{plan_id}/mission.kmz"]["get"]["parameters"] if p["name"] == "drone")
    assert set(drone["schema"]["enum"]) == {"m30", "m30t", "m3e", "m3t", "m3m"}


def test_unfinished_plan_is_409(start_api, sqlite_url):
    api = start_api(sqlite_url)  # no worker: the plan stays queued
    r = api.client.post("/plans", json={"scenario": "experiment", "optimizer": SMALL})
    plan_id = r.json()["id"]
    for path in ("mission.kmz", "mission.litchi.csv", "sortie.caltopo.json"):
        assert api.client.get(f"/plans/{plan_id}/{path}").status_code == 409
        assert api.client.get(f"/plans/nope/{path}").status_code == 404
