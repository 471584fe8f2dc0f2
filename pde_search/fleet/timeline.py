"""Where every vehicle of a fleet is, at every instant from its take-off to its landing, and
whether two of them come too close.

A vehicle's airborne timeline, in seconds after the person was last seen (absolute time T):

1. climb: from take-off ``t_takeoff`` it climbs at its start at ``CLIMB_RATE_MPS`` of its
   autopilot to the mission altitude h; the first leg starts at t0 (climb time plus the
   settling of :func:`pde_search.flight.flown.takeoff_to_first_leg_s`);
2. mission: the flight model's predicted trajectory (``Trajectory.sample(T - t0)``) until
   its last waypoint, reached at t0 + duration;
3. return: the mission ends with RTL: a straight line back to the start at the autopilot's
   cruise speed (ArduCopter WPNAV_SPEED, PX4 MPC_XY_CRUISE), at the mission altitude
   (the vehicles' RTL altitude must be set to it: ArduCopter ``RTL_ALT`` 0, PX4
   ``RTL_RETURN_ALT`` at or below the band; the return itself is an estimate: no log here
   covers one);
4. descent at the start at ``LAND_RATE_MPS``; on the ground it takes part in no conflict.

Positions are sampled on one grid of absolute times, ``sample_s`` apart. Two vehicles
conflict at a sample when both are airborne, their altitudes differ by less than the
vertical gap (infinite in ``separation`` mode) and their horizontal distance is below
``min_separation_m + (v_a + v_b) sample_s / 2``: between two samples neither can move more
than its top speed times half a step from the nearer sample, so a sampled distance above
that bound keeps ``min_separation_m`` at every instant.

:func:`fill_track` is the one timeline model: the planner's population kernel and the final
check (:func:`fleet_tracks`, :func:`separation_report`) both call it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..flight.flown import CLIMB_RATE_MPS, TAKEOFF_SETTLE_S
from ..flight.vehicle import ArduCopter, Vehicle
from ..optimizers.legs import _fly, _start_psi, vehicle_max_speed

#: descent rate at the end of RTL (m/s): between ArduCopter's LAND_SPEED 0.5 and
#: LAND_SPEED_HIGH 1.5 m/s and PX4's MPC_LAND_SPEED 0.7 m/s; slow is the cautious side
LAND_RATE_MPS = 0.7
#: mission samples are taken up to this long after the time budget (s): the budget cut ends
#: a mission within a few seconds of N dt (:mod:`pde_search.optimizers.legs`)
MISSION_TAIL_S = 30.0


def rtl_speed_mps(vehicle: Vehicle) -> float:
    """Ground speed of the return to launch (m/s): the autopilot's default cruise speed, capped
    by what the flight model lets the airframe fly."""
    v = vehicle.WPNAV_SPEED / 100.0 if isinstance(vehicle, ArduCopter) else float(vehicle.MPC_XY_CRUISE)
    return min(v, vehicle_max_speed(vehicle))


@dataclass(frozen=True)
class Timeline:
    """The fixed parts of one vehicle's timeline (module doc): take-off and t0 (s after last
    seen), start (m), altitude (m), climb, return and descent rates, top speed (m/s)."""

    t_takeoff_s: float
    t0_s: float
    start_xy: tuple[float, float]
    altitude_m: float
    climb_rate_mps: float
    rtl_speed_mps: float
    land_rate_mps: float
    top_speed_mps: float
    budget_s: float

    @classmethod
    def of(cls, problem, vehicle: Vehicle) -> "Timeline":
        """Timeline of a vehicle planned in ``problem`` (its t_start_s is t0)."""
        climb = CLIMB_RATE_MPS[vehicle.autopilot]
        t0 = float(problem.t_start_s)
        h = float(problem.altitude_m)
        rtl = rtl_speed_mps(vehicle)
        return cls(t0 - h / climb - TAKEOFF_SETTLE_S, t0, tuple(float(c) for c in problem.start_xy), h, climb, rtl,
                   LAND_RATE_MPS, max(vehicle_max_speed(vehicle), rtl), problem.looks * float(problem.dt_s))

    def array(self) -> np.ndarray:
        """(t_takeoff, t0, x0, y0, h, climb, rtl, land) for the kernels."""
        return np.array([self.t_takeoff_s, self.t0_s, self.start_xy[0], self.start_xy[1], self.altitude_m,
                         self.climb_rate_mps, self.rtl_speed_mps, self.land_rate_mps])

    @property
    def descent_s(self) -> float:
        """How long the descent at the start lasts (s): from the mission altitude at LAND_RATE_MPS."""
        return self.altitude_m / self.land_rate_mps

    def latest_home_s(self, diagonal_m: float) -> float:
        """Latest possible start of the descent (s after last seen): the budget, its tail, the longest return."""
        return self.t0_s + self.budget_s + MISSION_TAIL_S + diagonal_m / self.rtl_speed_mps

    def latest_landing_s(self, diagonal_m: float) -> float:
        """Latest possible landing (s after last seen): the budget, its tail, the longest return, the descent."""
        return self.latest_home_s(diagonal_m) + self.descent_s + 1.0


def time_grid(timelines, diagonal_m: float, sample_s: float) -> np.ndarray:
    """Absolute times (s after last seen) from the first take-off to the latest landing, sample_s apart."""
    t_first = min(t.t_takeoff_s for t in timelines)
    t_last = max(t.latest_landing_s(diagonal_m) for t in timelines)
    n = int(math.ceil((t_last - t_first) / sample_s)) + 1
    return t_first + np.arange(n) * sample_s


@nb.njit(cache=True, inline="always")
def fine_track(ap, params, n, wx, wy, speed, hold, yaw_mode, yaw_arg, yaw_rate, reached, tau, fx, fy, fpsi, fspd, mx,
               my, j0):
    """The mission part of a vehicle's track on the fleet's grid: a route of n legs flown at the
    times tau (s) into fx, fy, fpsi, fspd (scratch, len(tau) each) and its positions into mx, my
    from index j0; an empty route (n = 0) stays at its start. Returns the route's end (ex, ey)."""
    m = tau.shape[0]
    if n > 0:
        _fly(ap, wx[:n + 1], wy[:n + 1], speed[:n], hold[:n], yaw_mode[:n], yaw_arg[:n], yaw_rate[:n],
             _start_psi(wx, wy, n), params, tau, fx, fy, fpsi, fspd, reached[:n])
        for q in range(m):
            mx[j0 + q] = fx[q]
            my[j0 + q] = fy[q]
        return wx[n], wy[n]
    for q in range(m):
        mx[j0 + q] = wx[0]
        my[j0 + q] = wy[0]
    return wx[0], wy[0]


