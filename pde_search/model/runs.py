"""Runs: the cells one look covers on one grid row (SPEC section 4, the shared covering rule).

A look covers cell (i, j) when the cell centre moved by the drift ``v t`` lies in the closed
footprint polygon, every edge cross product ``(bx - ax)(py - ay) - (by - ay)(px - ax) >= 0``
(:func:`covers`, the reference's arithmetic operation for operation). On one row the covered
cells are one interval ``[lo, hi]``, a *run*: each edge's test, evaluated in floating point,
is monotone in the column (rounding is monotone), so each edge keeps a half-row and their
intersection is an interval.

How a run is found without testing its cells. For an edge with ``ey = by - ay != 0`` the
test passes on one side of the column where the row meets the edge's line,
``u = (ax - sx) / c - 0.5 + (py - ay) ex / (ey c)`` (a real-valued column index); edges going
down (``ey < 0``) bound the run on the left, edges going up on the right, and a horizontal
edge passes or fails the whole row. The run is ``[ceil(max u_left), floor(min u_right)]``:
this is the intersection of the four half-planes on the row, so rows near a vertex need no
special case. ``u`` and the rounded tests are within ~1e-11 cells of the exact crossing, so
wherever a crossing is farther than ``TOL_M`` (1e-7 m) from every cell centre the run ends
are certain; otherwise (probability ~1e-6 per run end) both ends are settled by stepping
with the exact test (:func:`settle_run`), which decides exactly as the reference does.

Per look the setup is done once (:func:`prepare_look`): the polygon's vertices (the same
formula as :meth:`pde_search.model.looks.Looks.polygon`), the lines' constants and the rows
it can reach; :func:`reaches_grid` first rejects, without trigonometry, looks whose
footprint cannot reach the grid (after the drift, most looks of a long sortie may lie
beyond the map). A run then costs one multiply-add per edge and two roundings
(:func:`run_ends`), whatever the number of cells it holds.

All functions are numba ``@njit(cache=True)`` and take plain arrays and scalars, so other
njit code can call them. The hot helpers take scalars only: a numba call that passes an
array costs two atomic reference-count updates per array, more than the run itself.

Per-look table ``F`` (float64, ``LOOK_F`` columns), written by :func:`prepare_look`:
  0 sx, 1 sy: the drift v t (m); 2-5 vertex x, 6-9 vertex y of A, B, C, D (m);
  10-13 left lines PL_e, 14-17 SL_e (u = PL + (py - ay) SL; -inf, 0 for other edges);
  18-21 right lines PR_e, 22-25 SR_e (-u, so that min u = -max(-u)); 26-29 XF_e = ex for
  horizontal edges (0 for others; the row passes when XF (py - ay) >= 0); 30 tolerance (cells);
  31 1.0 when the polygon has two left edges, two right edges and no horizontal one (nearly
  every footprint), then 32-37 the two left lines (ay, PL, SL) x 2 and 38-43 the two right
  lines (ay, PR, SR) x 2, for :func:`run_ends_2x2`.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

#: a run end whose crossing lies within this distance (m) of a cell centre is settled exactly
TOL_M = 1e-7
#: columns of the per-look table F
LOOK_F = 44


@nb.njit(cache=True)
def footprint_vertices(x, y, psi, r1, delta1, r2, delta2):
    """Corners A, B, C, D (counter-clockwise) of the footprint of a camera at nadir (x, y) facing
    psi (rad, CCW from east), in the polar form of eq. 5; the same arithmetic as ``Looks.polygon``.
    Returns (ax, bx, cx, dx, ay, by, cy, dy) in metres."""
    return (x + r1 * math.cos(psi - delta1), x + r2 * math.cos(psi - delta2),
            x + r2 * math.cos(psi + delta2), x + r1 * math.cos(psi + delta1),
            y + r1 * math.sin(psi - delta1), y + r2 * math.sin(psi - delta2),
            y + r2 * math.sin(psi + delta2), y + r1 * math.sin(psi + delta1))


@nb.njit(cache=True)
def covers(F, k, px, py):
    """The shared rule: is the point (px, py) in the closed polygon of look row ``k`` of F?"""
    for e in range(4):
        f = (e + 1) % 4
        ax = F[k, 2 + e]
        ay = F[k, 6 + e]
        if not ((F[k, 2 + f] - ax) * (py - ay) - (F[k, 6 + f] - ay) * (px - ax) >= 0.0):
            return False
    return True


@nb.njit(cache=True)
def reaches_grid(x, y, t, r1, r2, cell, nx, ny, vx, vy):
    """False when the footprint (within max(r1, r2) of the nadir), moved back by the drift
    v t, certainly reaches no cell of the nx x ny grid."""
    reach = max(r1, r2) * (1.0 + 1e-9) + 1e-6
    gx = x - vx * t
    gy = y - vy * t
    return not (gx + reach < 0.0 or gx - reach > nx * cell or gy + reach < 0.0 or gy - reach > ny * cell)


@nb.njit(cache=True)
def prepare_look(x, y, psi, t, r1, delta1, r2, delta2, cell, ny, vx, vy, F, k):
    """Fill row ``k`` of the look table for one look; return the grid rows (j0, j1) it may cover.

    x, y (m), psi (rad), t (s after last seen); r1, delta1, r2, delta2 its footprint; cell (m),
    ny the number of rows; vx, vy the drift (m/s). j0 > j1 when no row can be covered.
    """
    sx = vx * t
    sy = vy * t
    F[k, 0] = sx
    F[k, 1] = sy
    v = footprint_vertices(x, y, psi, r1, delta1, r2, delta2)
    for e in range(8):
        F[k, 2 + e] = v[e]
    ymin = min(min(v[4], v[5]), min(v[6], v[7]))
    ymax = max(max(v[4], v[5]), max(v[6], v[7]))
    j0 = max(int(math.floor(min(max((ymin - sy) / cell - 0.5, -1.0), ny + 1.0))), 0)
    j1 = min(int(math.ceil(min(max((ymax - sy) / cell - 0.5, -2.0), ny + 1.0))), ny - 1)
    scale = 0.0
    for e in range(4):
        f = (e + 1) % 4
        ax = v[e]
        ay = v[4 + e]
        ex = v[f] - ax
        ey = v[4 + f] - ay
        p = (ax - sx) / cell - 0.5
        F[k, 10 + e] = -math.inf
        F[k, 14 + e] = 0.0
        F[k, 18 + e] = -math.inf
        F[k, 22 + e] = 0.0
        F[k, 26 + e] = 0.0
        if ey < 0.0:  # left bound: covered where column >= u
            F[k, 10 + e] = p
            F[k, 14 + e] = ex / (ey * cell)
        elif ey > 0.0:  # right bound: covered where column <= u, stored as -u
            F[k, 18 + e] = -p
            F[k, 22 + e] = -(ex / (ey * cell))
        else:
            F[k, 26 + e] = ex
        scale = max(scale, abs(ax - sx) + abs(ax))
    # crossings and rounded tests agree to ~10 ulp of the coordinates' scale
    F[k, 30] = (TOL_M + 1e-13 * (scale + r2)) / cell
    n_left = 0
    n_right = 0
    for e in range(4):
        ey = v[4 + (e + 1) % 4] - v[4 + e]
        if ey < 0.0:
            if n_left < 2:
                F[k, 32 + 3 * n_left] = v[4 + e]
                F[k, 33 + 3 * n_left] = F[k, 10 + e]
                F[k, 34 + 3 * n_left] = F[k, 14 + e]
            n_left += 1
        elif ey > 0.0:
            if n_right < 2:
                F[k, 38 + 3 * n_right] = v[4 + e]
                F[k, 39 + 3 * n_right] = F[k, 18 + e]
                F[k, 40 + 3 * n_right] = F[k, 22 + e]
            n_right += 1
    F[k, 31] = 1.0 if (n_left == 2 and n_right == 2) else 0.0
    return j0, j1


@nb.njit(cache=True, inline="always")
def run_ends(py, nx, tol, ay0, ay1, ay2, ay3, pl0, pl1, pl2, pl3, sl0, sl1, sl2, sl3,
             pr0, pr1, pr2, pr3, sr0, sr1, sr2, sr3, xf0, xf1, xf2, xf3):
    """Candidate run (lo, hi) on the row at height py (m), and whether its ends must be settled
    exactly (a crossing within the tolerance of a cell centre). lo > hi: no cell covered.

    Scalars only and no branches (see the module docstring), so that a loop over the rows of
    one look vectorises.
    """
    d0 = py - ay0
    d1 = py - ay1
    d2 = py - ay2
    d3 = py - ay3
    left = max(max(pl0 + d0 * sl0, pl1 + d1 * sl1), max(pl2 + d2 * sl2, pl3 + d3 * sl3))
    right = -max(max(pr0 + d0 * sr0, pr1 + d1 * sr1), max(pr2 + d2 * sr2, pr3 + d3 * sr3))
    # a horizontal edge passes or fails the whole row; far apart crossings leave no cell
    ok = ((xf0 * d0 >= 0.0) & (xf1 * d1 >= 0.0)) & ((xf2 * d2 >= 0.0) & (xf3 * d3 >= 0.0)) & (left <= right + 1.0)
    left = min(max(left, -1.5), nx + 0.5)
    right = min(max(right, -1.5), nx + 0.5)
    lo = max(int(math.ceil(left)), 0)
    hi = min(int(math.floor(right)), nx - 1)
    settle = ok & ((abs(left - math.floor(left + 0.5)) < tol) | (abs(right - math.floor(right + 0.5)) < tol))
    lo = lo if ok else 1
    hi = hi if ok else 0
    return lo, hi, settle


@nb.njit(cache=True, inline="always")
def run_ends_2x2(py, nx, tol, al0, pl0, sl0, al1, pl1, sl1, ar0, pr0, sr0, ar1, pr1, sr1):
    """:func:`run_ends` for a polygon of two left and two right edges (no horizontal edge): the
    same lines and arithmetic, without the edges that cannot bound the row."""
    left = max(pl0 + (py - al0) * sl0, pl1 + (py - al1) * sl1)
    right = -max(pr0 + (py - ar0) * sr0, pr1 + (py - ar1) * sr1)
    ok = left <= right + 1.0
    left = min(max(left, -1.5), nx + 0.5)
    right = min(max(right, -1.5), nx + 0.5)
    lo = max(int(math.ceil(left)), 0)
    hi = min(int(math.floor(right)), nx - 1)
    settle = ok & ((abs(left - math.floor(left + 0.5)) < tol) | (abs(right - math.floor(right + 0.5)) < tol))
    lo = lo if ok else 1
    hi = hi if ok else 0
    return lo, hi, settle


@nb.njit(cache=True)
def settle_run(F, k, lo, hi, py, cell, nx):
    """Exact ends of a run whose candidate ends (lo, hi) are at most one cell off: step with
    the shared rule :func:`covers` (the reference's decision for each cell)."""
    sx = F[k, 0]
    while lo > 0 and covers(F, k, (lo - 1 + 0.5) * cell + sx, py):
        lo -= 1
    while lo <= hi and not covers(F, k, (lo + 0.5) * cell + sx, py):
        lo += 1
    while hi < nx - 1 and covers(F, k, (hi + 1 + 0.5) * cell + sx, py):
        hi += 1
    while hi >= lo and not covers(F, k, (hi + 0.5) * cell + sx, py):
        hi -= 1
    return lo, hi


@nb.njit(cache=True)
def row_run(F, k, j, cell, nx):
    """The run (lo, hi) of look row ``k`` of F on grid row j (lo > hi: no cell covered)."""
    py = (j + 0.5) * cell + F[k, 1]
    lo, hi, settle = run_ends(py, nx, F[k, 30], F[k, 6], F[k, 7], F[k, 8], F[k, 9],
                              F[k, 10], F[k, 11], F[k, 12], F[k, 13], F[k, 14], F[k, 15], F[k, 16], F[k, 17],
                              F[k, 18], F[k, 19], F[k, 20], F[k, 21], F[k, 22], F[k, 23], F[k, 24], F[k, 25],
                              F[k, 26], F[k, 27], F[k, 28], F[k, 29])
    if settle:
        lo, hi = settle_run(F, k, lo, hi, py, cell, nx)
    return lo, hi


@nb.njit(cache=True)
def look_runs(x, y, psi, t, geom, cell, nx, ny, vx, vy):
    """All runs of the looks, grouped by grid row, in look order within a row.

    Returns (row0, start, lo, hi, look): the runs of grid row ``row0 + r`` are
    ``start[r]:start[r + 1]``; ``look`` is the index of each run's look. Work and memory are
    proportional to the number of runs (for the curve and for a fixed set of looks, computed
    once; the sweep in :mod:`pde_search.model.sweep` never stores runs).
    """
    n = x.shape[0]
    F = np.empty((max(n, 1), LOOK_F))
    j0s = np.zeros(n, np.int64)
    j1s = np.full(n, -1, np.int64)
    cap = 0
    for k in range(n):
        if not reaches_grid(x[k], y[k], t[k], geom[k, 0], geom[k, 2], cell, nx, ny, vx, vy):
            continue
        j0, j1 = prepare_look(x[k], y[k], psi[k], t[k], geom[k, 0], geom[k, 1], geom[k, 2], geom[k, 3],
                              cell, ny, vx, vy, F, k)
        j0s[k] = j0
        j1s[k] = j1
        if j1 >= j0:
            cap += j1 - j0 + 1
    r_row = np.empty(cap, np.int64)
    r_lo = np.empty(cap, np.int64)
    r_hi = np.empty(cap, np.int64)
    r_look = np.empty(cap, np.int64)
    m = 0
    row_min = ny
    row_max = -1
    for k in range(n):
        for j in range(j0s[k], j1s[k] + 1):
            lo, hi = row_run(F, k, j, cell, nx)
            if lo > hi:
                continue
            r_row[m] = j
            r_lo[m] = lo
            r_hi[m] = hi
            r_look[m] = k
            m += 1
            row_min = min(row_min, j)
            row_max = max(row_max, j)
    if m == 0:
        return 0, np.zeros(1, np.int64), r_lo[:0].copy(), r_hi[:0].copy(), r_look[:0].copy()
    n_rows = row_max - row_min + 1
    start = np.zeros(n_rows + 1, np.int64)
    for r in range(m):
        start[r_row[r] - row_min + 1] += 1
    for r in range(n_rows):
        start[r + 1] += start[r]
    fill = start[:-1].copy()
    lo_s = np.empty(m, np.int64)
    hi_s = np.empty(m, np.int64)
    look_s = np.empty(m, np.int64)
    for r in range(m):  # stable: looks stay in their order within a row
        b = r_row[r] - row_min
        lo_s[fill[b]] = r_lo[r]
        hi_s[fill[b]] = r_hi[r]
        look_s[fill[b]] = r_look[r]
        fill[b] += 1
    return row_min, start, lo_s, hi_s, look_s
