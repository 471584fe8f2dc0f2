"""Fast fitness evaluator (numba), SPEC section 4.

Work per path is proportional to looks x cells per footprint and memory to the map
side, never to the map area: each look's footprint, moved back by the target drift
into the initial-belief frame, is cut into one run of covered cells per grid row;
runs are grouped by row, and a row-local coverage counter (length nx) gives the
number of earlier looks that covered each cell. With constant P_D = 1 - q, a look
that covers a cell already seen n times adds ``mass * P_D * q**n`` to the detection
probability of that look.

The covering rule is the one every evaluator shares: cell (i, j) is covered by
look k when its centre moved by k v dt lies in the closed footprint polygon F_k;
the point-in-polygon test is the same arithmetic as in :mod:`pde_search.model.reference`.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from .belief import Belief
from .path import decode_args, decode_into
from .problem import Problem


@nb.njit(cache=True)
def _covers(t0, t1, t2, t3, e0, e1, e2, e3, a0, a1, a2, a3, px):
    """Point-in-closed-polygon test on one row.

    The cross product of edge e and the point, (bx - ax) * (py - ay) - (by - ay) * (px - ax),
    must be >= 0 on every edge; t_e = (bx - ax) * (py - ay) is the row's constant part,
    e_e = by - ay and a_e = ax.
    """
    return (t0 - e0 * (px - a0) >= 0.0 and t1 - e1 * (px - a1) >= 0.0
            and t2 - e2 * (px - a2) >= 0.0 and t3 - e3 * (px - a3) >= 0.0)


@nb.njit(cache=True)
def footprint_vertices(x, y, psi, r1, delta1, r2, delta2, vx, vy):
    """Corners A, B, C, D of the footprint of a UAV at (x, y) heading psi (rad)."""
    vx[0] = x + r1 * math.cos(psi - delta1)
    vy[0] = y + r1 * math.sin(psi - delta1)
    vx[1] = x + r2 * math.cos(psi - delta2)
    vy[1] = y + r2 * math.sin(psi - delta2)
    vx[2] = x + r2 * math.cos(psi + delta2)
    vy[2] = y + r2 * math.sin(psi + delta2)
    vx[3] = x + r1 * math.cos(psi + delta1)
    vy[3] = y + r1 * math.sin(psi + delta1)


@nb.njit(cache=True)
def detection_curve(xs, ys, psis, geom, mass_x, mass_y, shift0_x, shift0_y, shift_x, shift_y, cell, p_d, curve):
    """Fill ``curve[k-1]`` with P_k, the cumulative detection probability after look k.

    xs, ys, psis: waypoints 0..N (m, rad); geom = (r1, delta1, r2, delta2);
    mass_x (nx,), mass_y (ny,): separable cell masses; shift0_x/y: target drift at the
    mission start, v * t_start (m); shift_x/y: target drift per look, v * dt (m); cell: cell side (m); p_d: detection probability per look.
    Returns J = P_N.
    """
    n_looks = xs.shape[0] - 1
    nx = mass_x.shape[0]
    ny = mass_y.shape[0]
    r1, delta1, r2, delta2 = geom[0], geom[1], geom[2], geom[3]
    q = 1.0 - p_d
    max_rows = int(2.0 * r2 / cell) + 4
    cap = n_looks * max_rows
    run_row = np.empty(cap, np.int64)
    run_lo = np.empty(cap, np.int64)
    run_hi = np.empty(cap, np.int64)
    run_look = np.empty(cap, np.int64)
    vx = np.empty(4)
    vy = np.empty(4)
    n_runs = 0
    row_min = ny
    row_max = -1
    ex = np.empty(4)  # edge vectors B - A of the 4 edges
    ey = np.empty(4)
    t = np.empty(4)  # per row: ex * (py - ay)
    for k in range(1, n_looks + 1):
        footprint_vertices(xs[k], ys[k], psis[k], r1, delta1, r2, delta2, vx, vy)
        for e in range(4):
            ex[e] = vx[(e + 1) % 4] - vx[e]
            ey[e] = vy[(e + 1) % 4] - vy[e]
        sx = shift0_x + k * shift_x
        sy = shift0_y + k * shift_y
        ymin = min(min(vy[0], vy[1]), min(vy[2], vy[3]))
        ymax = max(max(vy[0], vy[1]), max(vy[2], vy[3]))
        j0 = max(int(math.floor((ymin - sy) / cell - 0.5)), 0)
        j1 = min(int(math.ceil((ymax - sy) / cell - 0.5)), ny - 1)
        for j in range(j0, j1 + 1):
            py = (j + 0.5) * cell + sy
            # approximate run from the edges' crossings of this row ...
            xl = math.inf
            xr = -math.inf
            for e in range(4):
                ay = vy[e]
                t[e] = ex[e] * (py - ay)
                by = ay + ey[e]
                if (ay <= py <= by) or (by <= py <= ay):
                    if ey[e] == 0.0:
                        xl = min(xl, min(vx[e], vx[e] + ex[e]))
                        xr = max(xr, max(vx[e], vx[e] + ex[e]))
                    else:
                        xe = vx[e] + (py - ay) * ex[e] / ey[e]
                        xl = min(xl, xe)
                        xr = max(xr, xe)
            if xl > xr:
                continue
            row = (t[0], t[1], t[2], t[3], ey[0], ey[1], ey[2], ey[3], vx[0], vx[1], vx[2], vx[3])
            lo = max(int(math.ceil((xl - sx) / cell - 0.5)), 0)
            hi = min(int(math.floor((xr - sx) / cell - 0.5)), nx - 1)
            # ... whose ends are then settled by the shared point-in-polygon rule,
            # cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= 0 on every edge
            while lo > 0 and _covers(*row, (lo - 1 + 0.5) * cell + sx):
                lo -= 1
            while lo <= hi and not _covers(*row, (lo + 0.5) * cell + sx):
                lo += 1
            while hi < nx - 1 and _covers(*row, (hi + 1 + 0.5) * cell + sx):
                hi += 1
            while hi >= lo and not _covers(*row, (hi + 0.5) * cell + sx):
                hi -= 1
            if lo > hi:
                continue
            run_row[n_runs] = j
            run_lo[n_runs] = lo
            run_hi[n_runs] = hi
            run_look[n_runs] = k
            n_runs += 1
            row_min = min(row_min, j)
            row_max = max(row_max, j)

    p_first = np.zeros(n_looks + 1)  # p_first[k]: first-detection probability at look k
    if n_runs > 0:
        # stable counting sort of the runs by row (keeps looks in ascending order)
        n_rows = row_max - row_min + 1
        start = np.zeros(n_rows + 1, np.int64)
        for r in range(n_runs):
            start[run_row[r] - row_min + 1] += 1
        for r in range(n_rows):
            start[r + 1] += start[r]
        fill = start[:-1].copy()
        order = np.empty(n_runs, np.int64)
        for r in range(n_runs):
            b = run_row[r] - row_min
            order[fill[b]] = r
            fill[b] += 1
        qpow = np.empty(n_looks + 1)
        qpow[0] = 1.0
        for m in range(1, n_looks + 1):
            qpow[m] = qpow[m - 1] * q
        count = np.zeros(nx, np.int32)
        for b in range(n_rows):
            a0 = start[b]
            a1 = start[b + 1]
            if a0 == a1:
                continue
            my = mass_y[b + row_min] * p_d
            cmin = nx
            cmax = -1
            for t in range(a0, a1):
                r = order[t]
                acc = 0.0
                for i in range(run_lo[r], run_hi[r] + 1):
                    acc += mass_x[i] * qpow[count[i]]
                    count[i] += 1
                p_first[run_look[r]] += my * acc
                cmin = min(cmin, run_lo[r])
                cmax = max(cmax, run_hi[r])
            for i in range(cmin, cmax + 1):
                count[i] = 0
    total = 0.0
    for k in range(1, n_looks + 1):
        total += p_first[k]
        curve[k - 1] = total
    return total


@nb.njit(cache=True, parallel=True)
def _population_fitness(genes, dargs, geom, mass_x, mass_y, shift0_x, shift0_y, shift_x, shift_y, cell, p_d, out):
    n_pop = genes.shape[0]
    n_looks = genes.shape[1] // 2
    for p in nb.prange(n_pop):
        xs = np.empty(n_looks + 1)
        ys = np.empty(n_looks + 1)
        psis = np.empty(n_looks + 1)
        curve = np.empty(n_looks)
        decode_into(genes[p], dargs[0], dargs[1], dargs[2], dargs[3], dargs[4], dargs[5], dargs[6], dargs[7],
                    xs, ys, psis)
        out[p] = detection_curve(xs, ys, psis, geom, mass_x, mass_y, shift0_x, shift0_y, shift_x, shift_y, cell,
                                 p_d, curve)
    return out


class FastEvaluator:
    """Fitness of paths of one problem; J = P_N in [0, 1].

    Holds only 1-D arrays (O(map side) memory). ``population_fitness`` evaluates
    many gene vectors in parallel on numba's thread pool (``numba.set_num_threads``).
    """

    def __init__(self, problem: Problem):
        self.problem = problem
        belief = Belief(problem)
        self.mass_x = belief.mass_x
        self.mass_y = belief.mass_y
        fp = problem.footprint
        self.geom = np.array([fp.r1, fp.delta1, fp.r2, fp.delta2])
        self.shift_x = float(problem.target_velocity_xy_mps[0] * problem.dt_s)
        self.shift_y = float(problem.target_velocity_xy_mps[1] * problem.dt_s)
        self.shift0_x = float(problem.target_velocity_xy_mps[0] * problem.t_start_s)
        self.shift0_y = float(problem.target_velocity_xy_mps[1] * problem.t_start_s)
        self.p_d = float(problem.detection_probability)
        self.cell = float(problem.cell_m)
        self.dargs = np.array(decode_args(problem), dtype=np.float64)
        self.evaluations = 0

    def curve(self, xs, ys, psis) -> np.ndarray:
        """P_1..P_N for waypoints 0..N (arrays of length N+1)."""
        xs, ys, psis = (np.ascontiguousarray(a, dtype=np.float64) for a in (xs, ys, psis))
        out = np.empty(len(xs) - 1)
        detection_curve(xs, ys, psis, self.geom, self.mass_x, self.mass_y, self.shift0_x, self.shift0_y,
                        self.shift_x, self.shift_y, self.cell, self.p_d, out)
        self.evaluations += 1
        return out

    def path_fitness(self, xs, ys, psis) -> float:
        c = self.curve(xs, ys, psis)
        return float(c[-1]) if len(c) else 0.0

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        """J for each row of a (P, 2N) gene array."""
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = np.empty(genes.shape[0])
        _population_fitness(genes, self.dargs, self.geom, self.mass_x, self.mass_y, self.shift0_x, self.shift0_y,
                            self.shift_x, self.shift_y, self.cell, self.p_d, out)
        self.evaluations += genes.shape[0]
        return out
