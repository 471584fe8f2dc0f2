"""The plan GeoJSON contract (issue 2, item 6)."""
import json
import math

import geojson
import pytest
from shapely.geometry import shape

from pde_search.geo import compass_deg
from pde_search.geojson import FEATURE_KINDS, plan_geojson
from pde_search.planner import make_plan
from pde_search.presets import EXPERIMENT_LKP, SCENARIO_SW_CORNER, get_preset

PROBLEM_KEYS = {
    "width_m", "height_m", "cell_m", "start_xy", "mu0_xy", "sigma_m", "target_velocity_xy_mps", "dt_s", "looks",
    "altitude_m", "rho_min_m", "rho_max_m", "max_turn_deg", "detection_probability_per_look", "camera", "t_start_s",
}
CAMERA_KEYS = {"hfov_deg", "vfov_deg", "tilt_deg", "ttp", "v50", "target_area_m2"}


@pytest.fixture(scope="module")
def experiment_doc():
    preset = get_preset("experiment")
    plan = make_plan(preset.problem(), preset.frame, population=30, iterations=4, seed=5)
    return plan, json.loads(json.dumps(plan_geojson(plan), allow_nan=False))


def test_feature_collection_is_valid_rfc7946(experiment_doc):
    _, doc = experiment_doc
    obj = geojson.loads(json.dumps(doc))
    assert obj.is_valid, obj.errors()
    assert doc["type"] == "FeatureCollection"
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert set(kinds) == set(FEATURE_KINDS)
    n = doc["plan"]["problem"]["looks"]
    assert kinds.count("waypoint") == n + 1 and kinds.count("footprint") == n
    for k in ("search_area", "last_known_position", "target_track", "path"):
        assert kinds.count(k) == 1
    assert kinds.count("belief_region") == 2


def test_plan_member(experiment_doc):
    plan, doc = experiment_doc
    p = doc["plan"]
    assert p["detection_probability"] == plan.result.fitness == p["cumulative_detection"][-1]
    assert 0 < p["detection_probability"] < 1
    assert len(p["cumulative_detection"]) == plan.problem.looks
    assert p["algorithm"] == "pde" and p["seed"] == 5 and p["evaluations"] == 30 * 5
    assert p["elapsed_s"] > 0
    assert {"origin_lat", "origin_lon", "projection"} <= set(p["frame"])
    assert "+proj=aeqd" in p["frame"]["projection"]
    assert set(p["problem"]) == PROBLEM_KEYS
    assert set(p["problem"]["camera"]) == CAMERA_KEYS
    assert p["problem"]["detection_probability_per_look"] == pytest.approx(0.34093, abs=1e-5)


def test_waypoints(experiment_doc):
    plan, doc = experiment_doc
    wps = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    assert [w["properties"]["index"] for w in wps] == list(range(plan.problem.looks + 1))
    for w in wps:
        pr = w["properties"]
        assert {"index", "t_s", "x_m", "y_m", "heading_deg", "altitude_m", "cumulative_detection"} <= set(pr)
        i = pr["index"]
        assert pr["t_s"] == i * plan.problem.dt_s
        assert pr["x_m"] == plan.result.path.xs[i] and pr["y_m"] == plan.result.path.ys[i]
        assert 0 <= pr["heading_deg"] < 360
        assert pr["heading_deg"] == pytest.approx(compass_deg(plan.result.path.psis[i]))
        assert pr["cumulative_detection"] == (0.0 if i == 0 else doc["plan"]["cumulative_detection"][i - 1])
        lon, lat = w["geometry"]["coordinates"]
        assert 105.7 < lon < 105.8 and 21.0 < lat < 21.1  # lon, lat order


def test_compass_convention():
    assert compass_deg(math.pi / 2) == 0  # north
    assert compass_deg(0.0) == 90  # east
    assert compass_deg(-math.pi / 2) == 180  # south
    assert compass_deg(math.pi) == 270  # west


def test_polygons_closed_and_counter_clockwise(experiment_doc):
    _, doc = experiment_doc
    polys = [f for f in doc["features"] if f["geometry"]["type"] == "Polygon"]
    assert len(polys) == doc["plan"]["problem"]["looks"] + 1 + 2
    for f in polys:
        ring = f["geometry"]["coordinates"][0]
        assert ring[0] == ring[-1]
        if f["properties"]["kind"] != "belief_region":
            assert len(ring) == 5
        g = shape(f["geometry"])
        assert g.is_valid and g.exterior.is_ccw


def test_geographic_anchors(experiment_doc):
    _, doc = experiment_doc
    lkp = next(f for f in doc["features"] if f["properties"]["kind"] == "last_known_position")
    lon, lat = lkp["geometry"]["coordinates"]
    assert lat == pytest.approx(EXPERIMENT_LKP[0], abs=1e-9) and lon == pytest.approx(EXPERIMENT_LKP[1], abs=1e-9)
    area = next(f for f in doc["features"] if f["properties"]["kind"] == "search_area")
    # 80 m x 80 m: about 0.00072 degrees of latitude
    lats = [c[1] for c in area["geometry"]["coordinates"][0]]
    assert (max(lats) - min(lats)) * 111_000 == pytest.approx(80, rel=0.01)
    frame = get_preset("1").frame
    lon0, lat0 = frame.origin_lonlat
    assert (lat0, lon0) == pytest.approx(SCENARIO_SW_CORNER, abs=1e-12)


def test_target_track_follows_the_drift(experiment_doc):
    plan, doc = experiment_doc
    track = next(f for f in doc["features"] if f["properties"]["kind"] == "target_track")
    coords = track["geometry"]["coordinates"]
    assert len(coords) == plan.problem.looks + 1
    assert track["properties"]["course_deg"] == pytest.approx(180)  # walking south
    assert coords[-1][1] < coords[0][1] and coords[-1][0] == pytest.approx(coords[0][0], abs=1e-9)
