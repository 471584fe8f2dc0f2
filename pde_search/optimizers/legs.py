"""Flight-plan genes: legs, scored on the looks the vehicle will really take (issue 9).

The genes are K legs, five genes each, in the paper's polar form plus what a multicopter
can do besides flying straight:

    rho_k    leg length (m), [0, rho_leg_max]
    psi_k    leg heading (rad, counter-clockwise from east), [-pi, pi]
    v_k      ground speed of the leg (m/s), [v_min, v_max]
    hover_k  hover at the leg's end (s), [-hover_max, hover_max]; below 0.5 s no hover,
             else rounded to whole seconds (ArduPilot keeps whole seconds)
    yaw_k    during the hover, turn the camera to the leg's heading + yaw_k (rad, [-pi, pi]),
             sweeping at |yaw_k| / hover (ArduPilot; PX4 turns at its own rate)

Decoding (:func:`decode_route`): waypoint k = waypoint k-1 + rho_k (cos psi_k, sin psi_k),
clamped into the search area; a leg that moves less than ``MIN_LEG_M`` and does not
hover is dropped; a hover is a zero-length leg with a hold and a CONDITION_YAW, which the
flight model times from the autopilot's yaw limits. The flight model
(:func:`pde_search.flight.arducopter.fly` / :func:`pde_search.flight.px4.fly`) predicts the
trajectory; the camera takes look k at ``t0 + k dt`` (k = 1..N) while the mission flies.

The time budget N dt: no look is taken after N dt (the camera takes at most N photos),
and a route that flies longer than N dt + its braking time (:func:`braking_time_s`) is cut
and flown again: the leg in progress at N dt ends where the vehicle is at that cut time (or
stays whole if it ends before it), a hover in progress at N dt ends at the next whole
second, and later legs are dropped. So the vehicle is still flying the route, not braking
for the cut, at its last photos, and the mission ends with the stop after them: with
ArduCopter's defaults (6.5 s of braking from 10 m/s) up to about 10 s past N dt.
The fitness is J of those looks, by the run sweep, after the fixed looks
(earlier sorties, other vehicles) if any. :meth:`LegEncoding.decode` returns the
:class:`pde_search.flight.trajectory.FlightPlan` of the best genes and its looks from
:func:`pde_search.flight.flown.predict_flight`, the same prediction every plan reports.
"""
from __future__ import annotations

import math

import numba as nb
import numpy as np

from ..angles import wrap_angle
from ..flight import arducopter as _ac
from ..flight import px4 as _px4
from ..flight.flown import predict_flight
from ..flight.trajectory import FlightPlan, Leg, YawCommand
from ..flight.vehicle import ArduCopter, Vehicle
from ..geo import compass_deg
from ..model.fitness import CHUNK, FastEvaluator, chunks_one_at_a_time
from ..model.masses import n_cols
from ..model.mixture import MixtureEvaluator, make_evaluator
from ..model.problem import Problem
from ..model.sweep import looks_j, new_workspace, run_capacity
from .encoding import Decoded, Encoding

#: genes per leg
GENES_PER_LEG = 5
#: a leg shorter than this (m) that does not hover is no leg
MIN_LEG_M = 0.5
#: slowest yaw sweep (deg/s): a smaller turn is no sweep
MIN_SWEEP_RATE_DPS = 1.0
#: autopilot codes of the compiled kernels
ARDUPILOT, PX4 = 0, 1


