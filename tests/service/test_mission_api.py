"""Mission files and MAVLink upload through the running service (real uvicorn, worker,
SQLite file) against MAVSDK 4.1.0 in-process as the vehicle, configured by PDE_VEHICLES."""
from __future__ import annotations

import sys
import threading
import time
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import gpxpy
import pytest
from mavsdk.plugins.mission_raw_server import MissionRawServerResult
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mav

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the MAVLink peers
from pde_search.flight.export import FILE_FRAME  # noqa: E402
from pde_search.flight.mission import build_fence, build_mission, mission_spec  # noqa: E402

from mavsdk_peer import MavsdkAutopilot, assert_same_items, free_udp_port, mavsdk_ground_station  # noqa: E402

TOKEN = "s3cret-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
REQUEST = {"scenario": "experiment", "optimizer": {"population": 24, "iterations": 3, "seed": 4}}


@pytest.fixture
def vehicle():
    v = MavsdkAutopilot()
    yield v
    v.close()


@pytest.fixture
def service(start_api, start_worker, sqlite_url, vehicle):
    """API + worker; vehicles: 'sitl' = the MAVSDK vehicle, 'ghost' = a loopback port nobody serves."""
    ghost = free_udp_port()
    api = start_api(sqlite_url, PDE_API_TOKEN=TOKEN,
                    PDE_VEHICLES=f"sitl={vehicle.url}; ghost=udpout:127.0.0.1:{ghost}")
    start_worker(sqlite_url)
    return api


def finished_plan(api) -> tuple[str, dict]:
    r = api.client.post("/plans", json=REQUEST, headers=AUTH)
    assert r.status_code == 202, r.text
    plan_id = r.json()["id"]
    deadline = time.monotonic() + 90
    while True:
        status = api.client.get(f"/plans/{plan_id}").json()["status"]
        if status == "succeeded":
            break
        assert status in ("queued", "running") and time.monotonic() < deadline, status
        time.sleep(0.1)
    doc = api.client.get(f"/plans/{plan_id}.geojson").json()
    return plan_id, doc


def in_file_frames(items):
    return [replace(it, frame=FILE_FRAME.get(it.frame, it.frame)) for it in items]


