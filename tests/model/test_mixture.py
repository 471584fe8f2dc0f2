"""A target that is a weighted mixture of scenarios (docs/model.md section 9, pde_search/model/mixture.py).

- J of a mixture is the weighted sum of the scenarios' J against the exact reference oracle, to 1e-9, for
  the paper's looks (the polar kernel), flown looks (the flight-plan kernel that flies once for all
  scenarios), the curve, and after fixed looks;
- it agrees with a Monte Carlo that samples the mixture (scenario, then start position, then the drift);
- a one-scenario mixture is today's single target bit for bit (same plan, same seed);
- every optimiser plans against the mixture (its J is the mixture's);
- the report (POD and posterior weight per scenario), the shorthands' expansion, the problem's dict and
  the GeoJSON.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pde_search.errors import InvalidParameter
from pde_search.geojson import plan_geojson, plan_summary
from pde_search.model.belief import Belief
from pde_search.model.camera import Camera
from pde_search.model.fitness import FastEvaluator
from pde_search.model.looks import Looks, path_looks
from pde_search.model.mixture import (
    MixtureEvaluator,
    course_hypotheses,
    diffused_sigma,
    expand_target,
    make_evaluator,
    mixture_coarse_grid,
    reference_time_s,
    scenario_report,
    scenarios_of,
    speed_hypotheses,
)
from pde_search.model.path import Path, uniform_genes
from pde_search.model.problem import Problem, Scenario
from pde_search.model.reference import covered_mask
from pde_search.model.reference import looks_curve as reference_looks_curve
from pde_search.optimizers import ALGORITHMS
from pde_search.optimizers.legs import LegEncoding
from pde_search.planner import make_plan
from pde_search.presets import PRESETS

FRAME = PRESETS["experiment"].frame


def base_problem(**kw) -> Problem:
    d = dict(width_m=90, height_m=70, start_xy=(8, 6), mu0_xy=(45, 35), sigma_m=12, target_velocity_xy_mps=(0.0, 0.0),
             looks=25, altitude_m=10, rho_max_m=5, cell_m=1.0, t_start_s=20)
    d.update(kw)
    return Problem(**d)


def mixture(base: Problem, speed=1.0, course=None, stationary=0.2, **kw) -> Problem:
    return base.with_scenarios(scenarios_of(expand_target(speed, course, base.sigma_m, stationary_fraction=stationary,
                                                          **kw), 0.0, 0.0))


def reference_j(problem: Problem, looks: Looks) -> float:
    """sum_k w_k J_k by the reference oracle (the whole grid, per scenario)."""
    return sum(w * (reference_looks_curve(Belief(p), looks)[-1] if len(looks) else 0.0)
               for w, p in problem.scenario_problems())


# ------------------------------------------------------------------ J = sum_k w_k J_k, against the oracle
@st.composite
def mixtures(draw):
    cell = draw(st.sampled_from([0.5, 1.0, 2.0]))
    w, h = draw(st.floats(20, 80)), draw(st.floats(20, 80))
    cam = Camera(hfov_deg=draw(st.floats(30, 100)), vfov_deg=draw(st.floats(30, 70)), tilt_deg=draw(st.floats(0, 40)))
    k = draw(st.integers(2, 5))
    raw = [draw(st.floats(0.05, 1.0)) for _ in range(k)]
    scenarios = tuple(Scenario(r / math.fsum(raw), draw(st.floats(2, 50)),
                               (draw(st.floats(-3, 3)), draw(st.floats(-3, 3)))) for r in raw)
    base = Problem(width_m=w, height_m=h, cell_m=cell, start_xy=(draw(st.floats(0, w)), draw(st.floats(0, h))),
                   mu0_xy=(draw(st.floats(0, w)), draw(st.floats(0, h))), sigma_m=10.0,
                   target_velocity_xy_mps=(0.0, 0.0), dt_s=draw(st.sampled_from([0.5, 1.0, 2.0])),
                   looks=draw(st.integers(1, 12)), altitude_m=draw(st.floats(3, 15)), rho_max_m=draw(st.floats(1, 8)),
                   camera=cam, t_start_s=draw(st.sampled_from([0.0, 7.5, 60.0])))
    return base.with_scenarios(scenarios)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=mixtures(), seed=st.integers(0, 2**32 - 1))
def test_mixture_j_is_the_weighted_reference(problem, seed):
    rng = np.random.default_rng(seed)
    ev = make_evaluator(problem)
    assert isinstance(ev, MixtureEvaluator) and len(ev) == len(problem.scenarios)
    genes = uniform_genes(problem, rng, 6)
    pop = ev.population_fitness(genes)  # the polar kernel, once per scenario, weighted
    for g, j in zip(genes, pop):
        path = Path.from_genes(problem, g)
        looks = path_looks(problem, path.xs, path.ys, path.psis)
        ref = reference_j(problem, looks)
        assert j == pytest.approx(ref, abs=1e-9)
        assert ev.looks_fitness(looks) == pytest.approx(ref, abs=1e-9)
        assert ev.path_fitness(path.xs, path.ys, path.psis) == pytest.approx(ref, abs=1e-9)
        curve = ev.curve(path.xs, path.ys, path.psis)
        ref_curve = sum(w * reference_looks_curve(Belief(p), looks) for w, p in problem.scenario_problems())
        np.testing.assert_allclose(curve, ref_curve, atol=1e-9, rtol=0)
        rows = scenario_report(ev, looks)  # J = sum w_k pod_k, the posterior weights sum to 1
        assert sum(r["weight"] * r["pod"] for r in rows) == pytest.approx(ref, abs=1e-9)
        assert sum(r["posterior_weight"] for r in rows) == pytest.approx(1.0, abs=1e-9)


def test_flown_looks_of_a_mixture_are_the_weighted_reference():
    """The flight-plan kernel flies each route once and scores its looks on every scenario."""
    problem = mixture(base_problem(), speed=1.2, stationary=0.25)
    ev = make_evaluator(problem)
    enc = LegEncoding(problem, evaluator=ev)
    genes = enc.random(np.random.default_rng(5), 10)
    j = enc.population_fitness(genes)
    assert ev.evaluations == 10
    for g, jg in zip(genes, j):
        looks = enc.decode(g).looks
        assert jg == pytest.approx(reference_j(problem, looks), abs=1e-9)
        parts = [FastEvaluator(p) for _, p in problem.scenario_problems()]
        assert jg == pytest.approx(sum(w * e.looks_fitness(looks) for w, e in zip(ev.weights, parts)), abs=1e-12)


def test_a_mixture_after_fixed_looks():
    """J(A + B) of a mixture with looks A already flown: the weighted reference of A + B, per scenario;
    the report's weights before and after follow Bayes."""
    problem = mixture(base_problem(), speed=0.8, stationary=0.3)
    rng = np.random.default_rng(11)
    a = path_looks(problem, *(lambda p: (p.xs, p.ys, p.psis))(Path.from_genes(problem, uniform_genes(problem, rng))))
    ev = make_evaluator(problem, fixed=a)
    genes = uniform_genes(problem, rng, 4)
    pop = ev.population_fitness(genes)
    flown = LegEncoding(problem, evaluator=ev)
    leg_genes = flown.random(rng, 4)
    leg_j = flown.population_fitness(leg_genes)
    assert ev.fixed_fitness == pytest.approx(reference_j(problem, a), abs=1e-9)
    for g, j in zip(genes, pop):
        path = Path.from_genes(problem, g)
        b = path_looks(problem, path.xs, path.ys, path.psis)
        assert j == pytest.approx(reference_j(problem, Looks.concat([a, b])), abs=1e-9)
    for g, j in zip(leg_genes, leg_j):
        b = flown.decode(g).looks
        assert j == pytest.approx(reference_j(problem, Looks.concat([a, b])), abs=1e-9)
    rows = scenario_report(ev, b)
    j_a = [FastEvaluator(p).looks_fitness(a) for _, p in problem.scenario_problems()]
    left = 1 - ev.fixed_fitness
    for r, sc, ja in zip(rows, problem.scenarios, j_a):
        assert r["weight_before"] == pytest.approx(sc.weight * (1 - ja) / left, abs=1e-12)
    assert sum(r["weight_before"] for r in rows) == pytest.approx(1.0, abs=1e-12)
    assert sum(r["posterior_weight"] for r in rows) == pytest.approx(1.0, abs=1e-12)


