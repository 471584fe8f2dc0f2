"""The run-sweep J and the per-cell curve over general looks, against the reference oracle (SPEC section 4).

Looks with their own camera, altitude (hence footprint and P_D), time and vehicle, some with
P_D = 1, some reaching outside the area, optionally after a fixed set of looks A. The
injected-bug checks at the end show that the same comparison, run on the same strategy,
catches the bugs a fast evaluator is likely to have.
"""
import math

import numba as nb
import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, find, given, settings
from hypothesis import strategies as st
from hypothesis.errors import NoSuchExample

from pde_search.model.belief import Belief
from pde_search.model.camera import Camera
from pde_search.model.fitness import FastEvaluator
from pde_search.model.looks import Looks, path_looks
from pde_search.model.path import Path, uniform_genes
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve, looks_survival
from pde_search.model.runs import look_runs
from pde_search.model.sweep import looks_j, new_workspace, no_fixed, prefix_sums, run_capacity

CAMERAS = (Camera(), Camera(hfov_deg=60, vfov_deg=40, tilt_deg=10), Camera(hfov_deg=95, vfov_deg=70, tilt_deg=20))
TOL = 1e-9


@st.composite
def scenes(draw, one_sensor=False):
    """(problem, looks): a small area and 1-14 looks of several cameras, altitudes and vehicles.

    Looks come as a sortie would (each a few metres and seconds from the previous one, or
    anywhere, nadirs up to 15 m outside the area), at times up to ~100 s after last seen,
    given in any order; some with P_D = 1. one_sensor: one camera at one altitude (a single
    P_D, the paper's case).
    """
    cell = draw(st.sampled_from([0.25, 0.5, 1.0, 2.0]))
    w = draw(st.floats(12, 60 if cell < 0.5 else 90))
    h = draw(st.floats(12, 60 if cell < 0.5 else 90))
    problem = Problem(
        width_m=w, height_m=h, cell_m=cell, start_xy=(0.0, 0.0),
        mu0_xy=(draw(st.floats(0, w)), draw(st.floats(0, h))), sigma_m=draw(st.floats(2, 60)),
        target_velocity_xy_mps=(draw(st.floats(-3, 3)), draw(st.floats(-3, 3))),
        looks=1, altitude_m=10, rho_max_m=5, t_start_s=draw(st.sampled_from([0.0, 30.0])),
    )
    n = draw(st.integers(1, 14))
    altitudes = st.sampled_from([3.0, 5.0, 8.0, 12.0])
    sensor = (draw(st.sampled_from(CAMERAS)), draw(altitudes))
    x, y, t = draw(st.floats(0, w)), draw(st.floats(0, h)), draw(st.floats(0, 10))
    parts = []
    for _ in range(n):
        if draw(st.integers(0, 3)) > 0:  # the next look of a sortie (3 in 4)
            x, y, t = x + draw(st.floats(-5, 5)), y + draw(st.floats(-5, 5)), t + draw(st.floats(0, 3))
        else:  # anywhere, any time
            x, y, t = draw(st.floats(-15, w + 15)), draw(st.floats(-15, h + 15)), draw(st.floats(0, 90))
        cam, alt = sensor if one_sensor else (draw(st.sampled_from(CAMERAS)), draw(altitudes))
        parts.append(Looks.from_poses([x], [y], [draw(st.floats(-math.pi, math.pi))], [t], camera=cam,
                                      altitude_m=alt, vehicle=draw(st.integers(0, 2))))
    looks = Looks.concat(parts)
    order = draw(st.permutations(range(n)))
    looks = looks.take(np.array(order))
    certain = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n))) & (not one_sensor)
    if certain.any():
        looks = Looks(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.altitude_m, looks.geom,
                      np.where(certain, 1.0, looks.p_d), looks.vehicle)
    return problem, looks


