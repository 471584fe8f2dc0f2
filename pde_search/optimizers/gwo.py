"""Grey Wolf Optimizer on the polar genes (SPEC section 6, paper Table 2).

Mirjalili, Mirjalili & Lewis (2014), "Grey Wolf Optimizer", Adv. Eng. Softw. 69,
eqs. 3.1-3.7. The three best solutions found so far lead the pack (alpha, beta,
delta). For every wolf X and gene, with a fresh r1, r2 ~ U[0, 1] per leader:

    A = 2 a r1 - a,  C = 2 r2,  D_l = |C X_l - X|,  X_l' = X_l - A D_l  (l = alpha, beta, delta)
    X <- (X_alpha' + X_beta' + X_delta') / 3

clamped to the gene bounds. a decreases linearly from 2 to 0 over the iterations
(Table 2: "convergence parameter a: 2 -> 0"): a = 2 (1 - t / T) at iteration t = 0..T-1.
The whole pack moves and is evaluated every iteration (no greedy selection, as in the
original); the leaders are the best three of the leaders and the new pack.
"""
from __future__ import annotations

import numpy as np

from .base import Optimizer


class GWO(Optimizer):
    name = "gwo"

    def __init__(self, problem, *, a_start: float = 2.0, **kw):
        super().__init__(problem, **kw)
        self.a_start = a_start
        self.x = None
        self.leaders = self.leader_fitness = None

    def _update_leaders(self, x: np.ndarray, fit: np.ndarray) -> None:
        if self.leaders is None:
            pool, pool_fit = x, fit
        else:
            pool = np.concatenate([self.leaders, x])
            pool_fit = np.concatenate([self.leader_fitness, fit])
        top = np.argsort(-pool_fit, kind="stable")[:3]
        self.leaders = pool[top].copy()
        self.leader_fitness = pool_fit[top].copy()

    def init_population(self) -> None:
        self.x = self.random_genes(self.population_size)
        self.leaders = None
        self._update_leaders(self.x, self.evaluate(self.x))

    def step(self) -> None:
        n, d = self.x.shape
        a = self.a_start * (1.0 - self.iteration / max(self.iterations, 1))
        total = np.zeros_like(self.x)
        for leader in self.leaders:
            big_a = 2.0 * a * self.rng.random((n, d)) - a
            big_c = 2.0 * self.rng.random((n, d))
            dist = np.abs(big_c * leader - self.x)
            total += leader - big_a * dist
        self.x = self.clip(total / 3.0)
        self._update_leaders(self.x, self.evaluate(self.x))
