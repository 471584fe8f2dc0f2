"""A prior of regions with a POA (pde_search.model.prior, docs/model.md section 11): the fast evaluators
against the reference oracle on random looks, a Monte Carlo that samples the prior, the uniform case,
the POA rules, serialisation, and the default planner planning with it."""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import Point, Polygon

from pde_search.errors import InvalidParameter
from pde_search.model.camera import Camera
from pde_search.model.fitness import FastEvaluator
from pde_search.model.looks import Looks
from pde_search.model.mixture import make_evaluator
from pde_search.model.posterior import region_report
from pde_search.model.prior import Region, RegionBelief, belief_of, component_grids, prior_grid
from pde_search.model.problem import Problem
from pde_search.model.reference import covered_mask, looks_curve
from tests.model.test_sweep import scenes

TOL = 1e-9

#: three segments of an 80 m x 60 m area (local metres): a quadrilateral, a triangle reaching outside the
#: area, a concave L
SEGMENTS = (
    ((5.0, 5.0), (35.0, 8.0), (30.0, 30.0), (6.0, 26.0)),
    ((50.0, 30.0), (95.0, 40.0), (60.0, 58.0)),
    ((10.0, 35.0), (40.0, 35.0), (40.0, 42.0), (18.0, 42.0), (18.0, 58.0), (10.0, 58.0)),
)


def base(**kw) -> Problem:
    d = dict(width_m=80, height_m=60, start_xy=(40.0, 2.0), mu0_xy=(40.0, 30.0), sigma_m=20.0,
             target_velocity_xy_mps=(0.0, 0.0), looks=30, altitude_m=10.0, rho_max_m=5.0, cell_m=1.0)
    d.update(kw)
    return Problem(**d)


def with_segments(p: Problem, poas=(0.4, 0.25, 0.15)) -> Problem:
    return p.with_(regions=tuple(Region(v, a, f"S{k}") for k, (v, a) in enumerate(zip(SEGMENTS, poas))))


def reference_j(problem: Problem, looks: Looks) -> float:
    return float(looks_curve(belief_of(problem), looks)[-1]) if len(looks) else 0.0


@st.composite
def region_scenes(draw):
    """(problem with 1-3 random convex regions, random looks) from test_sweep's scenes (their areas, drifts,
    cameras, P_D = 1 looks, looks reaching outside the area)."""
    problem, looks = draw(scenes())
    w, h = problem.width_m, problem.height_m
    regions = []
    left = 1.0
    for k in range(draw(st.integers(1, 3))):
        cx, cy = draw(st.floats(0.1 * w, 0.9 * w)), draw(st.floats(0.1 * h, 0.9 * h))
        r = draw(st.floats(2.0, 0.6 * min(w, h)))
        n = draw(st.integers(3, 8))
        a0 = draw(st.floats(0, 2 * math.pi))
        ring = tuple((cx + r * math.cos(a0 + 2 * math.pi * i / n), cy + r * math.sin(a0 + 2 * math.pi * i / n))
                     for i in range(n))
        poa = draw(st.floats(0.0, left))
        left -= poa
        regions.append(Region(ring, poa))
    if draw(st.booleans()):
        problem = problem.with_(target_velocity_xy_mps=(0.0, 0.0))  # stationary, what the service plans
    return problem.with_(regions=tuple(regions)), looks


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=region_scenes(), split=st.floats(0, 1))
def test_fast_j_and_curve_equal_the_oracle_on_random_looks(scene, split):
    problem, looks = scene
    try:
        ev = FastEvaluator(problem)
    except InvalidParameter:  # regions covering the whole area with POAs below 1: refused (tested below)
        return
    ref = looks_curve(belief_of(problem), looks.by_time())
    assert ev.looks_fitness(looks) == pytest.approx(ref[-1], abs=TOL)
    assert np.allclose(ev.looks_curve(looks), ref, atol=TOL, rtol=0)
    # after a fixed set A: J(A + B) of the sweep's fixed-set path against the oracle on A + B
    k = int(split * len(looks))
    a, b = looks.take(np.arange(k)), looks.take(np.arange(k, len(looks)))
    ev_a = FastEvaluator(problem, fixed=a if len(a) else None)
    assert ev_a.fixed_fitness == pytest.approx(reference_j(problem, a), abs=TOL)
    assert ev_a.looks_fitness(b) == pytest.approx(ref[-1], abs=TOL)


