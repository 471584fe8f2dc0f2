"""The flyable planner (issue 9): legs scored on the looks the flight model predicts.

- The flown J ``flyable_pde`` reports (the compiled kernel's, the OptimizeResult's, the
  Plan's) is the FastEvaluator's J of the predicted looks and the reference oracle's, to 1e-9.
- Seeded runs reproduce bit for bit; different seeds differ.
- Every constraint of the encoding holds on returned plans: waypoints in the search area,
  speeds within the vehicle's and the problem's limits, altitude the problem's, whole-second
  hovers within hover_max with yaw rates within the autopilot's, at most N photos, none after
  N dt, the mission ending within the braking allowance past N dt.
- Cutting a route at the time budget does not change the looks taken before it.
- On scenario 1 at a small budget (3 seeds) the default beats random legs, the IAMSAR patterns
  (as the paper flies them and as legs) and the paper's PDE, in flight.
"""

import numpy as np
import pytest

from pde_search.flight.flown import predict_flight
from pde_search.flight.paths import turning_points
from pde_search.flight.trajectory import FlightPlan
from pde_search.flight.vehicle import PX4, ArduCopter
from pde_search.model.belief import Belief
from pde_search.model.fitness import FastEvaluator
from pde_search.model.looks import Looks
from pde_search.model.reference import looks_curve
from pde_search.optimizers.flyable import FlyablePDE
from pde_search.optimizers.legs import GENES_PER_LEG, LegEncoding, braking_time_s, vehicle_max_speed
from pde_search.planner import DEFAULT_ALGORITHM, make_plan
from pde_search.presets import get_preset

VEHICLES = {"ardupilot": ArduCopter(), "px4": PX4()}


def reference_j(problem, looks: Looks, fixed: Looks | None = None) -> float:
    """J by the plain-numpy oracle (fixed looks first, then the flown ones)."""
    allooks = looks if fixed is None else Looks.concat([fixed, looks])
    curve = looks_curve(Belief(problem), allooks)
    return float(curve[-1]) if len(curve) else 0.0


def solve(problem, seed, vehicle=None, population=20, iterations=6, **kw):
    solver = FlyablePDE(problem, population=population, iterations=iterations, seed=seed, vehicle=vehicle, **kw)
    return solver, solver.solve()


def test_flyable_pde_is_the_default():
    assert DEFAULT_ALGORITHM == "flyable_pde"


# ------------------------------------------------------- (a) flown J = evaluator = oracle
@pytest.mark.parametrize("scenario, autopilot", [("experiment", "ardupilot"), ("experiment", "px4"),
                                                 ("1", "ardupilot")])
def test_reported_flown_j_is_the_evaluators_and_the_oracles(scenario, autopilot):
    preset = get_preset(scenario)
    problem = preset.problem(0.25)
    vehicle = VEHICLES[autopilot]
    solver, result = solve(problem, seed=3, vehicle=vehicle)
    looks = predict_flight(problem, result.flight_plan, vehicle).looks
    assert 0 < len(looks) <= problem.looks
    j_fast = FastEvaluator(problem).looks_fitness(looks)
    j_ref = reference_j(problem, looks)
    assert abs(solver.best_fitness - j_fast) <= 1e-9  # the kernel's J of the genes in the search
    assert abs(result.fitness - j_fast) <= 1e-9
    assert abs(j_fast - j_ref) <= 1e-9
    np.testing.assert_allclose(result.looks.x_m, looks.x_m, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.looks.psi_rad, looks.psi_rad, rtol=0, atol=1e-12)
    # the plan the CLI and the API report
    plan = make_plan(problem, preset.frame, population=20, iterations=6, seed=3, vehicle=vehicle)
    assert not plan.idealised
    assert plan.detection_probability == pytest.approx(j_ref, abs=1e-9)
    np.testing.assert_allclose(plan.flown_curve, looks_curve(Belief(problem), looks), rtol=0, atol=1e-9)


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_kernel_j_of_random_legs_is_the_oracles_j_of_their_predicted_looks(autopilot):
    """Random genes (about half the legs hover and turn the camera; many routes are cut at the
    budget, some leave the area and are clamped): the population kernel's J is the oracle's J of
    the looks predict_flight takes on the decoded flight plan."""
    problem = get_preset("experiment").problem(0.25)
    vehicle = VEHICLES[autopilot]
    enc = LegEncoding(problem, vehicle)
    genes = enc.random(np.random.default_rng(11), 24)
    kernel = enc.population_fitness(genes)
    belief = Belief(problem)
    hovers = cuts = 0
    for g, j in zip(genes, kernel):
        plan = enc.flight_plan(g)
        flown = predict_flight(problem, plan, vehicle)
        hovers += any(leg.hold_s > 0 for leg in plan.legs)
        cuts += flown.duration_s > problem.looks * problem.dt_s
        curve = looks_curve(belief, flown.looks)
        assert abs(j - (curve[-1] if len(curve) else 0.0)) <= 1e-9
        np.testing.assert_allclose(enc.decode(g).curve, curve, rtol=0, atol=1e-9)
    assert hovers >= 6 and cuts >= 6  # the sample exercises hovers and the budget cut