def reference_j(belief, looks) -> float:
    return float(looks_curve(belief, looks)[-1]) if len(looks) else 0.0


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes(), split=st.floats(0, 1))
def test_sweep_and_curve_equal_reference(scene, split):
    problem, looks = scene
    belief = Belief(problem)
    # without a fixed set: J by the sweep, the curve per cell
    ev = FastEvaluator(problem)
    j_ref = reference_j(belief, looks)
    assert ev.looks_fitness(looks) == pytest.approx(j_ref, abs=TOL)
    curve = ev.looks_curve(looks)
    np.testing.assert_allclose(curve, looks_curve(belief, looks), rtol=0, atol=TOL)
    assert np.all(np.diff(curve) >= -1e-15) and 0 <= curve[0] and curve[-1] <= 1 + 1e-12
    # with a fixed set A (the first looks as given) and candidates B (the rest)
    m = int(split * len(looks))
    a, b = looks.take(np.arange(m)), looks.take(np.arange(m, len(looks)))
    ev_a = FastEvaluator(problem, fixed=a)
    assert ev_a.fixed_fitness == pytest.approx(reference_j(belief, a), abs=TOL)
    assert ev_a.looks_fitness(b) == pytest.approx(j_ref, abs=TOL)
    if len(b):
        b_by_time = b.by_time()
        expected = [reference_j(belief, Looks.concat([a, b_by_time.take(np.arange(k + 1))])) for k in range(len(b))]
        np.testing.assert_allclose(ev_a.looks_curve(b), expected, rtol=0, atol=TOL)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=scenes(), seed=st.integers(0, 2**32 - 1), looks=st.integers(1, 12),
       max_turn=st.one_of(st.none(), st.floats(5, 180)))
def test_population_after_a_fixed_set_equals_reference(scene, seed, looks, max_turn):
    """The paper's paths (parallel, from genes) after earlier looks: J(A + path) for every row."""
    problem, a = scene
    problem = problem.with_(looks=looks, max_turn_deg=max_turn, start_xy=(problem.width_m / 3, problem.height_m / 2))
    genes = uniform_genes(problem, np.random.default_rng(seed), 5)
    ev = FastEvaluator(problem, fixed=a)
    j = ev.population_fitness(genes)
    belief = Belief(problem)
    for g, jj in zip(genes, j):
        p = Path.from_genes(problem, g)
        expected = reference_j(belief, Looks.concat([a, path_looks(problem, p.xs, p.ys, p.psis)]))
        assert jj == pytest.approx(expected, abs=TOL)
        assert jj == ev.path_fitness(p.xs, p.ys, p.psis)  # the same kernel: bit-identical


def test_cell_centres_on_footprint_edges_decide_like_the_reference():
    """Footprints whose edges pass through cell centres (to the last bit or within an ulp), at the
    headings field patterns fly: the covering of those cells is a tie the exact rule settles."""
    problem = Problem(width_m=40, height_m=40, cell_m=1.0, start_xy=(0.0, 0.0), mu0_xy=(20.0, 20.0), sigma_m=8.0,
                      target_velocity_xy_mps=(0.0, 0.0), looks=1, altitude_m=10, rho_max_m=5)
    belief = Belief(problem)
    cam = Camera(hfov_deg=90, vfov_deg=60, tilt_deg=30)  # near edge under the nadir: d1 = 0
    ev = FastEvaluator(problem)
    sensitive = 0
    for psi in (0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4):
        for x in (20.5, 21.0, 20.5 + 1e-15):
            looks = Looks.from_poses([x, x + 3.0], [20.5, 17.5], [psi, psi], [1.0, 2.0], camera=cam, altitude_m=8.0)
            j_ref = reference_j(belief, looks)
            assert ev.looks_fitness(looks) == pytest.approx(j_ref, abs=1e-15)
            np.testing.assert_allclose(ev.looks_curve(looks), looks_curve(belief, looks), rtol=0, atol=1e-15)
            moved = Looks.from_poses([x + 1e-9, x + 3.0 + 1e-9], [20.5, 17.5], [psi, psi], [1.0, 2.0], camera=cam,
                                     altitude_m=8.0)
            sensitive += reference_j(belief, moved) != j_ref
    assert sensitive > 0  # some of these are true ties: a nanometre changes which cells are covered


