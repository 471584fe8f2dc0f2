"""Real-coded Genetic Algorithm on the polar genes (SPEC section 6, paper Table 2).

Holland's GA in its real-coded form as reviewed by Srinivas & Patnaik (1994, "Genetic
algorithms: a survey", IEEE Computer) and Katoch et al. (2021, "A review on genetic
algorithm", Multimed. Tools Appl.), the references the paper cites:

- selection: binary tournament (Goldberg & Deb 1991) on the fitness J;
- crossover with probability ``crossover`` = p_c = 0.4 per pair of parents: BLX-alpha
  blend crossover (Eshelman & Schaffer 1993), each child gene uniform in
  [min - alpha I, max + alpha I] of the two parent genes, I = |difference|, alpha = 0.5;
  pairs that are not crossed are copied;
- mutation with probability ``mutation`` = p_m = 0.15 per gene: Gaussian, standard
  deviation 0.1 x the gene's range;
- children clamped to the gene bounds, survival elitist (mu + lambda): parents and
  children together, the best ``population`` kept (stable sort, so ties are
  reproducible).

Interpretation of Table 2 ("crossover percentage 0.4, mutation percentage 0.15"): the
paper gives these two numbers only. We read them as the per-pair crossover and the
per-gene mutation probabilities of a generational GA that makes ``population``
children per iteration, so that the GA spends the same number of fitness evaluations
as every other method (Np per iteration); the paper's time table (GA as fast as PDE)
is consistent with that budget.
"""
from __future__ import annotations

import numpy as np

from .base import Optimizer


class GA(Optimizer):
    name = "ga"

    def __init__(self, problem, *, crossover: float = 0.4, mutation: float = 0.15, blend_alpha: float = 0.5,
                 mutation_scale: float = 0.1, **kw):
        super().__init__(problem, **kw)
        self.crossover = crossover
        self.mutation = mutation
        self.blend_alpha = blend_alpha
        self.mutation_sigma = mutation_scale * (self.upper - self.lower)
        self.genes = self.fitness = None

    def init_population(self) -> None:
        self.genes = self.random_genes(self.population_size)
        self.fitness = self.evaluate(self.genes)

    def _tournament(self, k: int) -> np.ndarray:
        a = self.rng.integers(0, self.genes.shape[0], size=k)
        b = self.rng.integers(0, self.genes.shape[0], size=k)
        return np.where(self.fitness[b] > self.fitness[a], b, a)

    def step(self) -> None:
        n, d = self.genes.shape
        n_pairs = (n + 1) // 2
        p1 = self.genes[self._tournament(n_pairs)]
        p2 = self.genes[self._tournament(n_pairs)]
        # BLX-alpha on the pairs that cross
        lo = np.minimum(p1, p2)
        span = np.abs(p1 - p2)
        a = self.blend_alpha
        u1 = self.rng.random((n_pairs, d))
        u2 = self.rng.random((n_pairs, d))
        c1 = lo - a * span + u1 * (1 + 2 * a) * span
        c2 = lo - a * span + u2 * (1 + 2 * a) * span
        cross = (self.rng.random(n_pairs) < self.crossover)[:, None]
        children = np.concatenate([np.where(cross, c1, p1), np.where(cross, c2, p2)])[:n]
        # Gaussian mutation per gene
        mutate = self.rng.random((n, d)) < self.mutation
        noise = self.rng.standard_normal((n, d)) * self.mutation_sigma
        children = self.clip(np.where(mutate, children + noise, children))
        child_fitness = self.evaluate(children)
        # (mu + lambda) elitist survival
        pool = np.concatenate([self.genes, children])
        pool_fitness = np.concatenate([self.fitness, child_fitness])
        keep = np.argsort(-pool_fitness, kind="stable")[:n]
        self.genes = pool[keep]
        self.fitness = pool_fitness[keep]