def test_fixed_looks_count_in_the_flown_j():
    """With looks already taken, the reported J is J(fixed + flown), the oracle's."""
    preset = get_preset("experiment")
    problem = preset.problem(0.25)
    fixed = Looks.from_poses([40.0, 50.0, 60.0], [60.0, 60.0, 60.0], [0.0, 0.0, 0.0], [5.0, 6.0, 7.0],
                             camera=problem.camera, altitude_m=problem.altitude_m, vehicle=1)
    plan = make_plan(problem, preset.frame, population=20, iterations=4, seed=5, fixed=fixed)
    j_ref = reference_j(problem, plan.flight.looks, fixed)
    assert plan.detection_probability == pytest.approx(j_ref, abs=1e-9)
    assert j_ref > reference_j(problem, plan.flight.looks) + 1e-6  # the fixed looks did count


# ------------------------------------------------------------- (b) reproducibility
def test_seeded_runs_reproduce_bit_for_bit_and_seeds_differ():
    problem = get_preset("experiment").problem(0.25)
    sa, a = solve(problem, seed=42)
    sb, b = solve(problem, seed=42)
    sc, c = solve(problem, seed=43)
    assert np.array_equal(a.genes, b.genes)
    assert a.fitness == b.fitness and a.history == b.history
    for f in ("x_m", "y_m", "psi_rad", "t_s"):
        assert np.array_equal(getattr(a.looks, f), getattr(b.looks, f))
    assert a.flight_plan == b.flight_plan
    assert np.array_equal(sa.genes, sb.genes) and np.array_equal(sa.fitness, sb.fitness)  # whole populations
    assert not np.array_equal(sa.genes, sc.genes)  # another seed searches elsewhere
    _, d = solve(problem, seed=42, population=40, iterations=30)
    _, e = solve(problem, seed=43, population=40, iterations=30)
    assert not np.array_equal(d.genes, e.genes) and d.fitness != e.fitness  # and ends elsewhere


