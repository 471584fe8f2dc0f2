"""A prior of POA regions through the API and the CLI (docs/service.md, docs/model.md section 11): a GeoJSON
FeatureCollection of polygons in lon/lat, stored and planned; bad input a 422 naming the feature's field;
refused with a mixture, for a fleet and for a search; the per-region table (POA, POD, posterior POA) in the
result and the GeoJSON, from a real worker and from ``pde-search plan --request``."""
from __future__ import annotations

import json

import numpy as np
import pytest

from pde_search.geo import LocalFrame
from pde_search.geojson import plan_geojson, plan_summary
from pde_search.planner import make_plan
from pde_search.requests.planning import build_job
from pde_search.requests.request_checks import Budgets
from pde_search.requests.schemas import CustomPlanRequest, ResultSummary

from .test_cli_request import cli_plan
from .test_validation import LKP, valid_request
from .test_workers import wait_status, wait_workers

#: the request's 80 m x 80 m area centred on the last known position
FRAME = LocalFrame.centred(LKP["lat"], LKP["lon"], 80, 80)
#: three segments in the area's local metres (the last one reaching 15 m outside it, to the east)
RINGS = (
    [(5, 5), (35, 8), (30, 35), (6, 30)],
    [(45, 40), (95, 45), (70, 75)],
    [(8, 45), (30, 45), (30, 75), (8, 75)],
)


def ring_lonlat(ring) -> list[list[float]]:
    lon, lat = FRAME.to_lonlat([x for x, _ in ring] + [ring[0][0]], [y for _, y in ring] + [ring[0][1]])
    return [[float(a), float(b)] for a, b in zip(lon, lat)]


def feature(ring, poa, **props) -> dict:
    return {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring_lonlat(ring)]},
            "properties": {"poa": poa, **props}}


def regions(*features) -> dict:
    return {"type": "FeatureCollection", "features": list(features)}


SEGMENTS = regions(feature(RINGS[0], 0.4, title="A"), feature(RINGS[1], 0.25, name="B"), feature(RINGS[2], 0.15))


def with_prior(fc=SEGMENTS, **target) -> dict:
    body = valid_request()
    body["target"] = {"sigma_m": 20, **target}
    body["prior"] = {"regions": fc}
    body["optimizer"] = {"algorithm": "flyable_pde", "population": 12, "iterations": 2, "seed": 5}
    return body


def test_a_prior_of_regions_is_stored_and_posted_again(client):
    r = client.post("/plans", json=with_prior())
    assert r.status_code == 202, r.text
    plan = client.get(r.headers["location"]).json()
    got = plan["problem"]["regions"]
    assert [g["poa"] for g in got] == [0.4, 0.25, 0.15] and [g.get("name") for g in got] == ["A", "B", None]
    for g, ring in zip(got, RINGS):  # lon/lat -> the local frame, the closing vertex dropped
        assert np.allclose(g["vertices"], ring, atol=1e-6, rtol=0)
    assert plan["problem"]["target_velocity_xy_mps"] == [0.0, 0.0]  # stationary
    assert plan["request"]["prior"] == {"regions": SEGMENTS}
    again = client.post("/plans", json=plan["request"])
    assert again.status_code == 202, again.text
    assert client.get(again.headers["location"]).json()["problem"] == plan["problem"]
    # a request without a prior is stored as before
    plain = client.get(client.post("/plans", json=valid_request()).headers["location"]).json()
    assert "prior" not in plain["request"] and "regions" not in plain["problem"]


BOW_TIE = [(10, 10), (30, 30), (30, 10), (10, 30)]
OUTSIDE = [(100, 100), (120, 100), (110, 120)]
POINT = {"type": "Feature", "geometry": {"type": "Point", "coordinates": [LKP["lon"], LKP["lat"]]},
         "properties": {"poa": 0.2}}
