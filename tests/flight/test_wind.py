"""Flying in wind (pde_search.flight.wind): calm unchanged bit for bit, the issue's SITL wind
flights within 10 % of their flown times, the ground-speed physics, the planner planning in the
wind and reporting it, and bad winds refused naming the field."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from pde_search.errors import InvalidParameter
from pde_search.flight import arducopter
from pde_search.flight.trajectory import FlightPlan, Leg, predict
from pde_search.flight.vehicle import PX4, ArduCopter, vehicle_from_spec, vehicle_to_spec
from pde_search.flight.wind import (
    check_wind,
    crab_deg,
    ground_speed_limit_mps,
    headway_mps,
    wind_report,
    wind_vector,
    with_wind,
)
from pde_search.flight.wind_flights import SITL_WIND_FLIGHTS, flight_plan_of, predicted_times

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tests/
import calm_snapshot  # noqa: E402  (tests/calm_snapshot.py)

TOLERANCE = 0.10  # the target: each wind flight's time within 10 % of the flown time


# ---------------------------------------------------------------- calm air: today's model, bit for bit

def test_calm_prediction_equals_the_model_before_wind():
    """Every flight log's mission, the wind flights' patterns and a mission with holds and yaw
    commands: durations, reached times and 2 Hz poses hash to the calm model's of before."""
    ref = json.loads(calm_snapshot.SNAPSHOT.read_text())
    assert calm_snapshot.digests() == ref
    # the wind's direction and the drag shape do not matter in calm air; a zero wind is calm
    assert calm_snapshot.digests(lambda v: v.replace(wind_from_deg=123.0, drag_linear_fraction=0.2)) == ref
    assert calm_snapshot.digests(lambda v: with_wind(v, 0.0, 45.0)) == ref


def test_calm_params_vector_has_no_wind():
    p = ArduCopter().to_array()
    assert p.shape == (arducopter.N_PARAMS,) and p[arducopter.K_WIND_X] == 0.0 and p[arducopter.K_WIND_Y] == 0.0


# ---------------------------------------------------------------- the flights (SITL, in wind)

@pytest.mark.parametrize("flight", SITL_WIND_FLIGHTS, ids=[f.name for f in SITL_WIND_FLIGHTS])
def test_wind_flight_time_within_10_percent_of_the_flown(flight):
    """A test per row of the issue's table: at every direction checked the predicted time lies
    within 10 % of the flown time (of its range); the range's ends within 10 % of the flown ends."""
    t = predicted_times(flight)
    lo, hi = flight.flown_s
    for d, ti in zip(flight.from_deg, t):
        assert lo * (1 - TOLERANCE) <= ti <= hi * (1 + TOLERANCE), f"wind from {d:g}: {ti:.1f} s vs {lo}-{hi} s"
    assert abs(t.min() - lo) <= TOLERANCE * lo, f"fastest {t.min():.1f} s vs flown {lo} s"
    assert abs(t.max() - hi) <= TOLERANCE * hi, f"slowest {t.max():.1f} s vs flown {hi} s"


def test_the_lawnmower_along_its_sweeps_is_what_the_flown_range_excludes():
    """Why the lawnmower row is checked off its sweeps' axis: with the wind along them the upwind
    sweeps crawl at 2 m/s (as the 150 m leg into 8 m/s did), far beyond 133 s."""
    flight = next(f for f in SITL_WIND_FLIGHTS if f.name.startswith("lawnmower 120"))
    plan = flight_plan_of(flight.points, flight.speed_mps)
    along = predict(plan, ArduCopter(wind_speed_mps=8.0, wind_from_deg=90.0)).duration_s
    assert along > 150.0
    assert ground_speed_limit_mps(ArduCopter(wind_speed_mps=8.0, wind_from_deg=90.0), 90.0) == pytest.approx(2.0)


# ---------------------------------------------------------------- the physics of a leg