def test_a_fixed_set_is_paid_once():
    """J(A + B) by the evaluator holding A equals the evaluator given A + B as candidates."""
    problem = Problem(width_m=300, height_m=300, cell_m=1.0, start_xy=(0.0, 0.0), mu0_xy=(150.0, 150.0),
                      sigma_m=60.0, target_velocity_xy_mps=(0.5, -0.3), looks=1, altitude_m=10, rho_max_m=5)
    rng = np.random.default_rng(2)

    def sortie(n, t0, cam, alt, vehicle):
        x = np.cumsum(rng.uniform(-8, 8, n)) + 150
        y = np.cumsum(rng.uniform(-8, 8, n)) + 150
        return Looks.from_poses(x, y, rng.uniform(-3, 3, n), t0 + np.arange(n), camera=cam, altitude_m=alt,
                                vehicle=vehicle)

    a = Looks.concat([sortie(300, 0.0, CAMERAS[0], 10.0, 0), sortie(300, 0.0, CAMERAS[1], 6.0, 1)])
    b = sortie(100, 300.0, CAMERAS[0], 12.0, 0)
    with_a = FastEvaluator(problem, fixed=a)
    assert with_a.looks_fitness(b) == pytest.approx(FastEvaluator(problem).looks_fitness(Looks.concat([a, b])),
                                                    abs=1e-12)
    survival_a = looks_survival(Belief(problem), a)
    assert with_a.fixed_fitness == pytest.approx(float(np.sum(Belief(problem).grid() * (1 - survival_a))), abs=1e-12)


def test_kernel_callable_with_plain_arrays_and_a_small_workspace():
    """The documented njit entry point, with a workspace too small for the runs (it allocates)."""
    problem = Problem(width_m=80, height_m=60, cell_m=0.5, start_xy=(0.0, 0.0), mu0_xy=(40.0, 30.0), sigma_m=20.0,
                      target_velocity_xy_mps=(1.0, 0.0), looks=1, altitude_m=10, rho_max_m=5)
    b = Belief(problem)
    looks = Looks.from_poses([30.0, 35.0, 40.0], [30.0, 31.0, 29.0], [0.0, 0.5, 1.0], [1.0, 2.0, 3.0],
                             camera=CAMERAS[2], altitude_m=[8.0, 8.0, 12.0])
    cum = prefix_sums(b.mass_x)
    assert cum[0] == 0.0 and cum[-1] == pytest.approx(1.0, abs=1e-14)
    args = (looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, looks.p_d, b.mass_x, cum, b.mass_y,
            problem.cell_m, *b.velocity_xy, no_fixed())
    big = looks_j(*args, new_workspace(3, b.nx, b.ny, run_capacity(3, float(looks.geom[:, 2].max()), 0.5, b.ny)))
    small = looks_j(*args, new_workspace(3, b.nx, b.ny, 1))
    assert big == small == pytest.approx(reference_j(b, looks), abs=TOL) and big > 0


# ----------------------------------------------------------------- injected bugs
def runs_evaluator(problem, looks, *, overlap_once=False, drift_scale=1.0, end_shift=0):
    """J from the production runs (pde_search.model.runs) with a plain per-cell survival, and
    optionally one deliberate bug: an overlap counted once, the drift scaled, run ends shifted."""
    b = Belief(problem)
    vx, vy = b.velocity_xy
    row0, start, lo, hi, look = look_runs(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, b.cell_m,
                                          b.nx, b.ny, vx * drift_scale, vy * drift_scale)
    j = 0.0
    for r in range(len(start) - 1):
        survival = np.ones(b.nx)
        for i in range(start[r], start[r + 1]):
            q = 1.0 - looks.p_d[look[i]]
            cells = slice(lo[i], min(hi[i] + end_shift, b.nx - 1) + 1)
            survival[cells] = np.minimum(survival[cells], q) if overlap_once else survival[cells] * q
        j += b.mass_y[row0 + r] * float(np.sum(b.mass_x * (1.0 - survival)))
    return j


def disagrees(evaluate):
    def check(scene):
        problem, looks = scene
        return abs(evaluate(problem, looks) - reference_j(Belief(problem), looks)) > TOL
    return check


#: search for a counterexample among as many scenes as the property test draws; deterministic
FIND = settings(max_examples=60, phases=[Phase.generate], database=None, deadline=None, derandomize=True,
                suppress_health_check=list(HealthCheck))