@nb.njit(cache=True)
def fill_track(T, tl, dur, ex, ey, mx, my, ox, oy, oz):
    """One vehicle's airborne positions at the absolute times T (module doc).

    tl: Timeline.array(); dur: mission duration (s from t0); (ex, ey): where the mission ends
    (its last waypoint, m); mx, my: the mission trajectory at T - t0 for every T in
    [t0, t0 + dur] (others unused). ox, oy, oz: out (m; NaN where the vehicle is on the ground).
    """
    t_to, t0, x0, y0, h, climb, rtl, land = tl[0], tl[1], tl[2], tl[3], tl[4], tl[5], tl[6], tl[7]
    t_end = t0 + dur
    d_home = math.hypot(x0 - ex, y0 - ey)
    t_home = t_end + d_home / rtl
    t_land = t_home + h / land
    for j in range(T.shape[0]):
        t = T[j]
        if t < t_to or t > t_land:
            ox[j] = np.nan
            oy[j] = np.nan
            oz[j] = np.nan
        elif t < t0:
            ox[j] = x0
            oy[j] = y0
            oz[j] = min(h, climb * (t - t_to))
        elif t <= t_end:
            ox[j] = mx[j]
            oy[j] = my[j]
            oz[j] = h
        elif t <= t_home:
            f = (t - t_end) * rtl / d_home if d_home > 0 else 1.0
            f = min(f, 1.0)
            ox[j] = ex + (x0 - ex) * f
            oy[j] = ey + (y0 - ey) * f
            oz[j] = h
        else:
            ox[j] = x0
            oy[j] = y0
            oz[j] = max(h - land * (t - t_home), 0.0)


