"""coarse_cell_m: early iterations scored on a coarser grid, the returned plan on the requested one."""
import numpy as np
import pytest

from pde_search.errors import InvalidParameter
from pde_search.model.fitness import FastEvaluator
from pde_search.optimizers import ExpandingSquare, ParallelTrack, PatternSeededPDE, PolarDE, get_optimizer
from pde_search.presets import get_preset


@pytest.fixture(scope="module")
def fine():
    return get_preset("1").problem(cell_m=0.5)


@pytest.mark.parametrize("algorithm", ["pde", "flyable_pde"])
def test_a_coarse_grid_equal_to_the_requested_one_changes_nothing(fine, algorithm):
    """The switch re-scores the population and draws no random number: same grid, same run."""
    cls = get_optimizer(algorithm)
    plain = cls(fine, population=16, iterations=4, seed=7).solve()
    same = cls(fine, population=16, iterations=4, seed=7, coarse_cell_m=0.5, fine_iterations=2).solve()
    assert same.genes.tobytes() == plain.genes.tobytes()
    assert same.history == plain.history and same.fitness == plain.fitness
    assert same.evaluations > plain.evaluations  # the re-scoring is counted


def test_the_returned_path_is_scored_on_the_requested_grid(fine):
    plain = PolarDE(fine, population=20, iterations=5, seed=3).solve()
    solver = PolarDE(fine, population=20, iterations=5, seed=3, coarse_cell_m=2.0, fine_iterations=2)
    assert solver.evaluator.problem.cell_m == 2.0
    result = solver.solve()
    assert solver.evaluator.problem.cell_m == 0.5
    p = result.path
    on_fine = FastEvaluator(fine).path_fitness(p.xs, p.ys, p.psis)
    on_coarse = FastEvaluator(fine.with_(cell_m=2.0)).path_fitness(p.xs, p.ys, p.psis)
    assert result.fitness == pytest.approx(on_fine, rel=1e-12) and result.curve[-1] == result.fitness
    assert abs(on_coarse - on_fine) > 1e-6  # the grids disagree: the check above could fail
    assert result.history[0] != plain.history[0]  # the initial population was scored on the coarse grid
    # initial population + 5 iterations + the re-scoring at the switch
    assert result.evaluations == 20 * (1 + 5) + 20
    again = PolarDE(fine, population=20, iterations=5, seed=3, coarse_cell_m=2.0, fine_iterations=2).solve()
    assert again.genes.tobytes() == result.genes.tobytes()


def test_no_fine_iteration_returns_the_last_populations_best_on_the_requested_grid(fine):
    solver = PolarDE(fine, population=12, iterations=3, seed=5, coarse_cell_m=3.0, fine_iterations=0)
    result = solver.solve()
    assert result.fitness == pytest.approx(float(np.max(FastEvaluator(fine).population_fitness(solver.genes))),
                                           rel=1e-12)


def test_the_seeded_guarantee_holds_on_the_requested_grid():
    """pde_seeded returns at least the best pattern, on the requested grid, although its seeds were
    first scored (and could have been replaced) on the coarse grid."""
    prob = get_preset("1").problem(sigma_fraction=0.1)
    patterns = max(cls(prob, seed=0).solve().fitness for cls in (ParallelTrack, ExpandingSquare))
    # on 5 m cells this run replaces the best pattern's individual by one that is worse on 1 m cells
    seeded = PatternSeededPDE(prob, population=30, iterations=6, seed=0, coarse_cell_m=5.0, fine_iterations=1)
    assert seeded.solve().fitness >= patterns


def test_fixed_looks_count_on_both_grids(fine):
    earlier = PolarDE(fine, population=8, iterations=0, seed=1).solve().looks
    ev = FastEvaluator(fine, fixed=earlier)
    solver = PolarDE(fine, population=12, iterations=3, seed=2, evaluator=ev, coarse_cell_m=2.0, fine_iterations=1)
    coarse_fixed = FastEvaluator(fine.with_(cell_m=2.0), fixed=earlier).fixed_fitness
    assert coarse_fixed > 0 and solver.evaluator.fixed_fitness == pytest.approx(coarse_fixed, rel=1e-12)
    result = solver.solve()
    assert solver.evaluator is ev
    assert result.fitness == pytest.approx(ev.looks_fitness(result.looks), rel=1e-12)
    assert result.fitness > ev.fixed_fitness


@pytest.mark.parametrize("kw,field", [
    ({"coarse_cell_m": 0.25}, "coarse_cell_m"),  # finer than the grid
    ({"coarse_cell_m": float("nan")}, "coarse_cell_m"),
    ({"coarse_cell_m": True}, "coarse_cell_m"),
    ({"coarse_cell_m": 700.0}, "coarse_cell_m: must not exceed the area"),  # scenario 1's map is 600 m
    ({"coarse_cell_m": 2.0, "fine_iterations": -1}, "fine_iterations"),
    ({"coarse_cell_m": 2.0, "fine_iterations": 1.5}, "fine_iterations"),
])
def test_bad_settings_name_their_parameter(fine, kw, field):
    with pytest.raises(InvalidParameter, match=field):
        PolarDE(fine, population=8, iterations=2, **kw)


def test_optimisers_without_a_population_to_rescore_refuse_a_coarse_grid(fine):
    with pytest.raises(InvalidParameter, match="coarse_cell_m.*not supported by pso"):
        get_optimizer("pso")(fine, population=8, iterations=2, coarse_cell_m=2.0)
    get_optimizer("pso")(fine, population=8, iterations=2)  # and nothing changes without one
