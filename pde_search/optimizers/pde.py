"""Polar-coordinate Differential Evolution (paper Algorithm 1, SPEC section 6)."""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numba as nb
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


@nb.njit(cache=True, nogil=True)
def _trial_rows(i0, i1, pop, r, gen_f, gen_cr, f_low, f_span, crossover, j_rand, lower, upper, clip, d, out):
    """Rows i0..i1-1 of where(take, pop[r0] + F (pop[r1] - pop[r2]), pop), clipped, on the first d
    genes (the others copied from pop): F = f_low + f_span u_f, take = u_cr <= crossover or the
    gene j_rand[i] (-1: none). gen_f and gen_cr are positioned at the draws of u_f[i0, 0] and
    u_cr[i0, 0] of the serial stream and draw as ``rng.random((n, d))`` would, gene after gene;
    the numpy expression's operations in the same order, so every number is the same bit for bit."""
    for i in range(i0, i1):
        for g in range(d, pop.shape[1]):
            out[i, g] = pop[i, g]
        a = r[i, 0]
        b = r[i, 1]
        c = r[i, 2]
        for g in range(d):
            u_f = gen_f.random()
            u_cr = gen_cr.random()
            if u_cr <= crossover or g == j_rand[i]:
                v = pop[a, g] + (f_low + f_span * u_f) * (pop[b, g] - pop[c, g])
            else:
                v = pop[i, g]
            if clip:
                v = min(max(v, lower[g]), upper[g])
            out[i, g] = v
    return out


#: genes from which the trial is built by all planner threads (below, starting them costs more)
PARALLEL_TRIAL_GENES = 200_000
_POOL: dict[int, ThreadPoolExecutor] = {}


def _pcg64_at(state: dict, draws: int) -> np.random.Generator:
    """A generator at ``draws`` 64-bit draws (one per double) after the PCG64 ``state``."""
    bg = np.random.PCG64()
    bg.state = state
    bg.advance(draws)
    return np.random.Generator(bg)