# ------------------------------------------------------------------ Monte Carlo over the mixture
def _monte_carlo_j(problem: Problem, looks: Looks, n: int, rng) -> tuple[float, float]:
    """J by sampling the mixture: a scenario by its weight, a start position from its truncated Gaussian
    (the truncation to the rectangle is separable: per-axis rejection), the drift to each look's time, and the
    looks' footprints (closed polygons) with their P_D. Returns (J, standard error)."""
    pairs = problem.scenario_problems()
    k = rng.choice(len(pairs), size=n, p=[w for w, _ in pairs])
    sx, sy, vx, vy = (np.empty(n) for _ in range(4))
    for i, (_, p) in enumerate(pairs):
        sel = np.flatnonzero(k == i)
        for out, mu, extent in ((sx, p.mu0_xy[0], p.width_m), (sy, p.mu0_xy[1], p.height_m)):
            vals = np.empty(0)
            while vals.size < sel.size:
                draw = rng.normal(mu, p.sigma_m, size=2 * sel.size + 16)
                vals = np.concatenate([vals, draw[(draw >= 0) & (draw <= extent)]])
            out[sel] = vals[:sel.size]
        vx[sel], vy[sel] = p.target_velocity_xy_mps
    survival = np.ones(n)
    for i in range(len(looks)):
        t = looks.t_s[i]
        covered = covered_mask(looks.polygon(i), sx + vx * t, sy + vy * t)
        survival = np.where(covered, survival * (1.0 - looks.p_d[i]), survival)
    detected = 1.0 - survival
    return float(detected.mean()), float(detected.std() / math.sqrt(n))