@nb.njit(cache=True)
def decode_route(genes, k_legs, dec, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate):
    """Legs of one gene vector into the flight model's arrays; returns the number of legs n.

    dec = (x0, y0, width, height, rho_max, v_min, v_max, hover_max, yaw_rate_max (rad/s),
    use_rate (1: sweep at |yaw| / hover, 0: the autopilot's rate), braking time (s, read by
    :func:`flown_route`)). wx, wy: n+1 points
    (the start first); speed, hold, yaw_mode (0 face the next waypoint, 1 absolute heading
    the short way), yaw_arg (rad), yaw_rate (rad/s, 0 the autopilot's): n legs.
    """
    x = dec[0]
    y = dec[1]
    width, height, rho_max, v_min, v_max, hover_max = dec[2], dec[3], dec[4], dec[5], dec[6], dec[7]
    rate_max, use_rate = dec[8], dec[9]
    wx[0] = x
    wy[0] = y
    n = 0
    heading = min(max(genes[1], -math.pi), math.pi) if k_legs > 0 else 0.0  # of the last leg that moved
    for k in range(k_legs):
        g = GENES_PER_LEG * k
        rho = min(max(genes[g], 0.0), rho_max)
        psi = min(max(genes[g + 1], -math.pi), math.pi)
        v = min(max(genes[g + 2], v_min), v_max)
        hv = min(max(genes[g + 3], -hover_max), hover_max)
        yaw = min(max(genes[g + 4], -math.pi), math.pi)
        nx_ = min(max(x + rho * math.cos(psi), 0.0), width)
        ny_ = min(max(y + rho * math.sin(psi), 0.0), height)
        h = math.floor(hv + 0.5) if hv >= 0.5 else 0.0
        if math.hypot(nx_ - x, ny_ - y) >= MIN_LEG_M:
            heading = math.atan2(ny_ - y, nx_ - x)
            x = nx_
            y = ny_
            wx[n + 1] = x
            wy[n + 1] = y
            speed[n] = v
            hold[n] = 0.0
            yaw_mode[n] = 0
            yaw_arg[n] = 0.0
            yaw_rate[n] = 0.0
            n += 1
        if h > 0.0:  # hover at (x, y), turning the camera to heading + yaw
            wx[n + 1] = x
            wy[n + 1] = y
            speed[n] = v
            hold[n] = h
            yaw_mode[n] = 1
            yaw_arg[n] = wrap_angle(heading + yaw)
            r = abs(yaw) / h
            r = max(r, math.radians(MIN_SWEEP_RATE_DPS))
            yaw_rate[n] = min(r, rate_max) if use_rate > 0.5 else 0.0
            n += 1
    return n


@nb.njit(cache=True, inline="always")
def _fly(ap, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, psi0, params, t, ox, oy, opsi, ospd, reached):
    if ap == ARDUPILOT:
        return _ac.fly(wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, psi0, params, t, ox, oy, opsi, ospd,
                       reached)
    return _px4.fly(wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, psi0, params, t, ox, oy, opsi, ospd, reached)


@nb.njit(cache=True)
def _start_psi(wx, wy, n):
    """Heading at t0: the first leg that moves (as FlightPlan.start_psi)."""
    for i in range(n):
        dx = wx[i + 1] - wx[i]
        dy = wy[i + 1] - wy[i]
        if dx * dx + dy * dy > 1e-12:
            return math.atan2(dy, dx)
    return 0.0


@nb.njit(cache=True)
def flown_route(genes, k_legs, dec, ap, params, budget_s, t, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate,
                ox, oy, opsi, ospd, reached):
    """Decode, fly, and cut at the time budget: the route of ``genes`` as the mission flies it.

    t: the photo times k dt, k = 1..N (N dt = budget_s), followed by the cut time budget_s +
    dec[10] (the braking time, :func:`braking_time_s`; m = N + 1 entries). A route that flies
    longer than the cut time ends its leg in progress where the vehicle is at the cut time, so
    that it is still flying its route, not braking, when the last photo is taken; a hover in
    progress at budget_s ends at the next whole second. Returns (n legs, duration s); ox, oy,
    opsi hold the poses at t (the last entry: at the cut time, before the cut).
    """
    n = decode_route(genes, k_legs, dec, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate)
    if n == 0:
        for k in range(t.shape[0]):
            ox[k] = wx[0]
            oy[k] = wy[0]
            opsi[k] = 0.0
        return 0, 0.0
    m = t.shape[0]
    cut_s = t[m - 1]
    psi0 = _start_psi(wx, wy, n)
    dur = _fly(ap, wx[:n + 1], wy[:n + 1], speed[:n], hold[:n], yaw_mode[:n], yaw_arg[:n], yaw_rate[:n], psi0,
               params, t, ox, oy, opsi, ospd, reached[:n])
    if dur <= cut_s + 1e-9:
        return n, dur
    # the leg in progress at the budget ends (a hover) at the next whole second after the budget,
    # (a flight) where the vehicle is at the cut time; later legs are dropped
    j = 0
    while j < n - 1 and reached[j] < budget_s:
        j += 1
    start_j = reached[j - 1] if j > 0 else 0.0
    if wx[j + 1] == wx[j] and wy[j + 1] == wy[j]:  # a hover: shorten it
        hold[j] = min(hold[j], max(math.ceil(budget_s - start_j - 1e-9), 0.0))  # never longer than asked
    elif reached[j] < cut_s:  # the leg ends before the cut time: it stays whole, later legs are dropped
        pass
    else:
        wx[j + 1] = ox[m - 1]
        wy[j + 1] = oy[m - 1]
        hold[j] = 0.0
    n = j + 1
    if math.hypot(wx[n] - wx[n - 1], wy[n] - wy[n - 1]) < MIN_LEG_M and hold[n - 1] <= 0.0:
        n -= 1  # the cut left nothing of the leg
        if n == 0:
            for k in range(m):
                ox[k] = wx[0]
                oy[k] = wy[0]
                opsi[k] = psi0
            return 0, 0.0
    psi0 = _start_psi(wx, wy, n)
    dur = _fly(ap, wx[:n + 1], wy[:n + 1], speed[:n], hold[:n], yaw_mode[:n], yaw_arg[:n], yaw_rate[:n], psi0,
               params, t, ox, oy, opsi, ospd, reached[:n])
    return n, dur


