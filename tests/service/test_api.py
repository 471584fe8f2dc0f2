"""The API in-process (httpx TestClient on the ASGI app, real SQLite file)."""
from __future__ import annotations

import math

import pytest
from fastapi import APIRouter, Depends

from app import deps, store
from app.db import Database
from app.main import create_app
from app.settings import Settings, get_settings
from pde_search.geo import LocalFrame
from pde_search.presets import PRESETS

from .conftest import EXPERIMENT_SMALL, TestClient, settings_for
from .test_validation import LKP, valid_request


def test_post_returns_202_with_location_and_links(client):
    r = client.post("/plans", json=EXPERIMENT_SMALL)
    assert r.status_code == 202
    body = r.json()
    pid = body["id"]
    assert body["status"] == "queued"
    assert r.headers["location"] == f"/plans/{pid}"
    assert body["links"] == {"self": f"/plans/{pid}", "geojson": f"/plans/{pid}.geojson",
                             "cancel": f"/plans/{pid}/cancel"}
    plan = client.get(f"/plans/{pid}").json()
    assert plan["status"] == "queued" and plan["attempts"] == 0 and plan["uploads"] == []
    assert plan["progress"] == {"iteration": None, "iterations": 10, "best_detection_probability": None,
                                "updated_at": None}
    assert plan["created_at"].endswith("Z") and plan["started_at"] is None and plan["finished_at"] is None
    # normalised: the preset's sigma fraction and every default written out
    assert plan["request"] == {"name": None, "scenario": "experiment", "sigma_fraction": 0.25,
                               "optimizer": {"algorithm": "flyable_pde", "population": 40, "iterations": 10, "seed": 1,
                                             "coarse_cell_m": None, "fine_iterations": 10},
                               "grid": {"cell_m": 1.0}, "last_seen": None, "takeoff": None, "looks": 30,
                               "vehicle": {"autopilot": "ardupilot", "params": {}},
                               "wind": {"speed_mps": 0.0, "from_deg": 0.0, "gust_mps": 0.0}}
    assert plan["problem"]["mu0_xy"] == [50.0, 70.0] and plan["problem"]["sigma_m"] == 20.0


def test_geojson_404_and_409(client):
    assert client.get("/plans/0123456789abcdef0123456789abcdef.geojson").status_code == 404
    assert client.get("/plans/nope").status_code == 404
    pid = client.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    r = client.get(f"/plans/{pid}.geojson")
    assert r.status_code == 409 and "queued" in r.json()["detail"]


def test_custom_request_defaults(client):
    """The paper's camera, looks and budget; the flyable planner."""
    body = {"last_known": dict(LKP),
            "search_area": {"center": dict(LKP), "width_m": 100, "height_m": 60},
            "target": {"speed_mps": 2.0, "course_deg": 90},
            "uav": {"start": {"lat": LKP["lat"] - 0.0002, "lon": LKP["lon"] - 0.0003}}}
    r = client.post("/plans", json=body)
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    req, prob = plan["request"], plan["problem"]
    assert req["camera"] == {"hfov_deg": 80.0, "vfov_deg": 60.0, "tilt_deg": 30.0, "ttp": 47.327, "v50": 2.7}
    assert req["target"]["area_m2"] == 0.25 and req["target"]["sigma_m"] == 15.0  # 25% of the shorter side
    assert req["optimizer"]["algorithm"] == "flyable_pde" and req["optimizer"]["population"] == 500
    assert req["optimizer"]["iterations"] == 100 and isinstance(req["optimizer"]["seed"], int)
    assert req["looks"] == 30 and req["dt_s"] == 1.0 and req["grid"] == {"cell_m": 1.0}
    assert prob["width_m"] == 100 and prob["height_m"] == 60
    # the last known position is the area centre; course 090 = due east
    assert prob["mu0_xy"] == pytest.approx([50.0, 30.0], abs=1e-6)
    assert prob["target_velocity_xy_mps"] == pytest.approx([2.0, 0.0], abs=1e-12)
    assert prob["rho_max_m"] == 5.0 and prob["rho_min_m"] == 0.0 and prob["altitude_m"] == 6.5
    # the start, converted back, is where it was posted
    frame = LocalFrame.centred(LKP["lat"], LKP["lon"], 100, 60)
    lon, lat = frame.to_lonlat(*prob["start_xy"])
    assert (float(lat), float(lon)) == pytest.approx((LKP["lat"] - 0.0002, LKP["lon"] - 0.0003), abs=1e-9)
    assert prob["start_xy"][0] < 50 and prob["start_xy"][1] < 30