def test_population_fitness_of_polar_genes_equals_the_oracle():
    problem = with_segments(base(looks=25))
    ev = make_evaluator(problem)
    from pde_search.model.looks import path_looks
    from pde_search.model.path import Path, uniform_genes

    genes = uniform_genes(problem, np.random.default_rng(3), 16)
    js = ev.population_fitness(genes)
    for g, j in zip(genes[:6], js[:6]):
        path = Path.from_genes(problem, g)
        assert j == pytest.approx(reference_j(problem, path_looks(problem, path.xs, path.ys, path.psis)), abs=TOL)
    assert js.max() > 0


# ------------------------------------------------------------------ the prior's masses
def test_masses_sum_to_the_poas_by_area_fraction():
    problem = with_segments(base(cell_m=0.5))
    grid = prior_grid(problem)
    assert grid.shape == (120, 160) and grid.sum() == pytest.approx(1.0, abs=1e-12)
    comps = component_grids(problem)
    assert [c[0] for c in comps] == pytest.approx([0.4, 0.25, 0.15, 0.2])
    for poa, g in comps:
        assert g.sum() == pytest.approx(1.0, abs=1e-12)
    # area fraction: a cell half inside a region holds half a whole cell's mass of that region
    area = Polygon(SEGMENTS[0]).area
    assert comps[0][1].max() == pytest.approx(0.25 / area, rel=1e-9)  # a whole 0.5 m cell inside
    # the triangle reaching outside the area: uniform over its part inside only
    tri = Polygon(SEGMENTS[1]).intersection(Polygon([(0, 0), (80, 0), (80, 60), (0, 60)]))
    assert comps[1][1].max() == pytest.approx(0.25 / tri.area, rel=1e-9)
    # uniform within a region, the outside uniform over the rest (cells wholly in one component)
    xs, ys = np.meshgrid((np.arange(160) + 0.5) * 0.5, (np.arange(120) + 0.5) * 0.5)
    inside = np.zeros(grid.shape, bool)
    for ring in SEGMENTS:
        inside |= np.vectorize(lambda x, y: Polygon(ring).buffer(0.75).covers(Point(x, y)))(xs, ys)
    rest = grid[~inside]
    assert rest.min() == pytest.approx(rest.max(), rel=1e-9)


def test_one_full_area_region_with_poa_1_is_the_uniform_prior():
    p = base(cell_m=1.0, width_m=80.5)  # a partial last column: mass by area
    full = p.with_(regions=(Region(((-5.0, -5.0), (90.0, -5.0), (90.0, 70.0), (-5.0, 70.0)), 1.0),))
    areas = np.outer(np.ones(60), np.r_[np.ones(80), 0.5])
    uniform = areas / areas.sum()
    assert np.allclose(prior_grid(full), uniform, atol=1e-15, rtol=0)
    # and J: no region at all with POA 0 outside -> the same uniform prior
    empty_outside = p.with_(regions=(Region(((1.0, 1.0), (2.0, 1.0), (2.0, 2.0)), 0.0),))
    assert np.allclose(prior_grid(empty_outside)[5:, 5:], uniform[5:, 5:] * 80.5 * 60 / (80.5 * 60 - 0.5), rtol=1e-9)
    looks = Looks.from_poses([20, 40, 60], [30, 30, 20], [0.0, 1.0, 2.0], [1, 2, 3], camera=Camera(), altitude_m=10.0)
    j = FastEvaluator(full).looks_fitness(looks)

    class Uniform:
        nx, ny, cell_m, velocity_xy = 81, 60, 1.0, (0.0, 0.0)
        centres_x = RegionBelief.centres_x
        centres_y = RegionBelief.centres_y

        def grid(self):
            return uniform

    assert j == pytest.approx(float(looks_curve(Uniform(), looks)[-1]), abs=1e-12)
    assert j > 0.05


