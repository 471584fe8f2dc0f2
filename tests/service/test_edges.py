"""Inputs at the edges (issue 14): finite in-range numbers that used to give 500 or fail in the worker,
text that is not text, the antimeridian, OPTIONS, the OpenAPI document. Every refusal is a 4xx in the
documented shape naming the field, and nothing is stored."""
from __future__ import annotations

import json

import pytest
from fastapi import APIRouter
from sqlalchemy import create_engine

from app.main import create_app
from app.settings import Settings
from pde_search.presets import PRESETS

from .conftest import TestClient, settings_for
from .test_validation import _counts, mutated, valid_request

TINY = 5e-324

EDGE = [
    # (case, body, field) -- issue 14 item 4: these were 500s
    ("altitude 0.001", mutated(("uav.altitude_m", 0.001)), "uav.altitude_m"),
    ("altitude 1e-6", mutated(("uav.altitude_m", 1e-6)), "uav.altitude_m"),
    ("altitude 5e-324", mutated(("uav.altitude_m", TINY)), "uav.altitude_m"),
    ("target area 1e6", mutated(("target.area_m2", 1e6)), "target.area_m2"),
    ("target area 1e300", mutated(("target.area_m2", 1e300)), "target.area_m2"),
    ("fovs 5e-324", mutated(("camera.hfov_deg", TINY), ("camera.vfov_deg", TINY)), "camera.hfov_deg"),
    # item 5: these were accepted, then failed in the worker
    ("ttp 1e308 with v50 5e-324", mutated(("camera.ttp", 1e308), ("camera.v50", TINY)), "camera.ttp"),
    ("sigma 1e300", mutated(("target.sigma_m", 1e300)), "target.sigma_m"),
    # in the schema's range, refused by the core / the service's sensor rules
    ("sigma far wider than a small area",
     mutated(("search_area.width_m", 3), ("search_area.height_m", 3), ("target.sigma_m", 1e7),
             ("uav.start", {"lat": 21.0528321, "lon": 105.7764591})), "target.sigma_m"),
    ("target larger than the footprint", mutated(("target.area_m2", 1e4)), "target.area_m2"),
    ("cell larger than the footprint", mutated(("uav.altitude_m", 0.5), ("grid.cell_m", 2.0)), "grid.cell_m"),
    ("target drifts 7200 km", mutated(("target.speed_mps", 100), ("dt_s", 3600), ("looks", 20),
                                      ("optimizer.population", 4), ("optimizer.iterations", 0)), "target.speed_mps"),
]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('edges') / 'pde.db'}"
    app = create_app(settings_for(url))
    with TestClient(app, raise_server_exceptions=False) as c:
        assert c.post("/plans", json=valid_request()).status_code == 202
        yield c, create_engine(url)


def _post(client, body=None, content: bytes | None = None):
    data = content if content is not None else json.dumps(body).encode()
    return client.post("/plans", content=data, headers={"Content-Type": "application/json"})


def _named(r) -> list[str]:
    detail = r.json()["detail"]
    assert isinstance(detail, list) and detail, r.text
    for e in detail:
        assert set(e) >= {"loc", "msg", "type"} and e["loc"][0] == "body" and e["msg"], e
    return [".".join(str(p) for p in e["loc"][1:]) for e in detail]


@pytest.mark.parametrize("case,body,field", EDGE, ids=[c[0] for c in EDGE])
def test_edge_numbers_are_a_422_naming_the_field(api, case, body, field):
    client, engine = api
    before = _counts(engine)
    r = _post(client, body)
    assert r.status_code == 422, r.text
    assert field in _named(r), f"{case}: {r.text}"
    assert _counts(engine) == before


