"""Fast fitness evaluator (numba), SPEC section 4: J by the run sweep, the curve per cell.

:class:`FastEvaluator` evaluates looks (:class:`pde_search.model.looks.Looks`) and the
paper's polar genes of one problem, optionally after a fixed set of looks A (earlier
sorties, other vehicles' looks): J is then J(A + B) for every candidate B.

- J (what every optimiser calls, thousands of times): :func:`pde_search.model.sweep.looks_j`,
  work proportional to the runs (one look's covered cells on one grid row, about the
  footprint's extent across the rows / cell per look, :func:`runs_per_look`), never to the
  cells; :meth:`population_fitness` decodes and evaluates a population in parallel on
  numba's thread pool, decoding only the looks the drift leaves within reach of the map
  (:func:`reachable_looks`).
- The curve P_1..P_N (once per plan, for the report): :func:`pde_search.model.curve.looks_curve`,
  per covered cell.

Both use the covering rule every evaluator shares (:mod:`pde_search.model.runs`) and agree
with the reference oracle (:mod:`pde_search.model.reference`) to 1e-9 (the tests check it).
Memory is proportional to the map side, never to its area: the belief is two 1-D arrays
and every scratch array has one entry per column, row, look or candidate run.
"""
from __future__ import annotations

import contextlib

import numba as nb
import numpy as np

from .belief import Belief
from .curve import looks_curve as _looks_curve
from .looks import Looks, path_looks
from .masses import n_cols
from .path import decode_args, decode_looks_into
from .problem import Problem
from .sweep import fixed_set, looks_j, looks_j_cs, new_workspace, no_fixed, prefix_sums, row_prefix_sums, run_capacity


@nb.njit(cache=True, parallel=True)
def _population_fitness(n_threads, n, genes, dargs, t_start, dt, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy,
                        fixed, run_cap, out):
    """J(A + looks of each gene row) into ``out``, decoding and evaluating the first n looks only
    (the later ones can reach no cell, :func:`reachable_looks`).

    One workspace per thread (``numba.get_thread_id``), allocated once per call; the rows go
    in chunks of CHUNK, handed out one at a time (numba's parallel chunk size 1, set by the
    caller), so that slow and fast paths, and a thread the machine preempts, spread evenly.
    A chunk's J values do not depend on the thread that computes them.
    """
    n_pop = genes.shape[0]
    nx = n_cols(mass_x)
    ny = mass_y.shape[0]
    workspaces = [new_workspace(n, nx, ny, run_cap) for _ in range(n_threads)]
    looks = np.empty((n_threads, 5, n))  # per thread: x, y, psi, cos psi, sin psi
    t = np.empty(n)
    for k in range(n):  # look k + 1 at t_start + (k + 1) dt, as path_looks
        t[k] = t_start + (k + 1.0) * dt
    n_chunks = (n_pop + CHUNK - 1) // CHUNK
    for c in nb.prange(n_chunks):
        tid = nb.get_thread_id()
        ws = workspaces[tid]
        x = looks[tid, 0]
        y = looks[tid, 1]
        psi = looks[tid, 2]
        cos_psi = looks[tid, 3]
        sin_psi = looks[tid, 4]
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n_pop)):
            decode_looks_into(genes[p, :2 * n], dargs[0], dargs[1], dargs[2], dargs[3], dargs[4], dargs[5], dargs[6],
                              dargs[7], x, y, psi, cos_psi, sin_psi)
            out[p] = looks_j_cs(x, y, psi, cos_psi, sin_psi, np.bool_(True), t, geom, p_d, mass_x, cum_x, mass_y, cell,
                                vx, vy, fixed, ws)
    return out


#: individuals per chunk of :func:`_population_fitness`
CHUNK = 8


@contextlib.contextmanager
def chunks_one_at_a_time():
    """numba's parallel chunk size 1 for the block (the population kernels hand out their own
    chunks of CHUNK rows, one at a time, so that slow and fast rows spread over the threads)."""
    before = nb.set_parallel_chunksize(1)
    try:
        yield
    finally:
        nb.set_parallel_chunksize(before)


def reachable_looks(problem: Problem) -> int:
    """How many of the paper's looks (k = 1..N, at t_start + k dt) can cover a cell at all.

    Waypoints stay in the area, footprints within max(r1, r2) of their waypoint; look k sees
    the initial belief's grid moved back by the drift v t_k. Once that shift exceeds the area
    plus the footprint's reach on either axis, no look at that time or later covers a cell,
    whatever the path: they add nothing to J and need not be decoded.
    """
    fp = problem.footprint
    reach = max(fp.r1, fp.r2) * (1.0 + 1e-9) + 1e-6 + problem.cell_m  # as runs.reaches_grid, with a cell to spare
    nx, ny = problem.grid_shape
    vx, vy = (float(v) for v in problem.target_velocity_xy_mps)
    for k in range(1, problem.looks + 1):
        t = problem.t_start_s + k * problem.dt_s
        sx, sy = vx * t, vy * t
        if (sx > problem.width_m + reach or -sx > nx * problem.cell_m + reach
                or sy > problem.height_m + reach or -sy > ny * problem.cell_m + reach):
            return k - 1
    return problem.looks


def runs_per_look(problem: Problem) -> float:
    """About how many runs (grid rows) one look's footprint spans: the wider of its depth d2 - d1
    and its far edge w2, in cells, plus one. The cost of one J is proportional to looks x this
    (the per-look setup and the decoding add a little per look, whatever the cell size)."""
    fp = problem.footprint
    return max(fp.d2 - fp.d1, fp.w2) / problem.cell_m + 1.0


