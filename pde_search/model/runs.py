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

Per look the setup is done once (:func:`prepare_looks`): the polygon's vertices (the same
formula as :meth:`pde_search.model.looks.Looks.polygon`), the lines' constants and the rows
it can reach; :func:`reaches_grid` first rejects, without trigonometry, looks whose
footprint cannot reach the grid (after the drift, most looks of a long sortie may lie
beyond the map). A run then costs one multiply-add per edge and two roundings
(:func:`run_ends`), whatever the number of cells it holds.

All functions are numba ``@njit(cache=True)`` and take plain arrays and scalars, so other
njit code can call them. The hot helpers take scalars only: a numba call that passes an
array costs two atomic reference-count updates per array, more than the run itself.

Per-look table ``F`` (float64, ``LOOK_F`` columns), written by :func:`prepare_looks`:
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
def body_corners(r1, delta1, r2, delta2):
    """(f1, l1, f2, l2): the footprint's corners in the camera's frame, forward and left (m)."""
    return r1 * math.cos(delta1), r1 * math.sin(delta1), r2 * math.cos(delta2), r2 * math.sin(delta2)


@nb.njit(cache=True)
def footprint_vertices(x, y, c, s, f1, l1, f2, l2):
    """Corners A, B, C, D (counter-clockwise) of a footprint with body corners (f1, l1, f2, l2) at
    nadir (x, y) facing psi, c = cos psi, s = sin psi: the arithmetic of
    :func:`pde_search.model.camera.footprint_corners` (and so of the reference), operation for
    operation. Returns (ax, bx, cx, dx, ay, by, cy, dy) in metres."""
    return (x + (f1 * c + l1 * s), x + (f2 * c + l2 * s), x + (f2 * c - l2 * s), x + (f1 * c - l1 * s),
            y + (f1 * s - l1 * c), y + (f2 * s - l2 * c), y + (f2 * s + l2 * c), y + (f1 * s + l1 * c))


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
def prepare_looks_cs(x, y, psi, cos_psi, sin_psi, have_cs, t, geom, p_d, cell, nx, ny, vx, vy, F, J0, J1, lq,
                     isq, compact):
    """:func:`prepare_looks` given cos psi and sin psi of every look (have_cs; else computed)."""
    n = x.shape[0]
    inv_cell = 1.0 / cell  # rounding of the line constants is covered by the settle tolerance
    n_live = 0
    jmin = ny
    jmax = -1
    mixed = False
    q0 = 1.0
    g0 = g1 = g2 = g3 = math.nan  # the footprint whose body corners are at hand
    f1 = l1 = f2 = l2 = 0.0
    for k in range(n):
        m = n_live if compact else k
        if not compact:
            J0[k] = 0
            J1[k] = -1
        r1 = geom[k, 0]
        r2 = geom[k, 2]
        if not reaches_grid(x[k], y[k], t[k], r1, r2, cell, nx, ny, vx, vy):
            continue
        sx = vx * t[k]
        sy = vy * t[k]
        F[m, 0] = sx
        F[m, 1] = sy
        if not (geom[k, 0] == g0 and geom[k, 1] == g1 and geom[k, 2] == g2 and geom[k, 3] == g3):
            g0, g1, g2, g3 = geom[k, 0], geom[k, 1], geom[k, 2], geom[k, 3]
            f1, l1, f2, l2 = body_corners(g0, g1, g2, g3)
        if have_cs:
            v = footprint_vertices(x[k], y[k], cos_psi[k], sin_psi[k], f1, l1, f2, l2)
        else:
            v = footprint_vertices(x[k], y[k], math.cos(psi[k]), math.sin(psi[k]), f1, l1, f2, l2)
        for e in range(8):
            F[m, 2 + e] = v[e]
        ymin = min(min(v[4], v[5]), min(v[6], v[7]))
        ymax = max(max(v[4], v[5]), max(v[6], v[7]))
        j0 = max(int(math.floor(min(max((ymin - sy) * inv_cell - 0.5, -1.0), ny + 1.0))), 0)
        j1 = min(int(math.ceil(min(max((ymax - sy) * inv_cell - 0.5, -2.0), ny + 1.0))), ny - 1)
        if j0 > j1:
            continue
        scale = 0.0
        n_left = 0
        n_right = 0
        for e in range(4):
            f = (e + 1) % 4
            ax = v[e]
            ay = v[4 + e]
            ex = v[f] - ax
            ey = v[4 + f] - ay
            p = (ax - sx) * inv_cell - 0.5
            F[m, 10 + e] = -math.inf
            F[m, 14 + e] = 0.0
            F[m, 18 + e] = -math.inf
            F[m, 22 + e] = 0.0
            F[m, 26 + e] = 0.0
            if ey < 0.0:  # left bound: covered where column >= u
                F[m, 10 + e] = p
                F[m, 14 + e] = ex * inv_cell / ey
                if n_left < 2:
                    F[m, 32 + 3 * n_left] = ay
                    F[m, 33 + 3 * n_left] = F[m, 10 + e]
                    F[m, 34 + 3 * n_left] = F[m, 14 + e]
                n_left += 1
            elif ey > 0.0:  # right bound: covered where column <= u, stored as -u
                F[m, 18 + e] = -p
                F[m, 22 + e] = -(ex * inv_cell / ey)
                if n_right < 2:
                    F[m, 38 + 3 * n_right] = ay
                    F[m, 39 + 3 * n_right] = F[m, 18 + e]
                    F[m, 40 + 3 * n_right] = F[m, 22 + e]
                n_right += 1
            else:
                F[m, 26 + e] = ex
            scale = max(scale, abs(ax - sx) + abs(ax))
        # crossings and rounded tests agree to ~10 ulp of the coordinates' scale
        F[m, 30] = (TOL_M + 1e-13 * (scale + r2)) * inv_cell
        F[m, 31] = 1.0 if (n_left == 2 and n_right == 2) else 0.0
        q = 1.0 - p_d[k]
        if n_live == 0:
            q0 = q
        elif q != q0:
            mixed = True
        J0[m] = j0
        J1[m] = j1
        lq[m] = q
        isq[m] = 1 if q == 0.0 else 0
        jmin = min(jmin, j0)
        jmax = max(jmax, j1)
        n_live += 1
    return n_live, jmin, jmax, mixed


