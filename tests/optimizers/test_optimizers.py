"""The comparison optimisers and the IAMSAR patterns (issue 5, SPEC section 6).

Every algorithm in the registry is checked through the one interface: seeded runs are
bit-identical, returned paths satisfy the step / area / turn limits, the callback runs
after every iteration and cancel stops the run, and each beats uniform random search
with the same number of fitness evaluations on scenario 1.
"""
import json
import math

import numpy as np
import pytest

from pde_search import cli
from pde_search.model.fitness import FastEvaluator
from pde_search.model.path import Path, gene_bounds
from pde_search.model.reference import reference_curve
from pde_search.optimizers import ALGORITHMS, Cancelled, get_optimizer
from pde_search.optimizers.de import CartesianDE, cartesian_to_polar, polar_to_cartesian
from pde_search.optimizers.gsk import GSK
from pde_search.optimizers.patterns import (
    ExpandingSquare,
    ParallelTrack,
    expanding_square_polyline,
    parallel_track_polyline,
    polyline_genes,
)
from pde_search.planner import make_plan
from pde_search.presets import get_preset

NEW = ["de", "pso", "ga", "gwo", "gsk", "parallel_track", "expanding_square"]
SEEDED = {"pde_seeded"}  # PDE started from the best pattern paths (tests/optimizers/test_seeded.py)
FLYABLE = {"flyable_pde"}  # flight-plan genes scored on the flown looks (tests/optimizers/test_flyable.py)
ALL = sorted(n for n in ALGORITHMS if n not in FLYABLE)  # the paper's comparison: idealised polar paths
PATTERNS = {"parallel_track", "expanding_square"}


@pytest.fixture(scope="module")
def scenario1():
    p = get_preset("1").problem()
    return p, FastEvaluator(p)


@pytest.fixture(scope="module")
def constrained():
    """The field experiment with a turn limit and a minimum step: small area, so the clamp bites."""
    p = get_preset("experiment").problem().with_(max_turn_deg=35.0, rho_min_m=2.0)
    return p, FastEvaluator(p)


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def test_registry_has_every_method_of_the_comparison():
    assert set(NEW) | {"pde"} | SEEDED | FLYABLE == set(ALGORITHMS)
    assert {n for n, c in ALGORITHMS.items() if c.uses_vehicle} == FLYABLE
    for name in ALL:
        cls = get_optimizer(name)
        assert cls.name == name
        assert cls.iterative is (name not in PATTERNS)


# ------------------------------------------------------------------ reproducibility
@pytest.mark.parametrize("name", ALL)
def test_same_seed_same_genes_bit_for_bit(name, scenario1):
    p, ev = scenario1
    cls = ALGORITHMS[name]
    a = cls(p, population=30, iterations=6, seed=11, evaluator=ev).solve()
    b = cls(p, population=30, iterations=6, seed=11, evaluator=ev).solve()
    c = cls(p, population=30, iterations=6, seed=12, evaluator=ev).solve()
    assert a.genes.tobytes() == b.genes.tobytes()
    assert a.fitness == b.fitness and a.history == b.history
    if name in PATTERNS:  # deterministic: the seed changes nothing
        assert a.genes.tobytes() == c.genes.tobytes()
    elif name not in SEEDED:  # (at this budget the best seeded pattern can stay best for any seed)
        assert a.genes.tobytes() != c.genes.tobytes()


# -------------------------------------------------------------------- constraints
def check_path(problem, path: Path):
    xs, ys, psis = path.xs, path.ys, path.psis
    w, h = problem.width_m, problem.height_m
    eps = 1e-9
    assert xs[0] == problem.start_xy[0] and ys[0] == problem.start_xy[1]
    assert len(xs) == problem.looks + 1
    assert np.all((xs >= 0) & (xs <= w) & (ys >= 0) & (ys <= h)), "waypoint outside the area"
    step = np.hypot(np.diff(xs), np.diff(ys))
    assert np.all(step <= problem.rho_max_m + eps), "step longer than rho_max"
    on_edge = (xs[1:] == 0) | (xs[1:] == w) | (ys[1:] == 0) | (ys[1:] == h)
    assert np.all((step >= problem.rho_min_m - eps) | on_edge), "step shorter than rho_min away from the area clamp"
    assert np.all((psis[1:] >= -math.pi) & (psis[1:] <= math.pi))
    # the camera faces the flight direction wherever the step was not clamped
    free = ~on_edge & (step > 1e-6)
    heading = np.arctan2(np.diff(ys), np.diff(xs))
    assert np.all(np.abs(wrap(heading - psis[1:]))[free] < 1e-6)
    if problem.max_turn_deg is not None:
        turn = np.abs(wrap(np.diff(np.concatenate([[problem.start_heading_rad], psis[1:]]))))
        assert turn.max() <= math.radians(problem.max_turn_deg) + 1e-9, "turn limit violated"