def test_mixture_j_agrees_with_a_monte_carlo_of_the_mixture():
    base = base_problem(width_m=80, height_m=80, mu0_xy=(40, 40), start_xy=(40, 10), sigma_m=10, looks=40,
                        cell_m=0.25, t_start_s=10)
    problem = mixture(base, speed=1.0, stationary=0.2)  # 8 courses at 1 m/s and a fifth staying put
    ev = make_evaluator(problem)
    enc = LegEncoding(problem, evaluator=ev)
    genes = enc.random(np.random.default_rng(2), 40)
    best = genes[int(np.argmax(enc.population_fitness(genes)))]
    looks = enc.decode(best).looks
    j = ev.looks_fitness(looks)
    j_mc, se = _monte_carlo_j(problem, looks, 400_000, np.random.default_rng(7))
    assert j > 0.05
    assert abs(j - j_mc) < 4 * se + 2e-3, (j, j_mc, se)
    # and the Monte Carlo tells the mixture from its best-guess single scenario
    single = problem.scenario_problems()[0][1]
    assert abs(FastEvaluator(single).looks_fitness(looks) - j_mc) > 4 * se + 2e-3


# ------------------------------------------------------------------ one scenario: today, bit for bit
@pytest.mark.parametrize("algorithm", ["flyable_pde", "pde"])
def test_one_scenario_is_todays_single_target_bit_for_bit(algorithm):
    today = base_problem(target_velocity_xy_mps=(0.6, -0.9))
    one = today.with_scenarios([Scenario(1.0, today.sigma_m, today.target_velocity_xy_mps)])
    assert one.scenarios and one.scenario_problems()[0][1] == today
    assert isinstance(make_evaluator(one), FastEvaluator)
    a = make_plan(today, FRAME, algorithm=algorithm, population=16, iterations=3, seed=42)
    b = make_plan(one, FRAME, algorithm=algorithm, population=16, iterations=3, seed=42)
    assert np.array_equal(a.result.genes, b.result.genes)
    assert a.result.fitness == b.result.fitness and a.result.history == b.result.history
    assert np.array_equal(a.flown_curve, b.flown_curve) and np.array_equal(a.result.curve, b.result.curve)
    assert a.scenarios is None and b.scenarios is None
    doc_a, doc_b = plan_geojson(a), plan_geojson(b)
    assert doc_b["plan"]["belief"] == doc_a["plan"]["belief"] and "scenarios" not in doc_b["plan"]
    assert [f["properties"]["kind"] for f in doc_a["features"]] == [f["properties"]["kind"] for f in doc_b["features"]]


@pytest.mark.parametrize("algorithm", sorted(ALGORITHMS))
def test_every_optimiser_plans_against_the_mixture(algorithm):
    problem = mixture(base_problem(), speed=1.0, stationary=0.2)
    plan = make_plan(problem, FRAME, algorithm=algorithm, population=8, iterations=1, seed=3)
    ev = make_evaluator(problem)
    assert plan.result.fitness == pytest.approx(ev.looks_fitness(plan.result.looks), abs=1e-12)
    assert plan.detection_probability == pytest.approx(ev.looks_fitness(plan.flight.looks), abs=1e-12)
    rows = plan.scenarios
    assert len(rows) == 9 and sum(r["weight"] * r["pod"] for r in rows) == pytest.approx(plan.detection_probability)


