"""The joint check: one DE over every vehicle's genes at once, scored on the fleet's J.

Coordinate ascent (:mod:`pde_search.fleet.planner`) moves one vehicle at a time; a move
that needs two vehicles to change together (swapping their regions, one giving way so the
other can pass) is out of its reach. :class:`JointPDE` searches the concatenated genes of
all K vehicles (each vehicle's :class:`pde_search.optimizers.legs.LegEncoding` block, in
order) with the paper's PDE operators; a candidate's fitness is J of the union of every
vehicle's flown looks (no fixed looks), or ``-(1e-6 + violation)`` when any pair breaks the
deconfliction (the same timeline model and check as the per-vehicle planner,
:mod:`pde_search.fleet.timeline`). The population starts from the fleet found by ascent
(the warm start), copies of it with a fifth of the genes redrawn, and uniform genes; the
best genes ever scored are kept, so the joint check never returns a worse fleet.
"""
from __future__ import annotations

import numba as nb
import numpy as np

from ..model.fitness import CHUNK, FastEvaluator, chunks_one_at_a_time
from ..model.looks import Looks
from ..model.sweep import looks_j, new_workspace, no_fixed, run_capacity
from ..optimizers.encoding import Decoded, Encoding
from ..optimizers.legs import LegEncoding, flown_route, route_scratch, thread_route
from ..optimizers.pde import PolarDE
from .timeline import MISSION_TAIL_S, fill_track, fine_track, pair_conflict

#: share of the warm-start copies' genes drawn anew
REDRAW_FRACTION = 0.2
#: share of the initial population that are such copies (the rest uniform, the first the warm start)
COPIES_FRACTION = 0.5


@nb.njit(cache=True, parallel=True)
def _population_joint(n_threads, genes, offs, kl, decs, aps, params, n_looks, dt, t_starts, geoms, p_ds, mass_x,
                      cum_x, mass_y, cell, vx, vy, fixed, run_cap, T, j0s, taus, n_taus, tls, req, d_v, out):
    """Fleet J of each row of ``genes`` (K vehicles' leg genes, vehicle v at offs[v]), or
    -(1e-6 + violation) when two of the vehicles' tracks conflict (module doc)."""
    n_v = offs.shape[0]
    n_pop = genes.shape[0]
    nx = mass_x.shape[0]
    ny = mass_y.shape[0]
    m = n_looks + 1
    times = np.empty((n_threads, m))  # per thread: the photo times, then the vehicle's cut time
    for q in range(n_threads):
        for k in range(n_looks):
            times[q, k] = (k + 1.0) * dt
    budget = n_looks * dt
    cap = 2 * int(np.max(kl))
    total = n_v * n_looks
    n_t = T.shape[0]
    n_tau_max = max(int(np.max(n_taus)), 1)
    workspaces = [new_workspace(total, nx, ny, run_cap) for _ in range(n_threads)]
    scratch = route_scratch(n_threads, cap, m)
    lk = np.empty((n_threads, 5, total))
    lgeom = np.empty((n_threads, total, 4))
    fine = np.empty((n_threads, 4, n_tau_max))
    mission = np.zeros((n_threads, 2, n_t))
    tracks = np.empty((n_threads, n_v, 3, n_t))
    n_chunks = (n_pop + CHUNK - 1) // CHUNK
    for c in nb.prange(n_chunks):
        tid = nb.get_thread_id()
        (wx, wy, speed, hold, yaw_arg, yaw_rate, reached, reached2, yaw_mode, ox, oy, opsi,
         ospd) = thread_route(scratch, tid)
        mx = mission[tid, 0]
        my = mission[tid, 1]
        t = times[tid]
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n_pop)):
            cnt = 0
            for v in range(n_v):
                t[n_looks] = budget + decs[v, 10]  # the cut time: budget + braking (legs.flown_route)
                g = genes[p, offs[v]:offs[v] + 5 * kl[v]]
                n, dur = flown_route(g, kl[v], decs[v], aps[v], params[v], budget, t, wx, wy, speed, hold, yaw_mode,
                                     yaw_arg, yaw_rate, ox, oy, opsi, ospd, reached)
                k_ok = 0
                if n > 0:
                    while k_ok < n_looks and t[k_ok] <= dur + 1e-9:
                        k_ok += 1
                for k in range(k_ok):
                    lk[tid, 0, cnt] = ox[k]
                    lk[tid, 1, cnt] = oy[k]
                    lk[tid, 2, cnt] = opsi[k]
                    lk[tid, 3, cnt] = t_starts[v] + t[k]
                    lk[tid, 4, cnt] = p_ds[v, k]
                    for q in range(4):
                        lgeom[tid, cnt, q] = geoms[v, k, q]
                    cnt += 1
                nt = n_taus[v]
                j0 = j0s[v]
                tau = taus[v, :nt]
                ex, ey = fine_track(aps[v], params[v], n, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, reached2,
                                    tau, fine[tid, 0, :nt], fine[tid, 1, :nt], fine[tid, 2, :nt], fine[tid, 3, :nt],
                                    mx, my, j0)
                if n == 0:
                    dur = 0.0
                if dur > tau[nt - 1] + 1e-9:
                    dur = -1.0  # flag: refused below
                fill_track(T, tls[v], max(dur, 0.0), ex, ey, mx, my, tracks[tid, v, 0], tracks[tid, v, 1],
                           tracks[tid, v, 2])
                if dur < 0:
                    cnt = -1
                    break
            if cnt < 0:
                out[p] = -1e9
                continue
            viol = 0.0
            for b in range(n_v):
                for a in range(b):
                    vv, _d = pair_conflict(tracks[tid, a, 0], tracks[tid, a, 1], tracks[tid, a, 2], tracks[tid, b, 0],
                                           tracks[tid, b, 1], tracks[tid, b, 2], req[a, b], d_v)
                    viol += vv
            if viol > 0.0:
                out[p] = -(1e-6 + viol)
            else:
                out[p] = looks_j(lk[tid, 0, :cnt], lk[tid, 1, :cnt], lk[tid, 2, :cnt], lk[tid, 3, :cnt],
                                 lgeom[tid, :cnt], lk[tid, 4, :cnt], mass_x, cum_x, mass_y, cell, vx, vy, fixed,
                                 workspaces[tid])
    return out