@pytest.mark.parametrize("where", ["name", "optimizer.algorithm", "scenario", "key"])
def test_a_lone_surrogate_anywhere_is_a_422_that_echoes_nothing_unencodable(api, where):
    client, engine = api
    before = _counts(engine)
    if where == "scenario":
        text = '{"scenario": "\\ud800"}'
    elif where == "key":
        text = json.dumps(valid_request())[:-1] + ', "\\udfff": 1}'
    else:
        body = mutated((where, "@@"))
        text = json.dumps(body).replace('"@@"', '"a\\ud800b"')
    r = _post(client, content=text.encode())
    assert r.status_code == 422, r.text
    (e,) = r.json()["detail"]
    assert e["type"] == "string_unicode" and "surrogate" in e["msg"]
    if where != "key":
        assert ".".join(map(str, e["loc"][1:])) == where
    r.content.decode("utf-8")  # the answer itself is valid UTF-8
    assert _counts(engine) == before


def test_a_nul_character_in_a_string_is_a_422(api):
    client, engine = api
    before = _counts(engine)
    r = _post(client, mutated(("name", "a\x00b")))
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "name"]
    assert _counts(engine) == before


def test_invalid_utf8_and_deep_nesting_get_the_documented_422(api):
    client, engine = api
    before = _counts(engine)
    for content, kind in ((b'{"name": "\xff\xfe"}', "json_invalid"), (b"[" * 5000 + b"]" * 5000, "json_too_deep"),
                          (b'{"name": ' + b"[" * 40 + b"]" * 40 + b"}", "json_too_deep")):
        r = _post(client, content=content)
        assert r.status_code == 422, r.text
        (e,) = r.json()["detail"]
        assert e["loc"] == ["body"] and e["type"] == kind and e["msg"]
    # nesting within the limit reaches validation, which names the field (and echoes it safely)
    r = _post(client, content=b'{"name": ' + b"[" * 30 + b"]" * 30 + b"}")
    assert r.status_code == 422 and "name" in _named(r)
    # the documented shape is the one the OpenAPI document lists for 422
    spec = client.get("/openapi.json").json()
    ref = spec["paths"]["/plans"]["post"]["responses"]["422"]["content"]["application/json"]["schema"]["$ref"]
    assert ref.endswith("/HTTPValidationError")
    assert _counts(engine) == before


def test_huge_offset_is_a_422_not_a_500(api):
    client, _ = api
    r = client.get("/plans", params={"offset": 2**63})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["query", "offset"]
    r = client.get("/plans", params={"offset": 2**63 - 1})
    assert r.status_code == 200 and r.json()["items"] == []


def test_odd_plan_ids_are_404_without_a_query(api):
    client, _ = api
    for pid in ("%00", "x" * 5000, "%F0%9F%98%80", "..%2F..%2Fetc"):
        for suffix in ("", ".geojson", "/mission.plan"):
            assert client.get(f"/plans/{pid}{suffix}").status_code == 404


# ------------------------------------------------------------ antimeridian
def _near(lat: float, lon: float, width_m: float = 80.0) -> dict:
    body = valid_request()
    body["last_known"] = {"lat": lat, "lon": lon}
    body["search_area"] = {"center": {"lat": lat, "lon": lon}, "width_m": width_m, "height_m": width_m}
    body["uav"]["start"] = {"lat": lat, "lon": lon}
    body["target"]["speed_mps"] = 0.0
    return body


@pytest.mark.parametrize("lat,lon", [(21.0, 179.9999), (21.0, -179.9999), (-45.0, 180.0), (89.9999, 10.0)])
def test_areas_across_the_antimeridian_or_round_a_pole_are_refused(api, lat, lon):
    client, engine = api
    before = _counts(engine)
    r = _post(client, _near(lat, lon))
    assert r.status_code == 422, r.text
    (e,) = r.json()["detail"]
    assert e["loc"] == ["body", "search_area"] and "antimeridian" in e["msg"]
    assert _counts(engine) == before


def test_bbox_across_the_antimeridian_says_so(api):
    client, _ = api
    body = _near(21.0, 179.9)
    body["search_area"] = {"bbox": [179.9995, 20.9995, -179.9995, 21.0005]}
    r = _post(client, body)
    assert r.status_code == 422 and "antimeridian" in r.json()["detail"][0]["msg"]


