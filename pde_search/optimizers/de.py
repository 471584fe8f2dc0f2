"""Cartesian Differential Evolution: the paper's "standard DE" comparison (SPEC section 6).

Storn & Price (1997), "Differential Evolution - A Simple and Efficient Heuristic for
Global Optimization over Continuous Spaces", J. Global Optim. 11: scheme DE/rand/1/bin.

The genes are waypoint coordinates (x_1, y_1, ..., x_N, y_N) inside the area, the
representation the paper contrasts with PDE's polar one. They are turned into polar
genes before evaluation (:func:`cartesian_to_polar`): segment k runs from gene waypoint
k-1 to gene waypoint k (waypoint 0 = the UAV start), rho_k = its length clamped to
[rho_min, rho_max] and psi_k = atan2 of it. The shared decoder then applies the same
step, turn and area limits as for every other optimiser, so the flown path may differ
from the gene waypoints where a segment was too long (it is flown in the segment's
direction at rho_max). The best path is kept as polar genes (``best_genes``), so
:meth:`Optimizer.solve` returns it like any other.

Choices documented here because the paper gives no DE parameters:
- F is drawn per gene from U[0.1, 0.4] and CR = 0.9, exactly PDE's settings, so that the
  comparison isolates the encoding (the paper's point); binomial crossover keeps one
  random gene j_rand from the mutant as in Storn & Price.
- Initial population: the waypoints of uniformly random polar paths (the same initial
  distribution PDE starts from), so both start from equally good, feasible paths; a
  uniform scatter of waypoints over the map would decode to the same kind of random
  walk but with genes far from the flown path.
- Out-of-area coordinates produced by mutation are clipped to [0, W] x [0, H].
"""
from __future__ import annotations

import numpy as np

from ..model.path import decode_args, decode_into
from .base import Optimizer
from .pde import rand1_bin_trial


def cartesian_to_polar(problem, coords: np.ndarray) -> np.ndarray:
    """(P, 2N) waypoint coordinates -> (P, 2N) polar genes (rho clamped, psi = atan2)."""
    coords = np.atleast_2d(np.asarray(coords, dtype=float))
    x = coords[:, 0::2]
    y = coords[:, 1::2]
    x0, y0 = problem.start_xy
    dx = np.diff(x, axis=1, prepend=float(x0))
    dy = np.diff(y, axis=1, prepend=float(y0))
    genes = np.empty_like(coords)
    genes[:, 0::2] = np.clip(np.hypot(dx, dy), problem.rho_min_m, problem.rho_max_m)
    genes[:, 1::2] = np.arctan2(dy, dx)
    return genes


def polar_to_cartesian(problem, genes: np.ndarray) -> np.ndarray:
    """(P, 2N) polar genes -> (P, 2N) coordinates of the decoded waypoints 1..N."""
    genes = np.atleast_2d(np.asarray(genes, dtype=float))
    n = problem.looks + 1
    args = decode_args(problem)
    out = np.empty_like(genes)
    xs, ys, psis = np.empty(n), np.empty(n), np.empty(n)
    for p in range(genes.shape[0]):
        decode_into(np.ascontiguousarray(genes[p]), *args, xs, ys, psis)
        out[p, 0::2] = xs[1:]
        out[p, 1::2] = ys[1:]
    return out


class CartesianDE(Optimizer):
    """DE/rand/1/bin on waypoint coordinates (Storn & Price 1997).

    mutant v = x_r1 + F (x_r2 - x_r3) (r1, r2, r3 distinct and != i, F per gene from
    ``f_range``); trial gene j from v when rand <= CR or j == j_rand, else from x_i;
    coordinates clipped into the area; greedy selection (trial replaces its parent
    only when strictly better).
    """

    name = "de"

    def __init__(self, problem, *, f_range: tuple[float, float] = (0.1, 0.4), crossover: float = 0.9, **kw):
        super().__init__(problem, **kw)
        self.f_range = f_range
        self.crossover = crossover
        n = problem.looks
        self.coord_lower = np.zeros(2 * n)
        self.coord_upper = np.tile([float(problem.width_m), float(problem.height_m)], n)
        self.coords: np.ndarray | None = None
        self.fitness: np.ndarray | None = None

    def evaluate_coords(self, coords: np.ndarray) -> np.ndarray:
        """Fitness of (P, 2N) waypoint coordinates, through the shared polar decoder."""
        return self.evaluate(cartesian_to_polar(self.problem, coords))

    def init_population(self) -> None:
        self.coords = polar_to_cartesian(self.problem, self.random_genes(self.population_size))
        self.fitness = self.evaluate_coords(self.coords)

    def step(self) -> None:
        trial = rand1_bin_trial(self.rng, self.coords, self.f_range, self.crossover, force_one_gene=True,
                                lower=self.coord_lower, upper=self.coord_upper)
        trial_fitness = self.evaluate_coords(trial)
        better = trial_fitness > self.fitness
        self.coords[better] = trial[better]
        self.fitness[better] = trial_fitness[better]
