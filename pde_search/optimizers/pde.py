"""Polar-coordinate Differential Evolution (paper Algorithm 1, SPEC section 6)."""
from __future__ import annotations

import numpy as np

from .base import Optimizer


def distinct_partners(rng: np.random.Generator, n: int, k: int = 3) -> np.ndarray:
    """(n, k) indices: for each row i, k distinct individuals, all different from i."""
    own = np.arange(n)[:, None]
    idx = rng.integers(0, n, size=(n, k))
    while True:
        bad = idx == own
        for a in range(k):
            for b in range(a):
                bad[:, a] |= idx[:, a] == idx[:, b]
        if not bad.any():
            return idx
        idx[bad] = rng.integers(0, n, size=int(bad.sum()))


def rand1_bin_trial(rng: np.random.Generator, pop: np.ndarray, f_range: tuple[float, float], crossover: float,
                    force_one_gene: bool = False) -> np.ndarray:
    """DE/rand/1/bin trial vectors (unclipped) for every row of ``pop``.

    mutant = U_r1 + F (U_r2 - U_r3), F per gene from U[f_range]; each gene is taken from
    the mutant with probability ``crossover`` (and one random gene always, when
    ``force_one_gene``, as in Storn & Price).
    """
    n, d = pop.shape
    r = distinct_partners(rng, n)
    f = rng.uniform(f_range[0], f_range[1], size=(n, d))
    mutant = pop[r[:, 0]] + f * (pop[r[:, 1]] - pop[r[:, 2]])
    take = rng.random((n, d)) <= crossover
    if force_one_gene:
        take[np.arange(n), rng.integers(0, d, size=n)] = True
    return np.where(take, mutant, pop)


class PolarDE(Optimizer):
    """DE/rand/1/bin on the polar genes (rho_k, psi_k).

    mutant = U_r1 + F * (U_r2 - U_r3), r1, r2, r3 distinct and != i, with F drawn
    per gene from U[f_min, f_max]; each gene taken from the mutant with probability
    ``crossover``; rho and psi clamped to their bounds; greedy selection (a trial
    replaces its parent only when strictly better).
    """

    name = "pde"

    def __init__(self, problem, *, f_range: tuple[float, float] = (0.1, 0.4), crossover: float = 0.9, **kw):
        super().__init__(problem, **kw)
        self.f_range = f_range
        self.crossover = crossover
        self.genes: np.ndarray | None = None
        self.fitness: np.ndarray | None = None

    def init_population(self) -> None:
        self.genes = self.random_genes(self.population_size)
        self.fitness = self.evaluate(self.genes)

    def step(self) -> None:
        trial = self.clip(rand1_bin_trial(self.rng, self.genes, self.f_range, self.crossover))
        trial_fitness = self.evaluate(trial)
        better = trial_fitness > self.fitness
        self.genes[better] = trial[better]
        self.fitness[better] = trial_fitness[better]
