"""One vehicle's legs scored on its flown looks, under the fleet's separation constraint.

:class:`SeparatedLegEncoding` is :class:`pde_search.optimizers.legs.LegEncoding` (the same
genes, decoding, budget cut and J of the predicted looks after the fixed looks of the
other vehicles) whose population kernel also flies every candidate on the fleet's time grid
(:mod:`pde_search.fleet.timeline`) and compares it with the other vehicles' tracks. A
candidate that comes too close to any of them scores ``-(1e-6 + violation)`` (violation in
metres x samples, :func:`pde_search.fleet.timeline.pair_conflict`), below every feasible
candidate (J >= 0): the optimiser's greedy selection then only ever trades a feasible plan
for a better feasible one, and is pushed towards feasibility before that.

:class:`FleetFlyablePDE` is the flyable planner on this encoding, with an optional warm
start (the vehicle's current genes, for coordinate ascent): the best genes ever scored are
returned, so a re-plan is never worse than the warm start.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from ..model.fitness import CHUNK, chunks_one_at_a_time
from ..model.sweep import new_workspace
from ..optimizers.flyable import FlyablePDE
from ..optimizers.legs import LegEncoding, flown_looks_j, flown_route, photo_times, route_scratch, thread_route
from .timeline import MISSION_TAIL_S, Timeline, fill_track, fine_track, pair_conflict

#: tolerance (m) the kernel adds to the required distance, so that rounding between the
#: kernel's flight and the final check's never turns a feasible candidate infeasible there
SLACK_M = 1e-6


@dataclass(frozen=True)
class Constraint:
    """What one vehicle must keep away from: the other vehicles' tracks (n_o, 3, n_T) on the time
    grid T (s after last seen), the horizontal distance required from each (m), the vertical gap
    (m, inf = any altitude), and the vehicle's own timeline."""

    T: np.ndarray
    others: np.ndarray
    required_m: np.ndarray
    vertical_gap_m: float
    timeline: Timeline


@nb.njit(cache=True, parallel=True)
def _population_flown_j_sep(n_threads, genes, k_legs, dec, ap, params, n_looks, dt, t_start, geom, p_d, mass_x,
                            cum_x, mass_y, cell, vx, vy, fixed, run_cap, T, j0, tau, tl, others, req, d_v, out):
    """As legs._population_flown_j, then the separation check of each candidate (module doc)."""
    n_pop = genes.shape[0]
    nx = mass_x.shape[0]
    ny = mass_y.shape[0]
    m = n_looks + 1
    t = photo_times(n_looks, dt, dec[10])
    budget = n_looks * dt
    cap = 2 * k_legs
    n_t = T.shape[0]
    n_tau = tau.shape[0]
    n_o = others.shape[0]
    workspaces = [new_workspace(n_looks, nx, ny, run_cap) for _ in range(n_threads)]
    scratch = route_scratch(n_threads, cap, m)
    ts = np.empty((n_threads, m))
    fine = np.empty((n_threads, 4, max(n_tau, 1)))
    mission = np.zeros((n_threads, 2, n_t))
    track = np.empty((n_threads, 3, n_t))
    n_chunks = (n_pop + CHUNK - 1) // CHUNK
    for c in nb.prange(n_chunks):
        tid = nb.get_thread_id()
        (wx, wy, speed, hold, yaw_arg, yaw_rate, reached, reached2, yaw_mode, ox, oy, opsi,
         ospd) = thread_route(scratch, tid)
        tl_ = ts[tid]
        fx = fine[tid, 0]
        fy = fine[tid, 1]
        fpsi = fine[tid, 2]
        fspd = fine[tid, 3]
        mx = mission[tid, 0]
        my = mission[tid, 1]
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n_pop)):
            n, dur = flown_route(genes[p], k_legs, dec, ap, params, budget, t, wx, wy, speed, hold, yaw_mode,
                                 yaw_arg, yaw_rate, ox, oy, opsi, ospd, reached)
            j = flown_looks_j(n, dur, t, n_looks, t_start, ox, oy, opsi, tl_, geom, p_d, mass_x, cum_x, mass_y, cell,
                              vx, vy, fixed, workspaces[tid])
            # the candidate's track on the fleet's grid
            ex, ey = fine_track(ap, params, n, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, reached2, tau,
                                fx[:n_tau], fy[:n_tau], fpsi[:n_tau], fspd[:n_tau], mx, my, j0)
            if n == 0:
                dur = 0.0
            if dur > tau[n_tau - 1] + 1e-9:  # cannot happen after the budget cut; refuse rather than guess
                out[p] = -1e9
                continue
            fill_track(T, tl, dur, ex, ey, mx, my, track[tid, 0], track[tid, 1], track[tid, 2])
            viol = 0.0
            for o in range(n_o):
                v, _d = pair_conflict(track[tid, 0], track[tid, 1], track[tid, 2], others[o, 0], others[o, 1],
                                      others[o, 2], req[o], d_v)
                viol += v
            out[p] = j if viol == 0.0 else -(1e-6 + viol)
    return out