@nb.njit(cache=True)
def photo_times(n_looks, dt, braking_s):
    """The times :func:`flown_route` samples: the photos k dt, k = 1..N, then the cut time
    N dt + braking_s (s; the budget and the braking time, :func:`braking_time_s`)."""
    t = np.empty(n_looks + 1)
    for k in range(n_looks):
        t[k] = (k + 1.0) * dt
    t[n_looks] = n_looks * dt + braking_s
    return t


@nb.njit(cache=True, inline="always")
def flown_looks_j(n, dur, t, n_looks, t_start, ox, oy, opsi, tl, geom, p_d, mass_x, cum_x, mass_y, cell, vx, vy, fixed,
                  ws):
    """J(A + the photos a flown route of n legs and ``dur`` s takes): those at the photo times t[k]
    up to its end (none for an empty route), each at t_start + t[k] (``tl``: scratch)."""
    k_ok = 0
    if n > 0:
        while k_ok < n_looks and t[k_ok] <= dur + 1e-9:
            k_ok += 1
    for k in range(k_ok):
        tl[k] = t_start + t[k]
    return looks_j(ox[:k_ok], oy[:k_ok], opsi[:k_ok], tl[:k_ok], geom[:k_ok], p_d[:k_ok], mass_x, cum_x, mass_y, cell,
                   vx, vy, fixed, ws)


@nb.njit(cache=True)
def route_scratch(n_threads, cap, m):
    """Per-thread scratch of :func:`flown_route` for routes of up to ``cap`` legs sampled at m
    times: (route, legs, modes, poses), each with a leading thread axis (:func:`thread_route`)."""
    return (np.empty((n_threads, 2, cap + 1)), np.empty((n_threads, 6, cap)), np.empty((n_threads, cap), np.int64),
            np.empty((n_threads, 4, m)))


@nb.njit(cache=True, inline="always")
def thread_route(scratch, tid):
    """Thread ``tid``'s views of :func:`route_scratch`: wx, wy (waypoints), speed, hold, yaw_arg,
    yaw_rate, reached, reached2 (per leg), yaw_mode (per leg), ox, oy, opsi, ospd (per sample)."""
    route, legs, modes, poses = scratch
    return (route[tid, 0], route[tid, 1], legs[tid, 0], legs[tid, 1], legs[tid, 2], legs[tid, 3], legs[tid, 4],
            legs[tid, 5], modes[tid], poses[tid, 0], poses[tid, 1], poses[tid, 2], poses[tid, 3])


@nb.njit(cache=True, parallel=True)
def _population_flown_j(n_threads, genes, k_legs, dec, ap, params, n_looks, dt, t_start, geom, p_d, mass_x, cum_x,
                        mass_y, cell, vx, vy, fixed, run_cap, out):
    """J(A + the flown looks of each gene row) into ``out`` (parallel over rows, one workspace
    per thread, rows in chunks of CHUNK handed out one at a time)."""
    n_pop = genes.shape[0]
    nx = n_cols(mass_x)
    ny = mass_y.shape[0]
    m = n_looks + 1
    t = photo_times(n_looks, dt, dec[10])
    budget = n_looks * dt
    cap = 2 * k_legs
    workspaces = [new_workspace(n_looks, nx, ny, run_cap) for _ in range(n_threads)]
    scratch = route_scratch(n_threads, cap, m)
    ts = np.empty((n_threads, m))
    n_chunks = (n_pop + CHUNK - 1) // CHUNK
    for c in nb.prange(n_chunks):
        tid = nb.get_thread_id()
        wx, wy, speed, hold, yaw_arg, yaw_rate, reached, _, yaw_mode, ox, oy, opsi, ospd = thread_route(scratch, tid)
        tl = ts[tid]
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n_pop)):
            n, dur = flown_route(genes[p], k_legs, dec, ap, params, budget, t, wx, wy, speed, hold, yaw_mode,
                                 yaw_arg, yaw_rate, ox, oy, opsi, ospd, reached)
            out[p] = flown_looks_j(n, dur, t, n_looks, t_start, ox, oy, opsi, tl, geom, p_d, mass_x, cum_x, mass_y,
                                   cell, vx, vy, fixed, workspaces[tid])
    return out


