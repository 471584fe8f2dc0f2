"""The cumulative detection curve P_1..P_N over looks in time order (SPEC section 4), for the report.

Per grid row, the runs of the looks are taken in time order and a row-local survival array
(length nx) is multiplied by ``q_k = 1 - P_D,k`` over each run; the first-detection
probability of look k gains ``mass_y[j] P_D,k sum_{i in run} mass_x[i] survival_i`` before the
multiplication. Work is proportional to looks x cells per footprint, once per plan (the
optimisers use the run sweep of :mod:`pde_search.model.sweep` for J, whose work does not
grow with the cells). With a fixed set of looks A, the row's survival starts from A's
(the segments of :func:`pde_search.model.sweep.fixed_set`) and the curve starts at J(A).
"""
from __future__ import annotations

import numba as nb
import numpy as np

from .masses import cell_mass, n_cols
from .runs import look_runs


@nb.njit(cache=True)
def looks_curve(x, y, psi, t, geom, p_d, mass_x, mass_y, cell, vx, vy, fixed, out):
    """Fill ``out[k]`` with J(A + looks[0..k]); the looks must be given in time order.

    Arguments as :func:`pde_search.model.sweep.looks_j`; ``out`` float64[n]. Returns J(A + looks).
    """
    a_row0, a_nrows, a_start, a_col, a_w, a_s, j_fixed = fixed
    nx = n_cols(mass_x)
    ny = mass_y.shape[0]
    n = x.shape[0]
    row0, start, lo, hi, look = look_runs(x, y, psi, t, geom, cell, nx, ny, vx, vy)
    p_first = np.zeros(n)
    surv = np.ones(nx)
    for r in range(start.shape[0] - 1):
        a0 = start[r]
        a1 = start[r + 1]
        if a0 == a1:
            continue
        j = row0 + r
        cmin = nx
        cmax = -1
        for i in range(a0, a1):
            cmin = min(cmin, lo[i])
            cmax = max(cmax, hi[i])
        ar = j - a_row0
        if 0 <= ar < a_nrows:  # survival under A on this row's span
            for p in range(a_start[ar], a_start[ar + 1] - 1):
                for c in range(max(a_col[p], cmin), min(a_col[p + 1], cmax + 1)):
                    surv[c] = a_s[p]
        my = mass_y[j]
        for i in range(a0, a1):
            k = look[i]
            q = 1.0 - p_d[k]
            acc = 0.0
            for c in range(lo[i], hi[i] + 1):
                acc += cell_mass(mass_x, j, c) * surv[c]
                surv[c] *= q
            p_first[k] += my * p_d[k] * acc
        for c in range(cmin, cmax + 1):
            surv[c] = 1.0
    total = j_fixed
    for k in range(n):
        total += p_first[k]
        out[k] = total
    return total