class FastEvaluator:
    """Fitness of looks and paths of one problem; J in [0, 1].

    fixed: looks already taken (or planned for other vehicles), counted in every J:
    ``looks_fitness(B)`` is J(A + B). A problem with a prior of regions (``problem.regions``,
    :mod:`pde_search.model.prior`) is scored on its (ny, nx) mass grid, or on ``mass`` when given
    (one region's own belief, for the report): ``mass_x`` is then that grid, ``cum_x`` its per-row
    prefix sums and ``mass_y`` ones (:mod:`pde_search.model.masses`). ``evaluations`` counts the J and
    curve evaluations.
    Holds only 1-D arrays for a Gaussian (O(map side) memory); not for concurrent use from several Python
    threads (its scratch arrays are reused), :meth:`population_fitness` is parallel inside.
    """

    def __init__(self, problem: Problem, fixed: Looks | None = None, mass: np.ndarray | None = None):
        if problem.scenarios:  # its sigma and velocity are only the mixture's reference
            raise ValueError("a mixture target's J is the weighted sum over its scenarios: use "
                             "pde_search.model.mixture.make_evaluator(problem), not FastEvaluator")
        self.problem = problem
        if problem.regions or mass is not None:  # a prior of regions: the (ny, nx) grid (model/masses.py)
            from .prior import RegionBelief

            belief = RegionBelief(problem)
            grid = belief.grid() if mass is None else np.ascontiguousarray(mass, dtype=np.float64)
            self.mass_x = grid
            self.mass_y = np.ones(grid.shape[0])
            self.cum_x = row_prefix_sums(grid)
        else:
            belief = Belief(problem)
            self.mass_x = belief.mass_x
            self.mass_y = belief.mass_y
            self.cum_x = prefix_sums(self.mass_x)
        self.nx, self.ny = belief.nx, belief.ny
        self.cell = float(problem.cell_m)
        self.vx, self.vy = belief.velocity_xy
        n = problem.looks
        fp = problem.footprint
        self.geom = np.ascontiguousarray(np.tile([fp.r1, fp.delta1, fp.r2, fp.delta2], (n, 1)))
        self.p_d = np.full(n, float(problem.detection_probability))
        self.t_start = float(problem.t_start_s)
        self.dt = float(problem.dt_s)
        self.dargs = np.array(decode_args(problem), dtype=np.float64)
        self.run_cap = run_capacity(n, max(fp.r1, fp.r2), self.cell, self.ny)
        self.n_reachable = reachable_looks(problem)
        self.fixed_looks = fixed if fixed is not None else Looks.empty()
        if len(self.fixed_looks):
            a = self.fixed_looks
            self.fixed = fixed_set(a.x_m, a.y_m, a.psi_rad, a.t_s, a.geom, a.p_d, self.mass_x, self.cum_x, self.mass_y,
                                   self.cell, self.vx, self.vy)
        else:
            self.fixed = no_fixed()
        self._ws = None
        self.evaluations = 0

    @property
    def fixed_fitness(self) -> float:
        """J(A) of the fixed looks alone (0 without any)."""
        return float(self.fixed[-1])

    def _args(self, looks: Looks) -> tuple:
        return (looks.x_m, looks.y_m, looks.psi_rad, looks.t_s, looks.geom, looks.p_d, self.mass_x)

    def _workspace(self, looks: Looks):
        n = len(looks)
        if self._ws is None or self._ws[0].shape[0] < n:
            n = max(n, self.problem.looks)
            r_max = float(np.max(looks.geom[:, [0, 2]])) if len(looks) else 0.0
            cap = run_capacity(n, max(r_max, self.problem.footprint.r2), self.cell, self.ny)
            self._ws = new_workspace(n, self.nx, self.ny, cap)
        return self._ws

    # ------------------------------------------------------------------ looks
    def looks_fitness(self, looks: Looks) -> float:
        """J(A + looks) by the run sweep."""
        self.evaluations += 1
        return float(looks_j(*self._args(looks), self.cum_x, self.mass_y, self.cell, self.vx, self.vy, self.fixed,
                             self._workspace(looks)))

    def looks_curve(self, looks: Looks) -> np.ndarray:
        """J(A + the first k looks in time order), k = 1..n (the cumulative detection curve)."""
        looks = looks.by_time()
        out = np.empty(len(looks))
        _looks_curve(*self._args(looks), self.mass_y, self.cell, self.vx, self.vy, self.fixed, out)
        self.evaluations += 1
        return out

    # ------------------------------------------------------------------ paths
    def curve(self, xs, ys, psis) -> np.ndarray:
        """P_1..P_N for waypoints 0..N (arrays of length N+1): the paper's looks (``path_looks``)."""
        return self.looks_curve(path_looks(self.problem, xs, ys, psis))

    def path_fitness(self, xs, ys, psis) -> float:
        """J of the paper's looks of waypoints 0..N, by the run sweep (bit-identical to
        :meth:`population_fitness` of the genes that decode to them)."""
        return self.looks_fitness(path_looks(self.problem, xs, ys, psis))

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        """J for each row of a (P, 2N) gene array, in parallel."""
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = np.empty(genes.shape[0])
        if genes.shape[0]:
            with chunks_one_at_a_time():
                _population_fitness(nb.get_num_threads(), self.n_reachable, genes, self.dargs, self.t_start, self.dt,
                                    self.geom, self.p_d, self.mass_x, self.cum_x, self.mass_y, self.cell, self.vx,
                                    self.vy, self.fixed, self.run_cap, out)
        self.evaluations += genes.shape[0]
        return out