def test_files_open_in_their_parsers_and_upload_reaches_the_vehicle(service, vehicle, tmp_path):
    api = service
    plan_id, doc = finished_plan(api)
    client = api.client

    # --- the four files, each through its real parser
    r = client.get(f"/plans/{plan_id}/mission.plan", params={"autopilot": "px4", "rtl": "false"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/json")
    assert r.headers["content-disposition"] == f'attachment; filename="pde-{plan_id}-mission.plan"'
    px4 = build_mission(doc, autopilot="px4", rtl=False)
    r_wp = client.get(f"/plans/{plan_id}/mission.waypoints", params={"autopilot": "ardupilot"})
    assert r_wp.status_code == 200 and r_wp.headers["content-type"].startswith("text/plain")
    assert r_wp.headers["content-disposition"].endswith('-mission.waypoints"')
    ardupilot = build_mission(doc, autopilot="ardupilot")
    with mavsdk_ground_station(f"udpout://127.0.0.1:{vehicle.port}") as (_gs, _system, mission_raw):
        imported = mission_raw.import_qgroundcontrol_mission_from_string(r.text)
        assert_same_items(imported.mission_items, in_file_frames(px4))
        imported = mission_raw.import_mission_planner_mission_from_string(r_wp.text)
        assert_same_items(imported.mission_items, in_file_frames(ardupilot))  # row 0 = our home item
    path = tmp_path / "m.waypoints"
    path.write_text(r_wp.text)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(ardupilot)
    for i, it in enumerate(ardupilot):
        w = loader.wp(i)
        assert (w.seq, w.command) == (i, it.command)
        if it.frame != mav.MAV_FRAME_MISSION:
            assert round(w.x * 1e7) == it.x and round(w.y * 1e7) == it.y

    waypoints = mission_spec(doc).waypoints
    r = client.get(f"/plans/{plan_id}/path.gpx")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/gpx+xml")
    gpx = gpxpy.parse(r.text)
    assert len(gpx.waypoints) == len(waypoints)
    for p, w in zip(gpx.routes[0].points, waypoints):
        assert abs(p.longitude - w.lon) < 1e-7 and abs(p.latitude - w.lat) < 1e-7
    r = client.get(f"/plans/{plan_id}/path.kml")
    assert r.status_code == 200 and r.headers["content-type"].startswith("application/vnd.google-earth.kml+xml")
    root = ET.fromstring(r.content)
    ns = "{http://www.opengis.net/kml/2.2}"
    line = root.find(f".//{ns}Placemark[@id='path']/{ns}LineString/{ns}coordinates").text.split()
    assert len(line) == len(waypoints)
    for c, w in zip(line, waypoints):
        lon, lat, _alt = map(float, c.split(","))
        assert abs(lon - w.lon) < 1e-7 and abs(lat - w.lat) < 1e-7

    # --- the upload: every item the vehicle holds is the plan's
    for autopilot, options in (("px4", {"rtl": False}), ("ardupilot", {})):
        r = client.post(f"/plans/{plan_id}/upload", json={"vehicle": "sitl", "autopilot": autopilot, **options},
                        headers=AUTH)
        assert r.status_code == 200, r.text
        want = build_mission(doc, autopilot=autopilot, **options)
        body = r.json()
        assert body["result"] == "accepted" and body["ack"] == "MAV_MISSION_ACCEPTED" and body["items"] == len(want)
        result, got = vehicle.wait_mission()
        assert result == MissionRawServerResult.SUCCESS
        assert_same_items(got, want)

    uploads = client.get(f"/plans/{plan_id}").json()["uploads"]
    assert [(u["vehicle"], u["autopilot"], u["result"], u["items"]) for u in uploads] == [
        ("sitl", "px4", "accepted", len(px4)), ("sitl", "ardupilot", "accepted", len(ardupilot))]
    # the .plan carries the search area as its inclusion geofence
    fence = build_fence(doc)
    plan_file = client.get(f"/plans/{plan_id}/mission.plan").json()
    assert plan_file["geoFence"]["polygons"][0]["polygon"] == [[it.x / 1e7, it.y / 1e7] for it in fence]


def test_upload_errors(service):
    api = service
    plan_id, _doc = finished_plan(api)
    client = api.client
    url = f"/plans/{plan_id}/upload"

    assert client.post(url, json={"vehicle": "sitl"}).status_code == 401  # the token is set
    assert client.post(url, json={"vehicle": "sitl"}, headers={"Authorization": "Bearer nope"}).status_code == 403
    r = client.post(url, json={"vehicle": "solo"}, headers=AUTH)
    assert r.status_code == 404 and "solo" in r.json()["detail"] and "sitl" in r.json()["detail"]
    for bad in ({"vehicle": "sitl", "connection": "udpout:127.0.0.1:14550"},
                {"vehicle": "sitl", "address": "127.0.0.1", "port": 14550},
                {"vehicle": "sitl", "device": "/dev/ttyACM0"}):
        r = client.post(url, json=bad, headers=AUTH)
        assert r.status_code == 422, r.text
        locs = {tuple(e["loc"][-1:]) for e in r.json()["detail"]}
        assert r.json()["detail"] and locs <= {("connection",), ("address",), ("port",), ("device",)}
    r = client.post(url, json={"vehicle": "udpout:127.0.0.1:14550"}, headers=AUTH)
    assert r.status_code == 404  # a connection string is not a vehicle name
    r = client.post(url, json={"vehicle": "sitl", "autopilot": "inav"}, headers=AUTH)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-1] == "autopilot"
    assert client.post("/plans/nosuchplan/upload", json={"vehicle": "sitl"}, headers=AUTH).status_code == 404
    assert client.get("/plans/nosuchplan/mission.plan").status_code == 404
    r = client.get(f"/plans/{plan_id}/mission.plan", params={"fence_margin_m": -1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "fence_margin_m"]

    # no vehicle behind 'ghost': 504 within the deadline; meanwhile the API keeps answering
    # (the transfer runs in a thread) and a second upload to the same vehicle is refused
    out = {}

    def slow_upload():
        t0 = time.monotonic()
        out["response"] = client.post(url, json={"vehicle": "ghost", "timeout_s": 2.5}, headers=AUTH)
        out["elapsed"] = time.monotonic() - t0

    t = threading.Thread(target=slow_upload)
    t.start()
    time.sleep(0.5)
    t0 = time.monotonic()
    assert client.get("/healthz").status_code in (200, 503)
    assert time.monotonic() - t0 < 1.0
    r = client.post(url, json={"vehicle": "ghost"}, headers=AUTH)
    assert r.status_code == 409 and "already running" in r.json()["detail"]
    t.join(10)
    r = out["response"]
    assert r.status_code == 504, r.text
    assert 2.4 < out["elapsed"] < 4.0
    assert r.json()["result"] == "not_responding"
    # named once, and the server does not reveal the vehicle's address
    assert r.json()["detail"] == "no heartbeat from vehicle 'ghost' within 2.5 s", r.json()
    uploads = client.get(f"/plans/{plan_id}").json()["uploads"]
    assert [(u["vehicle"], u["result"]) for u in uploads] == [("ghost", "not_responding")]
    assert uploads[0]["detail"] == r.json()["detail"]  # recorded as answered


def test_unfinished_plan_is_409(start_api, sqlite_url):
    api = start_api(sqlite_url, PDE_API_TOKEN=TOKEN, PDE_VEHICLES="sitl=udpout:127.0.0.1:9")  # no worker: stays queued
    r = api.client.post("/plans", json=REQUEST, headers=AUTH)
    assert r.status_code == 202, r.text
    plan_id = r.json()["id"]
    for fmt in ("mission.plan", "mission.waypoints", "path.gpx", "path.kml"):
        assert api.client.get(f"/plans/{plan_id}/{fmt}").status_code == 409
    r = api.client.post(f"/plans/{plan_id}/upload", json={"vehicle": "sitl"}, headers=AUTH)
    assert r.status_code == 409
