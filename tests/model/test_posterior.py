"""Several sorties: the conditional J of a sortie after earlier looks found nothing, against an
explicitly renormalised posterior on the full grid (the reference oracle), with mixed P_D and times."""
from __future__ import annotations

import numpy as np
import pytest

from pde_search.model.belief import Belief
from pde_search.model.camera import Camera
from pde_search.model.fitness import FastEvaluator
from pde_search.model.looks import Looks
from pde_search.model.posterior import (
    conditional_detection,
    posterior_heat_map,
    sortie_outlook,
    survival_grid,
    undetected_in_area,
)
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve, looks_survival

CAMERAS = (Camera(), Camera(hfov_deg=60, vfov_deg=40, tilt_deg=10, ttp=30.0))


def random_problem(rng) -> Problem:
    w, h = rng.uniform(20, 90, 2)
    return Problem(width_m=w, height_m=h, cell_m=float(rng.choice([0.5, 1.0, 2.0])),
                   start_xy=(rng.uniform(0, w), rng.uniform(0, h)), mu0_xy=(rng.uniform(0, w), rng.uniform(0, h)),
                   sigma_m=rng.uniform(4, 50), target_velocity_xy_mps=tuple(rng.uniform(-0.4, 0.4, 2)),
                   looks=10, altitude_m=8.0, rho_max_m=5.0, t_start_s=float(rng.choice([0.0, 30.0])))


def random_looks(problem: Problem, rng, n: int, t0: float, vehicle: int = 0) -> Looks:
    """Looks at mixed altitudes and cameras (mixed P_D), at increasing times from t0 (s after last seen),
    around where the belief's mean has drifted to (so that they overlap it and each other)."""
    parts = []
    t = t0
    vx, vy = problem.target_velocity_xy_mps
    spread = max(problem.width_m, problem.height_m) / 3
    for _ in range(n):
        t += rng.uniform(0.5, 4.0)
        cam = CAMERAS[int(rng.integers(len(CAMERAS)))]
        x, y = problem.mu0_xy[0] + vx * t, problem.mu0_xy[1] + vy * t
        parts.append(Looks.from_poses([x + rng.normal(0, spread)], [y + rng.normal(0, spread)],
                                      [rng.uniform(-np.pi, np.pi)], [t], camera=cam,
                                      altitude_m=float(rng.choice([4.0, 6.5, 10.0, 15.0])), vehicle=vehicle))
    return Looks.concat(parts)


def grid_posterior(problem: Problem, flown: Looks) -> np.ndarray:
    """The oracle: prior mass x survival under the flown looks, renormalised over the whole grid."""
    belief = Belief(problem)
    unnormalised = belief.grid() * looks_survival(belief, flown)
    return unnormalised / unnormalised.sum()


@pytest.mark.parametrize("seed", range(12))
def test_conditional_j_is_the_renormalised_posterior(seed):
    rng = np.random.default_rng(seed)
    problem = random_problem(rng)
    flown = random_looks(problem, rng, int(rng.integers(3, 25)), problem.t_start_s)
    after = float(np.max(flown.t_s)) + rng.uniform(0, 20)
    sortie = random_looks(problem, rng, int(rng.integers(3, 25)), after, vehicle=1)
    belief = Belief(problem)
    assert len(np.unique(np.concatenate([flown.p_d, sortie.p_d]))) > 1  # mixed P_D
    assert FastEvaluator(problem).looks_fitness(flown) > 1e-3  # the earlier looks saw something
    post = grid_posterior(problem, flown)
    oracle = float(np.sum(post * (1.0 - looks_survival(belief, sortie))))

    out = sortie_outlook(problem, flown, sortie)
    assert out.conditional > 1e-3
    assert out.conditional == pytest.approx(oracle, abs=1e-9)
    assert out.j_before == pytest.approx(looks_curve(belief, flown)[-1], abs=1e-9)
    assert out.j_after == pytest.approx(looks_curve(belief, Looks.concat([flown, sortie]))[-1], abs=1e-9)
    assert out.p_undetected == pytest.approx(1.0 - out.j_after, abs=1e-15)
    # the formula itself, from the fast evaluator's J with A as a fixed prefix
    ev = FastEvaluator(problem, fixed=flown)
    assert conditional_detection(ev.fixed_fitness, ev.looks_fitness(sortie)) == pytest.approx(oracle, abs=1e-9)