class SeparatedLegEncoding(LegEncoding):
    """LegEncoding whose fitness is -(1e-6 + violation) for a candidate that breaks ``constraint``
    (module doc); with no other vehicle it is LegEncoding's J exactly."""

    def __init__(self, problem, vehicle=None, *, constraint: Constraint, **kw):
        super().__init__(problem, vehicle, **kw)
        self.constraint = constraint
        c = constraint
        t0 = c.timeline.t0_s
        tau_all = c.T - t0
        sel = np.flatnonzero((tau_all >= 0.0) & (tau_all <= problem.looks * problem.dt_s + MISSION_TAIL_S))
        if sel.size == 0:
            raise ValueError("the fleet's time grid does not cover this vehicle's mission")
        self._j0 = int(sel[0])
        self._tau = np.ascontiguousarray(tau_all[sel[0]:sel[-1] + 1])
        self._tl = c.timeline.array()
        self._others = np.ascontiguousarray(c.others if len(c.others) else np.zeros((0, 3, c.T.shape[0])))
        self._req = np.ascontiguousarray(np.asarray(c.required_m, float) + SLACK_M)

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        if not len(self._others):
            return super().population_fitness(genes)
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = np.empty(genes.shape[0])
        if genes.shape[0]:
            ev = self.evaluator
            c = self.constraint
            with chunks_one_at_a_time():
                _population_flown_j_sep(nb.get_num_threads(), genes, self.k_legs, self.dec, self.autopilot,
                                        self.params, self.problem.looks, float(self.problem.dt_s),
                                        float(self.problem.t_start_s), self.geom, self.p_d, ev.mass_x, ev.cum_x,
                                        ev.mass_y, ev.cell, ev.vx, ev.vy, ev.fixed, self.run_cap, c.T, self._j0,
                                        self._tau, self._tl, self._others, self._req,
                                        float(min(c.vertical_gap_m, 1e300)), out)
            ev.evaluations += genes.shape[0]
        return out


class FleetFlyablePDE(FlyablePDE):
    """The flyable planner of one fleet vehicle (module doc). constraint: the separation it must
    keep; warm_start: genes to score first (its current plan); vehicle_index: the index its looks
    carry."""

    name = "fleet_flyable_pde"

    def __init__(self, problem, *, constraint: Constraint, warm_start: np.ndarray | None = None,
                 vehicle_index: int = 0, **kw):
        self.constraint = constraint
        self.warm_start = None if warm_start is None else np.asarray(warm_start, float)
        self.vehicle_index = int(vehicle_index)
        super().__init__(problem, **kw)

    def make_encoding(self, problem, evaluator):
        return SeparatedLegEncoding(problem, self.vehicle, legs=self.n_legs, evaluator=evaluator,
                                    constraint=self.constraint, vehicle_index=self.vehicle_index)

    def seed_genes(self) -> np.ndarray:
        genes = super().seed_genes()
        if self.warm_start is not None and self.warm_start.shape == genes.shape[1:]:
            genes = np.vstack([self.warm_start[None, :], genes])
        return genes
