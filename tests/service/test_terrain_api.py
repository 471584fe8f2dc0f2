"""The service with a DEM (PDE_DEM_PATH, issue 24's safety slice): a startup error naming the setting for a DEM
it cannot read, a 422 at POST /plans (nothing queued) for a flight that would not keep uav.min_clearance_m above
the ground, a plan over the valley floor that reports its clearance, and, without a DEM, flat ground as before."""
from __future__ import annotations

import copy
import json

import pytest
from sqlalchemy import create_engine, func, select

from app import queue
from app.main import create_app
from app.models import PlanRow
from app.settings import ConfigurationError, Settings
from tests.terrain_dems import CENTER, write_geotiff

from .conftest import TestClient, settings_for

LAT, LON = CENTER
VALLEY = {"last_known": {"lat": LAT, "lon": LON},
          "search_area": {"center": {"lat": LAT, "lon": LON}, "width_m": 400.0, "height_m": 300.0},
          "uav": {"start": {"lat": LAT, "lon": LON}, "altitude_m": 100.0, "max_speed_mps": 10.0},
          "looks": 20, "optimizer": {"population": 8, "iterations": 1, "seed": 5}}


@pytest.fixture(scope="module")
def valley_tif(tmp_path_factory):
    return write_geotiff(tmp_path_factory.mktemp("dem") / "valley_utm.tif", "EPSG:32632")


def _plans(url: str) -> int:
    eng = create_engine(url)
    try:
        with eng.connect() as conn:
            return conn.execute(select(func.count()).select_from(PlanRow)).scalar_one()
    finally:
        eng.dispose()


def _run_one(url: str) -> str:
    from worker.runner import Worker

    w = Worker(Settings(database_url=url, planner_threads=1))
    try:
        return w.run_job(queue.claim(w.Session, w.id, 60))
    finally:
        w.engine.dispose()


def test_a_dem_it_cannot_read_is_a_startup_error_naming_the_setting(sqlite_url, tmp_path):
    for path, why in ((tmp_path / "missing.tif", "does not exist"), (tmp_path, "no SRTM .hgt tiles")):
        with pytest.raises(ConfigurationError) as e:
            create_app(settings_for(sqlite_url, dem_path=str(path)))
        assert str(e.value).startswith("PDE_DEM_PATH: ") and why in str(e.value)


def test_too_low_over_the_valley_is_a_422_and_nothing_is_queued(sqlite_url, valley_tif):
    with TestClient(create_app(settings_for(sqlite_url, dem_path=valley_tif))) as client:
        low = copy.deepcopy(VALLEY)
        low["uav"]["altitude_m"] = 60.0
        r = client.post("/plans", json=low)
        assert r.status_code == 422, r.text
        (err,) = r.json()["detail"]
        assert err["loc"] == ["body", "uav", "altitude_m"] and err["type"] == "terrain_clearance"
        assert "min_clearance_m = 20 m" in err["msg"] and "fly at altitude_m >=" in err["msg"]
        assert "AMSL at (46.59" in err["msg"]  # where the highest ground is
        # a smaller min_clearance_m does not make 60 m enough over a 64 m rise
        low["uav"]["min_clearance_m"] = 0.0
        assert client.post("/plans", json=low).status_code == 422
        away = copy.deepcopy(VALLEY)  # 11 km north: off the DEM
        north = {"lat": LAT + 0.1, "lon": LON}
        away["last_known"], away["search_area"]["center"], away["uav"]["start"] = dict(north), dict(north), dict(north)
        r = client.post("/plans", json=away)
        assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "search_area"]
        assert "does not cover the area" in r.json()["detail"][0]["msg"]
        preset = client.post("/plans", json={"scenario": "experiment"})  # Hanoi: off the DEM too
        assert preset.status_code == 422 and preset.json()["detail"][0]["loc"] == ["body", "scenario"]
    assert _plans(sqlite_url) == 0


def test_a_plan_over_the_valley_floor_reports_its_clearance(sqlite_url, valley_tif):
    with TestClient(create_app(settings_for(sqlite_url, dem_path=valley_tif))) as client:
        r = client.post("/plans", json=VALLEY)
        assert r.status_code == 202, r.text
        pid = r.json()["id"]
        assert _run_one(sqlite_url) == "succeeded"
        doc = client.get(f"/plans/{pid}.geojson").json()
        stored = client.get(f"/plans/{pid}").json()
    terrain = doc["plan"]["terrain"]
    assert terrain["model"] == "dem" and terrain["dem"] == {"name": "valley_utm.tif", "kind": "geotiff", "files": 1,
                                                           "crs": "EPSG:32632", "resolution": [10.0, 10.0]}
    assert abs(terrain["takeoff_ground_m"] - 800.0) < 2
    assert terrain["track_clearance"]["min_m"] >= terrain["min_clearance_m"] == 20.0
    assert valley_tif not in json.dumps(doc)  # the server's path stays on the server
    assert stored["request"]["uav"]["min_clearance_m"] == 20.0  # the value checked, written out


def test_without_a_dem_nothing_changes(sqlite_url):
    with TestClient(create_app(settings_for(sqlite_url))) as client:
        r = client.post("/plans", json=VALLEY)
        assert r.status_code == 202
        pid = r.json()["id"]
        assert "min_clearance_m" not in client.get(f"/plans/{pid}").json()["request"]["uav"]
        assert _run_one(sqlite_url) == "succeeded"
        assert client.get(f"/plans/{pid}.geojson").json()["plan"]["terrain"]["model"] == "flat"
