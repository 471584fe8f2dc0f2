"""pde_seeded: PDE whose initial population includes the best pattern paths."""
import pytest

from pde_search.errors import InvalidParameter
from pde_search.optimizers import ALGORITHMS, ExpandingSquare, ParallelTrack, PatternSeededPDE, PolarDE
from pde_search.presets import get_preset


@pytest.mark.parametrize("scenario,sigma", [("4", 0.1), ("experiment", 0.25)])
def test_never_worse_than_the_best_pattern_and_beats_plain_pde(scenario, sigma):
    prob = get_preset(scenario).problem(sigma_fraction=sigma)
    patterns = max(cls(prob, seed=0).solve().fitness for cls in (ParallelTrack, ExpandingSquare))
    seeded = PatternSeededPDE(prob, population=40, iterations=5, seed=0).solve()
    plain = PolarDE(prob, population=40, iterations=5, seed=0).solve()
    assert seeded.fitness >= patterns
    assert seeded.fitness > plain.fitness


def test_seeded_is_reproducible_and_registered():
    prob = get_preset("1").problem()
    a = PatternSeededPDE(prob, population=30, iterations=3, seed=4).solve()
    b = PatternSeededPDE(prob, population=30, iterations=3, seed=4).solve()
    assert a.genes.tobytes() == b.genes.tobytes()
    assert ALGORITHMS["pde_seeded"] is PatternSeededPDE
    with pytest.raises(InvalidParameter, match="seed_fraction"):
        PatternSeededPDE(prob, seed_fraction=0)