@nb.njit(cache=True)
def climb_only(T, tl, ox, oy, oz):
    """The part of a timeline known before the vehicle is planned: its climb at the start
    (NaN at every other time)."""
    t_to, t0, x0, y0, h, climb = tl[0], tl[1], tl[2], tl[3], tl[4], tl[5]
    for j in range(T.shape[0]):
        t = T[j]
        if t_to <= t <= t0:
            ox[j] = x0
            oy[j] = y0
            oz[j] = min(h, climb * (t - t_to))
        else:
            ox[j] = np.nan
            oy[j] = np.nan
            oz[j] = np.nan


@nb.njit(cache=True)
def pair_conflict(ax, ay, az, bx, by, bz, d_h, d_v):
    """(violation, smallest horizontal distance) of two sampled tracks: violation = sum over the
    samples where both fly within d_v of each other vertically of max(0, d_h - horizontal
    distance) (m x samples; 0 = the constraint holds); the smallest distance is over the same
    samples (inf if there are none)."""
    viol = 0.0
    dmin = np.inf
    for j in range(ax.shape[0]):
        if math.isnan(ax[j]) or math.isnan(bx[j]):
            continue
        if abs(az[j] - bz[j]) >= d_v:
            continue
        d = math.hypot(ax[j] - bx[j], ay[j] - by[j])
        if d < dmin:
            dmin = d
        if d < d_h:
            viol += d_h - d
    return viol, dmin


def track_of(T: np.ndarray, timeline: Timeline, trajectory) -> np.ndarray:
    """(3, len(T)) positions x, y, z of a planned vehicle (its predicted ``Trajectory``)."""
    tau = np.maximum(T - timeline.t0_s, 0.0)
    inside = tau <= trajectory.duration_s
    mx = np.zeros(T.shape[0])
    my = np.zeros(T.shape[0])
    if inside.any():
        poses = trajectory.sample(tau[inside])
        mx[inside] = poses.x_m
        my[inside] = poses.y_m
    out = np.empty((3, T.shape[0]))
    end = trajectory.plan.legs[-1]
    fill_track(T, timeline.array(), float(trajectory.duration_s), float(end.x_m), float(end.y_m), mx, my,
               out[0], out[1], out[2])
    return out


def climb_track(T: np.ndarray, timeline: Timeline) -> np.ndarray:
    out = np.empty((3, T.shape[0]))
    climb_only(T, timeline.array(), out[0], out[1], out[2])
    return out


def required_m(dec, a: Timeline, b: Timeline) -> float:
    """The sampled horizontal distance two vehicles must keep (m): the separation plus what they
    can close in half a sample step (module doc)."""
    return float(dec.min_separation_m) + 0.5 * (a.top_speed_mps + b.top_speed_mps) * float(dec.sample_s)


def _fmt(t: float) -> str:
    return f"{round(t, 1) + 0.0:.1f} s"  # + 0.0: no "-0.0 s" for a take-off at -4e-16 s