def test_poa_rules():
    p = base()
    ring = SEGMENTS[0]
    with pytest.raises(InvalidParameter) as e:
        p.with_(regions=(Region(ring, -0.1),))
    assert e.value.field == "regions[0].poa"
    with pytest.raises(InvalidParameter) as e:
        with_segments(p, (0.5, 0.4, 0.2))
    assert e.value.field == "regions" and "sum to 1.1" in e.value.reason
    with_segments(p, (0.5, 0.4, 0.1 + 1e-10))  # within the tolerance: accepted, the outside holds nothing
    with pytest.raises(InvalidParameter) as e:  # a bow tie
        p.with_(regions=(Region(((10, 10), (30, 30), (30, 10), (10, 30)), 0.3),))
    assert e.value.field == "regions[0].vertices" and "valid" in e.value.reason
    with pytest.raises(InvalidParameter) as e:
        p.with_(regions=(Region(ring, 0.3), Region(((100, 100), (120, 100), (110, 120)), 0.3)))
    assert e.value.field == "regions[1]" and "outside" in e.value.reason
    with pytest.raises(InvalidParameter) as e:
        p.with_(regions=(Region(((1, 1), (2, 2)), 0.3),))
    assert e.value.field == "regions[0].vertices"
    # regions covering the whole area: their POAs must sum to 1 (nowhere to put the rest)
    halves = (Region(((0, 0), (40, 0), (40, 60), (0, 60)), 0.3), Region(((40, 0), (80, 0), (80, 60), (40, 60)), 0.5))
    with pytest.raises(InvalidParameter) as e:
        FastEvaluator(p.with_(regions=halves))
    assert e.value.field == "regions" and "cover the whole" in e.value.reason
    tiled = p.with_(regions=(halves[0], Region(halves[1].vertices, 0.7)))
    comps = component_grids(tiled)
    assert comps[-1] == (0.0, None)
    assert prior_grid(tiled)[:, :40].sum() == pytest.approx(0.3, abs=1e-12)
    # POAs summing below 1: the rest, 1 - sum, outside every region
    grid = prior_grid(with_segments(p))
    assert grid.sum() == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(InvalidParameter) as e:
        with_segments(p).with_scenarios([__import__("pde_search.model.problem", fromlist=["Scenario"]).Scenario(
            1.0, 10.0, (0.0, 0.0))])
    assert e.value.field == "regions"


def test_overlapping_regions_add_their_densities():
    p = base()
    a = Region(((0, 0), (40, 0), (40, 40), (0, 40)), 0.4)
    b = Region(((20, 20), (60, 20), (60, 60), (20, 60)), 0.4)
    grid = prior_grid(p.with_(regions=(a, b)))
    assert grid[30, 30] == pytest.approx(0.4 / 1600 + 0.4 / 1600, rel=1e-9)  # in both
    assert grid[10, 10] == pytest.approx(0.4 / 1600, rel=1e-9)
    assert grid[50, 70] == pytest.approx(0.2 / (4800 - 1600 - 1600 + 400), rel=1e-9)


def test_problem_round_trips_through_its_dict():
    p = with_segments(base(target_velocity_xy_mps=(0.5, 0.0)))
    d = p.to_dict()
    assert d["regions"][0] == {"vertices": [list(v) for v in SEGMENTS[0]], "poa": 0.4, "name": "S0"}
    assert Problem.from_dict(d) == p
    assert "regions" not in base().to_dict()  # a Gaussian's dict is as before