MULTI = {"type": "Feature", "geometry": {"type": "MultiPolygon", "coordinates": [[ring_lonlat(RINGS[0])]]},
         "properties": {"poa": 0.2}}
HOLE = {"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring_lonlat([(0, 0), (60, 0), (60, 60),
                                                                                        (0, 60)]),
                                                                           ring_lonlat(RINGS[0])]},
        "properties": {"poa": 0.2}}
REGIONS = "prior.regions"
F0, F1 = f"{REGIONS}.features.0", f"{REGIONS}.features.1"
BAD = [
    ("negative POA", with_prior(regions(feature(RINGS[0], -0.1))), f"{F0}.properties.poa"),
    ("POA above 1", with_prior(regions(feature(RINGS[0], 1.5))), f"{F0}.properties.poa"),
    ("POA missing", with_prior(regions(feature(RINGS[0], 0.3) | {"properties": {}})), f"{F0}.properties.poa"),
    ("POA a string", with_prior(regions(feature(RINGS[0], "0.3"))), f"{F0}.properties.poa"),
    ("POAs summing above 1", with_prior(regions(feature(RINGS[0], 0.6), feature(RINGS[1], 0.5))), REGIONS),
    ("a self-intersecting polygon", with_prior(regions(feature(RINGS[0], 0.3), feature(BOW_TIE, 0.3))),
     f"{F1}.geometry"),
    ("a point", with_prior(regions(POINT)), f"{F0}.geometry"),
    ("a multipolygon", with_prior(regions(feature(RINGS[0], 0.3), MULTI)), f"{F1}.geometry"),
    ("a polygon with a hole", with_prior(regions(HOLE)), f"{F0}.geometry.coordinates"),
    ("a region wholly outside the area", with_prior(regions(feature(OUTSIDE, 0.3))), f"{F0}.geometry"),
    ("no features", with_prior(regions()), f"{REGIONS}.features"),
    ("not a FeatureCollection", with_prior({"type": "Feature"}), REGIONS),
    ("regions covering the area, POAs below 1",
     with_prior(regions(feature([(0, 0), (40, 0), (40, 80), (0, 80)], 0.3),
                        feature([(40, 0), (80, 0), (80, 80), (40, 80)], 0.5))), REGIONS),
    ("with an unknown course", with_prior(speed_mps=1.0), "target"),
    ("with scenarios", with_prior(scenarios=[{"weight": 1}, {"weight": 2, "speed_mps": 1, "course_deg": 0}]),
     "target"),
    ("for a fleet", {**with_prior(), "fleet": {"vehicles": [
        {"start": {"lat": 21.0525621, "lon": 105.7761691}}, {"start": {"lat": 21.0525621, "lon": 105.7767491}}]}},
     "prior"),
]


@pytest.mark.parametrize("case,body,field", BAD, ids=[c[0] for c in BAD])
def test_bad_priors_name_the_field(client, case, body, field):
    r = client.post("/plans", content=json.dumps(body), headers={"Content-Type": "application/json"})
    assert r.status_code == 422, r.text
    named = [".".join(str(p) for p in e["loc"][1:]) for e in r.json()["detail"]]
    assert field in named, f"{case}: expected {field!r} in {named}"


def test_the_reasons_say_what_is_wrong(client):
    def msgs(body):
        r = client.post("/plans", json=body)
        assert r.status_code == 422, r.text
        return " ".join(e["msg"] for e in r.json()["detail"])

    assert "sum to 1.1" in msgs(with_prior(regions(feature(RINGS[0], 0.6), feature(RINGS[1], 0.5))))
    assert "self-intersect" in msgs(with_prior(regions(feature(BOW_TIE, 0.3))))
    assert "wholly outside" in msgs(with_prior(regions(feature(OUTSIDE, 0.3))))
    assert "[0, 1]" in msgs(with_prior(regions(feature(RINGS[0], -0.1))))
    assert "Polygon" in msgs(with_prior(regions(POINT)))


