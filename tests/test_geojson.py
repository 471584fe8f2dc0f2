"""The plan GeoJSON contract: what will be flown (waypoints, predicted track, looks) beside the idealised path."""
import json
import math

import geojson
import numpy as np
import pytest
from shapely.geometry import shape

from pde_search.flight.mission import flight_plan, mission_spec
from pde_search.flight.trajectory import predict
from pde_search.geo import compass_deg
from pde_search.geojson import FEATURE_KINDS, plan_geojson, plan_summary
from pde_search.model.belief import Belief
from pde_search.model.reference import looks_curve
from pde_search.planner import make_plan
from pde_search.presets import EXPERIMENT_LKP, SCENARIO_SW_CORNER, get_preset

PROBLEM_KEYS = {
    "width_m", "height_m", "cell_m", "start_xy", "mu0_xy", "sigma_m", "target_velocity_xy_mps", "dt_s", "looks",
    "altitude_m", "rho_min_m", "rho_max_m", "max_turn_deg", "detection_probability_per_look", "camera", "t_start_s",
}
CAMERA_KEYS = {"hfov_deg", "vfov_deg", "tilt_deg", "ttp", "v50", "target_area_m2"}


def _doc(algorithm):
    preset = get_preset("experiment")
    plan = make_plan(preset.problem(), preset.frame, algorithm=algorithm, population=30, iterations=4, seed=5)
    return plan, json.loads(json.dumps(plan_geojson(plan), allow_nan=False))


@pytest.fixture(scope="module")
def experiment_doc():
    """A plan of the paper's PDE: idealised, so the flown prediction is made of its turning points."""
    return _doc("pde")


@pytest.fixture(scope="module")
def flyable_doc():
    return _doc("flyable_pde")


def kinds(doc):
    return [f["properties"]["kind"] for f in doc["features"]]


def features(doc, kind):
    return [f for f in doc["features"] if f["properties"]["kind"] == kind]


def test_feature_collection_is_valid_rfc7946(experiment_doc, flyable_doc):
    for doc, ideal in ((experiment_doc[1], True), (flyable_doc[1], False)):
        obj = geojson.loads(json.dumps(doc))
        assert obj.is_valid, obj.errors()
        assert doc["type"] == "FeatureCollection" and doc["plan"]["format"] == 2
        k = kinds(doc)
        assert set(k) == set(FEATURE_KINDS) - (set() if ideal else {"ideal_path"})
        n = doc["plan"]["mission"]["looks"]
        assert k.count("look") == k.count("footprint") == n > 0
        assert k.count("waypoint") == doc["plan"]["mission"]["legs"] + 1
        for one in ("search_area", "last_known_position", "target_track", "path", "flown_track"):
            assert k.count(one) == 1
        assert k.count("belief_region") == 2


def test_plan_member(experiment_doc):
    plan, doc = experiment_doc
    p = doc["plan"]
    # J in flight is the headline; the paper's idealised J beside it
    assert p["detection_probability"] == p["detection_probability_flown"] == p["cumulative_detection"][-1]
    assert p["detection_probability_ideal"] == plan.result.fitness == p["cumulative_detection_ideal"][-1]
    assert 0 < p["detection_probability"] < p["detection_probability_ideal"] < 1  # what the idealised model misses
    assert len(p["cumulative_detection_ideal"]) == plan.problem.looks
    assert len(p["cumulative_detection"]) == p["mission"]["looks"] <= plan.problem.looks
    assert p["algorithm"] == "pde" and p["seed"] == 5 and p["evaluations"] == 30 * 5
    assert p["elapsed_s"] > 0
    assert p["vehicle"]["autopilot"] == "ardupilot" and p["vehicle"]["params"]["WPNAV_SPEED"] == 1000.0
    assert p["mission"]["budget_s"] == plan.problem.looks * plan.problem.dt_s
    assert {"origin_lat", "origin_lon", "projection"} <= set(p["frame"])
    assert "+proj=aeqd" in p["frame"]["projection"]
    assert set(p["problem"]) == PROBLEM_KEYS
    assert set(p["problem"]["camera"]) == CAMERA_KEYS
    assert p["problem"]["detection_probability_per_look"] == pytest.approx(0.34093, abs=1e-5)
    s = plan_summary(doc)
    assert s["detection_probability"] == p["detection_probability"] and s["looks"] == plan.problem.looks
    assert s["mission"] == p["mission"]