def test_the_check_would_catch_planning_from_the_prior():
    """A sortie that re-flies the first one's looks: J on the prior is not what it adds."""
    rng = np.random.default_rng(3)
    problem = Problem(width_m=60, height_m=60, start_xy=(5, 5), mu0_xy=(30, 30), sigma_m=12,
                      target_velocity_xy_mps=(0.0, 0.0), looks=10, altitude_m=4.0, rho_max_m=5)
    flown = Looks.from_poses(rng.uniform(20, 40, 20), rng.uniform(20, 40, 20), rng.uniform(-3, 3, 20),
                             np.arange(1.0, 21.0), camera=Camera(), altitude_m=4.0)
    again = Looks.from_poses(flown.x_m, flown.y_m, flown.psi_rad, flown.t_s + 100, camera=Camera(), altitude_m=4.0)
    belief = Belief(problem)
    oracle = float(np.sum(grid_posterior(problem, flown) * (1.0 - looks_survival(belief, again))))
    naive = FastEvaluator(problem).looks_fitness(again)
    out = sortie_outlook(problem, flown, again)
    assert out.conditional == pytest.approx(oracle, abs=1e-9)
    assert naive - out.conditional > 0.05  # the re-flown cells are worth less the second time


@pytest.mark.parametrize("seed", range(6))
def test_survival_grid_and_heat_map_against_the_full_grid(seed):
    rng = np.random.default_rng(100 + seed)
    problem = random_problem(rng)
    flown = random_looks(problem, rng, 15, problem.t_start_s)
    belief = Belief(problem)
    surv = looks_survival(belief, flown)
    np.testing.assert_allclose(survival_grid(problem, flown), surv, rtol=0, atol=1e-13)

    t = float(np.max(flown.t_s)) + rng.uniform(0, 40)
    cells = 7
    doc = posterior_heat_map(problem, flown, t, max_cells=cells)
    nbx, nby = doc["nx"], doc["ny"]
    assert (nbx, nby) == (min(cells, belief.nx), min(cells, belief.ny))
    # the oracle: every grid cell's posterior at its drifted centre, binned
    post = grid_posterior(problem, flown)
    vx, vy = belief.velocity_xy
    px, py = np.meshgrid(belief.centres_x() + vx * t, belief.centres_y() + vy * t)
    inside = (px >= 0) & (px <= problem.width_m) & (py >= 0) & (py <= problem.height_m)
    bx = np.minimum((px / (problem.width_m / nbx)).astype(int), nbx - 1)
    by = np.minimum((py / (problem.height_m / nby)).astype(int), nby - 1)
    expected = np.zeros((nby, nbx))
    np.add.at(expected, (by[inside], bx[inside]), post[inside])
    np.testing.assert_allclose(np.array(doc["mass"]), expected, rtol=0, atol=1e-12)
    assert doc["mass_in_area"] == pytest.approx(expected.sum(), abs=1e-12)
    left = float(np.sum(belief.grid() * surv))
    assert doc["p_undetected"] == pytest.approx(left, abs=1e-12)
    assert doc["p_undetected_in_area"] == pytest.approx(float(np.sum((belief.grid() * surv)[inside])), abs=1e-12)
    assert undetected_in_area(problem, flown, t) == pytest.approx(doc["p_undetected_in_area"], abs=1e-13)
    # the cells that cooled are the covered ones: the posterior differs from the prior only there
    prior = np.zeros((nby, nbx))
    np.add.at(prior, (by[inside], bx[inside]), belief.grid()[inside])
    np.testing.assert_allclose(np.array(doc["cooled"]), prior - expected, rtol=0, atol=1e-12)


def test_posterior_is_the_prior_off_the_covered_cells():
    problem = Problem(width_m=40, height_m=40, start_xy=(5, 5), mu0_xy=(20, 20), sigma_m=10,
                      target_velocity_xy_mps=(0.0, 0.0), looks=10, altitude_m=6.5, rho_max_m=5)
    flown = Looks.from_poses([20.0], [20.0], [0.0], [1.0], camera=Camera(), altitude_m=6.5)
    belief = Belief(problem)
    covered = survival_grid(problem, flown) < 1
    post = grid_posterior(problem, flown)
    j = FastEvaluator(problem).looks_fitness(flown)
    np.testing.assert_allclose(post[~covered], belief.grid()[~covered] / (1 - j), rtol=1e-12)
    assert np.all(post[covered] < belief.grid()[covered])
    assert conditional_detection(1.0, 1.0) == 0.0 and conditional_detection(0.2, 0.2) == 0.0
