"""The PDE optimiser (SPEC section 6)."""
import numba
import numpy as np
import pytest

from pde_search.model.path import uniform_genes
from pde_search.optimizers import ALGORITHMS, Cancelled, PolarDE, get_optimizer
from pde_search.optimizers.pde import distinct_partners
from pde_search.presets import get_preset


@pytest.fixture(scope="module")
def experiment():
    return get_preset("experiment").problem()


def test_paper_defaults(experiment):
    s = PolarDE(experiment, seed=0)
    assert s.population_size == 500 and s.iterations == 100
    assert s.f_range == (0.1, 0.4) and s.crossover == 0.9
    assert get_optimizer("pde") is PolarDE and "pde" in ALGORITHMS
    with pytest.raises(ValueError, match="unknown algorithm"):
        get_optimizer("simplex")


def test_partners_are_distinct_and_not_self():
    idx = distinct_partners(np.random.default_rng(0), 7)
    for i, row in enumerate(idx):
        assert len(set(row)) == 3 and i not in row


def test_same_seed_same_path_bit_for_bit(experiment):
    a = PolarDE(experiment, population=40, iterations=8, seed=123).solve()
    b = PolarDE(experiment, population=40, iterations=8, seed=123).solve()
    c = PolarDE(experiment, population=40, iterations=8, seed=124).solve()
    assert a.genes.tobytes() == b.genes.tobytes() and a.fitness == b.fitness
    assert a.genes.tobytes() != c.genes.tobytes()


def test_result_does_not_depend_on_thread_count(experiment):
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = PolarDE(experiment, population=30, iterations=5, seed=9).solve()
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = PolarDE(experiment, population=30, iterations=5, seed=9).solve()
    finally:
        numba.set_num_threads(before)
    assert one.genes.tobytes() == many.genes.tobytes()


def test_progress_after_every_iteration_and_monotone(experiment):
    seen = []
    res = PolarDE(experiment, population=30, iterations=6, seed=1, callback=seen.append).solve()
    assert [p.iteration for p in seen] == list(range(7))
    best = [p.best_fitness for p in seen]
    assert best == sorted(best) and best[-1] == res.fitness
    assert [p.evaluations for p in seen] == [30 * (i + 1) for i in range(7)]
    assert res.evaluations == 30 * 7
    assert res.history == best


def test_cancel_stops_within_one_iteration(experiment):
    seen = []
    solver = PolarDE(experiment, population=30, iterations=50, seed=1, callback=seen.append,
                     cancel=lambda: len(seen) >= 3)
    with pytest.raises(Cancelled):
        solver.solve()
    assert len(seen) == 3 and solver.iteration == 2


def test_optimisation_beats_the_initial_population(experiment):
    res = PolarDE(experiment, population=60, iterations=30, seed=4).solve()
    rng = np.random.default_rng(4)
    solver = PolarDE(experiment, population=60, iterations=0, seed=4)
    random_best = solver.evaluate(uniform_genes(experiment, rng, 60 * 31)).max()
    assert res.fitness > random_best
    assert 0 < res.fitness < 1
    assert res.curve[-1] == res.fitness


@pytest.mark.parametrize("force_one_gene", [False, True])
@pytest.mark.parametrize("shape", [(40, 24), (260, 800)])  # the second: blocks on all threads
@pytest.mark.parametrize("active", [None, 10])
def test_fused_trial_is_the_numpy_expression_bit_for_bit(force_one_gene, shape, active):
    """rand1_bin_trial's kernel reproduces where(take, U_r1 + F (U_r2 - U_r3), U), clipped, from the
    same random numbers in the same order, and leaves the generator where numpy's draws would
    (including PCG64's buffered 32-bit half, which integers() uses for small ranges). With
    ``genes=active`` only the first ``active`` genes evolve (the expression on them) and the others
    are copied, drawing no numbers."""
    from pde_search.optimizers.pde import PARALLEL_TRIAL_GENES, distinct_partners, rand1_bin_trial

    pop = np.random.default_rng(1).uniform(-5, 20, size=shape)
    half = shape[1] // 2
    lower, upper = np.tile([0.0, -np.pi], half), np.tile([15.0, np.pi], half)
    if shape[0] * shape[1] >= PARALLEL_TRIAL_GENES:
        assert numba.get_num_threads() > 1  # the parallel path runs
    rng = np.random.default_rng(3)
    n, d = pop.shape
    full, lower_all, upper_all = pop, lower, upper
    if active is not None:
        d = active
        pop, lower, upper = pop[:, :d], lower[:d], upper[:d]
    r = distinct_partners(rng, n)
    f = rng.uniform(0.1, 0.4, size=(n, d))
    mutant = pop[r[:, 0]] + f * (pop[r[:, 1]] - pop[r[:, 2]])
    take = rng.random((n, d)) <= 0.9
    if force_one_gene:
        take[np.arange(n), rng.integers(0, d, size=n)] = True
    expected = np.concatenate([np.clip(np.where(take, mutant, pop), lower, upper), full[:, d:]], axis=1)
    mine = np.random.default_rng(3)
    got = rand1_bin_trial(mine, full, (0.1, 0.4), 0.9, force_one_gene, lower=lower_all, upper=upper_all,
                          out=np.full(shape, np.nan), genes=active)
    assert got.tobytes() == expected.tobytes()
    assert not np.array_equal(got[:, :d], np.clip(pop, lower, upper))  # some genes did change
    assert mine.integers(0, 500, size=5).tolist() == rng.integers(0, 500, size=5).tolist()
    assert mine.random(3).tobytes() == rng.random(3).tobytes()


def test_pde_evolves_only_the_genes_that_can_change_j():
    """Looks the drift takes out of the map's reach cannot change J: PDE leaves their genes as drawn
    (no random numbers spent on them, issue 8) and evolves the others."""
    problem = get_preset("6").problem().with_(looks=700)
    solver = PolarDE(problem, population=12, iterations=3, seed=4)
    reach = solver.evaluator.n_reachable
    assert 0 < reach < 700 and solver.encoding.active_genes == 2 * reach
    solver.init_population()
    initial = solver.genes.copy()
    for _ in range(3):
        solver.step()
    assert np.array_equal(solver.genes[:, 2 * reach:], initial[:, 2 * reach:])
    assert not np.array_equal(solver.genes[:, :2 * reach], initial[:, :2 * reach])
    assert np.array_equal(solver.fitness, solver.evaluator.population_fitness(solver.genes))
