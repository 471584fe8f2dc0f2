"""Fast evaluator vs the reference oracle on the paper's paths, and analytic checks of the fitness
(SPEC section 4). General looks (several sensors, a fixed set, injected bugs): tests/model/test_sweep.py."""
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pde_search.model.belief import Belief
from pde_search.model.camera import Camera, footprint_polygon
from pde_search.model.fitness import FastEvaluator
from pde_search.model.path import Path
from pde_search.model.path import uniform_genes as random_genes
from pde_search.model.problem import Problem
from pde_search.model.reference import covered_mask, reference_curve, reference_first_detection


@st.composite
def problems(draw):
    cell = draw(st.sampled_from([0.5, 1.0, 2.0, 3.0]))
    w = draw(st.floats(15, 90))
    h = draw(st.floats(15, 90))
    cam = Camera(
        hfov_deg=draw(st.floats(20, 120)),
        vfov_deg=draw(st.floats(20, 100)),
        tilt_deg=draw(st.floats(0, 35)),
        ttp=draw(st.floats(10, 80)),
        v50=draw(st.floats(1, 5)),
        target_area_m2=draw(st.floats(0.05, 2.0)),
    )
    if cam.tilt_deg + cam.vfov_deg / 2 >= 89:
        cam = Camera(hfov_deg=cam.hfov_deg, vfov_deg=60, tilt_deg=20)
    return Problem(
        width_m=w, height_m=h, cell_m=cell,
        start_xy=(draw(st.floats(0, w)), draw(st.floats(0, h))),
        mu0_xy=(draw(st.floats(0, w)), draw(st.floats(0, h))),
        sigma_m=draw(st.floats(2, 60)),
        target_velocity_xy_mps=(draw(st.floats(-3, 3)), draw(st.floats(-3, 3))),
        dt_s=draw(st.sampled_from([0.5, 1.0, 2.0])),
        looks=draw(st.integers(1, 10)),
        altitude_m=draw(st.floats(2, 15)),
        rho_max_m=draw(st.floats(0.5, 10)),
        max_turn_deg=draw(st.one_of(st.none(), st.floats(5, 180))),
        camera=cam,
        t_start_s=draw(st.sampled_from([0.0, 0.0, 7.5, 60.0])),
    )


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=problems(), seed=st.integers(0, 2**32 - 1))
def test_fast_equals_reference(problem, seed):
    rng = np.random.default_rng(seed)
    genes = random_genes(problem, rng)
    path = Path.from_genes(problem, genes)
    ev = FastEvaluator(problem)
    fast = ev.curve(path.xs, path.ys, path.psis)
    ref = reference_curve(problem, path.xs, path.ys, path.psis)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
    # J by the run sweep, as the optimisers get it (one path, and decoded in the parallel kernel)
    j = ev.path_fitness(path.xs, path.ys, path.psis)
    assert j == pytest.approx(ref[-1], abs=1e-9)
    assert ev.population_fitness(genes[None, :])[0] == j
    # a probability curve: within [0, 1], nondecreasing
    assert np.all(fast >= 0) and np.all(fast <= 1 + 1e-12)
    assert np.all(np.diff(fast) >= -1e-15)
    # first-detection terms, each computed on its own, add up to J
    first = reference_first_detection(problem, path.xs, path.ys, path.psis)
    assert np.all(first >= 0)
    assert first.sum() == pytest.approx(fast[-1], abs=1e-12)
    np.testing.assert_allclose(np.diff(np.concatenate([[0.0], fast])), first, atol=1e-12)


def test_population_fitness_matches_single_paths(small_problem):
    rng = np.random.default_rng(5)
    genes = random_genes(small_problem, rng, 64)
    ev = FastEvaluator(small_problem)
    j = ev.population_fitness(genes)
    for g, jj in zip(genes, j):
        p = Path.from_genes(small_problem, g)
        assert jj == ev.path_fitness(p.xs, p.ys, p.psis)  # bit-identical
    assert ev.evaluations == 128