def unavoidable_conflict(dec, T: np.ndarray, tls, diagonal_m: float) -> tuple[int, str, str] | None:
    """A conflict between two vehicles that no plan avoids, decided from the timelines alone
    (before planning): (index of the vehicle whose take-off to move, its field, the reason),
    or None. What every plan has in common, in this module's timeline model:

    - each vehicle k is at its start from its take-off to t0_k (the climb) and for its whole
      descent, ``altitude / LAND_RATE_MPS`` long, which begins at the earliest at t0_k (an
      empty route) and at the latest at :meth:`Timeline.latest_home_s` (the budget, its tail
      and the longest return); so it cannot be on the ground again before
      t0_k + descent_s, and between t0_k and then it is within ``top_speed_mps (t - t0_k)``
      of its start, at a height between ``h - LAND_RATE_MPS (t - t0_k)`` and h;
    - **departure**: at a sample of T where one vehicle climbs and another can be neither on
      the ground nor far enough from that start yet (the largest distance it can have flown
      is still below the separation required, and every height it can be at is within the
      vertical gap), every plan breaks the constraint there;
    - **shared launch point** (``separation`` mode, starts closer than the separation
      required): the two climbs and the two descents happen at those starts, so none of one
      vehicle's may overlap the other's by more than a sample step; when no placement of the
      two descents within their earliest and latest times keeps them apart and clear of the
      other's climb, every plan breaks the constraint.

    The climbs themselves are checked by the caller (both positions are known there). Both
    rules are necessary conditions of the check :func:`separation_report` makes on every plan,
    never stricter: a fleet they refuse is one the planner could only fail on.
    """
    s = float(dec.sample_s)
    d_v = dec.vertical_gap_m
    n = len(tls)
    for late in range(n):  # the vehicle that takes off later is the one to move
        for early in range(n):
            if early == late:
                continue
            a, b = tls[early], tls[late]
            if (a.t_takeoff_s, early) > (b.t_takeoff_s, late):
                continue
            r = required_m(dec, a, b)
            d = math.hypot(a.start_xy[0] - b.start_xy[0], a.start_xy[1] - b.start_xy[1])
            for m, c in ((a, b), (b, a)):  # m may be flying while c climbs
                why = _departure(T, m, c, d, r, d_v)
                if why is not None:
                    t, reach = why
                    who_m, who_c = (early, late) if m is a else (late, early)
                    return late, "takeoff_delay_s", (
                        f"vehicles[{who_c}] climbs at its start from {_fmt(c.t_takeoff_s)} to {_fmt(c.t0_s)} after "
                        f"last seen, while vehicles[{who_m}] (first leg at {_fmt(m.t0_s)}, its descent alone takes "
                        f"{_fmt(m.descent_s)}, so it cannot be down before {_fmt(m.t0_s + m.descent_s)}) can be at "
                        f"most {d + reach:.1f} m from there at {_fmt(t)}; they need {r:.1f} m: whatever the plan, they "
                        f"conflict. Delay vehicles[{late}]'s take-off further (takeoff_delay_s, or "
                        "deconfliction.stagger_s), or move its start")
            if math.isinf(d_v) and d < r and not _descents_fit(a, b, s, diagonal_m):
                return late, "takeoff_delay_s", (
                    f"vehicles[{early}] and vehicles[{late}] take off {d:.1f} m apart (they need {r:.1f} m), so "
                    f"neither one's climb nor its descent there may overlap the other's: the climbs are "
                    f"{_fmt(a.t_takeoff_s)} to {_fmt(a.t0_s)} and {_fmt(b.t_takeoff_s)} to {_fmt(b.t0_s)} after "
                    f"last seen, the descents take {_fmt(a.descent_s)} and {_fmt(b.descent_s)} and begin at the "
                    f"latest at {_fmt(a.latest_home_s(diagonal_m))} and {_fmt(b.latest_home_s(diagonal_m))}; no "
                    "order of their landings fits, whatever the plans. Move a start away from the other, fly "
                    f"lower (a shorter descent), or change vehicles[{late}]'s take-off delay (takeoff_delay_s, "
                    "or deconfliction.stagger_s)")
    return None


