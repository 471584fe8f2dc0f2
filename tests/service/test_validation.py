"""Bad input: every invalid field gets a 4xx naming it, in one error format, and changes nothing."""
from __future__ import annotations

import json

import pytest
from sqlalchemy import create_engine, func, select

from app.main import create_app
from app.models import AttemptRow, PlanRow, UploadRow
from app.settings import Settings

from .conftest import TestClient, settings_for

LKP = {"lat": 21.0528321, "lon": 105.7764591}


def valid_request() -> dict:
    """The field experiment written out in full (start ~30 m south-west of the area centre)."""
    return {
        "name": "field experiment",
        "last_known": dict(LKP),
        "search_area": {"center": dict(LKP), "width_m": 80, "height_m": 80},
        "target": {"speed_mps": 1.5, "course_deg": 180, "sigma_m": 20, "area_m2": 0.25},
        "uav": {"start": {"lat": 21.0525621, "lon": 105.7761691}, "altitude_m": 6.5, "max_speed_mps": 5,
                "min_speed_mps": 0, "max_turn_deg": 180},
        "camera": {"hfov_deg": 80, "vfov_deg": 60, "tilt_deg": 30, "ttp": 47.327, "v50": 2.7},
        "looks": 30,
        "dt_s": 1.0,
        "optimizer": {"algorithm": "pde", "population": 40, "iterations": 10, "seed": 7},
        "grid": {"cell_m": 1.0},
    }


def _set(body: dict, path: str, value) -> dict:
    keys = path.split(".")
    d = body
    for k in keys[:-1]:
        d = d[k]
    if value is _DELETE:
        del d[keys[-1]]
    else:
        d[keys[-1]] = value
    return body


_DELETE = object()


def mutated(*changes) -> dict:
    body = valid_request()
    for path, value in changes:
        _set(body, path, value)
    return body


NAN, INF = float("nan"), float("inf")