@nb.njit(cache=True)
def prepare_looks(x, y, psi, t, geom, p_d, cell, nx, ny, vx, vy, F, J0, J1, lq, isq, compact):
    """Set up the look table F for the looks (x, y, psi, t, geom, p_d: as in ``Looks``).

    compact: the looks that can cover a cell ("live") take rows 0, 1, ... of F in their order;
    otherwise look k takes row k and a dead look gets J0 > J1. Live row m: grid rows
    J0[m]..J1[m], lq[m] = q = 1 - P_D, isq[m] = 1 when q == 0. Returns (n_live, jmin, jmax,
    mixed), mixed True when q differs between live looks. One call for all looks: a numba call
    that passes arrays costs atomic reference counts, per call.
    """
    return prepare_looks_cs(x, y, psi, x, x, np.bool_(False), t, geom, p_d, cell, nx, ny, vx, vy, F, J0, J1, lq, isq,
                            np.bool_(compact))  # not literals: one compiled prepare_looks_cs for every caller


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
    cl = math.ceil(left)
    fr = math.floor(right)
    lo = max(int(cl), 0)
    hi = min(int(fr), nx - 1)
    dl = cl - left  # distances of the crossings to the nearest cell centres: min(d, 1 - d)
    dr = right - fr
    settle = ok & ((min(dl, 1.0 - dl) < tol) | (min(dr, 1.0 - dr) < tol))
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
    cl = math.ceil(left)
    fr = math.floor(right)
    lo = max(int(cl), 0)
    hi = min(int(fr), nx - 1)
    dl = cl - left  # distances of the crossings to the nearest cell centres: min(d, 1 - d)
    dr = right - fr
    settle = ok & ((min(dl, 1.0 - dl) < tol) | (min(dr, 1.0 - dr) < tol))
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
    j0s = np.empty(max(n, 1), np.int64)
    j1s = np.empty(max(n, 1), np.int64)
    lq = np.empty(max(n, 1))
    isq = np.empty(max(n, 1), np.int64)
    prepare_looks(x, y, psi, t, geom, np.zeros(n), cell, nx, ny, vx, vy, F, j0s, j1s, lq, isq, np.bool_(False))
    cap = 0
    for k in range(n):
        if j1s[k] >= j0s[k]:
            cap += j1s[k] - j0s[k] + 1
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