def test_flown_numbers_are_the_reference_evaluators(experiment_doc, flyable_doc):
    """J in flight = the reference oracle on the looks the GeoJSON lists (poses, times, footprints)."""
    for plan, doc in (experiment_doc, flyable_doc):
        looks = plan.flight.looks
        ref = looks_curve(Belief(plan.problem), looks)
        np.testing.assert_allclose(doc["plan"]["cumulative_detection"], ref, rtol=0, atol=1e-9)
        for f, i in zip(features(doc, "look"), range(len(looks))):
            pr = f["properties"]
            assert pr["index"] == i + 1
            assert pr["x_m"] == looks.x_m[i] and pr["y_m"] == looks.y_m[i]
            assert pr["t_s"] == pytest.approx(looks.t_s[i] - plan.problem.t_start_s, abs=1e-9)
            assert pr["t_s"] == pytest.approx((i + 1) * plan.problem.dt_s)  # the camera timer
            assert pr["heading_deg"] == pytest.approx(compass_deg(looks.psi_rad[i]))
            assert pr["cumulative_detection"] == doc["plan"]["cumulative_detection"][i]


def test_waypoints_are_the_flight_plan_and_replay_to_the_same_flight(experiment_doc, flyable_doc):
    """The mission builder reads the waypoints back into the flight plan that was predicted: the
    same legs, so the same trajectory and reached times."""
    for plan, doc in (experiment_doc, flyable_doc):
        wps = features(doc, "waypoint")
        assert [w["properties"]["index"] for w in wps] == list(range(len(plan.flight.plan.legs) + 1))
        replay = flight_plan(mission_spec(doc))
        assert len(replay.legs) == len(plan.flight.plan.legs)
        traj = predict(replay, plan.vehicle)
        np.testing.assert_allclose(traj.reached_s, plan.flight.trajectory.reached_s, atol=1e-6)
        assert [w["properties"]["t_s"] for w in wps[1:]] == pytest.approx(list(plan.flight.trajectory.reached_s))
        for w in wps[1:]:
            pr = w["properties"]
            assert 0 < pr["speed_mps"] <= plan.problem.rho_max_m / plan.problem.dt_s + 1e-9
            lon, lat = w["geometry"]["coordinates"]
            assert 105.7 < lon < 105.8 and 21.0 < lat < 21.1  # lon, lat order


def test_the_idealised_path_is_kept_for_the_papers_algorithms(experiment_doc):
    plan, doc = experiment_doc
    (ideal,) = features(doc, "ideal_path")
    assert len(ideal["geometry"]["coordinates"]) == plan.problem.looks + 1
    assert ideal["properties"]["heading_deg"][3] == pytest.approx(compass_deg(plan.result.path.psis[3]))
    # its waypoints are the path's turning points: never more than one per look
    assert doc["plan"]["mission"]["legs"] <= plan.problem.looks


def test_flown_track_is_the_predicted_trajectory(flyable_doc):
    plan, doc = flyable_doc
    (track,) = features(doc, "flown_track")
    t = track["properties"]["t_s"]
    assert t[0] == 0 and t[-1] == pytest.approx(plan.flight.duration_s, abs=1e-3)
    assert len(track["geometry"]["coordinates"]) == len(t) == len(track["properties"]["heading_deg"])
    assert track["properties"]["duration_s"] == doc["plan"]["mission"]["duration_s"]


def test_compass_convention():
    assert compass_deg(math.pi / 2) == 0  # north
    assert compass_deg(0.0) == 90  # east
    assert compass_deg(-math.pi / 2) == 180  # south
    assert compass_deg(math.pi) == 270  # west


def test_polygons_closed_and_counter_clockwise(experiment_doc):
    _, doc = experiment_doc
    polys = [f for f in doc["features"] if f["geometry"]["type"] == "Polygon"]
    assert len(polys) == doc["plan"]["mission"]["looks"] + 1 + 2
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
    assert track["properties"]["t_s"][-1] == pytest.approx(max(plan.flight.duration_s, plan.problem.looks))
    assert track["properties"]["course_deg"] == pytest.approx(180)  # walking south
    assert coords[-1][1] < coords[0][1] and coords[-1][0] == pytest.approx(coords[0][0], abs=1e-9)
