"""Polar-coordinate Differential Evolution (paper Algorithm 1, SPEC section 6)."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba as nb
import numpy as np

from .base import Optimizer


#: uniform numbers drawn in parallel from this many on (measured in a PDE run: below ~1e6 the
#: helper threads cost more than they save, at 1.5e6 they save ~17 %)
PARALLEL_RANDOM = 1_000_000
_POOL: dict[int, ThreadPoolExecutor] = {}


def uniforms(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """``rng.random(shape)``, bit for bit and leaving ``rng`` in the same state, filled by as many
    threads as the planner has (numpy releases the GIL while it fills; PCG64 can ``advance`` a
    copy to where each thread's part of the stream starts), for a 1,500-look population (1.5
    million numbers, twice per iteration)."""
    n = int(np.prod(shape))
    parts = min(nb.get_num_threads(), 8)
    bg = rng.bit_generator
    if n < PARALLEL_RANDOM or parts < 2 or type(bg) is not np.random.PCG64:
        return rng.random(shape)
    pool = _POOL.get(parts - 1) or _POOL.setdefault(parts - 1, ThreadPoolExecutor(parts - 1))
    out = np.empty(shape)
    flat = out.reshape(-1)
    bounds = [n * i // parts for i in range(parts + 1)]
    state = bg.state
    futures, last = [], None
    for i in range(1, parts):
        other = np.random.PCG64()
        other.state = state
        other.advance(bounds[i])  # each double takes one 64-bit draw
        futures.append(pool.submit(np.random.Generator(other).random, out=flat[bounds[i]:bounds[i + 1]]))
        last = other
    rng.random(out=flat[:bounds[1]])
    for f in futures:
        f.result()
    final = last.state
    # advance() clears the buffered half of a 64-bit draw (kept for 32-bit requests); doubles never
    # touch it, so it stays as it was
    final["has_uint32"], final["uinteger"] = state["has_uint32"], state["uinteger"]
    bg.state = final
    return out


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


@nb.njit(cache=True)
def _trial_row(i, pop, r, u_f, f_low, f_span, u_cr, crossover, j_rand, lower, upper, clip, out):
    """Row i of out = where(take, pop[r0] + F (pop[r1] - pop[r2]), pop), clipped; F = f_low + f_span u_f,
    take = u_cr <= crossover or the gene j_rand[i] (-1: none). The numpy expression's operations
    in the same order, so the result is the same bit for bit."""
    a = r[i, 0]
    b = r[i, 1]
    c = r[i, 2]
    for g in range(pop.shape[1]):
        if u_cr[i, g] <= crossover or g == j_rand[i]:
            v = pop[a, g] + (f_low + f_span * u_f[i, g]) * (pop[b, g] - pop[c, g])
        else:
            v = pop[i, g]
        if clip:
            v = min(max(v, lower[g]), upper[g])
        out[i, g] = v


@nb.njit(cache=True)
def _trial_serial(pop, r, u_f, f_low, f_span, u_cr, crossover, j_rand, lower, upper, clip, out):
    for i in range(pop.shape[0]):
        _trial_row(i, pop, r, u_f, f_low, f_span, u_cr, crossover, j_rand, lower, upper, clip, out)
    return out


@nb.njit(cache=True, parallel=True)
def _trial_parallel(pop, r, u_f, f_low, f_span, u_cr, crossover, j_rand, lower, upper, clip, out):
    for i in nb.prange(pop.shape[0]):
        _trial_row(i, pop, r, u_f, f_low, f_span, u_cr, crossover, j_rand, lower, upper, clip, out)
    return out


#: genes from which the trial is built on all threads (below, starting the threads costs more)
PARALLEL_TRIAL_GENES = 200_000


def rand1_bin_trial(rng: np.random.Generator, pop: np.ndarray, f_range: tuple[float, float], crossover: float,
                    force_one_gene: bool = False, lower: np.ndarray | None = None,
                    upper: np.ndarray | None = None) -> np.ndarray:
    """DE/rand/1/bin trial vectors for every row of ``pop`` (clipped to [lower, upper] when given).

    mutant = U_r1 + F (U_r2 - U_r3), F per gene from U[f_range]; each gene is taken from
    the mutant with probability ``crossover`` (and one random gene always, when
    ``force_one_gene``, as in Storn & Price). Random numbers are drawn in this order:
    partners, F, crossover, the forced gene; the arithmetic runs in one parallel pass
    (:func:`_trial_row`), which for a 1,500-look sortie is 10x faster than the numpy expression
    ``np.where(take, pop[r0] + F (pop[r1] - pop[r2]), pop)`` it reproduces bit for bit.
    """
    n, d = pop.shape
    r = distinct_partners(rng, n)
    u_f = uniforms(rng, (n, d))  # rng.uniform(f_low, f_high) is f_low + (f_high - f_low) u, bit for bit
    u_cr = uniforms(rng, (n, d))
    j_rand = rng.integers(0, d, size=n) if force_one_gene else np.full(n, -1, np.int64)
    clip = lower is not None
    bounds = (np.ascontiguousarray(lower, dtype=np.float64), np.ascontiguousarray(upper, dtype=np.float64)) if clip \
        else (np.zeros(d), np.zeros(d))
    kernel = _trial_parallel if n * d >= PARALLEL_TRIAL_GENES else _trial_serial
    return kernel(np.ascontiguousarray(pop, dtype=np.float64), r, u_f, float(f_range[0]),
                  float(f_range[1]) - float(f_range[0]), u_cr, float(crossover), j_rand, *bounds, clip,
                  np.empty((n, d)))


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
        trial = rand1_bin_trial(self.rng, self.genes, self.f_range, self.crossover, lower=self.lower, upper=self.upper)
        trial_fitness = self.evaluate(trial)
        better = trial_fitness > self.fitness
        self.genes[better] = trial[better]
        self.fitness[better] = trial_fitness[better]
