"""Issue 21: a take-off outside the search area (the first leg is the transit in) and an endurance budget."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pde_search.errors import InvalidParameter
from pde_search.flight.flown import takeoff_to_first_leg_s
from pde_search.flight.sortie import (
    check_endurance,
    descent_s,
    farthest_return_m,
    return_speed_mps,
    sortie_budget,
    sortie_times,
)
from pde_search.flight.vehicle import ArduCopter
from pde_search.model.looks import Looks
from pde_search.model.mixture import make_evaluator
from pde_search.model.problem import MAX_TAKEOFF_DISTANCE_M, Problem
from pde_search.optimizers import FlyablePDE, PolarDE
from pde_search.optimizers.legs import GENES_PER_LEG, LegEncoding
from pde_search.planner import make_plan


def problem(start=(-800.0, 60.0), **kw) -> Problem:
    """A 120 m x 120 m area, the person last seen at its centre drifting east; take-off 800 m west."""
    d = dict(width_m=120, height_m=120, start_xy=start, mu0_xy=(60, 60), sigma_m=30,
             target_velocity_xy_mps=(0.5, 0.0), looks=60, altitude_m=20, rho_max_m=8.0, dt_s=1.0, cell_m=2.0)
    d.update(kw)
    return Problem(**d)


def test_a_take_off_outside_the_area_is_a_problem_up_to_20_km_away():
    assert problem(start=(-17.0, 60.0)).start_outside_m == pytest.approx(17.0)
    assert problem(start=(-800.0, -600.0)).start_outside_m == pytest.approx(1000.0)
    assert problem(start=(30.0, 40.0)).start_outside_m == 0.0
    assert problem(start=(60.0, 120.0 + MAX_TAKEOFF_DISTANCE_M)).start_outside_m == pytest.approx(20_000.0)
    with pytest.raises(InvalidParameter) as e:
        problem(start=(60.0, 120.0 + 25_000.0))
    assert e.value.field == "start_xy" and "25 km" in e.value.reason and "20 km" in e.value.reason
    with pytest.raises(InvalidParameter) as e:  # the last known position still lies in the area
        problem(mu0_xy=(-5.0, 60.0))
    assert e.value.field == "mu0_xy"


def test_only_the_flight_plan_planner_takes_off_outside_the_area():
    p = problem()
    with pytest.raises(InvalidParameter) as e:
        PolarDE(p, population=8, iterations=1, seed=1)
    assert e.value.field == "start_xy" and "flyable_pde" in e.value.reason and "800 m" in e.value.reason
    FlyablePDE(p, population=8, iterations=1, seed=1)  # no error
    PolarDE(problem(start=(10.0, 10.0)), population=8, iterations=1, seed=1)


def test_a_start_inside_keeps_the_gene_bounds():
    p = problem(start=(10.0, 10.0))
    enc = LegEncoding(p, ArduCopter())
    assert enc.rho_leg_max == math.hypot(120, 120)
    far = LegEncoding(problem(), ArduCopter())
    assert far.rho_leg_max == pytest.approx(math.hypot(920, 60))  # the transit can end anywhere in the area


def _transit_genes(enc: LegEncoding, to_xy) -> np.ndarray:
    """One leg from the take-off to ``to_xy`` at top speed, no other leg, no hover."""
    g = np.zeros(enc.lower.size)
    g[3::GENES_PER_LEG] = -enc.hover_max_s
    g[2::GENES_PER_LEG] = enc.v_max
    x0, y0 = enc.problem.start_xy
    g[0] = math.hypot(to_xy[0] - x0, to_xy[1] - y0)
    g[1] = math.atan2(to_xy[1] - y0, to_xy[0] - x0)
    return np.clip(g, enc.lower, enc.upper)


def test_transit_looks_are_scored_like_any_look():
    """A route that is only the transit in, across the belief, scores the looks it takes on the way (those
    outside the area cover no belief mass, those over the area may see the person); its J is the
    evaluator's J of the flight model's looks."""
    p = problem(start=(-200.0, 60.0), looks=40)
    enc = LegEncoding(p, ArduCopter())
    genes = _transit_genes(enc, (120.0, 60.0))
    dec = enc.decode(genes)
    assert len(dec.flight_plan.legs) == 1
    assert (dec.flight_plan.start_x_m, dec.flight_plan.start_y_m) == (-200.0, 60.0)
    looks = dec.looks
    outside = looks.x_m < -40.0  # a footprint reaches 20 m x tan(30 + 60/2 degrees) = 34.6 m ahead at 20 m
    assert outside.sum() >= 10 and (~outside).sum() >= 10
    j = float(enc.population_fitness(genes[None, :])[0])
    ev = make_evaluator(p)
    assert j == pytest.approx(ev.looks_fitness(looks), rel=1e-9) and j > 0.05
    only_outside = Looks.from_poses(looks.x_m[outside], looks.y_m[outside], looks.psi_rad[outside],
                                    looks.t_s[outside], camera=p.camera, altitude_m=p.altitude_m)
    assert ev.looks_fitness(only_outside) == 0.0


def test_the_first_waypoint_lies_in_the_area_whatever_the_genes():
    """(When the budget outlasts the transit, flown at top speed: a budget that ends in transit cuts it
    where the vehicle is.)"""
    p = problem(looks=300)
    enc = LegEncoding(p, ArduCopter())
    rng = np.random.default_rng(5)
    genes = enc.random(rng, 200)
    genes[:, 2] = enc.v_max
    for g in genes:
        fp = enc.flight_plan(g)
        x, y = fp.waypoints_xy[1]
        assert 0.0 <= x <= 120.0 and 0.0 <= y <= 120.0


def test_bad_endurance_and_reserve_name_the_field():
    for value in (0, -5, math.nan, math.inf, 40_000, "x"):
        with pytest.raises(InvalidParameter) as e:
            check_endurance(value, None)
        assert e.value.field == "endurance_s"
    for value in (-1, 600, 700, math.nan):
        with pytest.raises(InvalidParameter) as e:
            check_endurance(600, value)
        assert e.value.field == "reserve_s"
    assert check_endurance(600, None) == (600.0, 120.0)
    assert check_endurance(600, 0) == (600.0, 0.0)
    with pytest.raises(InvalidParameter) as e:  # not even one look after the climb, return and landing
        sortie_budget(problem(), ArduCopter(), 150)
    assert e.value.field == "endurance_s" and "no time to search" in e.value.reason


def test_px4_has_no_endurance_budget_yet():
    from pde_search.flight.vehicle import PX4

    with pytest.raises(InvalidParameter) as e:
        sortie_budget(problem(), PX4(), 600)
    assert e.value.field == "endurance_s" and "px4" in e.value.reason


def test_looks_are_the_photos_of_the_time_left():
    p, v = problem(), ArduCopter()
    b = sortie_budget(p, v, 600)
    assert b.reserve_s == 120.0
    assert b.climb_s == takeoff_to_first_leg_s(v, 20) == 20 / 2.5 + 2.0
    assert b.return_max_s == pytest.approx(math.hypot(920, 60) / return_speed_mps(v))
    assert b.descent_s == descent_s(20)
    assert b.looks == math.floor((600 - 120 - b.overhead_s) / p.dt_s)
    assert 200 < b.looks < 480
    assert sortie_budget(p.with_(dt_s=2.0, rho_max_m=16.0), v, 600).looks == math.floor((480 - b.overhead_s) / 2)
    assert sortie_budget(p, v, 600, 60).looks == b.looks + 60
    assert sortie_budget(p, v, 36_000, max_looks=2000).looks == 2000


@pytest.mark.parametrize("start,endurance,wind", [((-800.0, 60.0), 600, 0), ((-17.0, 60.0), 600, 0),
                                                   ((30.0, 40.0), 600, 0), ((900.0, 700.0), 600, 0),
                                                   ((30.0, 40.0), 300, 0), ((-300.0, 60.0), 420, 6)])
def test_every_route_of_the_budget_fits_the_endurance(start, endurance, wind):
    """Whatever the genes, climb + the mission as flown (after the budget cut) + the return from its end +
    the descent <= endurance - reserve: the guarantee the budget's looks are derived for (in a west wind
    too: its gusts slow the return the budget assumes)."""
    from pde_search.flight.wind import with_wind

    v = with_wind(ArduCopter(), wind, 270.0, 2.0 if wind else 0.0, min_ground_speed_mps=0.5)
    p0 = problem(start=start)
    b = sortie_budget(p0, v, endurance)
    p = p0.with_(looks=b.looks)
    enc = LegEncoding(p, v)
    rng = np.random.default_rng(11)
    totals = []
    for g in enc.random(rng, 300):
        r = enc.route_arrays(g)
        end = (r["wx"][-1], r["wy"][-1])
        back = math.hypot(end[0] - start[0], end[1] - start[1]) / return_speed_mps(v)
        totals.append(b.climb_s + r["duration_s"] + back + b.descent_s)
    assert max(totals) <= 0.8 * endurance, max(totals)
    assert farthest_return_m(p) >= max(math.hypot(c[0] - start[0], c[1] - start[1])
                                       for c in ((0, 0), (120, 0), (0, 120), (120, 120))) - 1e-9


def test_a_plan_from_800_m_outside_fits_its_battery_and_reports_the_sortie():
    v = ArduCopter()
    p0 = problem()
    b = sortie_budget(p0, v, 600)
    p = p0.with_(looks=b.looks)
    from pde_search.geo import LocalFrame
    from pde_search.geojson import plan_geojson

    plan = make_plan(p, LocalFrame.centred(46.6, 7.9, 120, 120), population=16, iterations=3, seed=2, vehicle=v,
                     threads=1)
    t = sortie_times(p, v, plan.flight)
    assert t["total_s"] <= 600 - 120
    assert 0 < t["transit_s"] <= plan.flight.trajectory.reached_s[0] and 798 <= t["transit_m"] <= 801  # within 1 m
    assert t["total_s"] == pytest.approx(t["climb_s"] + t["transit_s"] + t["search_s"] + t["return_s"]
                                         + t["descent_s"])
    doc = plan_geojson(plan, battery={"endurance_s": 600.0, "reserve_s": 120.0})
    m = doc["plan"]["mission"]
    (transit,) = [f for f in doc["features"] if f["properties"]["kind"] == "transit"]
    (back,) = [f for f in doc["features"] if f["properties"]["kind"] == "return"]
    assert transit["properties"]["duration_s"] == m["transit_s"] and transit["properties"]["length_m"] == m["transit_m"]
    assert back["properties"]["length_m"] == pytest.approx(m["return_m"])
    assert back["properties"]["duration_s"] == pytest.approx(m["return_s"])
    assert back["geometry"]["coordinates"][-1] == transit["geometry"]["coordinates"][0]  # both at the take-off
    assert m["endurance_s"] == 600.0 and m["reserve_s"] == 120.0
    assert m["endurance_left_s"] == pytest.approx(600 - m["total_s"]) and m["endurance_left_s"] >= 120
    assert m["takeoff_outside_m"] == pytest.approx(800.0)
    assert m["duration_s"] == pytest.approx(m["transit_s"] + m["search_s"])
    doc = plan_geojson(make_plan(problem(start=(10.0, 10.0)), LocalFrame.centred(46.6, 7.9, 120, 120),
                                 population=8, iterations=1, seed=2, vehicle=v, threads=1))
    inside = doc["plan"]["mission"]
    assert inside["transit_s"] == 0.0 and inside["endurance_s"] is None and inside["endurance_left_s"] is None
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert "transit" not in kinds and kinds.count("return") == 1