def test_coarse_to_fine_with_a_mixture():
    problem = mixture(base_problem(), speed=1.0, stationary=0.0)
    plan = make_plan(problem, FRAME, algorithm="flyable_pde", population=8, iterations=3, seed=1, coarse_cell_m=2.0,
                     fine_iterations=1)
    assert plan.result.fitness == pytest.approx(make_evaluator(problem).looks_fitness(plan.result.looks), abs=1e-12)


def test_single_target_evaluators_refuse_a_mixture():
    problem = mixture(base_problem())
    with pytest.raises(ValueError, match="make_evaluator"):
        FastEvaluator(problem)
    with pytest.raises(ValueError, match="scenario_problems"):
        Belief(problem)


# ------------------------------------------------------------------ the problem and its checks
def test_problem_dict_round_trip():
    problem = mixture(base_problem(), speed=[0.5, 1.5], course=90, course_spread_deg=90, stationary=0.1)
    d = problem.to_dict()
    assert len(d["scenarios"]) == 10 and Problem.from_dict(json.loads(json.dumps(d))) == problem
    assert "scenarios" not in base_problem().to_dict()  # a single target's dict is as it was
    assert problem.target_velocity_xy_mps == pytest.approx(
        tuple(sum(s.weight * s.velocity_xy_mps[i] for s in problem.scenarios) for i in (0, 1)))


@pytest.mark.parametrize("scenarios,field", [
    ((Scenario(0.5, 10, (0, 0)), Scenario(0.4, 10, (1, 0))), "scenarios"),  # weights sum to 0.9
    ((Scenario(-0.5, 10, (0, 0)), Scenario(1.5, 10, (1, 0))), "scenarios[0].weight"),
    ((Scenario(0.5, 0, (0, 0)), Scenario(0.5, 10, (1, 0))), "scenarios[0].sigma_m"),
    ((Scenario(0.5, 10, (0, 0)), Scenario(0.5, 1e9, (1, 0))), "scenarios[1].sigma_m"),
    ((Scenario(0.5, 10, (0, 0)), Scenario(0.5, 10, (1e6, 0))), "scenarios[1].velocity_xy_mps"),
    ((Scenario(0.5, 10, (0, math.nan)), Scenario(0.5, 10, (1, 0))), "scenarios[0].velocity_xy_mps[1]"),
])
def test_bad_scenarios_name_the_field(scenarios, field):
    with pytest.raises(InvalidParameter) as exc:
        base_problem().with_(scenarios=scenarios)
    assert exc.value.field == field


# ------------------------------------------------------------------ the shorthands
def test_unknown_course_is_eight_courses_round_the_compass():
    hyps = expand_target(1.0, None, 30.0)
    assert [h.course_deg for h in hyps] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert all(h.weight == 0.125 and h.speed_mps == 1.0 and h.sigma_m == 30.0 for h in hyps)
    vx, vy = hyps[2].velocity_xy_mps()  # compass 90: east
    assert (vx, vy) == pytest.approx((1.0, 0.0))


def test_fans_speed_ranges_and_a_stationary_share():
    assert course_hypotheses(180, 90, None) == [150, 180, 210]  # centres of three 30-degree sectors
    assert course_hypotheses(180, 60, 2) == [165, 195]
    assert course_hypotheses(10, 360, 4) == [10, 100, 190, 280]
    assert speed_hypotheses([0.5, 1.5], None) == pytest.approx([2 / 3, 1.0, 4 / 3])
    hyps = expand_target([0.5, 1.5], 180, 20.0, course_spread_deg=90, stationary_fraction=0.2)
    assert len(hyps) == 10 and hyps[-1].speed_mps == 0 and hyps[-1].weight == 0.2
    assert math.fsum(h.weight for h in hyps) == pytest.approx(1.0, abs=1e-15)
    assert all(h.weight == pytest.approx(0.8 / 9) for h in hyps[:-1])
    assert expand_target(0.0, None, 20.0) == expand_target(0.0, 0.0, 20.0)  # stationary: one hypothesis