def test_an_area_close_to_the_antimeridian_plans_without_a_jump(tmp_path):
    """1 km west of +-180 (the footprints reach ~25 m): accepted, and its GeoJSON never jumps 360 degrees."""
    from worker.runner import Worker

    url = f"sqlite:///{tmp_path / 'pde.db'}"
    settings = settings_for(url)
    app = create_app(settings)
    with TestClient(app) as c:
        body = _near(21.0, 179.99)
        body["optimizer"].update(population=8, iterations=2)
        r = _post(c, body)
        assert r.status_code == 202, r.text
        pid = r.json()["id"]
        w = Worker(Settings(database_url=url, planner_threads=1))
        from app import queue

        job = queue.claim(w.Session, w.id, 60)
        assert w.run_job(job) == "succeeded"
        w.engine.dispose()
        doc = c.get(f"/plans/{pid}.geojson").json()
    lons = []

    def walk(coords):
        if isinstance(coords[0], (int, float)):
            lons.append(coords[0])
        else:
            for c_ in coords:
                walk(c_)

    for f in doc["features"]:
        walk(f["geometry"]["coordinates"])
    assert lons and all(179.9 < lon <= 180.0 for lon in lons), (min(lons), max(lons))


# ----------------------------------------------------------- HTTP details
def test_options_lists_every_method_of_the_path(api):
    client, _ = api
    r = client.options("/plans")
    assert r.status_code == 204 and set(r.headers["allow"].split(", ")) == {"GET", "POST", "OPTIONS"}
    assert set(client.options("/plans/abc").headers["allow"].split(", ")) == {"GET", "OPTIONS"}
    assert client.options("/nope").status_code == 404
    r = client.delete("/plans")  # a 405 lists them too
    assert r.status_code == 405 and set(r.headers["allow"].split(", ")) == {"GET", "POST", "OPTIONS"}


def test_the_request_schema_lists_the_scenarios(api):
    client, _ = api
    spec = client.get("/openapi.json").json()
    scenario = spec["components"]["schemas"]["PresetPlanRequest"]["properties"]["scenario"]
    assert sorted(scenario["enum"]) == sorted(PRESETS)
    r = _post(client, {"scenario": "7"})
    assert r.status_code == 422 and "scenario" in _named(r) and "experiment" in r.text
    assert _post(client, {"scenario": 1, "optimizer": {"population": 8, "iterations": 1}}).status_code == 202


@pytest.mark.parametrize("token,protect", [("", "off"), ("tok", "off"), ("tok", "on")])
def test_openapi_advertises_bearer_security_only_as_configured(tmp_path, token, protect):
    app = create_app(Settings(database_url=f"sqlite:///{tmp_path / 'pde.db'}", api_token=token,
                              protect_reads=protect))
    with TestClient(app) as c:
        spec = c.get("/openapi.json").json()
    ops = {(path, m): op for path, item in spec["paths"].items() for m, op in item.items()}
    secured = {k for k, op in ops.items() if op.get("security")}
    assert ("post", "/plans")[::-1] in ops
    for k, op in ops.items():
        if k not in secured:
            assert not {"401", "403"} & set(op.get("responses", {})), k
    if not token:
        assert not secured and "HTTPBearer" not in spec.get("components", {}).get("securitySchemes", {})
        return
    assert spec["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    writes = {k for k in ops if k[1] == "post"}
    reads = {k for k in ops if k[1] == "get" and k[0].startswith("/plans")}
    assert writes <= secured
    assert (reads <= secured) == (protect == "on") and not (reads & secured and protect == "off")
    assert ("/healthz", "get") not in secured and ("/scenarios", "get") not in secured
    for k in secured:
        assert {"401", "403"} <= set(ops[k]["responses"])


def test_a_500_closes_the_connection_and_says_so(tmp_path):
    app = create_app(settings_for(f"sqlite:///{tmp_path / 'pde.db'}"))
    router = APIRouter()

    @router.get("/boom")
    async def boom():
        raise RuntimeError("a bug")

    app.include_router(router)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/boom")
    assert r.status_code == 500 and r.headers["connection"] == "close"
    assert set(r.json()) == {"detail", "error_id"} and "a bug" not in r.text