# ----------------------------------------------------------------- (c) constraints
def check_constraints(problem, vehicle, enc: LegEncoding, plan: FlightPlan, looks: Looks, duration_s: float):
    budget = problem.looks * problem.dt_s
    wp = plan.waypoints_xy
    assert np.all(wp >= -1e-9) and np.all(wp[:, 0] <= problem.width_m + 1e-9)
    assert np.all(wp[:, 1] <= problem.height_m + 1e-9)
    assert tuple(wp[0]) == tuple(float(v) for v in problem.start_xy)
    assert plan.altitude_m == problem.altitude_m
    v_cap = min(problem.rho_max_m / problem.dt_s, vehicle_max_speed(vehicle))
    rate_max = (vehicle.ATC_SLEW_YAW / 100.0 if isinstance(vehicle, ArduCopter) else vehicle.MPC_YAWRAUTO_MAX)
    assert 1 <= len(plan.legs) <= 2 * enc.k_legs
    for leg in plan.legs:
        assert enc.v_min - 1e-12 <= leg.speed_mps <= v_cap + 1e-12
        if leg.hold_s > 0:  # a hover turning the camera: whole seconds, a rate the autopilot has
            assert float(leg.hold_s).is_integer() and leg.hold_s <= enc.hover_max_s
            assert leg.yaw is not None and leg.yaw.rate_dps <= rate_max + 1e-9
    # the camera: at most N photos, every dt from t0, none after the budget, at the plan's altitude
    t = looks.t_s - problem.t_start_s
    assert len(looks) <= problem.looks
    np.testing.assert_allclose(t, np.arange(1, len(looks) + 1) * problem.dt_s, rtol=0, atol=1e-9)
    assert np.all(t <= budget + 1e-9)
    assert np.all(looks.altitude_m == problem.altitude_m)
    # the mission ends with the stop after its last photo: within the braking allowance past N dt
    assert duration_s <= budget + 2.0 * braking_time_s(vehicle, enc.v_max) + 1.0
    # and the predicted flight stays over the search area (corners are cut inside it)
    traj = predict_flight(problem, plan, vehicle).trajectory.track(5.0)
    margin = 0.5
    assert np.all((traj.x_m >= -margin) & (traj.x_m <= problem.width_m + margin))
    assert np.all((traj.y_m >= -margin) & (traj.y_m <= problem.height_m + margin))


@pytest.mark.parametrize("scenario, autopilot", [("experiment", "ardupilot"), ("1", "px4"), ("6", "ardupilot")])
def test_every_constraint_holds_on_returned_plans(scenario, autopilot):
    preset = get_preset(scenario)
    problem = preset.problem(0.25)
    vehicle = VEHICLES[autopilot]
    plan = make_plan(problem, preset.frame, population=16, iterations=3, seed=2, vehicle=vehicle)
    enc = LegEncoding(problem, vehicle)
    check_constraints(problem, vehicle, enc, plan.flight.plan, plan.flight.looks, plan.flight.duration_s)
    # random genes, beyond every bound (the decoder clamps them), hold the same constraints
    rng = np.random.default_rng(7)
    span = enc.upper - enc.lower
    genes = rng.uniform(enc.lower - span, enc.upper + span, size=(12, enc.lower.size))
    for g in genes:
        fp = enc.flight_plan(g)
        flown = predict_flight(problem, fp, vehicle)
        check_constraints(problem, vehicle, enc, fp, flown.looks, flown.duration_s)


def test_speeds_respect_a_slow_problem_and_a_slow_vehicle():
    """The leg speed is capped by the problem's rho_max / dt and by the vehicle (PX4 MPC_XY_VEL_MAX)."""
    problem = get_preset("1").problem(0.25).with_(rho_max_m=4.0)
    enc = LegEncoding(problem, ArduCopter())
    assert enc.v_max == 4.0
    enc = LegEncoding(get_preset("1").problem(0.25), PX4(MPC_XY_VEL_MAX=6.0, MPC_XY_CRUISE=5.0))
    assert enc.v_max == 6.0
    g = enc.random(np.random.default_rng(1), 1)[0]
    g[2::GENES_PER_LEG] = 50.0  # asks for far more
    assert all(leg.speed_mps == 6.0 for leg in enc.flight_plan(g).legs)