# (case id, body, the field the answer must name)
BAD = [
    ("lat above 90", mutated(("last_known.lat", 91.0)), "last_known.lat"),
    ("lon below -180", mutated(("last_known.lon", -181.0)), "last_known.lon"),
    ("lat NaN literal", mutated(("last_known.lat", NAN)), "last_known.lat"),
    ("altitude Infinity literal", mutated(("uav.altitude_m", INF)), "uav.altitude_m"),
    ("start lon -Infinity", mutated(("uav.start.lon", -INF)), "uav.start.lon"),
    ("zero altitude", mutated(("uav.altitude_m", 0)), "uav.altitude_m"),
    ("negative altitude", mutated(("uav.altitude_m", -6.5)), "uav.altitude_m"),
    ("tilt + vfov/2 >= 90", mutated(("camera.tilt_deg", 65)), "camera.tilt_deg"),
    ("hfov 180", mutated(("camera.hfov_deg", 180)), "camera.hfov_deg"),
    ("v50 zero", mutated(("camera.v50", 0)), "camera.v50"),
    ("start outside the area", mutated(("uav.start.lat", 21.0628321)), "uav.start"),
    ("last known outside the area", mutated(("last_known.lon", 105.7800)), "last_known"),
    ("zero looks", mutated(("looks", 0)), "looks"),
    ("too many looks", mutated(("looks", 100_000)), "looks"),
    ("fractional looks", mutated(("looks", 2.5)), "looks"),
    ("looks as a string", mutated(("looks", "30")), "looks"),
    ("population below 4", mutated(("optimizer.population", 2)), "optimizer.population"),
    ("population too large", mutated(("optimizer.population", 1_000_000)), "optimizer.population"),
    ("negative iterations", mutated(("optimizer.iterations", -1)), "optimizer.iterations"),
    ("unknown algorithm", mutated(("optimizer.algorithm", "simulated_annealing")), "optimizer.algorithm"),
    ("negative seed", mutated(("optimizer.seed", -1)), "optimizer.seed"),
    ("compute budget", mutated(("optimizer.population", 10_000), ("optimizer.iterations", 10_000)), "optimizer"),
    ("coarse grid finer than the grid", mutated(("optimizer.coarse_cell_m", 0.5)), "optimizer.coarse_cell_m"),
    ("zero coarse cell", mutated(("optimizer.coarse_cell_m", 0)), "optimizer.coarse_cell_m"),
    ("coarse cell larger than the area", mutated(("optimizer.coarse_cell_m", 200)), "optimizer.coarse_cell_m"),
    ("coarse cell larger than the footprint", mutated(("optimizer.coarse_cell_m", 30)), "optimizer.coarse_cell_m"),
    ("coarse grid for an optimiser without a population", mutated(("optimizer.algorithm", "pso"),
                                                                  ("optimizer.coarse_cell_m", 2)),
     "optimizer.coarse_cell_m"),
    ("negative fine iterations", mutated(("optimizer.coarse_cell_m", 2), ("optimizer.fine_iterations", -1)),
     "optimizer.fine_iterations"),
    ("negative target speed", mutated(("target.speed_mps", -1)), "target.speed_mps"),
    ("course out of range", mutated(("target.course_deg", 400)), "target.course_deg"),
    ("zero sigma", mutated(("target.sigma_m", 0)), "target.sigma_m"),
    ("min speed above max speed", mutated(("uav.min_speed_mps", 10)), "uav.min_speed_mps"),
    ("zero turn limit", mutated(("uav.max_turn_deg", 0)), "uav.max_turn_deg"),
    ("zero cell", mutated(("grid.cell_m", 0)), "grid.cell_m"),
    ("cell larger than the area", mutated(("grid.cell_m", 200)), "grid.cell_m"),
    ("zero dt", mutated(("dt_s", 0)), "dt_s"),
    ("area too wide", mutated(("search_area.width_m", 1e6)), "search_area.width_m"),
    ("no search area", mutated(("search_area", _DELETE)), "search_area"),
    ("center without width", mutated(("search_area.width_m", _DELETE)), "search_area.width_m"),
    ("center and bbox", mutated(("search_area.bbox", [105.776, 21.052, 105.777, 21.053])), "search_area"),
    ("bbox min > max", mutated(("search_area", {"bbox": [105.777, 21.053, 105.776, 21.052]})), "search_area.bbox"),
    ("bbox latitude out of range", mutated(("search_area", {"bbox": [105.776, -95, 105.777, 21.053]})),
     "search_area.bbox.1"),
    ("bbox of three numbers", mutated(("search_area", {"bbox": [105.776, 21.052, 105.777]})), "search_area.bbox"),
    ("no uav", mutated(("uav", _DELETE)), "uav"),
    ("no last known position", mutated(("last_known", _DELETE)), "last_known"),
    ("misspelt field", mutated(("uav.altitude", 10)), "uav.altitude"),
    ("name too long", mutated(("name", "x" * 201)), "name"),
    ("unknown scenario", {"scenario": "7"}, "scenario"),
    ("scenario with a negative sigma fraction", {"scenario": "1", "sigma_fraction": -0.5}, "sigma_fraction"),
    ("scenario mixed with coordinates", {"scenario": "1", "last_known": LKP}, "last_known"),
    ("scenario with an unknown algorithm", {"scenario": "experiment", "optimizer": {"algorithm": "x"}},
     "optimizer.algorithm"),
    ("scenario over the compute budget", {"scenario": "6", "optimizer": {"population": 10_000, "iterations": 1000}},
     "optimizer"),
    # the vehicle: bad flight-model parameters name the parameter (issue 10)
    ("zero waypoint acceleration", mutated(("vehicle", {"params": {"WPNAV_ACCEL": 0}})), "vehicle.params.WPNAV_ACCEL"),
    ("negative waypoint speed", mutated(("vehicle", {"params": {"WPNAV_SPEED": -500}})), "vehicle.params.WPNAV_SPEED"),
    ("NaN waypoint radius", mutated(("vehicle", {"params": {"WPNAV_RADIUS": NAN}})), "vehicle.params.WPNAV_RADIUS"),
    ("absurd waypoint radius", mutated(("vehicle", {"params": {"WPNAV_RADIUS": 1e9}})), "vehicle.params.WPNAV_RADIUS"),
    ("absurd jerk", mutated(("vehicle", {"params": {"WPNAV_JERK": 1e6}})), "vehicle.params.WPNAV_JERK"),
    ("misspelt parameter", mutated(("vehicle", {"params": {"WPNAV_ACEL": 250}})), "vehicle.params.WPNAV_ACEL"),
    ("PX4 zero acceleration", mutated(("vehicle", {"autopilot": "px4", "params": {"MPC_ACC_HOR": 0}})),
     "vehicle.params.MPC_ACC_HOR"),
    ("unknown autopilot", mutated(("vehicle", {"autopilot": "inav"})), "vehicle.autopilot"),
    ("paper algorithm faster than PX4 flies", mutated(("uav.max_speed_mps", 15),
                                                      ("vehicle", {"autopilot": "px4"})), "uav.max_speed_mps"),
    ("scenario with a bad vehicle parameter", {"scenario": "1", "vehicle": {"params": {"WPNAV_ACCEL": -1}}},
     "vehicle.params.WPNAV_ACCEL"),
    ("negative wind speed", mutated(("wind", {"speed_mps": -1})), "wind.speed_mps"),
    ("wind direction 360", mutated(("wind", {"speed_mps": 3, "from_deg": 360})), "wind.from_deg"),
    ("negative wind direction", mutated(("wind", {"speed_mps": 3, "from_deg": -5})), "wind.from_deg"),
    ("a wind the vehicle cannot make headway in", mutated(("wind", {"speed_mps": 9.5, "from_deg": 90})),
     "wind.speed_mps"),
    ("gusts that take the headway", {"scenario": "1", "wind": {"speed_mps": 7, "gust_mps": 3}}, "wind.gust_mps"),
    ("PX4 in wind", mutated(("vehicle", {"autopilot": "px4"}), ("wind", {"speed_mps": 3})), "wind"),
]