def test_ground_speed_into_behind_and_across_the_wind():
    v = ArduCopter(wind_speed_mps=4.0, wind_from_deg=90.0)     # from the east
    top = v.max_ground_speed_mps
    assert ground_speed_limit_mps(v, 90.0) == pytest.approx(top - 4.0, abs=1e-12)   # into it
    assert ground_speed_limit_mps(v, 270.0) == pytest.approx(top + 4.0, abs=1e-12)  # with it
    across = ground_speed_limit_mps(v, 0.0)
    assert top - 4.0 < across < top
    # isotropic drag (all linear) across: sqrt(V^2 - w^2); all quadratic per axis: (V^4 - w^4)^(1/4)
    assert ground_speed_limit_mps(v.replace(drag_linear_fraction=1.0), 0.0) == pytest.approx(math.sqrt(100 - 16))
    assert ground_speed_limit_mps(v.replace(drag_linear_fraction=0.0), 0.0) == pytest.approx((1e4 - 4 ** 4) ** 0.25)
    # more wind across: slower; beyond the limit no leg, and no headway into a wind of the top speed
    speeds = [ground_speed_limit_mps(v.replace(wind_speed_mps=w), 0.0) for w in (2.0, 4.0, 6.0, 8.0, 9.5)]
    assert all(a > b for a, b in zip(speeds, speeds[1:]))
    assert ground_speed_limit_mps(v.replace(wind_speed_mps=12.0), 0.0) <= 0.0
    assert ground_speed_limit_mps(v.replace(wind_speed_mps=10.0), 90.0) == pytest.approx(0.0, abs=1e-12)
    assert headway_mps(v.replace(gust_mps=2.0)) == pytest.approx(top - 6.0)


def test_wind_conventions_and_crab():
    ex, ny = wind_vector(5.0, 90.0)              # from the east: the air moves west
    assert ex == pytest.approx(-5.0) and ny == pytest.approx(0.0, abs=1e-12)
    ex, ny = wind_vector(5.0, 0.0)               # from the north: the air moves south
    assert ex == pytest.approx(0.0, abs=1e-12) and ny == pytest.approx(-5.0)
    v = ArduCopter(wind_speed_mps=5.0, wind_from_deg=270.0)  # from the west, flying north
    p = v.to_array()
    assert p[arducopter.K_WIND_X] == pytest.approx(5.0) and p[arducopter.K_WIND_Y] == pytest.approx(0.0, abs=1e-12)
    # flying north at 5 m/s with 5 m/s from the west: the air velocity (5 m/s west, 5 m/s north) is
    # 45 degrees left of the nose (negative); from the east, 45 degrees right
    assert crab_deg(v, 0.0, 5.0) == pytest.approx(-45.0)
    assert crab_deg(ArduCopter(wind_speed_mps=5.0, wind_from_deg=90.0), 0.0, 5.0) == pytest.approx(45.0)


def test_a_leg_in_wind_flies_at_the_limited_speed_faces_its_track_and_ends_at_its_waypoint():
    plan = FlightPlan.through([(0, 0), (150, 0), (150, 100)], 30.0, 10.0)
    v = ArduCopter(wind_speed_mps=6.0, wind_from_deg=90.0)
    traj = predict(plan, v)
    p = traj.sample(np.arange(0.0, traj.duration_s, 0.1))
    first = p.t_s < traj.reached_s[0] - 1.0
    assert p.speed_mps[first].max() == pytest.approx(4.0, abs=1e-9)           # 10 - 6 into the wind
    second = p.t_s > traj.reached_s[0] + 1.0
    cap = ground_speed_limit_mps(v, 0.0)
    assert p.speed_mps[second].max() == pytest.approx(min(10.0, cap), abs=1e-9)  # across it
    # WP_YAW_BEHAVIOR 2: the nose (and camera) on the ground track, wind or not
    mid = (p.t_s > 5.0) & (p.t_s < traj.reached_s[0] - 6.0)
    assert np.allclose(p.heading_deg[mid], 90.0, atol=1e-6)
    end = traj.sample([traj.duration_s + 1.0])
    assert math.hypot(end.x_m[0] - 150.0, end.y_m[0] - 100.0) < 1e-9
    calm = predict(plan, ArduCopter())
    assert traj.duration_s > calm.duration_s + 15.0


def test_a_tail_wind_lets_a_leg_fly_its_commanded_speed_above_the_calm_top_speed():
    plan = FlightPlan.through([(0, 0), (300, 0)], 30.0, 14.0)
    assert predict(plan, ArduCopter()).duration_s > predict(plan, ArduCopter(wind_speed_mps=6.0,
                                                                            wind_from_deg=270.0)).duration_s + 5.0


def test_a_leg_the_vehicle_cannot_fly_against_the_wind_is_refused_naming_wind():
    plan = FlightPlan.through([(0, 0), (100, 0)], 30.0, 8.0)
    with pytest.raises(InvalidParameter) as e:
        predict(plan, ArduCopter(wind_speed_mps=11.0, wind_from_deg=90.0))
    assert e.value.field == "wind.speed_mps"
    predict(plan, ArduCopter(wind_speed_mps=11.0, wind_from_deg=270.0))  # downwind: fine


# ---------------------------------------------------------------- bad input, and the vehicle spec