def test_bbox_request(client):
    body = valid_request()
    body["search_area"] = {"bbox": [105.7760, 21.0525, 105.7769, 21.0532]}
    body["uav"]["start"] = {"lat": 21.0526, "lon": 105.7761}
    r = client.post("/plans", json=body)
    assert r.status_code == 202, r.text
    prob = client.get(r.headers["location"]).json()["problem"]
    # 0.0009 deg of longitude at 21.05 N ~ 93.5 m, 0.0007 deg of latitude ~ 77.5 m
    assert prob["width_m"] == pytest.approx(93.5, abs=0.5) and prob["height_m"] == pytest.approx(77.5, abs=0.5)


def test_course_is_compass(client):
    body = valid_request()  # course 180: walking south
    prob = client.get(client.post("/plans", json=body).headers["location"]).json()["problem"]
    assert prob["target_velocity_xy_mps"] == pytest.approx([0.0, -1.5], abs=1e-12)


def test_list_newest_first_paginated_and_filtered(client):
    ids = [client.post("/plans", json=EXPERIMENT_SMALL).json()["id"] for _ in range(5)]
    client.post(f"/plans/{ids[1]}/cancel")
    page = client.get("/plans", params={"limit": 2}).json()
    assert page["total"] == 5 and page["limit"] == 2 and page["offset"] == 0
    assert [p["id"] for p in page["items"]] == ids[::-1][:2]
    page2 = client.get("/plans", params={"limit": 2, "offset": 2}).json()
    assert [p["id"] for p in page2["items"]] == ids[::-1][2:4]
    cancelled = client.get("/plans", params={"status": "cancelled"}).json()
    assert cancelled["total"] == 1 and cancelled["items"][0]["id"] == ids[1]
    assert client.get("/plans", params={"status": "queued"}).json()["total"] == 4