def test_a_search_refuses_a_prior_for_now(client):
    body = {"last_seen": "2024-05-01T09:59:50Z", "last_known": dict(LKP),
            "search_area": {"center": dict(LKP), "width_m": 80, "height_m": 80}, "prior": {"regions": SEGMENTS}}
    r = client.post("/searches", json=body)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "prior"], r.text


def test_a_drift_moves_the_prior():
    job = build_job(CustomPlanRequest.model_validate(with_prior(speed_mps=1.0, course_deg=90)), Budgets())
    assert job.problem.regions and job.problem.target_velocity_xy_mps == pytest.approx((1.0, 0.0))


def test_openapi_documents_the_prior(client):
    schemas = client.get("/openapi.json").json()["components"]["schemas"]
    desc = schemas["Prior"]["properties"]["regions"]["description"]
    for words in ("FeatureCollection", "properties.poa", "[0, 1]", "1 - the POAs' sum"):
        assert words in desc
    assert "prior" in schemas["ResultSummary"]["properties"]


def _check_table(doc: dict, result: dict | None = None) -> None:
    prior = doc["plan"]["prior"]
    rows = prior["regions"] + [prior["outside"]]
    j = doc["plan"]["detection_probability"]
    assert prior["detection_probability"] == pytest.approx(j, abs=1e-9)
    assert [r["poa"] for r in rows] == pytest.approx([0.4, 0.25, 0.15, 0.2])
    assert sum(r["poa"] * r["pod"] for r in rows) == pytest.approx(j, abs=1e-9)
    assert sum(r["posterior_poa"] for r in rows) == pytest.approx(1.0, abs=1e-9)
    for r in rows:
        assert r["posterior_poa"] == pytest.approx(r["poa"] * (1 - r["pod"]) / (1 - j), abs=1e-9)
    assert prior["regions"][1]["area_m2"] < 0.5 * 50 * 35  # clipped to the area
    feats = [f for f in doc["features"] if f["properties"]["kind"] == "prior_region"]
    assert [f["properties"]["index"] for f in feats] == [0, 1, 2]
    assert feats[0]["properties"]["name"] == "A" and feats[0]["properties"]["poa"] == 0.4
    assert feats[0]["geometry"]["coordinates"][0][0] == feats[0]["geometry"]["coordinates"][0][-1]
    assert not [f for f in doc["features"] if f["properties"]["kind"] == "belief_region"]
    belief = doc["plan"]["belief"]
    assert sum(map(sum, belief["mass"])) == pytest.approx(1.0, abs=1e-9)
    if result is not None:
        assert result["prior"] == prior


def test_the_result_carries_the_table():
    job = build_job(CustomPlanRequest.model_validate(with_prior()), Budgets())
    plan = make_plan(job.problem, job.frame, algorithm=job.algorithm, population=8, iterations=1, seed=job.seed)
    doc = plan_geojson(plan)
    summary = ResultSummary.model_validate(plan_summary(doc)).model_dump()
    _check_table(doc, summary)


def test_a_prior_plans_through_a_worker_and_the_cli(sqlite_url, start_api, start_worker, tmp_path):
    start_worker(sqlite_url)
    c = start_api(sqlite_url).client
    wait_workers(c, 1)
    body = with_prior()
    r = c.post("/plans", json=body)
    assert r.status_code == 202, r.text
    plan = wait_status(c, r.json()["id"], ("succeeded", "failed"), 300)
    assert plan["status"] == "succeeded", plan["error"]
    doc = c.get(f"/plans/{plan['id']}.geojson").json()
    _check_table(doc, plan["result"])
    # the CLI plans the same request to the same plan
    out = cli_plan(body, tmp_path)
    assert out.returncode == 0, out.stderr
    cli = json.loads((tmp_path / "cli.geojson").read_text())
    _check_table(cli)
    assert cli["features"] == doc["features"]
    assert cli["plan"]["prior"] == doc["plan"]["prior"]