def _departure(T, m: Timeline, c: Timeline, d: float, r: float, d_v: float):
    """(first sample, m's largest distance from its start there) where c climbs and m is surely
    airborne, too close and within the vertical gap (see :func:`unavoidable_conflict`); None if none."""
    eps = 1e-9
    t_down = m.t0_s + m.descent_s  # m's earliest landing
    lo, hi = max(c.t_takeoff_s, m.t0_s), min(c.t0_s, t_down)
    if lo > hi:
        return None
    for t in T[(T >= lo - eps) & (T <= hi + eps)]:
        t = float(t)
        if not (c.t_takeoff_s <= t <= c.t0_s and m.t0_s < t < t_down):
            continue  # a sample outside either phase, by rounding: left to the plan's check
        reach = m.top_speed_mps * (t - m.t0_s)
        if d + reach >= r - eps:
            return None  # from here on m can be far enough
        z_c = min(c.altitude_m, c.climb_rate_mps * (t - c.t_takeoff_s))
        z_low = max(m.altitude_m - m.land_rate_mps * (t - m.t0_s), 0.0)
        if max(m.altitude_m - z_c, z_c - z_low) < d_v:
            return t, reach
    return None


def _descents_fit(a: Timeline, b: Timeline, s: float, diagonal_m: float) -> bool:
    """Whether the descents of two vehicles sharing a launch point can be placed (each beginning
    between its first leg and its latest return) so that neither overlaps the other's descent
    or climb by more than s (see :func:`unavoidable_conflict`)."""
    def allowed(v: Timeline, other: Timeline) -> list[tuple[float, float]]:
        lo, hi = v.t0_s, v.latest_home_s(diagonal_m)
        before = (lo, min(hi, other.t_takeoff_s + s - v.descent_s))  # landed before the other takes off
        after = (max(lo, other.t0_s - s), hi)  # begun once the other has climbed
        return [iv for iv in (before, after) if iv[0] <= iv[1]]

    for xa in allowed(a, b):
        for xb in allowed(b, a):
            if xb[1] - xa[0] >= a.descent_s - s or xa[1] - xb[0] >= b.descent_s - s:
                return True
    return False


@dataclass(frozen=True)
class SeparationReport:
    """Smallest distances between the vehicles' predicted tracks.

    min_horizontal_m: smallest horizontal distance at a sample where two vehicles flew within
    the vertical gap of each other (None if that never happened, e.g. in distinct bands);
    pairs: per pair (i, j) that distance; min_vertical_m: smallest altitude difference of two
    airborne vehicles in flight at the same instant (both at mission altitude); violations:
    the pairs that break the constraint (empty on every returned plan).
    """

    min_horizontal_m: float | None
    pairs: dict
    min_vertical_m: float | None
    violations: tuple
    required_m: dict

    def to_dict(self) -> dict:
        return {"min_horizontal_separation_m": self.min_horizontal_m,
                "min_vertical_separation_m": self.min_vertical_m,
                "pairs": [{"vehicles": list(k), "min_horizontal_separation_m": v, "required_m": self.required_m[k]}
                          for k, v in self.pairs.items()],
                "violations": [list(v) for v in self.violations]}


def separation_report(tracks, timelines, dec) -> SeparationReport:
    """Check every pair of (3, n) tracks on one time grid against the constraint ``dec``."""
    pairs, req, viol = {}, {}, []
    d_v = dec.vertical_gap_m
    min_vert = math.inf
    for j in range(len(tracks)):
        for i in range(j):
            r = required_m(dec, timelines[i], timelines[j])
            v, dmin = pair_conflict(*tracks[i], *tracks[j], r, d_v)
            pairs[(i, j)] = None if not math.isfinite(dmin) else float(dmin)
            req[(i, j)] = r
            if v > 0:
                viol.append((i, j))
            both = ~np.isnan(tracks[i][2]) & ~np.isnan(tracks[j][2])
            both &= (tracks[i][2] >= timelines[i].altitude_m - 1e-9) & (tracks[j][2] >= timelines[j].altitude_m - 1e-9)
            if both.any():
                min_vert = min(min_vert, float(np.min(np.abs(tracks[i][2][both] - tracks[j][2][both]))))
    finite = [d for d in pairs.values() if d is not None]
    return SeparationReport(min(finite) if finite else None, pairs, min_vert if math.isfinite(min_vert) else None,
                            tuple(viol), req)
