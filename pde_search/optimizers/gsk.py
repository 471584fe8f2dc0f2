"""Gaining-Sharing Knowledge based algorithm on the polar genes (SPEC section 6, Table 2).

Mohamed, Hadi & Mohamed (2020, online 2019), "Gaining-sharing knowledge based
algorithm for solving optimization problems: a novel nature-inspired algorithm",
Int. J. Mach. Learn. & Cyber. 11, 1501-1529. Each iteration the population is ranked
by fitness (best first) and every individual x_i builds a new vector from two phases:

- junior gaining-sharing (for the "junior" genes): with x_b / x_w its nearest better
  and worse neighbours in the ranking (the best uses ranks 2 and 3, the worst the two
  ranks above it) and x_r a random other individual,
  x_i + kf [(x_b - x_w) + (x_r - x_i)] if x_r is better than x_i, else
  x_i + kf [(x_b - x_w) + (x_i - x_r)];
- senior gaining-sharing (for the other genes): x_pb, x_m, x_pw random members of the
  best p = 10 %, middle 80 % and worst 10 % of the ranking,
  x_i + kf [(x_pb - x_pw) + (x_m - x_i)] if x_m is better than x_i, else
  x_i + kf [(x_pb - x_pw) + (x_i - x_m)].

The number of junior genes is D_junior = ceil(D (1 - g/G)^K) (the experience equation;
g the iteration, G the budget); as in the authors' code each gene is junior with
probability D_junior / D, senior otherwise, and is actually changed only with
probability kr (knowledge ratio). A coordinate that leaves its bounds is set halfway
between its old value and the bound (the original's bound handling). Selection is
greedy: the new vector replaces x_i only when strictly better.

Table 2: kf = 0.5, kr = 0.5 (the original used kr = 0.9). Table 2 also lists
"Dimension Junior (D) = 100", which is no parameter of the original; we read it as the
share of junior genes at the first iteration, 100 % of the dimensions, which is what the
experience equation gives at g = 0 with the original's knowledge rate K = 10 (kept).
"""
from __future__ import annotations

import math

import numpy as np

from .base import Optimizer


class GSK(Optimizer):
    name = "gsk"

    def __init__(self, problem, *, kf: float = 0.5, kr: float = 0.5, k: float = 10.0, p: float = 0.1, **kw):
        super().__init__(problem, **kw)
        self.kf, self.kr, self.k, self.p = kf, kr, k, p
        self.genes = self.fitness = None

    def init_population(self) -> None:
        self.genes = self.random_genes(self.population_size)
        self.fitness = self.evaluate(self.genes)

    def _junior_partners(self, order: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = order.size
        rank = np.empty(n, dtype=np.int64)
        rank[order] = np.arange(n)
        rb = np.clip(rank - 1, 0, n - 1)
        rw = rank + 1
        rb[rank == 0], rw[rank == 0] = 1, 2
        rb[rank == n - 1], rw[rank == n - 1] = n - 3, n - 2
        better, worse = order[rb], order[rw]
        own = np.arange(n)
        rnd = self.rng.integers(0, n, size=n)
        while True:
            bad = (rnd == own) | (rnd == better) | (rnd == worse)
            if not bad.any():
                return better, worse, rnd
            rnd[bad] = self.rng.integers(0, n, size=int(bad.sum()))

    def _senior_partners(self, order: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = order.size
        top = max(1, int(round(n * self.p)))
        bottom = min(n - 1, max(top + 1, int(round(n * (1 - self.p)))))
        pb = order[self.rng.integers(0, top, size=n)]
        mid = order[self.rng.integers(top, bottom, size=n)]
        pw = order[self.rng.integers(bottom, n, size=n)]
        return pb, mid, pw

    def step(self) -> None:
        x, fit = self.genes, self.fitness
        n, d = x.shape
        order = np.argsort(-fit, kind="stable")
        kf = self.kf

        b, w, r = self._junior_partners(order)
        sign = np.where(fit[r] > fit, 1.0, -1.0)[:, None]
        junior = x + kf * ((x[b] - x[w]) + sign * (x[r] - x))

        pb, m, pw = self._senior_partners(order)
        sign = np.where(fit[m] > fit, 1.0, -1.0)[:, None]
        senior = x + kf * ((x[pb] - x[pw]) + sign * (x[m] - x))

        frac = math.ceil(d * (1.0 - self.iteration / max(self.iterations, 1)) ** self.k) / d
        is_junior = self.rng.random((n, d)) <= frac
        use_junior = is_junior & (self.rng.random((n, d)) <= self.kr)
        use_senior = ~is_junior & (self.rng.random((n, d)) <= self.kr)
        trial = np.where(use_junior, junior, np.where(use_senior, senior, x))
        trial = np.where(trial < self.lower, (self.lower + x) / 2, trial)
        trial = np.where(trial > self.upper, (self.upper + x) / 2, trial)

        trial_fitness = self.evaluate(trial)
        better = trial_fitness > fit
        self.genes[better] = trial[better]
        self.fitness[better] = trial_fitness[better]
