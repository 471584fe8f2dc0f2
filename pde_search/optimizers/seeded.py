"""PDE whose initial population includes the best IAMSAR pattern paths.

Algorithm 1 of the paper starts from uniformly random polar genes: random walks around
the UAV start. When the last known position is far from the start, or the belief is
tight, those walks never reach the probable area within the budget, and the planned
path detects less than a lawnmower a field team would fly (bench/results/compare.md).

``pde_seeded`` is the same PDE (same mutation, crossover, clamping and greedy
selection) with one change at initialisation: every candidate of the parallel-track
and expanding-square grids is scored, and the best ``seed_fraction`` of the population
is taken from them (the rest stays uniform). Greedy selection never loses the best
individual, so the returned path detects at least as well as the best pattern, and
PDE then refines it. The pattern grid's evaluations are counted in ``evaluations``.
"""
from __future__ import annotations

import numpy as np

from ..errors import InvalidParameter
from .patterns import ExpandingSquare, ParallelTrack, polyline_genes
from .pde import PolarDE


class PatternSeededPDE(PolarDE):
    """PolarDE with the best pattern paths in its initial population."""

    name = "pde_seeded"

    def __init__(self, problem, *, seed_fraction: float = 0.1, **kw):
        super().__init__(problem, **kw)
        if not 0.0 < seed_fraction <= 1.0:
            raise InvalidParameter("seed_fraction", f"must be in (0, 1], got {seed_fraction}")
        self.seed_fraction = float(seed_fraction)

    def pattern_genes(self) -> np.ndarray:
        """Polar genes of every candidate of both pattern grids."""
        genes = []
        for cls in (ParallelTrack, ExpandingSquare):
            pattern = cls(self.problem, population=self.population_size, evaluator=self.evaluator, seed=self.seed)
            for _params, vertices in pattern.candidate_paths():
                genes.append(polyline_genes(vertices, pattern.step_m, self.problem.looks))
        return self.clip(np.array(genes))

    def init_population(self) -> None:
        self.seeded_population(self.pattern_genes(), self.seed_fraction)