@pytest.mark.parametrize("bug", [
    pytest.param(dict(overlap_once=True), id="overlap counted once"),
    pytest.param(dict(drift_scale=1.001), id="drift off by 0.1 %"),
    pytest.param(dict(end_shift=1), id="run end off by one cell"),
])
def test_the_comparison_catches_injected_bugs(bug):
    counterexample = find(scenes(), disagrees(lambda p, lk: runs_evaluator(p, lk, **bug)), settings=FIND)
    problem, looks = counterexample
    assert len(looks) >= 1


def test_the_unbroken_runs_evaluator_passes_the_same_comparison():
    """Control for the injected-bug checks: without a bug, no counterexample in as many tries."""
    with pytest.raises(NoSuchExample):
        find(scenes(), disagrees(runs_evaluator), settings=settings(FIND, max_examples=30))


def test_the_comparison_catches_an_overlap_counted_once_in_the_sweep_itself():
    """The production kernel with its q^n table poisoned (survival q whatever the overlap count)."""
    def poisoned(problem, looks):
        b = Belief(problem)
        ws = new_workspace(len(looks), b.nx, b.ny, 1)
        qpow, om, state = ws[12], ws[13], ws[14]
        q = 1.0 - looks.p_d[0]
        qpow[0], om[0] = 1.0, 0.0  # q^0 as the kernel's own table has it (np.empty leaves garbage there)
        qpow[1:] = q
        om[1:] = 1.0 - q
        state[:] = (q, len(qpow))
        return looks_j(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, looks.p_d, b.mass_x,
                       prefix_sums(b.mass_x), b.mass_y, b.cell_m, *b.velocity_xy, no_fixed(), ws)

    find(scenes(one_sensor=True), disagrees(poisoned), settings=FIND)
    with pytest.raises(NoSuchExample):  # control: the same kernel, not poisoned
        find(scenes(one_sensor=True), disagrees(lambda p, lk: FastEvaluator(p).looks_fitness(lk)),
             settings=settings(FIND, max_examples=30))


def test_runs_per_look_estimates_the_runs_of_a_look():
    """The budget's cost model (app check_budget): runs per look ~ max(depth, far edge) / cell + 1."""
    from pde_search.model.fitness import runs_per_look
    from pde_search.presets import get_preset

    rng = np.random.default_rng(0)
    for cell in (1.0, 0.5, 0.25):
        problem = get_preset("6").problem(cell_m=cell)
        b = Belief(problem)
        n = 200
        looks = Looks.from_poses(rng.uniform(200, 1800, n), rng.uniform(200, 1800, n), rng.uniform(-np.pi, np.pi, n),
                                 np.zeros(n), camera=problem.camera, altitude_m=problem.altitude_m)
        runs = len(look_runs(looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, cell, b.nx, b.ny, 0.0, 0.0)[2])
        assert runs / n <= runs_per_look(problem) <= 1.5 * runs / n


def test_looks_the_drift_took_beyond_reach_are_not_decoded_and_change_nothing():
    """A long sortie after a target walking fast: the later looks can cover no cell whatever the path."""
    from pde_search.model.fitness import reachable_looks

    problem = Problem(width_m=60, height_m=40, cell_m=1.0, start_xy=(30.0, 20.0), mu0_xy=(30.0, 20.0), sigma_m=15.0,
                      target_velocity_xy_mps=(-2.0, 1.0), looks=120, altitude_m=6.5, rho_max_m=4, dt_s=1.0)
    n = reachable_looks(problem)
    assert 0 < n < problem.looks
    genes = uniform_genes(problem, np.random.default_rng(4), 6)
    ev = FastEvaluator(problem)
    j = ev.population_fitness(genes)
    belief = Belief(problem)
    for g, jj in zip(genes, j):
        p = Path.from_genes(problem, g)
        looks = path_looks(problem, p.xs, p.ys, p.psis)
        assert jj == ev.looks_fitness(looks)  # all 120 looks, bit for bit
        assert jj == pytest.approx(reference_j(belief, looks), abs=TOL)
        later = looks.take(np.arange(n, problem.looks))
        assert ev.looks_fitness(later) == 0.0 and jj > 0
    assert reachable_looks(problem.with_(target_velocity_xy_mps=(0.0, 0.0))) == problem.looks


