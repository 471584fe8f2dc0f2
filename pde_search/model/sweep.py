"""J by the run sweep: work proportional to runs, never to the cells they cover (SPEC section 4).

J = sum over cells of mass_x[i] mass_y[j] (1 - survival_ij). On grid row j the runs of all
looks are intervals [lo, hi]; between consecutive run end points the survival is constant,
so each such segment [a, b) adds ``mass_y[j] (1 - survival) (C_x[b] - C_x[a])`` with C_x the
prefix sums of mass_x (:func:`prefix_sums`). First every look's runs are computed from its
edge lines (:func:`pde_search.model.runs.run_ends`, a branch-free loop over the look's rows
that the compiler vectorises); then the sweep goes row by row with the looks whose footprint
reaches the row ("active" looks, bucketed by first row):

each run marks its two end columns in a row-local bitmap (one bit per column, nx / 64 words)
and adds its coverage change there; the set bits are read in column order with trailing-zero
counts, which gives the segments without sorting (insertion-sorting the row's 2R ends
instead is 3-4x slower on the paths PDE evolves on scenario 6's map).

The paper's case (one P_D, no fixed set) has its own branch-light row loop
(:func:`_rows_one_pd`); the general loop adds a row with one run directly,
``(1 - q) (C_x[hi + 1] - C_x[lo])``. Measured on scenario 6's map, one thread: about 2-3 ns per candidate
run for the run ends, 6-7 ns per run for the sweep (bench/results/speed.md).

Survival of a segment: with one P_D for every look (the paper's case) it is q^n, n the
number of covering runs (an integer count and a table of q^n, the reference's product
bit for bit); with P_D differing between looks (several altitudes, cameras or vehicles)
it is exp(sum of log q) over the covering runs, with looks of P_D = 1 counted apart so
that their survival is exactly 0.

A fixed set of looks A (earlier sorties, other vehicles) is folded in once per evaluator
(:func:`fixed_set`): per grid row, the survival under A is piecewise constant; its weighted
prefix ``C_A(col) = sum_{i < col} mass_x[i] s_A(i)`` is stored at A's own segment ends. Then
``J(A + B) = J(A) + sum over rows of mass_y sum over B's segments (1 - s_B) (C_A(b) - C_A(a))``,
so a candidate B pays only for its own runs plus a lookup in A's segments of the rows it
reaches, not for A's runs again.

Kernel for other njit code (all ``@njit(cache=True)``, not parallel, thread-safe with one
workspace per thread; e.g. a planner decoding its own genes into looks inside ``prange``)::

    cum_x = prefix_sums(mass_x)                       # once per belief
    fixed = no_fixed()                                # or fixed_set(x, y, psi, t, geom, p_d, mass_x, cum_x,
                                                      #              mass_y, cell, vx, vy), once
    ws = new_workspace(n_looks_max, nx, ny, run_capacity(n_looks_max, r_max, cell, ny))  # per thread
    J = looks_j(x, y, psi, t, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, ws)
    J = looks_j_cs(x, y, psi, cos_psi, sin_psi, True, t, geom, p_d, ...same...)  # cos/sin at hand

    x, y, psi, t, p_d: float64[n] (m, m, rad CCW from east, s after last seen, probability);
    geom: float64[n, 4] (r1 m, delta1 rad, r2 m, delta2 rad); mass_x: float64[nx],
    cum_x: float64[nx + 1]; mass_y: float64[ny]; cell (m); vx, vy: the target drift (m/s);
    fixed: the tuple of :func:`fixed_set`. Returns J(A + looks) in [0, 1]. Looks may come in
    any order; r_max (m) bounds the footprints' corner distances max(r1, r2) (a smaller
    workspace still works: looks_j then allocates its run arrays per call). The paper's genes
    decode into such arrays with :func:`pde_search.model.path.decode_looks_into` (cos and sin
    of psi included); :func:`pde_search.model.fitness._population_fitness` is the example.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from .masses import cum_at, n_cols
from .runs import LOOK_F, look_runs, prepare_looks_cs, run_ends, run_ends_2x2, settle_run


@nb.njit(cache=True)
def prefix_sums(mass):
    """C[0] = 0, C[i] = mass[0] + ... + mass[i-1] (compensated: error ~1 ulp of C, not n ulp)."""
    n = mass.shape[0]
    out = np.empty(n + 1)
    s = 0.0
    comp = 0.0
    out[0] = 0.0
    for i in range(n):
        v = mass[i]
        t = s + v
        if abs(s) >= abs(v):
            comp += (s - t) + v
        else:
            comp += (v - t) + s
        s = t
        out[i + 1] = s + comp
    return out


def row_prefix_sums(grid: np.ndarray) -> np.ndarray:
    """(ny, nx + 1) prefix sums of each row of a (ny, nx) mass grid, each row as :func:`prefix_sums`:
    the ``cum_x`` of a belief that is not separable (:mod:`pde_search.model.masses`)."""
    grid = np.ascontiguousarray(grid, dtype=np.float64)
    out = np.empty((grid.shape[0], grid.shape[1] + 1))
    for j in range(grid.shape[0]):
        out[j] = prefix_sums(grid[j])
    return out


@nb.njit(cache=True)
def run_capacity(n_looks, r_max, cell, ny):
    """Room for the candidate runs of ``n_looks`` looks whose footprints lie within r_max (m) of
    their nadir, on cells of ``cell`` m and ny rows (a look spans at most 2 r_max / cell + 3 rows)."""
    return max(n_looks, 1) * min(ny, int(2.0 * r_max / cell) + 3)


@nb.njit(cache=True)
def new_workspace(n_looks, nx, ny, run_cap):
    """Scratch arrays for :func:`looks_j` with up to ``n_looks`` looks on an nx x ny grid and
    ``run_cap`` candidate runs (:func:`run_capacity`; more are allocated per call when needed).
    Memory ~ 300 B per look + 16 B per candidate run + 21 B per column + 8 B per row."""
    n = max(n_looks, 1)
    F = np.empty((n, LOOK_F))
    j0 = np.empty(n, np.int64)
    j1 = np.empty(n, np.int64)
    order = np.empty(n, np.int64)
    active = np.empty(n, np.int64)
    bucket = np.zeros(ny + 1, np.int64)
    dcount = np.zeros(nx + 2, np.int32)
    dcert = np.zeros(nx + 2, np.int32)
    dlog = np.zeros(nx + 2)
    bits = np.zeros((nx + 2) // 64 + 2, np.uint64)
    lq = np.empty(n)  # per live look: q = 1 - P_D, then log q when P_D differs between looks
    isq = np.empty(n, np.int64)  # per live look: 1 when P_D == 1 (certain detection)
    qpow = np.empty(n + 2)  # q^n for one common q
    om = np.empty(n + 2)  # 1 - q^n
    state = np.full(2, np.nan)  # q of the tables, their length
    rl = np.empty(max(run_cap, 1), np.int64)  # candidate runs [lo, end) of each live look, row by row
    rh = np.empty(max(run_cap, 1), np.int64)  # end = hi + 1
    rb = np.empty(n, np.int64)  # where each live look's runs start in rl, rh
    act_o = np.empty(n, np.int64)  # per active look: rb - j0
    act_j1 = np.empty(n, np.int64)  # per active look: its last row
    return (F, j0, j1, order, active, bucket, dcount, dcert, dlog, bits, lq, isq, qpow, om, state, rl, rh, rb, act_o,
            act_j1)


@nb.njit(cache=True)
def no_fixed():
    """The empty fixed set (J(A) = 0, no rows)."""
    return (0, 0, np.zeros(1, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0), 0.0)


@nb.njit(cache=True)
def _runs_into(F, n_live, J0, J1, RB, cell, nx, RL, RH):
    """The runs of each live look k on its rows J0[k]..J1[k] into RL, RH from index RB[k] (settled
    where needed): a branch-free loop over the look's rows, vectorised; unsigned store indices
    (no wraparound arithmetic); one call for all looks (array arguments cost atomics per call)."""
    for k in range(n_live):
        _one_look_runs(F, k, J0[k], J1[k], cell, nx, RL, RH, RB[k])


@nb.njit(cache=True, inline="always")
def _one_look_runs(F, k, j0, j1, cell, nx, RL, RH, b):
    sy = F[k, 1]
    tol = F[k, 30]
    ay0, ay1, ay2, ay3 = F[k, 6], F[k, 7], F[k, 8], F[k, 9]
    pl0, pl1, pl2, pl3 = F[k, 10], F[k, 11], F[k, 12], F[k, 13]
    sl0, sl1, sl2, sl3 = F[k, 14], F[k, 15], F[k, 16], F[k, 17]
    pr0, pr1, pr2, pr3 = F[k, 18], F[k, 19], F[k, 20], F[k, 21]
    sr0, sr1, sr2, sr3 = F[k, 22], F[k, 23], F[k, 24], F[k, 25]
    xf0, xf1, xf2, xf3 = F[k, 26], F[k, 27], F[k, 28], F[k, 29]
    any_settle = False
    if F[k, 31] == 1.0:  # two left and two right edges (nearly every footprint)
        al0, pl0_, sl0_, al1, pl1_, sl1_ = F[k, 32], F[k, 33], F[k, 34], F[k, 35], F[k, 36], F[k, 37]
        ar0, pr0_, sr0_, ar1, pr1_, sr1_ = F[k, 38], F[k, 39], F[k, 40], F[k, 41], F[k, 42], F[k, 43]
        for j in range(j0, j1 + 1):
            py = (j + 0.5) * cell + sy
            lo, hi, settle = run_ends_2x2(py, nx, tol, al0, pl0_, sl0_, al1, pl1_, sl1_, ar0, pr0_, sr0_, ar1, pr1_,
                                          sr1_)
            RL[np.uint64(b + j - j0)] = lo
            RH[np.uint64(b + j - j0)] = hi + 1
            any_settle |= settle
    else:
        for j in range(j0, j1 + 1):
            py = (j + 0.5) * cell + sy
            lo, hi, settle = run_ends(py, nx, tol, ay0, ay1, ay2, ay3, pl0, pl1, pl2, pl3, sl0, sl1, sl2, sl3,
                                      pr0, pr1, pr2, pr3, sr0, sr1, sr2, sr3, xf0, xf1, xf2, xf3)
            RL[np.uint64(b + j - j0)] = lo
            RH[np.uint64(b + j - j0)] = hi + 1
            any_settle |= settle
    if any_settle:  # rare: again, row by row, settling the ends that need it
        for j in range(j0, j1 + 1):
            py = (j + 0.5) * cell + sy
            lo, hi, settle = run_ends(py, nx, tol, ay0, ay1, ay2, ay3, pl0, pl1, pl2, pl3, sl0, sl1, sl2, sl3,
                                      pr0, pr1, pr2, pr3, sr0, sr1, sr2, sr3, xf0, xf1, xf2, xf3)
            if settle:
                lo, hi = settle_run(F, k, lo, hi, py, cell, nx)
                RL[b + j - j0] = lo
                RH[b + j - j0] = hi + 1


@nb.njit(cache=True)
def _rows_one_pd(jmin, jmax, n_live, J0, J1, RB, order, act_o, act_j1, RL, RH, bits, dcount, om, cum_x, mass_y, nx):
    """The row sweep of :func:`looks_j` for one P_D and no fixed set (the common case), without
    the branches of the general loop: om[0] = 0 makes uncovered segments add nothing. Indices
    are unsigned where they cannot be negative: numba then skips its wraparound arithmetic,
    20 % of this loop."""
    one = np.uint64(1)
    six = np.uint64(6)
    sixty3 = np.uint64(63)
    total = 0.0
    n_act = 0
    nxt = 0
    for j in range(jmin, jmax + 1):
        while nxt < n_live and J0[order[nxt]] == j:
            k = order[nxt]
            act_o[n_act] = RB[k] - J0[k]  # the look's run on row j is at RL[act_o + j]
            act_j1[n_act] = J1[k]
            n_act += 1
            nxt += 1
        if n_act == 0:
            continue
        keep = 0
        wmin = nx
        wmax = -1
        for a in range(n_act):
            o = act_o[np.uint64(a)]
            j1 = act_j1[np.uint64(a)]
            if j1 > j:
                act_o[np.uint64(keep)] = o
                act_j1[np.uint64(keep)] = j1
                keep += 1
            r = np.uint64(o + j)
            lo = RL[r]
            e = RH[r]
            if lo >= e:
                continue
            lu = np.uint64(lo)
            eu = np.uint64(e)
            bits[lu >> six] |= one << (lu & sixty3)
            bits[eu >> six] |= one << (eu & sixty3)
            wmin = min(wmin, lo >> 6)
            wmax = max(wmax, e >> 6)
            dcount[lu] += 1
            dcount[eu] -= 1
        n_act = keep
        if wmax < 0:  # no run on this row
            continue
        row = 0.0
        cnt = 0
        prev_c = 0.0
        for w in range(wmin, wmax + 1):
            wu = np.uint64(w)
            word = bits[wu]
            if word == 0:
                continue
            bits[wu] = 0
            base = wu << six
            while word != 0:
                col = base + trailing_zeros(word)
                word &= word - one
                c = cum_at(cum_x, j, col)
                row += om[np.uint64(cnt)] * (c - prev_c)
                prev_c = c
                cnt += dcount[col]
                dcount[col] = 0
        total += mass_y[j] * row
    return total


@nb.njit(cache=True)
def looks_j(x, y, psi, t, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, ws):
    """J(A + looks) by the run sweep (see the module docstring for the arguments)."""
    # np.bool_, not a literal False/True: one compiled looks_j_cs (and prepare_looks_cs) for every caller
    return looks_j_cs(x, y, psi, x, x, np.bool_(False), t, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, ws)


@nb.njit(cache=True)
def looks_j_cs(x, y, psi, cos_psi, sin_psi, have_cs, t, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed, ws):
    """:func:`looks_j` given cos psi and sin psi of every look when have_cs (a decoder computed
    them already: the same values, two trigonometric calls less per look)."""
    (F, J0, J1, order, active, bucket, dcount, dcert, dlog, bits, lq, isq, qpow, om, state, RL, RH, RB, act_o,
     act_j1) = ws
    a_row0, a_nrows, a_start, a_col, a_w, a_s, j_fixed = fixed
    nx = n_cols(mass_x)
    ny = mass_y.shape[0]
    n_live, jmin, jmax, mixed = prepare_looks_cs(x, y, psi, cos_psi, sin_psi, have_cs, t, geom, p_d, cell, nx, ny, vx,
                                                 vy, F, J0, J1, lq, isq, np.bool_(True))
    if n_live == 0:
        return j_fixed
    if mixed:
        for k in range(n_live):
            lq[k] = math.log(lq[k]) if isq[k] == 0 else 0.0
    elif not (state[0] == lq[0] and state[1] >= n_live + 1):  # q^n by repeated products
        q0 = lq[0]
        qpow[0] = 1.0
        om[0] = 0.0
        for m in range(1, n_live + 1):
            qpow[m] = qpow[m - 1] * q0
            om[m] = 1.0 - qpow[m]
        state[0] = q0
        state[1] = n_live + 1
    # ---- every live look's runs, look by look (a branch-free loop over its rows: vectorised)
    tot = 0
    for k in range(n_live):
        RB[k] = tot
        tot += J1[k] - J0[k] + 1
    if tot > RL.shape[0]:
        RL = np.empty(tot, np.int64)
        RH = np.empty(tot, np.int64)
    _runs_into(F, n_live, J0, J1, RB, cell, nx, RL, RH)
    # ---- bucket the live looks by first row (counting sort)
    span = jmax - jmin + 1
    for r in range(span + 1):
        bucket[r] = 0
    for k in range(n_live):
        bucket[J0[k] - jmin + 1] += 1
    for r in range(span):
        bucket[r + 1] += bucket[r]
    for k in range(n_live):
        b = J0[k] - jmin
        order[bucket[b]] = k
        bucket[b] += 1
    # ---- the row sweep
    if not mixed and a_nrows == 0:  # the paper's case: one P_D, nothing fixed
        return j_fixed + _rows_one_pd(jmin, jmax, n_live, J0, J1, RB, order, act_o, act_j1, RL, RH, bits, dcount, om,
                                      cum_x, mass_y, nx)
    one = np.uint64(1)
    total = 0.0
    n_act = 0
    nxt = 0
    for j in range(jmin, jmax + 1):
        while nxt < n_live and J0[order[nxt]] == j:
            kk = order[nxt]
            active[n_act] = kk
            act_o[n_act] = RB[kk] - J0[kk]  # the look's run on row j is at RL[act_o + j]
            act_j1[n_act] = J1[kk]
            n_act += 1
            nxt += 1
        if n_act == 0:
            continue
        ar = j - a_row0
        has_a = 0 <= ar < a_nrows and a_start[ar] < a_start[ar + 1]
        runs = 0
        keep = 0
        f_lo = 0
        f_hi = -1
        f_k = 0
        wmin = nx
        wmax = -1
        for a in range(n_act):
            k = active[a]
            o = act_o[a]
            j1 = act_j1[a]
            if j1 > j:
                active[keep] = k
                act_o[keep] = o
                act_j1[keep] = j1
                keep += 1
            lo = RL[o + j]
            hi = RH[o + j] - 1
            if lo > hi:
                continue
            runs += 1
            if runs == 1 and not has_a:  # the first run waits: a row with one run needs no sweep
                f_lo = lo
                f_hi = hi
                f_k = k
                continue
            for rep in range(2 if (runs == 2 and not has_a) else 1):
                if rep == 1:
                    lo, hi, k = f_lo, f_hi, f_k
                e = hi + 1
                bits[lo >> 6] |= one << np.uint64(lo & 63)
                bits[e >> 6] |= one << np.uint64(e & 63)
                wmin = min(wmin, lo >> 6)
                wmax = max(wmax, e >> 6)
                dcount[lo] += 1
                dcount[e] -= 1
                if mixed:
                    if isq[k]:
                        dcert[lo] += 1
                        dcert[e] -= 1
                    else:
                        dlog[lo] += lq[k]
                        dlog[e] -= lq[k]
        n_act = keep
        if runs == 0:
            continue
        row = 0.0
        if runs == 1 and not has_a:
            if mixed:  # lq holds log q
                g = 1.0 if isq[f_k] else 1.0 - math.exp(lq[f_k])
            else:
                g = om[1]
            row = g * (cum_at(cum_x, j, f_hi + 1) - cum_at(cum_x, j, f_lo))
        else:
            p = a_start[ar] if has_a else 0
            p_end = a_start[ar + 1] if has_a else 0
            cnt = 0
            cert = 0
            slog = 0.0
            prev_c = 0.0
            for w in range(wmin, wmax + 1):
                word = bits[w]
                if word == 0:
                    continue
                bits[w] = 0
                while word != 0:
                    col = (w << 6) + trailing_zeros(word)
                    word &= word - one
                    if has_a:  # C_A(col): A's segment holding col (columns come in increasing order)
                        while p + 1 < p_end and a_col[p + 1] <= col:
                            p += 1
                        if a_col[p] > col:
                            c = cum_at(cum_x, j, col)
                        else:
                            c = a_w[p] + a_s[p] * (cum_at(cum_x, j, col) - cum_at(cum_x, j, a_col[p]))
                    else:
                        c = cum_at(cum_x, j, col)
                    if cnt > 0:
                        if mixed:
                            g = 1.0 if cert > 0 else 1.0 - math.exp(slog)
                        else:
                            g = om[cnt]
                        row += g * (c - prev_c)
                    prev_c = c
                    cnt += dcount[col]
                    dcount[col] = 0
                    if mixed:
                        cert += dcert[col]
                        dcert[col] = 0
                        slog += dlog[col]
                        dlog[col] = 0.0
                        if cnt == 0:
                            slog = 0.0
        total += mass_y[j] * row
    return j_fixed + total


@nb.njit(cache=True)
def fixed_set(x, y, psi, t, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy):
    """Fold a fixed set of looks A into per-row survival segments (once per evaluator).

    Returns (row0, n_rows, start, col, w, s, J(A)): on grid row ``row0 + r`` the segments are
    ``start[r]:start[r + 1]``; segment p starts at column col[p] (increasing), has survival
    s[p] up to the next segment's column (the last segment of a row has s = 1), and
    w[p] = C_A(col[p]) = sum_{i < col[p]} mass_x[i] s_A(i).
    """
    nx = n_cols(mass_x)
    row0, start, lo, hi, look = look_runs(x, y, psi, t, geom, cell, nx, mass_y.shape[0], vx, vy)
    n_rows = start.shape[0] - 1
    m = lo.shape[0]
    seg_start = np.zeros(n_rows + 1, np.int64)
    cols = np.empty(2 * m, np.int64)
    w = np.empty(2 * m)
    s = np.empty(2 * m)
    ev_col = np.empty(2 * m, np.int64)
    ev_cnt = np.empty(2 * m, np.int64)
    ev_cert = np.empty(2 * m, np.int64)
    ev_log = np.empty(2 * m)
    j_a = 0.0
    out = 0
    for r in range(n_rows):
        a0 = start[r]
        a1 = start[r + 1]
        seg_start[r] = out
        if a0 == a1:
            continue
        ne = 0
        for i in range(a0, a1):
            q = 1.0 - p_d[look[i]]
            certain = 1 if q == 0.0 else 0
            lg = 0.0 if certain else math.log(q)
            ev_col[ne] = lo[i]
            ev_cnt[ne] = 1
            ev_cert[ne] = certain
            ev_log[ne] = lg
            ev_col[ne + 1] = hi[i] + 1
            ev_cnt[ne + 1] = -1
            ev_cert[ne + 1] = -certain
            ev_log[ne + 1] = -lg
            ne += 2
        idx = np.argsort(ev_col[:ne], kind="mergesort")
        cnt = 0
        cert = 0
        slog = 0.0
        j = row0 + r
        c_a = cum_at(cum_x, j, ev_col[idx[0]])
        e = 0
        row = 0.0
        while e < ne:
            col = ev_col[idx[e]]
            while e < ne and ev_col[idx[e]] == col:
                cnt += ev_cnt[idx[e]]
                cert += ev_cert[idx[e]]
                slog += ev_log[idx[e]]
                e += 1
            if cnt == 0:
                slog = 0.0
            surv = 1.0 if cnt == 0 else (0.0 if cert > 0 else math.exp(slog))
            cols[out] = col
            w[out] = c_a
            s[out] = surv
            out += 1
            if e < ne:
                nxt = ev_col[idx[e]]
                dc = cum_at(cum_x, j, nxt) - cum_at(cum_x, j, col)
                c_a += surv * dc
                row += (1.0 - surv) * dc
        j_a += mass_y[row0 + r] * row
    seg_start[n_rows] = out
    return (row0, n_rows, seg_start, cols[:out].copy(), w[:out].copy(), s[:out].copy(), j_a)