@nb.njit(cache=True, parallel=True)
def _population_flown_j_mix(n_threads, genes, k_legs, dec, ap, params, n_looks, dt, t_start, geom, p_d, weights,
                            mass_x, cum_x, mass_y, cell, vx, vy, fixed, run_cap, out):
    """A mixture target's J = sum_s w_s J_s(A + the flown looks of each gene row) into ``out``: each route
    is flown once and its looks scored against every scenario s (mass_x[s], cum_x[s], mass_y[s], vx[s],
    vy[s], fixed[s]: a typed List), in scenario order, on the thread's one workspace (as
    :func:`_population_flown_j` otherwise)."""
    n_pop = genes.shape[0]
    nx = mass_x.shape[1]
    ny = mass_y.shape[1]
    n_sc = weights.shape[0]
    m = n_looks + 1
    t = photo_times(n_looks, dt, dec[10])
    budget = n_looks * dt
    cap = 2 * k_legs
    workspaces = [new_workspace(n_looks, nx, ny, run_cap) for _ in range(n_threads)]
    scratch = route_scratch(n_threads, cap, m)
    ts = np.empty((n_threads, m))
    n_chunks = (n_pop + CHUNK - 1) // CHUNK
    for c in nb.prange(n_chunks):
        tid = nb.get_thread_id()
        wx, wy, speed, hold, yaw_arg, yaw_rate, reached, _, yaw_mode, ox, oy, opsi, ospd = thread_route(scratch, tid)
        tl = ts[tid]
        for p in range(c * CHUNK, min((c + 1) * CHUNK, n_pop)):
            n, dur = flown_route(genes[p], k_legs, dec, ap, params, budget, t, wx, wy, speed, hold, yaw_mode,
                                 yaw_arg, yaw_rate, ox, oy, opsi, ospd, reached)
            total = 0.0
            for s in range(n_sc):
                total += weights[s] * flown_looks_j(n, dur, t, n_looks, t_start, ox, oy, opsi, tl, geom, p_d,
                                                    mass_x[s], cum_x[s], mass_y[s], cell, vx[s], vy[s], fixed[s],
                                                    workspaces[tid])
            out[p] = total
    return out


def default_legs(problem: Problem, vehicle: Vehicle) -> int:
    """Legs K for a sortie: about one per three footprint widths flown in the time budget,
    in [6, 40]."""
    fp = problem.footprint
    swath = 0.5 * (fp.w1 + fp.w2)
    v = min(problem.rho_max_m / problem.dt_s, vehicle_max_speed(vehicle))
    distance = problem.looks * problem.dt_s * v
    return int(min(max(round(distance / (3.0 * swath)), 6), 40))


def braking_time_s(vehicle: Vehicle, speed_mps: float) -> float:
    """Seconds the vehicle needs to stop from ``speed_mps`` with its jerk-limited braking
    (speed / acceleration + acceleration / jerk): a route cut this long after the time budget
    is still flying, not braking, at its last photo."""
    if isinstance(vehicle, ArduCopter):
        accel, jerk = vehicle.WPNAV_ACCEL / 100.0, vehicle.scurve_jerk_snap()[0]
    else:
        accel, jerk = float(vehicle.MPC_ACC_HOR), float(vehicle.MPC_JERK_AUTO)
    return float(speed_mps) / accel + accel / jerk


def vehicle_max_speed(vehicle: Vehicle) -> float:
    """The fastest the vehicle flies a mission (m/s), as the flight model caps it."""
    if isinstance(vehicle, ArduCopter):
        return min(vehicle.max_ground_speed_mps, 20.0)
    return float(vehicle.MPC_XY_VEL_MAX)