def test_cancel_a_queued_plan(client):
    pid = client.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    r = client.post(f"/plans/{pid}/cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled" and r.json()["finished_at"]
    assert client.post(f"/plans/{pid}/cancel").status_code == 200  # idempotent
    assert client.post("/plans/0123456789abcdef0123456789abcdef/cancel").status_code == 404
    assert client.get(f"/plans/{pid}.geojson").status_code == 409


def test_scenarios_lists_the_presets(client):
    body = client.get("/scenarios").json()
    assert body["scenarios"] == [p.summary() for p in PRESETS.values()]
    assert "pde" in body["algorithms"]


def test_healthz_without_workers_is_503(client):
    r = client.get("/healthz")
    assert r.status_code == 503
    body = r.json()
    assert body["database"] == "ok" and body["workers"] == [] and "python -m worker" in body["detail"]


def test_openapi_docs(client):
    spec = client.get("/openapi.json").json()
    assert "/plans" in spec["paths"] and "/plans/{plan_id}.geojson" in spec["paths"]
    assert client.get("/docs").status_code == 200


def test_unexpected_errors_are_a_500_without_traceback(sqlite_url):
    app = create_app(settings_for(sqlite_url))
    router = APIRouter()

    @router.get("/boom")
    def boom():
        raise RuntimeError("secret internals /etc/passwd")

    app.include_router(router)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/boom")
    assert r.status_code == 500
    assert r.json()["detail"] == "internal server error" and len(r.json()["error_id"]) == 12
    assert "secret" not in r.text and "Traceback" not in r.text


# ------------------------------------------------- glue for the mission routes
def test_record_upload_is_listed_on_the_plan(client):
    pid = client.post("/plans", json=EXPERIMENT_SMALL).json()["id"]
    Session_ = client.app.state.sessionmaker
    with Session_() as db:
        row = store.record_upload(db, pid, vehicle="sitl", autopilot="px4", items=34, result="accepted",
                                  detail="MAV_MISSION_ACCEPTED")
        assert row.id
        with pytest.raises(store.PlanNotFound):
            store.record_upload(db, "nope", vehicle="x", autopilot="px4", items=0, result="x", detail=None)
    uploads = client.get(f"/plans/{pid}").json()["uploads"]
    assert len(uploads) == 1
    u = uploads[0]
    assert (u["vehicle"], u["autopilot"], u["items"], u["result"], u["detail"]) == (
        "sitl", "px4", 34, "accepted", "MAV_MISSION_ACCEPTED")


def test_shared_dependencies(sqlite_url):
    """get_finished_plan_geojson / require_token / get_settings as another router uses them."""
    settings = settings_for(sqlite_url, api_token="tok",
                            vehicles="solo=udpout:192.168.1.10:14550; sitl=udpin:127.0.0.1:14551")
    app = create_app(settings)
    router = APIRouter()

    @router.post("/t/{plan_id}", dependencies=[Depends(deps.require_token)])
    async def t(plan_id: str, doc: dict = Depends(deps.get_finished_plan_geojson),
                s: Settings = Depends(get_settings), database: Database = Depends(deps.get_database)):
        status = await database.run(lambda db: store.get_plan(db, plan_id).status)
        return {"kind": doc["type"], "vehicles": s.vehicle_map(), "status": status}

    app.include_router(router)
    auth = {"Authorization": "Bearer tok"}
    with TestClient(app) as c:
        assert c.post("/t/nope").status_code == 401
        assert c.post("/t/nope", headers=auth).status_code == 404
        pid = c.post("/plans", json=EXPERIMENT_SMALL, headers=auth).json()["id"]
        assert c.post(f"/t/{pid}", headers=auth).status_code == 409
        # finish it by hand, as a worker would
        with app.state.sessionmaker() as db:
            row = store.get_plan(db, pid)
            row.status, row.result_geojson = "succeeded", '{"type": "FeatureCollection", "features": []}'
            db.commit()
        r = c.post(f"/t/{pid}", headers=auth)
        assert r.status_code == 200
        assert r.json() == {"kind": "FeatureCollection", "status": "succeeded",
                            "vehicles": {"solo": "udpout:192.168.1.10:14550", "sitl": "udpin:127.0.0.1:14551"}}
        assert c.get(f"/plans/{pid}.geojson").text == '{"type": "FeatureCollection", "features": []}'
        assert c.get(f"/plans/{pid}.geojson").headers["content-type"] == "application/geo+json"


def test_vehicle_map_parsing():
    assert Settings(vehicles="").vehicle_map() == {}
    assert Settings(vehicles="a=udpin:0.0.0.0:14550;;b = tcp:127.0.0.1:5760 ;").vehicle_map() == {
        "a": "udpin:0.0.0.0:14550", "b": "tcp:127.0.0.1:5760"}
    with pytest.raises(ValueError, match="name=connection"):
        Settings(vehicles="justaname").vehicle_map()


def test_settings_from_environment(monkeypatch):
    monkeypatch.setenv("DATABASE_URL", "sqlite:////tmp/x.db")
    monkeypatch.setenv("PDE_API_TOKEN", "abc")
    monkeypatch.setenv("PDE_WORKER_PROCESSES", "2")
    monkeypatch.setenv("PDE_VEHICLES", "solo=udpout:10.0.0.1:14550")
    s = Settings()
    assert s.database_url == "sqlite:////tmp/x.db" and s.token == "abc" and "abc" not in repr(s)
    assert s.host == "127.0.0.1" and s.port == 8000 and s.max_attempts == 3
    from app.settings import available_cores

    assert s.planner_threads == max(1, available_cores() // 2)
    assert s.vehicle_map() == {"solo": "udpout:10.0.0.1:14550"}
    get_settings.cache_clear()
    try:
        assert get_settings().token == "abc"
    finally:
        get_settings.cache_clear()
    assert math.isclose(Settings().worker_timeout_s, 3 * Settings().heartbeat_s)
