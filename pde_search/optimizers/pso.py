"""Particle Swarm Optimisation on the polar genes (SPEC section 6, paper Table 2).

Kennedy & Eberhart (1995), "Particle swarm optimization", Proc. ICNN'95, with the
inertia weight of Shi & Eberhart (1998), "A modified particle swarm optimizer", decayed
geometrically (the "inertia weight damping ratio" of the paper's Table 2):

    v <- w v + c1 r1 (pbest - x) + c2 r2 (gbest - x),   x <- x + v,   w <- w * w_damp

with r1, r2 ~ U[0, 1] per particle and gene; Table 2: w = 1, w_damp = 0.9, c1 = c2 = 1.
Velocities are clamped to +-V_max, V_max = ``v_max_fraction`` (1.0) x each gene's range
(the original's V_max, set to the dynamic range as Eberhart & Shi 2000 recommend; a
tighter 0.1 x range froze the swarm within ~20 iterations under Table 2's fast inertia
decay and made PSO no better than random search); a particle leaving the bounds is put
back on the bound and the velocity component that pushed it out is reversed. Initial
velocities are zero, the initial positions uniform in the bounds. Every iteration
evaluates the whole swarm.
"""
from __future__ import annotations

import numpy as np

from .base import Optimizer


class PSO(Optimizer):
    name = "pso"

    def __init__(self, problem, *, inertia: float = 1.0, inertia_damping: float = 0.9, c1: float = 1.0,
                 c2: float = 1.0, v_max_fraction: float = 1.0, **kw):
        super().__init__(problem, **kw)
        self.inertia0 = inertia
        self.inertia_damping = inertia_damping
        self.c1, self.c2 = c1, c2
        self.v_max = v_max_fraction * (self.upper - self.lower)
        self.w = inertia
        self.x = self.v = self.pbest = self.pbest_fitness = None

    def init_population(self) -> None:
        self.w = self.inertia0
        self.x = self.random_genes(self.population_size)
        self.v = np.zeros_like(self.x)
        fit = self.evaluate(self.x)
        self.pbest = self.x.copy()
        self.pbest_fitness = fit.copy()

    def step(self) -> None:
        n, d = self.x.shape
        gbest = self.best_genes
        r1 = self.rng.random((n, d))
        r2 = self.rng.random((n, d))
        self.v = self.w * self.v + self.c1 * r1 * (self.pbest - self.x) + self.c2 * r2 * (gbest - self.x)
        self.v = np.clip(self.v, -self.v_max, self.v_max)
        x = self.x + self.v
        out = (x < self.lower) | (x > self.upper)
        self.v[out] = -self.v[out]
        self.x = self.clip(x)
        fit = self.evaluate(self.x)
        better = fit > self.pbest_fitness
        self.pbest[better] = self.x[better]
        self.pbest_fitness[better] = fit[better]
        self.w *= self.inertia_damping