def max_leg_m(problem: Problem) -> float:
    """Longest leg (m): the area's diagonal, or, from a take-off outside the area, the distance to its
    farthest corner (so that the first leg, the transit in, can end anywhere in the area)."""
    (x0, y0), w, h = problem.start_xy, problem.width_m, problem.height_m
    far = max(math.hypot(cx - x0, cy - y0) for cx in (0.0, w) for cy in (0.0, h))
    return float(max(math.hypot(w, h), far))


class LegEncoding(Encoding):
    """K legs (see the module doc) of one vehicle, scored on its predicted flown looks.

    problem: the search (its belief, camera, altitude, dt, N looks, UAV speed limits
    rho_min/rho_max per dt); vehicle: the autopilot's parameters (ArduCopter or PX4);
    legs: K (default :func:`default_legs`); hover_max_s: longest hover (default a tenth of
    the budget, at most 30 s); evaluator: a FastEvaluator of the problem (its fixed looks
    count in every J).
    """

    def __init__(self, problem: Problem, vehicle: Vehicle | None = None, *, legs: int | None = None,
                 hover_max_s: float | None = None, evaluator: FastEvaluator | None = None, vehicle_index: int = 0):
        self.problem = problem
        self.vehicle = vehicle if vehicle is not None else ArduCopter()
        self.evaluator = evaluator if evaluator is not None else make_evaluator(problem)
        self.vehicle_index = int(vehicle_index)
        self.k_legs = int(legs) if legs is not None else default_legs(problem, self.vehicle)
        budget = problem.looks * problem.dt_s
        self.hover_max_s = float(hover_max_s) if hover_max_s is not None else min(30.0, max(1.0, budget / 10.0))
        v_max = min(problem.rho_max_m / problem.dt_s, vehicle_max_speed(self.vehicle))
        v_min = min(max(problem.rho_min_m / problem.dt_s, 0.5), v_max)
        self.v_min, self.v_max = v_min, v_max
        self.rho_leg_max = max_leg_m(problem)
        self.autopilot = ARDUPILOT if isinstance(self.vehicle, ArduCopter) else PX4
        if isinstance(self.vehicle, ArduCopter):
            rate_max = math.radians(self.vehicle.ATC_SLEW_YAW / 100.0)
        else:
            rate_max = math.radians(self.vehicle.MPC_YAWRAUTO_MAX)
        self.dec = np.array([problem.start_xy[0], problem.start_xy[1], problem.width_m, problem.height_m,
                             self.rho_leg_max, v_min, v_max, self.hover_max_s, rate_max,
                             1.0 if self.autopilot == ARDUPILOT else 0.0, braking_time_s(self.vehicle, v_max)],
                            dtype=np.float64)
        self.params = self.vehicle.to_array()
        k = self.k_legs
        self.lower = np.tile([0.0, -math.pi, v_min, -self.hover_max_s, -math.pi], k)
        self.upper = np.tile([self.rho_leg_max, math.pi, v_max, self.hover_max_s, math.pi], k)
        n = problem.looks
        fp = problem.footprint
        self.geom = np.ascontiguousarray(np.tile([fp.r1, fp.delta1, fp.r2, fp.delta2], (n, 1)))
        self.p_d = np.full(n, float(problem.detection_probability))
        self.run_cap = run_capacity(n, max(fp.r1, fp.r2), float(problem.cell_m), problem.grid_shape[1])

    def random(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform genes (so about half of a random individual's legs hover)."""
        return rng.uniform(self.lower, self.upper, size=(n, self.lower.size))

    def population_fitness(self, genes: np.ndarray) -> np.ndarray:
        genes = np.ascontiguousarray(genes, dtype=np.float64)
        out = np.empty(genes.shape[0])
        if genes.shape[0] and isinstance(self.evaluator, MixtureEvaluator):  # fly once, score every scenario
            ev = self.evaluator
            weights, mass_x, cum_x, mass_y, vx, vy, fixed = ev.stacked()
            with chunks_one_at_a_time():
                _population_flown_j_mix(nb.get_num_threads(), genes, self.k_legs, self.dec, self.autopilot,
                                        self.params, self.problem.looks, float(self.problem.dt_s),
                                        float(self.problem.t_start_s), self.geom, self.p_d, weights, mass_x, cum_x,
                                        mass_y, ev.cell, vx, vy, fixed, self.run_cap, out)
            ev.evaluations += genes.shape[0]
        elif genes.shape[0]:
            ev = self.evaluator
            with chunks_one_at_a_time():
                _population_flown_j(nb.get_num_threads(), genes, self.k_legs, self.dec, self.autopilot, self.params,
                                    self.problem.looks, float(self.problem.dt_s), float(self.problem.t_start_s),
                                    self.geom, self.p_d, ev.mass_x, ev.cum_x, ev.mass_y, ev.cell, ev.vx, ev.vy,
                                    ev.fixed, self.run_cap, out)
            ev.evaluations += genes.shape[0]
        return out

    # ---------------------------------------------------------------- decoding
    def route_arrays(self, genes: np.ndarray) -> dict:
        """The flown route of ``genes`` (after the budget cut) as plain arrays."""
        k = self.k_legs
        n_looks = self.problem.looks
        dt = float(self.problem.dt_s)
        t = np.append(np.arange(1, n_looks + 1, dtype=np.float64) * dt, n_looks * dt + self.dec[10])
        cap = 2 * k
        wx, wy = np.empty(cap + 1), np.empty(cap + 1)
        speed, hold, yaw_arg, yaw_rate, reached = (np.empty(cap) for _ in range(5))
        yaw_mode = np.empty(cap, np.int64)
        ox, oy, opsi, ospd = (np.empty(t.shape[0]) for _ in range(4))
        n, dur = flown_route(np.ascontiguousarray(genes, dtype=np.float64), k, self.dec, self.autopilot, self.params,
                             n_looks * dt, t, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, ox, oy, opsi, ospd,
                             reached)
        return dict(n=int(n), duration_s=float(dur), wx=wx[:n + 1], wy=wy[:n + 1], speed=speed[:n], hold=hold[:n],
                    yaw_mode=yaw_mode[:n], yaw_arg=yaw_arg[:n], yaw_rate=yaw_rate[:n])

    def flight_plan(self, genes: np.ndarray) -> FlightPlan:
        """The FlightPlan the genes decode to (legs with speeds, holds and yaw commands)."""
        r = self.route_arrays(genes)
        legs = []
        for i in range(r["n"]):
            yaw = None
            if r["yaw_mode"][i] == 1:
                yaw = YawCommand(heading_deg=compass_deg(float(r["yaw_arg"][i])),
                                 rate_dps=math.degrees(float(r["yaw_rate"][i])))
            legs.append(Leg(float(r["wx"][i + 1]), float(r["wy"][i + 1]), float(r["speed"][i]), float(r["hold"][i]),
                            yaw))
        if not legs:  # nothing flies: hover at the start (a zero-length leg)
            legs.append(Leg(float(r["wx"][0]), float(r["wy"][0]), self.v_min, 0.0, None))
        return FlightPlan(float(r["wx"][0]), float(r["wy"][0]), float(self.problem.altitude_m), tuple(legs))

    def decode(self, genes: np.ndarray) -> Decoded:
        plan = self.flight_plan(genes)
        flown = predict_flight(self.problem, plan, self.vehicle, vehicle_index=self.vehicle_index)
        return Decoded(looks=flown.looks, curve=self.evaluator.looks_curve(flown.looks), flight_plan=plan,
                       flight=flown)

    # ---------------------------------------------------------------- encoding
    def genes_of_polyline(self, points, speed: float | None = None) -> np.ndarray:
        """Genes of flying the polyline ``points`` (the start first) at ``speed`` (default the
        fastest), no hovers; legs beyond K are dropped, missing ones left empty."""
        pts = np.asarray(points, dtype=float)
        g = np.zeros(self.lower.size)
        g[3::GENES_PER_LEG] = -self.hover_max_s  # no hovers
        g[2::GENES_PER_LEG] = self.v_max if speed is None else speed
        d = np.diff(pts, axis=0)
        lengths = np.hypot(d[:, 0], d[:, 1])
        keep = lengths >= MIN_LEG_M
        d, lengths = d[keep], lengths[keep]
        for k in range(min(self.k_legs, len(lengths))):
            g[GENES_PER_LEG * k] = lengths[k]
            g[GENES_PER_LEG * k + 1] = math.atan2(d[k, 1], d[k, 0])
        return np.clip(g, self.lower, self.upper)