def test_cutting_at_the_budget_keeps_the_looks_taken_before_it():
    """A route longer than the budget is cut and flown again; the vehicle must still be flying the
    route, not braking for the cut, at its last photos: the looks equal those of the uncut route
    (the paper's expanding square through its turning points, flown as legs)."""
    preset = get_preset("1")
    problem = preset.problem(0.1)
    enc = LegEncoding(problem, ArduCopter())
    pattern = make_plan(problem, preset.frame, algorithm="expanding_square", seed=0)
    xs, ys = pattern.result.path.xs, pattern.result.path.ys
    idx = turning_points(xs, ys)
    pts = np.c_[np.r_[xs[0], xs[idx]], np.r_[ys[0], ys[idx]]]
    genes = enc.genes_of_polyline(pts)
    uncut = predict_flight(problem, FlightPlan.through(pts[:enc.k_legs + 1], problem.altitude_m, enc.v_max))
    assert uncut.duration_s > problem.looks * problem.dt_s + 20  # far longer than the budget
    cut = enc.decode(genes)
    assert len(cut.looks) == len(uncut.looks) == problem.looks
    np.testing.assert_allclose(cut.looks.x_m, uncut.looks.x_m, rtol=0, atol=1e-4)
    np.testing.assert_allclose(cut.looks.y_m, uncut.looks.y_m, rtol=0, atol=1e-4)
    j_uncut = FastEvaluator(problem).looks_fitness(uncut.looks)
    assert enc.population_fitness(genes[None])[0] == pytest.approx(j_uncut, abs=1e-12)
    assert abs(j_uncut - pattern.detection_probability) <= 1e-9  # = the pattern plan's flown J


# ----------------------------------------------------- (d) better than the baselines
@pytest.fixture(scope="module")
def scenario1_runs():
    """Scenario 1, population 60, 20 iterations, seeds 1-3: the default and its baselines, in flight."""
    preset = get_preset("1")
    out = {}
    for sigma in (0.1, 0.5):
        problem = preset.problem(sigma)
        patterns = {a: make_plan(problem, preset.frame, algorithm=a, seed=0).detection_probability
                    for a in ("parallel_track", "expanding_square")}
        rows = []
        for seed in (1, 2, 3):
            solver, res = solve(problem, seed, population=60, iterations=20)
            enc = solver.encoding
            seeds = solver.seed_genes()
            pattern_legs = float(enc.population_fitness(seeds).max())
            rnd = float(enc.population_fitness(enc.random(np.random.default_rng(100 + seed), res.evaluations)).max())
            pde = make_plan(problem, preset.frame, algorithm="pde", population=60, iterations=20, seed=seed)
            rows.append(dict(default=res.fitness, random=rnd, pattern_legs=pattern_legs,
                             pde=pde.detection_probability, evaluations=res.evaluations))
        out[sigma] = (patterns, rows)
    return out


@pytest.mark.parametrize("sigma", [0.1, 0.5])
def test_default_beats_random_legs_and_the_patterns_on_scenario_1(scenario1_runs, sigma):
    """Measured (this budget): the default's flown J over random legs (best of as many evaluations)
    +6..+9 % at sigma0 10 %, +0.4..+2 % at 50 %; over the best pattern as the paper flies it
    +1.2 % at 10 %, +2.6 % at 50 %; over the patterns laid out as legs +0.0..+0.4 %. The belief
    is broad and the sortie short (30 s from 270 m away): a straight run at full speed to the
    drifted datum is close to the best any method finds here."""
    patterns, rows = scenario1_runs[sigma]
    best_pattern = max(patterns.values())
    for r in rows:
        assert r["default"] > r["random"]
        assert r["default"] >= r["pattern_legs"]  # greedy selection keeps the best seed
        assert r["default"] >= best_pattern
    mean = {k: float(np.mean([r[k] for r in rows])) for k in ("default", "random")}
    if sigma == 0.1:
        assert mean["default"] >= 1.04 * mean["random"]
        assert min(r["default"] for r in rows) >= 1.006 * best_pattern
    else:
        assert min(r["default"] for r in rows) >= 1.015 * best_pattern
        assert mean["default"] >= 1.004 * mean["random"]


def test_default_delivers_more_in_flight_than_the_papers_pde_on_scenario_1(scenario1_runs):
    """Measured: 1.57x the flown J of `pde` at sigma0 50 % (the issue's target: 1.5x)."""
    _, rows = scenario1_runs[0.5]
    assert float(np.mean([r["default"] for r in rows])) >= 1.45 * float(np.mean([r["pde"] for r in rows]))
