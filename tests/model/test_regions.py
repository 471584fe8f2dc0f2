"""Belief regions and the coarse mass grid at mission start (pde_search.model.regions, plan GeoJSON)."""
import json
import math

import numpy as np
import pytest
from shapely.geometry import Point, Polygon, shape

from pde_search.geojson import plan_geojson
from pde_search.model.belief import Belief
from pde_search.model.problem import Problem
from pde_search.model.regions import area_mass, coarse_grid, mass_within, region_polygon, region_radius
from pde_search.planner import make_plan
from pde_search.presets import get_preset


def problem(**kw) -> Problem:
    base = dict(width_m=80, height_m=60, start_xy=(5, 5), mu0_xy=(50, 45), sigma_m=15,
                target_velocity_xy_mps=(0.0, 0.0), looks=4, altitude_m=6.5, rho_max_m=5)
    base.update(kw)
    return Problem(**base)


def grid_mass_inside(p: Problem, ring) -> float:
    """Sum of the planner's own cell masses (b0) whose centres lie in the ring (moved back by the drift)."""
    b = Belief(p)
    vx, vy = p.target_velocity_xy_mps
    poly = Polygon([(x - vx * p.t_start_s, y - vy * p.t_start_s) for x, y in ring])
    xs, ys = b.centres_x(), b.centres_y()
    inside = np.array([[poly.covers(Point(x, y)) for x in xs] for y in ys])
    return float(b.grid()[inside].sum())


def test_untruncated_gaussian_has_the_textbook_radius():
    p = problem(width_m=4000, height_m=4000, mu0_xy=(2000, 2000), sigma_m=50, cell_m=10)
    for q in (0.5, 0.9):
        assert region_radius(p, q) == pytest.approx(50 * math.sqrt(-2 * math.log(1 - q)), rel=1e-7)


def test_angular_integral_agrees_with_the_separable_mass():
    p = problem(mu0_xy=(70, 50))  # near a corner: most rays are short
    theta_mass = mass_within(p, 1e6)  # r beyond every edge: the whole area
    assert theta_mass == pytest.approx(1.0, abs=1e-7)
    assert 0 < area_mass(p) < 1


@pytest.mark.parametrize("mu0", [(50, 45), (78, 58), (0, 30)])
def test_truncated_regions_hold_their_probability_on_the_planning_grid(mu0):
    p = problem(mu0_xy=mu0, cell_m=0.5)
    for q in (0.5, 0.9):
        r, ring = region_polygon(p, q)
        assert r < 15 * math.sqrt(-2 * math.log(1 - q))  # truncation puts the mass closer to mu0
        assert grid_mass_inside(p, ring) == pytest.approx(q, abs=0.01)
        poly = Polygon(ring)
        assert poly.is_valid and poly.exterior.is_ccw
        assert poly.bounds[0] >= -1e-9 and poly.bounds[2] <= 80 + 1e-9  # clipped to the area


def test_regions_and_grid_drift_with_the_time_since_last_seen():
    still = problem(target_velocity_xy_mps=(0.0, -1.0))
    later = problem(target_velocity_xy_mps=(0.0, -1.0), t_start_s=20.0)
    (r0, ring0), (r1, ring1) = region_polygon(still, 0.5), region_polygon(later, 0.5)
    assert r0 == r1
    c0, c1 = Polygon(ring0).centroid, Polygon(ring1).centroid
    assert (c1.x, c1.y) == pytest.approx((c0.x, c0.y - 20.0), abs=1e-9)
    assert grid_mass_inside(later, ring1) == pytest.approx(0.5, abs=0.01)
    g0, g1 = coarse_grid(still), coarse_grid(later)
    assert g0["mass_in_area"] == pytest.approx(1.0, abs=1e-12)
    y = (np.arange(g1["ny"]) + 0.5) * g1["cell_y_m"]
    mean_y0 = np.dot(y, g0["mass_y"]) / sum(g0["mass_y"])
    mean_y1 = np.dot(y, g1["mass_y"]) / sum(g1["mass_y"])
    assert mean_y1 == pytest.approx(mean_y0 - 20.0, abs=2.0)  # cell-sized rounding
    gone = coarse_grid(problem(target_velocity_xy_mps=(5.0, 0.0), t_start_s=600.0))
    assert gone["mass_in_area"] < 1e-9  # walked out of the area long ago


def test_coarse_grid_matches_the_planning_grid():
    p = problem(width_m=80, height_m=80, cell_m=1.0, mu0_xy=(30, 50))
    g = coarse_grid(p, max_cells=16)
    assert (g["nx"], g["ny"], g["cell_x_m"]) == (16, 16, 5.0)
    fine = Belief(p).grid()  # (ny, nx), 1 m cells: 5 x 5 fine cells per coarse cell
    coarse = fine.reshape(16, 5, 16, 5).sum(axis=(1, 3))
    assert np.outer(g["mass_y"], g["mass_x"]) == pytest.approx(coarse, abs=1e-12)


def test_plan_geojson_has_the_regions_and_the_grid():
    preset = get_preset("experiment")
    prob = preset.problem().with_(t_start_s=8.0)
    doc = json.loads(json.dumps(plan_geojson(make_plan(prob, preset.frame, population=8, iterations=1, seed=3)),
                                allow_nan=False))
    regions = [f for f in doc["features"] if f["properties"]["kind"] == "belief_region"]
    assert [f["properties"]["probability"] for f in regions] == [0.5, 0.9]
    assert all(f["properties"]["t_since_last_seen_s"] == 8.0 for f in regions)
    small, large = (shape(f["geometry"]) for f in regions)
    # nested: where both are clipped, they share the area edge (chords of its projected curve: tiny slivers)
    assert small.difference(large).area < 1e-5 * small.area < large.area
    lkp = next(f for f in doc["features"] if f["properties"]["kind"] == "last_known_position")
    # the person walks south at 1.5 m/s: after 8 s the 50 % region is centred 12 m south of the LKP
    assert small.centroid.y < lkp["geometry"]["coordinates"][1]
    belief = doc["plan"]["belief"]
    assert belief["t_since_last_seen_s"] == 8.0 and len(belief["mass_x"]) == belief["nx"]
    assert 0.9 < belief["mass_in_area"] <= 1.0