def test_kernels_and_reference_see_the_same_polygon_to_the_bit():
    from pde_search.model.runs import LOOK_F, prepare_looks

    rng = np.random.default_rng(8)
    n = 200
    looks = Looks.concat([Looks.from_poses(rng.uniform(-1e4, 1e4, n), rng.uniform(-1e4, 1e4, n),
                                           rng.uniform(-4, 4, n), np.zeros(n), camera=cam, altitude_m=alt)
                          for cam, alt in zip(CAMERAS, (3.0, 15.0, 120.0))])
    m = len(looks)
    F = np.empty((m, LOOK_F))
    j0, j1, lq, isq = np.empty(m, np.int64), np.empty(m, np.int64), np.empty(m), np.empty(m, np.int64)
    # a grid covering every nadir, no drift: every look is set up in its own row of F
    prepare_looks(looks.x_m + 2e4, looks.y_m + 2e4, looks.psi_rad, looks.t_s, looks.geom, looks.p_d, 1.0,
                  40_000, 40_000, 0.0, 0.0, F, j0, j1, lq, isq, False)
    for i in range(m):
        shifted = looks.take([i])
        shifted = Looks(shifted.x_m + 2e4, shifted.y_m + 2e4, shifted.psi_rad, shifted.t_s, shifted.altitude_m,
                        shifted.geom, shifted.p_d, shifted.vehicle)
        poly = shifted.polygon(0)
        assert poly[:, 0].tobytes() == F[i, 2:6].tobytes() and poly[:, 1].tobytes() == F[i, 6:10].tobytes()


@nb.njit(cache=True, parallel=True)
def _many_j(n_threads, xs, ys, psis, ts, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, run_cap):
    """A planner's own parallel loop: one workspace per thread, looks_j for each set of looks."""
    n_sets, n = xs.shape
    workspaces = [new_workspace(n, mass_x.shape[0], mass_y.shape[0], run_cap) for _ in range(n_threads)]
    out = np.empty(n_sets)
    for s in nb.prange(n_sets):
        ws = workspaces[nb.get_thread_id()]
        out[s] = looks_j(xs[s], ys[s], psis[s], ts[s], geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, ws)
    return out


def test_other_njit_code_calls_the_kernel_inside_its_own_prange():
    """The documented use: a planner's own parallel loop decodes looks and calls looks_j per thread."""
    from pde_search.model.sweep import fixed_set

    problem = Problem(width_m=80, height_m=60, cell_m=0.5, start_xy=(0.0, 0.0), mu0_xy=(40.0, 30.0), sigma_m=20.0,
                      target_velocity_xy_mps=(0.3, -0.2), looks=1, altitude_m=10, rho_max_m=5)
    b = Belief(problem)
    rng = np.random.default_rng(5)
    n_sets, n = 16, 12
    xs, ys = rng.uniform(0, 80, (n_sets, n)), rng.uniform(0, 60, (n_sets, n))
    psis, ts = rng.uniform(-3, 3, (n_sets, n)), np.tile(np.arange(1.0, n + 1), (n_sets, 1))
    a = Looks.from_poses([30.0, 50.0], [20.0, 40.0], [0.0, 2.0], [0.0, 0.5], camera=CAMERAS[1], altitude_m=6.0)
    cum = prefix_sums(b.mass_x)
    fixed = fixed_set(a.x_m, a.y_m, a.psi_rad, a.t_s, a.geom, a.p_d, b.mass_x, cum, b.mass_y, 0.5, *b.velocity_xy)
    cam_looks = Looks.from_poses(xs[0], ys[0], psis[0], ts[0], camera=CAMERAS[0], altitude_m=8.0)
    geom, p_d = cam_looks.geom, cam_looks.p_d
    j = _many_j(nb.get_num_threads(), xs, ys, psis, ts, geom, p_d, b.mass_x, cum, b.mass_y, 0.5, *b.velocity_xy, fixed,
               run_capacity(n, float(geom[0, 2]), 0.5, b.ny))
    ev = FastEvaluator(problem, fixed=a)
    for s in range(n_sets):
        looks = Looks.from_poses(xs[s], ys[s], psis[s], ts[s], camera=CAMERAS[0], altitude_m=8.0)
        assert j[s] == ev.looks_fitness(looks)
        assert j[s] == pytest.approx(reference_j(b, Looks.concat([a, looks])), abs=TOL)