@pytest.mark.parametrize("kw,field", [
    (dict(speed_mps=-1.0), "wind.speed_mps"),
    (dict(speed_mps=5.0, from_deg=360.0), "wind.from_deg"),
    (dict(speed_mps=5.0, from_deg=-10.0), "wind.from_deg"),
    (dict(speed_mps=float("nan")), "wind.speed_mps"),
    (dict(speed_mps=5.0, gust_mps=-2.0), "wind.gust_mps"),
    (dict(speed_mps=9.5), "wind.speed_mps"),                 # makes 0.5 m/s into it: no headway
    (dict(speed_mps=12.0), "wind.speed_mps"),
    (dict(speed_mps=7.0, gust_mps=2.5), "wind.gust_mps"),    # the gust margin takes the headway
    (dict(speed_mps=51.0), "wind.speed_mps"),
])
def test_bad_wind_names_the_field(kw, field):
    with pytest.raises(InvalidParameter) as e:
        with_wind(ArduCopter(), **kw)
    assert e.value.field == field


def test_px4_in_wind_is_refused_and_calm_px4_is_unchanged():
    with pytest.raises(InvalidParameter) as e:
        with_wind(PX4(), 3.0, 90.0)
    assert e.value.field == "wind"
    assert with_wind(PX4(), 0.0, 90.0) == PX4()


def test_the_wind_travels_with_the_vehicle_spec():
    v = with_wind(ArduCopter(), 5.0, 90.0, 1.0)
    back = vehicle_from_spec(**vehicle_to_spec(v))
    assert back == v and back.to_array()[arducopter.K_WIND_X] == pytest.approx(-5.0)
    check_wind(v)
    with pytest.raises(InvalidParameter):
        check_wind(v, min_ground_speed_mps=4.5)  # 10 - 5 - 1 = 4 m/s into it


def test_wind_report_lists_each_legs_ground_speed():
    plan = FlightPlan(0, 0, 30.0, (Leg(100, 0, 8.0), Leg(100, 0, hold_s=2), Leg(100, 100), Leg(0, 100)))
    doc = wind_report(ArduCopter(wind_speed_mps=6.0, wind_from_deg=90.0), plan)
    assert doc["speed_mps"] == 6.0 and doc["from_deg"] == 90.0 and len(doc["legs"]) == 4
    assert doc["legs"][0]["ground_speed_mps"] == pytest.approx(4.0)
    assert doc["legs"][1]["ground_speed_mps"] is None
    assert doc["legs"][3]["ground_speed_mps"] == pytest.approx(8.0)
    calm = wind_report(ArduCopter(), plan)
    assert [leg["ground_speed_mps"] for leg in calm["legs"]] == [8.0, None, 8.0, 8.0]


# ---------------------------------------------------------------- planning in the wind

@pytest.fixture(scope="module")
def windy_plans():
    from pde_search.planner import make_plan
    from pde_search.presets import get_preset

    preset = get_preset("experiment")
    problem = preset.problem(cell_m=2.0)
    out = {}
    for label, vehicle in (("calm", ArduCopter()), ("wind", with_wind(ArduCopter(), 6.0, 90.0))):
        out[label] = make_plan(problem, preset.frame, population=24, iterations=4, seed=3, vehicle=vehicle)
    return problem, out


def test_the_planner_plans_and_scores_with_the_wind(windy_plans):
    from pde_search.flight.flown import predict_flight
    from pde_search.model.fitness import FastEvaluator

    problem, plans = windy_plans
    plan = plans["wind"]
    assert plan.vehicle.wind_speed_mps == 6.0
    again = predict_flight(problem, plan.flight.plan, plan.vehicle)   # the plan's J is its flight in that wind
    assert FastEvaluator(problem).looks_fitness(again.looks) == pytest.approx(plan.detection_probability, abs=1e-9)


def test_the_optimisers_kernel_flies_its_legs_in_the_wind():
    """The population kernel (what flyable_pde optimises) scores a route flown into the wind as the
    flight model predicts it in that wind, not as in calm air."""
    from pde_search.flight.flown import predict_flight
    from pde_search.model.fitness import FastEvaluator
    from pde_search.optimizers.legs import LegEncoding
    from pde_search.presets import get_preset

    problem = get_preset("experiment").problem(cell_m=2.0)
    x0, y0 = problem.start_xy
    route = [(x0, y0), (problem.width_m, y0), (problem.width_m, problem.height_m)]
    js = {}
    for label, vehicle in (("calm", ArduCopter()), ("wind", with_wind(ArduCopter(), 8.0, 90.0))):
        enc = LegEncoding(problem, vehicle)
        genes = enc.genes_of_polyline(route)
        js[label] = enc.population_fitness(genes[None])[0]
        flown = predict_flight(problem, enc.flight_plan(genes), vehicle)
        assert js[label] == pytest.approx(FastEvaluator(problem).looks_fitness(flown.looks), abs=1e-12)
        if label == "wind":
            assert flown.trajectory.sample([5.0]).speed_mps[0] <= 2.0 + 1e-9   # 10 - 8 m/s into the wind
    assert js["wind"] != js["calm"]