def _counts(engine) -> tuple:
    from sqlalchemy.orm import Session

    with Session(engine) as db:
        return tuple(db.scalar(select(func.count()).select_from(t)) for t in (PlanRow, AttemptRow, UploadRow)) + (
            tuple(db.scalars(select(PlanRow.id).order_by(PlanRow.id))),)


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('validation') / 'pde.db'}"
    app = create_app(settings_for(url))
    with TestClient(app) as c:
        # one valid plan, so "unchanged" means more than "still empty"
        assert c.post("/plans", json=valid_request()).status_code == 202
        yield c, create_engine(url)


def test_valid_request_is_accepted(api):
    client, _ = api
    r = client.post("/plans", json=valid_request())
    assert r.status_code == 202, r.text


@pytest.mark.parametrize("case,body,field", BAD, ids=[c[0] for c in BAD])
def test_bad_request_names_the_field_and_changes_nothing(api, case, body, field):
    client, engine = api
    before = _counts(engine)
    # json.dumps writes NaN / Infinity literals, as a careless client would
    r = client.post("/plans", content=json.dumps(body), headers={"Content-Type": "application/json"})
    assert 400 <= r.status_code < 500, r.text
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert isinstance(detail, list) and detail
    for e in detail:
        assert set(e) >= {"loc", "msg", "type"} and e["loc"][0] == "body" and e["msg"]
    named = [".".join(str(p) for p in e["loc"][1:]) for e in detail]
    assert field in named, f"{case}: expected the field {field!r} in {named}: {r.text}"
    assert "Traceback" not in r.text
    assert _counts(engine) == before


def test_budget_message_says_the_budget(api):
    client, _ = api
    r = client.post("/plans", json={"scenario": "6", "optimizer": {"population": 10_000, "iterations": 1000}})
    msg = r.json()["detail"][0]["msg"]
    assert "budget" in msg and "2e+10" in msg and "PDE_COMPUTE_BUDGET" in msg
    # 200 looks x 10000 x 1001 x 51.35 runs per look (far edge 50.35 m at 15 m, 1 m cells, plus one)
    assert "runs per look 51.3" in msg and "1.03e+11" in msg