@pytest.mark.parametrize("name", ALL)
def test_returned_paths_satisfy_the_limits(name, constrained, scenario1):
    for problem, ev in (constrained, scenario1):
        res = ALGORITHMS[name](problem, population=30, iterations=8, seed=3, evaluator=ev).solve()
        check_path(problem, res.path)
        # the reported J is the fitness of the returned path, and the best seen
        assert res.fitness == pytest.approx(ev.path_fitness(res.path.xs, res.path.ys, res.path.psis), abs=1e-12)
        assert res.fitness == pytest.approx(max(res.history), abs=1e-12)
        assert res.history == sorted(res.history)
        if problem is constrained[0]:  # and it is the true J (slow numpy oracle, small map only)
            ref = reference_curve(problem, res.path.xs, res.path.ys, res.path.psis)
            assert res.fitness == pytest.approx(ref[-1], abs=1e-9)


def test_turn_limit_holds_for_every_member_of_a_de_population(constrained):
    """Cartesian DE genes ignore headings; the shared decoder still enforces the turn limit."""
    problem, ev = constrained
    s = CartesianDE(problem, population=40, iterations=5, seed=5, evaluator=ev)
    s.solve()
    assert np.all((s.coords >= s.coord_lower) & (s.coords <= s.coord_upper))
    for genes in cartesian_to_polar(problem, s.coords):
        check_path(problem, Path.from_genes(problem, genes))


def test_cartesian_to_polar(scenario1):
    p, _ = scenario1
    rng = np.random.default_rng(0)
    lo, hi = gene_bounds(p)
    polar = rng.uniform(lo, hi, size=(5, lo.size))
    coords = polar_to_cartesian(p, polar)
    back = cartesian_to_polar(p, coords)
    for g0, g1 in zip(polar, back):  # a feasible waypoint list decodes to itself
        a, b = Path.from_genes(p, g0), Path.from_genes(p, g1)
        np.testing.assert_allclose(b.xs, a.xs, atol=1e-9)
        np.testing.assert_allclose(b.ys, a.ys, atol=1e-9)
    far = np.tile([0.0, 0.0], p.looks)  # every gene waypoint at the SW corner
    g = cartesian_to_polar(p, far)[0]
    x0, y0 = p.start_xy
    assert g[0] == p.rho_max_m and g[1] == pytest.approx(math.atan2(-y0, -x0))
    assert np.all(g[2::2] == p.rho_min_m)  # zero-length segments clamp to rho_min


# ------------------------------------------------------------- callback and cancel
@pytest.mark.parametrize("name", ALL)
def test_callback_every_iteration_and_cancel(name, constrained):
    problem, ev = constrained
    cls = ALGORITHMS[name]
    seen = []
    res = cls(problem, population=20, iterations=5, seed=1, evaluator=ev, callback=seen.append).solve()
    expected = 0 if name in PATTERNS else 5
    assert [s.iteration for s in seen] == list(range(expected + 1))
    assert all(s.iterations == expected for s in seen)
    assert [s.best_fitness for s in seen] == res.history
    assert seen[-1].evaluations == res.evaluations > 0
    assert all(a.evaluations < b.evaluations for a, b in zip(seen, seen[1:]))
    if name not in PATTERNS | SEEDED:
        assert res.evaluations == 20 * 6

    calls = []
    stop_after = 1 if name in PATTERNS else 3
    with pytest.raises(Cancelled):
        cls(problem, population=20, iterations=50, seed=1, evaluator=ev, callback=calls.append,
            cancel=lambda: len(calls) >= stop_after).solve()
    assert len(calls) == stop_after


# --------------------------------------------------------------- beats random search
def random_search_best(problem, ev, evaluations, seed):
    lo, hi = gene_bounds(problem)
    genes = np.random.default_rng(seed).uniform(lo, hi, size=(evaluations, lo.size))
    return float(ev.population_fitness(genes).max())


@pytest.mark.parametrize("name", NEW + ["pde"])
def test_beats_random_search_on_scenario_1(name, scenario1):
    """Best J of the method vs the best of the same number of uniformly random polar paths.

    Budget 40 x 30 iterations (1240 evaluations), three seeds. Random search's best over
    1240 paths is J ~ 0.0066 +- 0.0001 on scenario 1; the weakest method (Cartesian DE)
    reaches ~0.0072, so the margin is several standard deviations, not luck.
    """
    p, ev = scenario1
    cls = ALGORITHMS[name]
    method, rand = [], []
    for seed in range(3):
        res = cls(p, population=40, iterations=30, seed=seed, evaluator=ev).solve()
        method.append(res.fitness)
        rand.append(random_search_best(p, ev, res.evaluations, 1000 + seed))
    assert np.mean(method) > np.mean(rand) + 3 * max(np.std(rand), 1e-5), (method, rand)
    assert min(method) > max(rand), (method, rand)