def test_a_windy_plans_geojson_reports_its_wind_and_ground_speeds(windy_plans):
    from pde_search.geojson import plan_geojson

    problem, plans = windy_plans
    doc = plan_geojson(plans["wind"])["plan"]
    assert doc["wind"]["speed_mps"] == 6.0 and doc["wind"]["from_deg"] == 90.0
    assert len(doc["wind"]["legs"]) == doc["mission"]["legs"]
    assert doc["vehicle"]["validated"] is True and doc["vehicle"]["params"]["wind_speed_mps"] == 6.0
    calm = plan_geojson(plans["calm"])["plan"]
    assert calm["wind"]["speed_mps"] == 0.0


def test_a_px4_plan_says_its_flight_model_is_not_validated():
    from pde_search.flight.wind import vehicle_report

    doc = vehicle_report(PX4())
    assert doc["validated"] is False and "not validated" in doc["validation"]


def test_make_plan_refuses_a_wind_the_vehicle_cannot_fly_against():
    from pde_search.planner import make_plan
    from pde_search.presets import get_preset

    preset = get_preset("experiment")
    with pytest.raises(InvalidParameter) as e:
        make_plan(preset.problem(cell_m=4.0), preset.frame, population=4, iterations=1, seed=1,
                  vehicle=ArduCopter(wind_speed_mps=9.5))
    assert e.value.field == "wind.speed_mps"


# ---------------------------------------------------------------- the request (API and CLI)

@pytest.mark.parametrize("wind,field", [
    ({"speed_mps": -1}, "wind.speed_mps"),
    ({"speed_mps": 5, "from_deg": 360}, "wind.from_deg"),
    ({"speed_mps": 5, "from_deg": -1}, "wind.from_deg"),
    ({"speed_mps": 9.5, "from_deg": 90}, "wind.speed_mps"),
    ({"speed_mps": 7, "gust_mps": 3}, "wind.gust_mps"),
    ({"speed_mps": "5"}, "wind.speed_mps"),
    ({"speed": 5}, "wind.speed"),
])
def test_request_with_a_bad_wind_names_the_field(wind, field):
    from pde_search.cli import RequestErrors, job_from_request

    with pytest.raises(RequestErrors) as e:
        job_from_request({"scenario": "experiment", "wind": wind})
    assert field in [f for f, _ in e.value.errors], e.value.errors


def test_request_wind_reaches_the_vehicle_and_refusals_of_px4_fleets_and_params():
    from pde_search.cli import RequestErrors, job_from_request

    job = job_from_request({"scenario": "experiment", "wind": {"speed_mps": 5.5, "from_deg": 90, "gust_mps": 1}})
    assert (job.vehicle.wind_speed_mps, job.vehicle.wind_from_deg, job.vehicle.gust_mps) == (5.5, 90.0, 1.0)
    assert job.request["wind"] == {"speed_mps": 5.5, "from_deg": 90.0, "gust_mps": 1.0}
    assert job.context()["vehicle"]["params"]["wind_speed_mps"] == 5.5   # what the worker reads back
    calm = job_from_request({"scenario": "experiment"})
    assert calm.vehicle == ArduCopter()
    for req, field in (({"scenario": "experiment", "vehicle": {"autopilot": "px4"}, "wind": {"speed_mps": 3}}, "wind"),
                       ({"scenario": "experiment", "vehicle": {"params": {"wind_speed_mps": 3}}},
                        "vehicle.params.wind_speed_mps")):
        with pytest.raises(RequestErrors) as e:
            job_from_request(req)
        assert field in [f for f, _ in e.value.errors], e.value.errors


def test_cli_wind_flags_make_the_request_wind():
    from pde_search.cli import _apply_overrides, build_parser

    args = build_parser().parse_args(["plan", "--scenario", "experiment", "--wind-speed", "6", "--wind-from", "90",
                                      "--gust", "1", "--out", "-"])
    req = _apply_overrides({"scenario": "experiment"}, args)
    assert req["wind"] == {"speed_mps": 6.0, "from_deg": 90.0, "gust_mps": 1.0}
    args = build_parser().parse_args(["plan", "--scenario", "experiment", "--out", "-"])
    assert "wind" not in _apply_overrides({"scenario": "experiment"}, args)