# ------------------------------------------------------------------ Monte Carlo over the prior
def _sample_prior(problem: Problem, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """n start positions from the continuous prior: a component by its POA, then uniform in its polygon's
    part of the area (the outside: the area minus every polygon), by rejection."""
    w, h = problem.width_m, problem.height_m
    area = Polygon([(0, 0), (w, 0), (w, h), (0, h)])
    polys = [Polygon(r.vertices).intersection(area) for r in problem.regions]
    from shapely import contains_xy, union_all

    union = union_all(polys)
    poas = [r.poa for r in problem.regions] + [1.0 - sum(r.poa for r in problem.regions)]
    k = rng.choice(len(poas), size=n, p=np.array(poas) / sum(poas))
    sx, sy = np.empty(n), np.empty(n)
    for i in range(len(poas)):
        sel = np.flatnonzero(k == i)
        got_x, got_y = np.empty(0), np.empty(0)
        bounds = polys[i].bounds if i < len(polys) else (0, 0, w, h)
        while got_x.size < sel.size:
            x = rng.uniform(bounds[0], bounds[2], 4 * sel.size + 16)
            y = rng.uniform(bounds[1], bounds[3], 4 * sel.size + 16)
            ok = contains_xy(polys[i], x, y) if i < len(polys) else ~contains_xy(union, x, y)
            got_x, got_y = np.concatenate([got_x, x[ok]]), np.concatenate([got_y, y[ok]])
        sx[sel], sy[sel] = got_x[:sel.size], got_y[:sel.size]
    return sx, sy


def test_j_agrees_with_a_monte_carlo_of_the_prior():
    from pde_search.optimizers.legs import LegEncoding

    problem = with_segments(base(cell_m=0.25, looks=40, target_velocity_xy_mps=(0.3, -0.2)))
    ev = make_evaluator(problem)
    enc = LegEncoding(problem, evaluator=ev)
    genes = enc.random(np.random.default_rng(2), 40)
    best = genes[int(np.argmax(enc.population_fitness(genes)))]
    looks = enc.decode(best).looks
    j = ev.looks_fitness(looks)
    n = 400_000
    sx, sy = _sample_prior(problem, n, np.random.default_rng(7))
    vx, vy = problem.target_velocity_xy_mps
    survival = np.ones(n)
    for i in range(len(looks)):
        t = looks.t_s[i]
        covered = covered_mask(looks.polygon(i), sx + vx * t, sy + vy * t)
        survival = np.where(covered, survival * (1.0 - looks.p_d[i]), survival)
    detected = 1.0 - survival
    j_mc, se = float(detected.mean()), float(detected.std() / math.sqrt(n))
    assert j > 0.05
    assert abs(j - j_mc) < 4 * se + 2e-3, (j, j_mc, se)
    # and the Monte Carlo tells the prior from the Gaussian at the same looks
    gauss = problem.with_(regions=())
    assert abs(FastEvaluator(gauss).looks_fitness(looks) - j_mc) > 4 * se + 2e-3


# ------------------------------------------------------------------ the report and the default planner
def test_region_report_is_bayes():
    problem = with_segments(base())
    looks = Looks.from_poses([20, 22, 24, 55, 60], [15, 17, 19, 40, 45], [0.0, 0.5, 1.0, 1.5, 2.0],
                             [1, 2, 3, 4, 5], camera=Camera(), altitude_m=10.0)
    rep = region_report(problem, looks)
    j = FastEvaluator(problem).looks_fitness(looks)
    assert rep["detection_probability"] == pytest.approx(j, abs=1e-12)
    rows = rep["regions"] + [rep["outside"]]
    assert sum(r["posterior_poa"] for r in rows) == pytest.approx(1.0, abs=1e-12)
    assert sum(r["poa"] * r["pod"] for r in rows) == pytest.approx(j, abs=1e-12)
    for r in rows:
        assert r["posterior_poa"] == pytest.approx(r["poa"] * (1 - r["pod"]) / (1 - j), abs=1e-12)
    assert rep["regions"][0]["pod"] > 0 and rep["regions"][0]["name"] == "S0"
    # after fixed looks A: the sortie's POD is conditional, the posterior after A + B
    a, b = looks.take(np.arange(2)), looks.take(np.arange(2, 5))
    rep_ab = region_report(problem, b, fixed=a)
    for r, r_ab in zip(rows, rep_ab["regions"] + [rep_ab["outside"]]):
        assert r_ab["posterior_poa"] == pytest.approx(r["posterior_poa"], abs=1e-12)


def test_the_default_planner_plans_with_a_region_prior():
    from pde_search.planner import make_plan
    from pde_search.presets import get_preset

    problem = with_segments(base(looks=40, cell_m=1.0))
    plan = make_plan(problem, get_preset("experiment").frame, population=16, iterations=4, seed=1)
    assert plan.regions is not None
    j_ref = reference_j(problem, plan.flight.looks)
    assert plan.detection_probability == pytest.approx(j_ref, abs=TOL)
    assert plan.regions["detection_probability"] == pytest.approx(j_ref, abs=1e-9)
    again = make_plan(problem, get_preset("experiment").frame, population=16, iterations=4, seed=1)
    assert again.detection_probability == plan.detection_probability  # seeded


def test_the_seeds_also_search_the_most_probable_regions():
    from pde_search.optimizers.flyable import SEED_REGIONS, FlyablePDE

    problem = with_segments(base(looks=40))
    gauss = problem.with_(regions=())
    seeds = FlyablePDE(problem, population=8, iterations=1, seed=1, evaluator=make_evaluator(problem)).seed_genes()
    plain = FlyablePDE(gauss, population=8, iterations=1, seed=1, evaluator=make_evaluator(gauss)).seed_genes()
    assert len(seeds) == (1 + min(SEED_REGIONS, 3)) * len(plain)
    assert np.array_equal(seeds[:len(plain)], plain)  # the last known position's first, as for the Gaussian
    ev = make_evaluator(problem)
    enc = FlyablePDE(problem, population=8, iterations=1, seed=1, evaluator=ev).encoding
    assert enc.population_fitness(seeds).max() >= enc.population_fitness(plain).max()


def test_a_coarse_grid_plans_a_region_prior():
    from pde_search.planner import make_plan
    from pde_search.presets import get_preset

    problem = with_segments(base(looks=30, cell_m=0.5))
    plan = make_plan(problem, get_preset("experiment").frame, population=12, iterations=4, seed=2,
                     coarse_cell_m=2.0, fine_iterations=2)
    assert plan.detection_probability == pytest.approx(reference_j(problem, plan.flight.looks), abs=TOL)