@pytest.mark.parametrize("kwargs,field", [
    (dict(speed_mps=[1.5, 0.5]), "speed_mps"),
    (dict(speed_mps=[1.0, 1.0]), "speed_mps"),
    (dict(speed_mps=1.0, speed_count=3), "speed_count"),
    (dict(speed_mps=1.0, course_deg=None, course_spread_deg=90), "course_spread_deg"),
    (dict(speed_mps=1.0, course_deg=10, course_count=4), "course_count"),
    (dict(speed_mps=0.0, stationary_fraction=0.3), "stationary_fraction"),
    (dict(speed_mps=1.0, stationary_fraction=1.0), "stationary_fraction"),
    (dict(speed_mps=[0.1, 2.0], speed_count=16, course_count=36), "scenarios"),
])
def test_bad_shorthands_name_the_field(kwargs, field):
    kwargs.setdefault("course_deg", None)
    with pytest.raises(InvalidParameter) as exc:
        expand_target(sigma_m=10.0, **{k: v for k, v in kwargs.items()})
    assert exc.value.field == field


def test_diffusion_grows_sigma_as_a_random_walk_to_the_mean_look_time():
    p = base_problem(t_start_s=600.0, looks=30, dt_s=2.0)
    t = reference_time_s(p)
    assert t == 600.0 + 31.0
    assert diffused_sigma(12.0, 0.5, t) == pytest.approx(math.sqrt(144.0 + 2 * 0.5 * t))
    assert diffused_sigma(12.0, 0.0, t) == 12.0
    (s,) = scenarios_of(expand_target(0.0, None, 12.0), 0.5, t)
    assert s.sigma_m == pytest.approx(math.sqrt(144.0 + t))


# ------------------------------------------------------------------ the GeoJSON
def test_the_geojson_of_a_mixture():
    problem = mixture(base_problem(), speed=1.0, stationary=0.2)
    plan = make_plan(problem, FRAME, algorithm="flyable_pde", population=8, iterations=1, seed=9)
    doc = json.loads(json.dumps(plan_geojson(plan), allow_nan=False))
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("scenario_track") == 9 and "belief_region" not in kinds and "target_track" in kinds
    table = doc["plan"]["scenarios"]
    assert [r["index"] for r in table] == list(range(9))
    assert [r["course_deg"] for r in table[:8]] == [0, 45, 90, 135, 180, 225, 270, 315]
    assert table[8]["course_deg"] is None
    j = doc["plan"]["detection_probability"]
    assert sum(r["weight"] * r["pod"] for r in table) == pytest.approx(j, abs=1e-12)
    for r in table:
        assert r["posterior_weight"] == pytest.approx(r["weight"] * (1 - r["pod"]) / (1 - j), abs=1e-12)
    tracks = [f["properties"] for f in doc["features"] if f["properties"]["kind"] == "scenario_track"]
    assert [t["weight"] for t in tracks] == [r["weight"] for r in table]
    belief = doc["plan"]["belief"]
    assert sum(map(sum, belief["mass"])) == pytest.approx(belief["mass_in_area"])
    assert belief == json.loads(json.dumps(mixture_coarse_grid(problem)))
    assert plan_summary(doc)["scenarios"] == table


# ------------------------------------------------------------------ the command line
def test_the_shorthand_flags_are_the_request(tmp_path):
    """pde-search plan --target-speed LO-HI --stationary-fraction ... is the same search as the --request JSON
    with the same shorthands."""
    import subprocess
    import sys

    request = {"last_known": {"lat": 21.05, "lon": 105.77},
               "search_area": {"center": {"lat": 21.05, "lon": 105.77}, "width_m": 120, "height_m": 120},
               "target": {"speed_mps": [0.5, 1.5], "speed_count": 2, "course_count": 4, "stationary_fraction": 0.2,
                          "diffusion_m2ps": 0.5},
               "uav": {"start": {"lat": 21.0497, "lon": 105.7697}, "altitude_m": 10},
               "optimizer": {"population": 8, "iterations": 1, "seed": 4}}
    (tmp_path / "req.json").write_text(json.dumps(request))

    def run(*args):
        r = subprocess.run([sys.executable, "-m", "pde_search.cli", *args, "--quiet"], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr

    run("plan", "--request", str(tmp_path / "req.json"), "--out", str(tmp_path / "a.geojson"))
    run("plan", "--lat", "21.05", "--lon", "105.77", "--start-lat", "21.0497", "--start-lon", "105.7697",
        "--area-m", "120", "--altitude", "10", "--target-speed", "0.5-1.5", "--speed-count", "2", "--course-count", "4",
        "--stationary-fraction", "0.2", "--diffusion", "0.5", "--population", "8", "--iterations", "1", "--seed", "4",
        "--out", str(tmp_path / "b.geojson"))
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.geojson", "b.geojson"))
    assert a["plan"]["problem"] == b["plan"]["problem"] and a["features"] == b["features"]
    assert len(a["plan"]["scenarios"]) == 2 * 4 + 1