def test_invalid_json_is_a_422(api):
    client, engine = api
    before = _counts(engine)
    r = client.post("/plans", content=b'{"scenario": ', headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"][0]["type"] == "json_invalid"
    assert _counts(engine) == before


def test_body_without_json_content_type_says_so(api):
    client, engine = api
    before = _counts(engine)
    r = client.post("/plans", content=json.dumps(valid_request()),
                    headers={"Content-Type": "application/x-www-form-urlencoded"})  # curl -d without -H
    assert r.status_code == 422
    (e,) = r.json()["detail"]
    assert e["loc"] == ["body"] and "Content-Type: application/json" in e["msg"]
    assert _counts(engine) == before


def test_body_that_is_not_an_object(api):
    client, _ = api
    r = client.post("/plans", json=[1, 2])
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body"]


def test_bad_query_parameters_name_the_parameter(api):
    client, _ = api
    r = client.get("/plans", params={"status": "done"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "status"]
    r = client.get("/plans", params={"limit": 0})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "limit"]


# ------------------------------------------------------------------ 413
def test_body_over_the_limit_is_413(tmp_path):
    url = f"sqlite:///{tmp_path / 'pde.db'}"
    app = create_app(settings_for(url, max_body_bytes=2000))
    engine = create_engine(url)
    with TestClient(app) as c:
        small = valid_request()
        assert c.post("/plans", json=small).status_code == 202
        before = _counts(engine)
        big = valid_request()
        big["name"] = None
        big["padding"] = "x" * 3000  # would be a 422 (unknown field) if it got through
        r = c.post("/plans", content=json.dumps(big), headers={"Content-Type": "application/json"})
        assert r.status_code == 413 and "2000 bytes" in r.json()["detail"]

        def chunks():  # no Content-Length: the size is counted while streaming
            data = json.dumps(big).encode()
            for i in range(0, len(data), 500):
                yield data[i:i + 500]

        r = c.post("/plans", content=chunks(), headers={"Content-Type": "application/json"})
        assert r.status_code == 413
        assert _counts(engine) == before


# ----------------------------------------------------------------- auth
def test_token_guards_create_and_cancel_only(tmp_path):
    url = f"sqlite:///{tmp_path / 'pde.db'}"
    app = create_app(Settings(database_url=url, api_token="s3cret"))
    engine = create_engine(url)
    good = {"Authorization": "Bearer s3cret"}
    with TestClient(app) as c:
        r = c.post("/plans", json=valid_request())
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert c.post("/plans", json=valid_request(), headers={"Authorization": "Bearer nope"}).status_code == 403
        assert c.post("/plans", json=valid_request(), headers={"Authorization": "Basic czNjcmV0"}).status_code == 401
        # authentication comes before validation: no hints for strangers
        assert c.post("/plans", json={"scenario": "nope"}).status_code == 401
        assert _counts(engine)[0] == 0
        r = c.post("/plans", json=valid_request(), headers=good)
        assert r.status_code == 202
        pid = r.json()["id"]
        # reading needs no token
        assert c.get(f"/plans/{pid}").status_code == 200
        assert c.get("/plans").status_code == 200
        assert c.get("/scenarios").status_code == 200
        assert c.post(f"/plans/{pid}/cancel").status_code == 401
        assert c.post(f"/plans/{pid}/cancel", headers={"Authorization": "Bearer s3cre"}).status_code == 403
        assert c.get(f"/plans/{pid}").json()["status"] == "queued"
        r = c.post(f"/plans/{pid}/cancel", headers=good)
        assert r.status_code == 200 and r.json()["status"] == "cancelled"


def test_no_token_configured_means_open(client):
    assert client.post("/plans", json=valid_request(), headers={"Authorization": "Bearer anything"}).status_code == 202