# ------------------------------------------------------------------- the patterns
def test_polyline_genes_walk_the_polyline_at_the_step_limit():
    pts = np.array([[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]])
    g = polyline_genes(pts, 10.0, 6)
    np.testing.assert_allclose(g[0::2], 10.0)
    np.testing.assert_allclose(g[1::2], [0, 0, 0, math.pi / 2, math.pi / 2, math.pi / 2], atol=1e-12)
    g = polyline_genes(pts, 4.0, 20)  # corner at arc length 30 is cut by a chord; extended past the end
    rho = g[0::2]
    assert rho.max() <= 4.0 + 1e-12 and np.sum(rho < 4.0 - 1e-9) == 1
    assert rho[7] == pytest.approx(math.hypot(2.0, 2.0))  # from (28, 0) to (30, 2)


def test_expanding_square_geometry():
    v = expanding_square_polyline((100.0, 100.0), 0.0, 1, 10.0, 150.0)
    legs = np.hypot(*np.diff(v, axis=0).T)
    np.testing.assert_allclose(legs[:6], [10, 10, 20, 20, 30, 30])
    headings = np.degrees(np.arctan2(*np.diff(v, axis=0).T[::-1]))
    np.testing.assert_allclose(wrap(np.radians(np.diff(headings))), math.pi / 2, atol=1e-12)  # left turns
    assert legs.sum() >= 150.0


def test_parallel_track_geometry():
    v = parallel_track_polyline((0.0, 0.0), math.pi / 2, -1, 20.0, 100.0, 3)  # legs north, stepping east
    np.testing.assert_allclose(v, [[0, 0], [0, 100], [20, 100], [20, 0], [40, 0], [40, 100]], atol=1e-12)


@pytest.mark.parametrize("cls", [ParallelTrack, ExpandingSquare])
def test_pattern_is_the_best_of_its_grid(cls, scenario1):
    p, ev = scenario1
    s = cls(p, population=500, iterations=100, seed=0, evaluator=ev)
    res = s.solve()
    assert res.iterations == 0 and s.iterations == 0 and len(res.history) == 1
    grid = [polyline_genes(v, p.rho_max_m, p.looks) for _, v in s.candidate_paths()]
    assert len(grid) == len(s.candidates) == res.evaluations
    fit = ev.population_fitness(np.array(grid))
    assert res.fitness == pytest.approx(fit.max(), abs=1e-12)
    assert len(set(np.round(fit, 12))) > len(fit) // 4  # the grid really varies the path
    # the UAV flies at its step limit along the pattern (area clamp aside) and reaches the CSP
    step = np.hypot(np.diff(res.path.xs), np.diff(res.path.ys))
    assert np.median(step) == pytest.approx(p.rho_max_m)
    csp = np.array(s.best_params["csp"])
    assert np.min(np.hypot(res.path.xs - csp[0], res.path.ys - csp[1])) <= p.rho_max_m


def test_gsk_junior_share_decays_from_all_dimensions(scenario1):
    p, ev = scenario1
    s = GSK(p, population=20, iterations=10, seed=0, evaluator=ev)
    assert (s.kf, s.kr, s.k) == (0.5, 0.5, 10.0)
    d = 2 * p.looks
    shares = [math.ceil(d * (1 - g / 10) ** s.k) / d for g in range(10)]
    assert shares[0] == 1.0 and shares[-1] < 0.05


# ------------------------------------------------------------ one interface: CLI + API
@pytest.mark.parametrize("name", NEW)
def test_plans_through_make_plan_and_the_cli(name, tmp_path, capsys):
    preset = get_preset("experiment")
    plan = make_plan(preset.problem(), preset.frame, algorithm=name, population=12, iterations=2, seed=4)
    assert plan.result.algorithm == name
    out = tmp_path / "plan.geojson"
    rc = cli.main(["plan", "--scenario", "experiment", "--algorithm", name, "--population", "12",
                   "--iterations", "2", "--seed", "4", "--quiet", "--out", str(out)])
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["plan"]["algorithm"] == name
    assert doc["plan"]["detection_probability_ideal"] == pytest.approx(plan.result.fitness, abs=1e-12)
    assert doc["plan"]["detection_probability"] == pytest.approx(plan.detection_probability, abs=1e-12)
    assert len(doc["plan"]["convergence"]) == (1 if name in PATTERNS else 3)


def test_a_take_off_outside_the_area_is_refused_naming_the_registered_transit_algorithms():
    """The refusal names the registry's algorithms that fly a transit in, not the fleet planner's own
    subclass (imported here first, as in a service that planned a fleet)."""
    import pde_search.fleet  # noqa: F401  (defines a FlyablePDE subclass outside the registry)
    from pde_search.optimizers import ALGORITHMS

    transit = sorted(n for n, c in ALGORITHMS.items() if c.takeoff_outside)
    assert transit == ["flyable_pde"]
    for name, cls in ALGORITHMS.items():
        refusal = cls.takeoff_refusal()
        if cls.takeoff_outside:
            assert refusal is None
        else:
            assert refusal == (f"{name} plans steps that start inside it; a take-off outside the area is planned "
                               "by flyable_pde (the first leg is the transit in)")