def test_footprint_reaching_outside_still_sees_walked_out_target():
    # target walks east out of a 40 m area; UAV on the east edge looking east sees beyond it
    prob = Problem(width_m=40, height_m=40, start_xy=(40, 20), mu0_xy=(35, 20), sigma_m=3,
                   target_velocity_xy_mps=(3.0, 0.0), looks=5, altitude_m=6.5, rho_max_m=1)
    xs, ys, psis = np.full(6, 40.0), np.full(6, 20.0), np.zeros(6)
    j = FastEvaluator(prob).curve(xs, ys, psis)[-1]
    assert j > 0.3
    assert j == pytest.approx(reference_curve(prob, xs, ys, psis)[-1], abs=1e-12)


def test_one_look_on_near_uniform_belief():
    prob = Problem(width_m=300, height_m=300, start_xy=(150, 150), mu0_xy=(150, 150), sigma_m=1e6,
                   target_velocity_xy_mps=(0, 0), looks=1, altitude_m=10, rho_max_m=10, cell_m=0.5)
    ev = FastEvaluator(prob)
    j = ev.curve(np.array([150.0, 150.0]), np.array([150.0, 150.0]), np.array([0.0, 0.3]))[-1]
    expected = prob.detection_probability * prob.footprint.area_m2 / (300 * 300)
    assert j == pytest.approx(expected, rel=0.01)


@pytest.mark.parametrize("k", [1, 2, 5, 9])
def test_repeated_looks_on_static_target(k):
    prob = Problem(width_m=80, height_m=80, start_xy=(30, 40), mu0_xy=(45, 40), sigma_m=12,
                   target_velocity_xy_mps=(0, 0), looks=k, altitude_m=8, rho_max_m=5)
    xs, ys, psis = np.full(k + 1, 30.0), np.full(k + 1, 40.0), np.full(k + 1, 0.2)
    b = Belief(prob)
    cx, cy = np.meshgrid(b.centres_x(), b.centres_y())
    covered = covered_mask(footprint_polygon(prob.footprint, 30.0, 40.0, 0.2), cx, cy)
    mass = b.grid()[covered].sum()
    j = FastEvaluator(prob).curve(xs, ys, psis)[-1]
    assert j == pytest.approx(mass * (1 - (1 - prob.detection_probability) ** k), rel=1e-12)


#: relative change of J allowed when the cell side is halved from 1 m to 0.5 m (documented in README)
CELL_TOLERANCE = 0.02


def test_halving_cell_size_changes_j_little():
    base = Problem(width_m=200, height_m=200, start_xy=(20, 20), mu0_xy=(120, 110), sigma_m=40,
                   target_velocity_xy_mps=(-1.0, 0.5), looks=25, altitude_m=10, rho_max_m=12)
    rng = np.random.default_rng(11)
    for _ in range(3):
        genes = random_genes(base, rng)
        js = []
        for c in (1.0, 0.5):
            prob = base.with_(cell_m=c)
            p = Path.from_genes(prob, genes)
            js.append(FastEvaluator(prob).curve(p.xs, p.ys, p.psis)[-1])
        assert js[0] > 0
        assert abs(js[0] - js[1]) / js[1] < CELL_TOLERANCE


def test_large_map_does_not_allocate_full_map_array():
    """A 20 km x 20 km area at 1 m cells: 4e8 cells (3.2 GB as float64, 0.4 GB as a byte mask) must not be
    allocated; the process (numpy, numba, the kernels) peaks near 160 MB."""
    code = r"""
import numpy as np
from pde_search.model.problem import Problem
from pde_search.model.fitness import FastEvaluator
from pde_search.model.path import Path
from pde_search.model.path import uniform_genes as random_genes
p = Problem(width_m=20000, height_m=20000, start_xy=(10000, 10000), mu0_xy=(10300, 9800), sigma_m=2000,
            target_velocity_xy_mps=(1, 1), looks=200, altitude_m=15, rho_max_m=15)
ev = FastEvaluator(p)
rng = np.random.default_rng(0)
g = rng.uniform(np.tile([0, -np.pi], 200), np.tile([15, np.pi], 200), size=(16, 400))
j = ev.population_fitness(g)
assert (j > 0).all()
# this process's own peak (ru_maxrss of a forked child starts at its parent's peak)
print([int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:")][0])
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    max_rss_kb = int(out.stdout.strip().splitlines()[-1])
    assert max_rss_kb < 350_000, f"peak RSS {max_rss_kb} kB"