def rand1_bin_trial(rng: np.random.Generator, pop: np.ndarray, f_range: tuple[float, float], crossover: float,
                    force_one_gene: bool = False, lower: np.ndarray | None = None,
                    upper: np.ndarray | None = None, out: np.ndarray | None = None,
                    genes: int | None = None) -> np.ndarray:
    """DE/rand/1/bin trial vectors for every row of ``pop`` (clipped to [lower, upper] when given).

    mutant = U_r1 + F (U_r2 - U_r3), F per gene from U[f_range]; each gene is taken from
    the mutant with probability ``crossover`` (and one random gene always, when
    ``force_one_gene``, as in Storn & Price). Random numbers are drawn in this order:
    partners, F (n x d), crossover (n x d), the forced gene. The result is, bit for bit, the
    numpy expression ``np.where(rng.random((n, d)) <= crossover, pop[r0] + rng.uniform(f_low,
    f_high, (n, d)) (pop[r1] - pop[r2]), pop)``, but built in one pass that draws the numbers
    where they are used (:func:`_trial_rows`; PCG64 generators advanced to each block's part
    of the stream, one block per planner thread for a large population) instead of
    materialising 2 n d numbers: for 1,500 looks x 500 individuals, 17 -> ~5 ms per iteration.
    ``out``: a (n, d) float64 buffer to write into (reused between iterations). ``genes``: only the
    first ``genes`` genes evolve (those that can change J), the rest are copied from ``pop`` and
    draw no numbers; the result is then the above on ``pop[:, :genes]``.
    """
    n, d_all = pop.shape
    d = d_all if genes is None else max(0, min(int(genes), d_all))
    pop = np.ascontiguousarray(pop, dtype=np.float64)
    r = distinct_partners(rng, n)
    f_low, f_span = float(f_range[0]), float(f_range[1]) - float(f_range[0])
    clip = lower is not None
    bounds = (np.ascontiguousarray(lower[:d], dtype=np.float64), np.ascontiguousarray(upper[:d], dtype=np.float64)) \
        if clip else (np.zeros(d), np.zeros(d))
    out = np.empty((n, d_all)) if out is None else out
    bg = rng.bit_generator
    if type(bg) is not np.random.PCG64:  # no advance(): the numpy expression itself
        f = rng.uniform(f_range[0], f_range[1], size=(n, d))
        take = rng.random((n, d)) <= crossover
        if force_one_gene:
            take[np.arange(n), rng.integers(0, d, size=n)] = True
        head = pop[:, :d]
        trial = np.where(take, head[r[:, 0]] + f * (head[r[:, 1]] - head[r[:, 2]]), head)
        out[:, :d] = np.clip(trial, *bounds) if clip else trial
        out[:, d:] = pop[:, d:]
        return out
    state = bg.state
    parts = min(nb.get_num_threads(), n, 8) if n * d >= PARALLEL_TRIAL_GENES else 1
    rows = [n * i // parts for i in range(parts + 1)]
    gens = [(_pcg64_at(state, i0 * d), _pcg64_at(state, (n + i0) * d)) for i0 in rows[:-1]]
    after = _pcg64_at(state, 2 * n * d).bit_generator.state
    # advance() clears the buffered half of a 64-bit draw (kept for 32-bit requests); doubles never
    # touch it, so it stays as it was
    after["has_uint32"], after["uinteger"] = state["has_uint32"], state["uinteger"]
    bg.state = after
    j_rand = rng.integers(0, d, size=n) if force_one_gene else np.full(n, -1, np.int64)
    args = (pop, r, f_low, f_span, float(crossover), j_rand, *bounds, clip, d, out)

    def block(t):
        _trial_rows(rows[t], rows[t + 1], args[0], args[1], gens[t][0], gens[t][1], *args[2:])

    if parts == 1:
        block(0)
        return out
    pool = _POOL.get(parts - 1) or _POOL.setdefault(parts - 1, ThreadPoolExecutor(parts - 1))
    futures = [pool.submit(block, t) for t in range(1, parts)]
    block(0)
    for fut in futures:
        fut.result()
    return out


class PolarDE(Optimizer):
    """DE/rand/1/bin on the polar genes (rho_k, psi_k).

    mutant = U_r1 + F * (U_r2 - U_r3), r1, r2, r3 distinct and != i, with F drawn
    per gene from U[f_min, f_max]; each gene taken from the mutant with probability
    ``crossover``; rho and psi clamped to their bounds; greedy selection (a trial
    replaces its parent only when strictly better).
    """

    name = "pde"
    supports_coarse = True

    def __init__(self, problem, *, f_range: tuple[float, float] = (0.1, 0.4), crossover: float = 0.9, **kw):
        super().__init__(problem, **kw)
        self.f_range = f_range
        self.crossover = crossover
        self.genes: np.ndarray | None = None
        self.fitness: np.ndarray | None = None

    def init_population(self) -> None:
        self.genes = self.random_genes(self.population_size)
        self.fitness = self.evaluate(self.genes)

    def rescore(self) -> None:
        """The population's J on the current grid. A seeded population's candidates are scored
        there too (so the best seen, which the run returns, is at least the best seed on this
        grid: the guarantee of ``pde_seeded`` and ``flyable_pde``), and when the best of them
        beats every individual it takes the worst one's place, for the last iterations to refine."""
        self.fitness = self.evaluate(self.genes)
        if self.seed_candidates is not None:
            seeds = self.evaluate(self.seed_candidates)
            best, worst = int(np.argmax(seeds)), int(np.argmin(self.fitness))
            if seeds[best] > np.max(self.fitness):
                self.genes[worst] = self.seed_candidates[best]
                self.fitness[worst] = seeds[best]
            self.seed_candidates = None

    def step(self) -> None:
        if getattr(self, "_trial", None) is None or self._trial.shape != self.genes.shape:
            self._trial = np.empty_like(self.genes)  # reused: the trial is only read until selection
        trial = rand1_bin_trial(self.rng, self.genes, self.f_range, self.crossover, lower=self.lower, upper=self.upper,
                                out=self._trial, genes=self.encoding.active_genes)
        trial_fitness = self.evaluate(trial)
        better = trial_fitness > self.fitness
        self.genes[better] = trial[better]
        self.fitness[better] = trial_fitness[better]