class JointEncoding(Encoding):
    """The K vehicles' leg genes end to end; fitness: the fleet's J under the deconfliction.

    problem: the search; encodings: each vehicle's LegEncoding (its problem, vehicle, legs);
    T: the fleet's time grid; timelines; required: (K, K) horizontal distances (m);
    vertical_gap_m: as the Constraint's.
    """

    def __init__(self, problem, encodings: list[LegEncoding], T, timelines, required, vertical_gap_m: float):
        self.problem = problem
        self.encodings = encodings
        self.evaluator = FastEvaluator(problem)
        self.lower = np.concatenate([e.lower for e in encodings])
        self.upper = np.concatenate([e.upper for e in encodings])
        sizes = [e.lower.size for e in encodings]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.sizes = sizes
        self.kl = np.array([e.k_legs for e in encodings], np.int64)
        self.decs = np.array([e.dec for e in encodings])
        self.aps = np.array([e.autopilot for e in encodings], np.int64)
        width = max(e.params.size for e in encodings)
        self.params = np.zeros((len(encodings), width))
        for i, e in enumerate(encodings):
            self.params[i, :e.params.size] = e.params
        self.t_starts = np.array([float(e.problem.t_start_s) for e in encodings])
        self.geoms = np.array([e.geom for e in encodings])
        self.p_ds = np.array([e.p_d for e in encodings])
        n = problem.looks
        r_max = max(max(e.problem.footprint.r1, e.problem.footprint.r2) for e in encodings)
        self.run_cap = run_capacity(n * len(encodings), r_max, float(problem.cell_m), len(self.evaluator.mass_y))
        self.T = np.ascontiguousarray(T)
        self.tls = np.array([tl.array() for tl in timelines])
        j0s, taus = [], []
        for e, tl in zip(encodings, timelines):
            tau_all = self.T - tl.t0_s
            sel = np.flatnonzero((tau_all >= 0.0) & (tau_all <= e.problem.looks * e.problem.dt_s + MISSION_TAIL_S))
            j0s.append(int(sel[0]))
            taus.append(tau_all[sel[0]:sel[-1] + 1])
        self.j0s = np.array(j0s, np.int64)
        self.n_taus = np.array([len(t) for t in taus], np.int64)
        self.taus = np.zeros((len(taus), int(self.n_taus.max())))
        for i, t in enumerate(taus):
            self.taus[i, :len(t)] = t
        self.req = np.ascontiguousarray(np.asarray(required, float) + 1e-6)
        self.d_v = float(min(vertical_gap_m, 1e300))
        self.fixed = no_fixed()

    def split(self, genes: np.ndarray) -> list[np.ndarray]:
        return [np.array(genes[o:o + s]) for o, s in zip(self.offsets, self.sizes)]

    def random(self, rng, n):
        return rng.uniform(self.lower, self.upper, size=(n, self.lower.size))

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = np.empty(genes.shape[0])
        if genes.shape[0]:
            ev = self.evaluator
            with chunks_one_at_a_time():
                _population_joint(nb.get_num_threads(), genes, self.offsets, self.kl, self.decs, self.aps, self.params,
                                  self.problem.looks, float(self.problem.dt_s), self.t_starts, self.geoms, self.p_ds,
                                  ev.mass_x, ev.cum_x, ev.mass_y, ev.cell, ev.vx, ev.vy, self.fixed, self.run_cap,
                                  self.T, self.j0s, self.taus, self.n_taus, self.tls, self.req, self.d_v, out)
            ev.evaluations += genes.shape[0]
        return out

    def decode(self, genes: np.ndarray) -> Decoded:
        looks = Looks.concat([e.decode(g).looks for e, g in zip(self.encodings, self.split(genes))])
        return Decoded(looks=looks, curve=self.evaluator.looks_curve(looks) if len(looks) else np.zeros(0))


class JointPDE(PolarDE):
    """PDE over the joint genes, warm-started from the ascent's fleet (module doc)."""

    name = "fleet_joint_pde"

    def __init__(self, problem, *, encoding: JointEncoding, warm_start: np.ndarray, **kw):
        self.warm_start = np.asarray(warm_start, float)
        super().__init__(problem, encoding=encoding, **kw)

    def init_population(self) -> None:
        n = self.population_size
        n_copies = max(1, int(COPIES_FRACTION * n))
        copies = np.repeat(self.warm_start[None, :], n_copies, axis=0)
        redraw = self.rng.random(copies.shape) < REDRAW_FRACTION
        copies[redraw] = self.random_genes(n_copies)[redraw]
        copies[0] = self.warm_start
        self.genes = np.vstack([copies, self.random_genes(n - n_copies)])
        self.fitness = self.evaluate(self.genes)
