"""The whole sortie a team flies, from take-off to landing, and what fits a battery (issue 21).

A sortie, in the order it is flown (the same timing as the fleet's timeline,
:mod:`pde_search.fleet.timeline`):

1. climb at the take-off point to the mission altitude h (``takeoff_to_first_leg_s``:
   h / the autopilot's climb rate + a settling time);
2. the mission from t0, as the flight model predicts it: from a take-off outside the search
   area its first leg is the transit in (it ends where the search begins, the optimiser's
   first waypoint, always in the area), then the search legs; the camera takes a photo every
   dt from t0, in transit too (the transit reported is the time until the vehicle enters the
   area), for at most N looks (the time budget N dt); the budget cut
   ends a route within :func:`mission_tail_s` of N dt (:mod:`pde_search.optimizers.legs`);
3. the return to launch: a straight line from the mission's end to the take-off point at the
   RTL speed (:func:`pde_search.fleet.timeline.rtl_speed_mps`; in wind, that speed less the
   wind and its gusts, the headwind of the worst direction);
4. the descent and landing at the take-off point at ``LAND_RATE_MPS`` (+ 1 s to touch down).

An endurance budget (:func:`endurance_looks`): the usable flight time of a full battery minus
a reserve (default :data:`DEFAULT_RESERVE_FRACTION` of it) must hold the climb, the longest
mission the budget cut allows (N dt + the tail), the longest return a route of the plan could
need (from the area's corner farthest from the take-off, or from the transit, nearer) and the
descent; the search gets what is left: N = the photos the camera takes in it, at dt.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidParameter
from .flown import takeoff_to_first_leg_s
from .vehicle import Vehicle

#: the reserve SAR pilots land with, as a fraction of the endurance, when none is given
DEFAULT_RESERVE_FRACTION = 0.2
#: seconds from the end of the descent to the motors' stop (as the fleet's latest landing)
TOUCHDOWN_S = 1.0
#: slowest return the model assumes in wind (m/s), however strong the headwind
MIN_RETURN_SPEED_MPS = 1.0
#: longest endurance a request may give (s): 10 h
MAX_ENDURANCE_S = 36_000.0


def return_speed_mps(vehicle: Vehicle) -> float:
    """Ground speed of the return to launch (m/s): the RTL speed, less the wind and its gusts (the
    worst case, a headwind all the way home)."""
    from ..fleet.timeline import rtl_speed_mps  # numba kernels: only when a sortie is timed

    wind = float(getattr(vehicle, "wind_speed_mps", 0.0)) + float(getattr(vehicle, "gust_mps", 0.0))
    return max(rtl_speed_mps(vehicle) - wind, MIN_RETURN_SPEED_MPS)


def descent_s(altitude_m: float) -> float:
    """Descent from the mission altitude and touch-down at the take-off point (s)."""
    from ..fleet.timeline import LAND_RATE_MPS

    return float(altitude_m) / LAND_RATE_MPS + TOUCHDOWN_S


def farthest_return_m(problem) -> float:
    """Longest way home a route of ``problem`` could need (m): from the area's corner farthest
    from the take-off point (a route's waypoints all lie in the area, or on the transit in)."""
    (x0, y0), w, h = problem.start_xy, problem.width_m, problem.height_m
    return max(math.hypot(cx - x0, cy - y0) for cx in (0.0, w) for cy in (0.0, h))


def mission_tail_s(vehicle: Vehicle, problem) -> float:
    """Longest a route of ``problem`` flies past its budget N dt (s), ArduCopter: the budget cut lets a
    leg run to the cut time (N dt + the braking time from the top speed) and the vehicle then stops at
    its end (another braking time), or a hover runs to the next whole second and may end with a camera
    turn of up to half a circle at ATC_SLEW_YAW; + 2 s of margin. Measured over 2500 random routes
    in each of 12 cases (6 budgets, a take-off inside and 300 m outside): at most 9.2 s past N dt at
    8 m/s with the defaults (this bound: 16.4 s). PX4's flight model has no such bound (measured up
    to 39 s past N dt on slow last legs): :func:`sortie_budget` refuses it."""
    from ..optimizers.legs import braking_time_s, vehicle_max_speed

    v = min(problem.rho_max_m / problem.dt_s, vehicle_max_speed(vehicle))
    yaw_rate_dps = float(getattr(vehicle, "ATC_SLEW_YAW", 6000.0)) / 100.0
    return 2.0 * braking_time_s(vehicle, v) + 180.0 / max(yaw_rate_dps, 1.0) + 2.0


@dataclass(frozen=True)
class SortieBudget:
    """What an endurance leaves the search (s): the fixed parts (climb, the mission's tail past
    N dt, the longest return, the descent), the search time and its looks."""

    endurance_s: float
    reserve_s: float
    climb_s: float
    tail_s: float
    return_max_s: float
    descent_s: float
    looks: int

    @property
    def overhead_s(self) -> float:
        """The time that is not the budget N dt (s): climb, tail, longest return, descent."""
        return self.climb_s + self.tail_s + self.return_max_s + self.descent_s

    @property
    def search_s(self) -> float:
        """The time the camera may run (s): endurance - reserve - the overhead."""
        return self.endurance_s - self.reserve_s - self.overhead_s


def check_endurance(endurance_s, reserve_s) -> tuple[float, float]:
    """(endurance_s, reserve_s) as floats, the reserve defaulting to DEFAULT_RESERVE_FRACTION of the
    endurance; :class:`InvalidParameter` naming ``endurance_s`` or ``reserve_s``."""
    try:
        e = float(endurance_s)
    except (TypeError, ValueError):
        raise InvalidParameter("endurance_s", f"must be a number of seconds, got {endurance_s!r}") from None
    if not (math.isfinite(e) and 0 < e <= MAX_ENDURANCE_S):
        raise InvalidParameter("endurance_s", f"must be in (0, {MAX_ENDURANCE_S:g}] s, got {endurance_s!r}")
    if reserve_s is None:
        return e, DEFAULT_RESERVE_FRACTION * e
    try:
        r = float(reserve_s)
    except (TypeError, ValueError):
        raise InvalidParameter("reserve_s", f"must be a number of seconds, got {reserve_s!r}") from None
    if not (math.isfinite(r) and 0 <= r < e):
        raise InvalidParameter("reserve_s", f"must be in [0, endurance_s = {e:g}) s, got {reserve_s!r}")
    return e, r


def sortie_budget(problem, vehicle: Vehicle, endurance_s, reserve_s=None, *, max_looks: int | None = None
                  ) -> SortieBudget:
    """What ``endurance_s`` (less ``reserve_s``) leaves ``problem``'s search (its looks replaced):
    looks = floor(search time / dt), at most ``max_looks``. :class:`InvalidParameter` naming
    ``endurance_s`` when not even one look fits, ``reserve_s`` / ``endurance_s`` for bad values."""
    e, r = check_endurance(endurance_s, reserve_s)
    if vehicle.autopilot != "ardupilot":
        raise InvalidParameter("endurance_s", f"not for {vehicle.autopilot} yet: its flight model does not bound how "
                                              "long a mission runs past its last photo (measured up to 39 s); give "
                                              "looks, or plan for ardupilot")
    climb = takeoff_to_first_leg_s(vehicle, problem.altitude_m)
    tail = mission_tail_s(vehicle, problem)
    back = farthest_return_m(problem) / return_speed_mps(vehicle)
    down = descent_s(problem.altitude_m)
    search = e - r - (climb + tail + back + down)
    n = math.floor(search / problem.dt_s + 1e-9)
    if n < 1:
        raise InvalidParameter("endurance_s", f"{e:g} s less the reserve {r:g} s leaves no time to search: the "
                                              f"climb ({climb:.1f} s), the mission's end past its last photo "
                                              f"({tail:.1f} s), the longest return ({back:.1f} s) and the descent "
                                              f"({down:.1f} s) take {climb + tail + back + down:.1f} s, and one "
                                              f"look {problem.dt_s:g} s more")
    if max_looks is not None:
        n = min(n, int(max_looks))
    return SortieBudget(e, r, climb, tail, back, down, int(n))


#: time step (s) at which the transit's entry into the area is found on the predicted trajectory
ENTRY_STEP_S = 0.05


#: how close to the area (m) the vehicle counts as in it (the autopilot cuts a corner on the area's edge)
ENTRY_TOLERANCE_M = 1.0


def transit_in(problem, flight) -> tuple[float, float]:
    """(s, m): how long the mission flies from t0 until the vehicle enters the search area (within
    ENTRY_TOLERANCE_M of it), and how far it flew to get there; (0, 0) from a take-off inside. The first
    leg from a take-off outside ends in the area, so the transit ends by that leg's end at the latest;
    a budget that ended in transit (the first waypoint, its cut, outside the area): the whole mission."""
    traj, plan = flight.trajectory, flight.plan
    if problem.start_outside_m <= 0 or not plan.legs:
        return 0.0, 0.0
    x1, y1 = plan.waypoints_xy[1]
    w, h = problem.width_m, problem.height_m
    end = float(traj.duration_s)
    cut = not (0 <= x1 <= w and 0 <= y1 <= h)
    if not cut:
        end = min(float(traj.reached_s[0]), end)
    t = np.append(np.arange(0.0, end, ENTRY_STEP_S), end)
    poses = traj.sample(t)
    tol = ENTRY_TOLERANCE_M
    inside = (poses.x_m >= -tol) & (poses.x_m <= w + tol) & (poses.y_m >= -tol) & (poses.y_m <= h + tol)
    k = int(np.argmax(inside)) if inside.any() and not cut else len(t) - 1
    return float(t[k]), float(np.hypot(np.diff(poses.x_m[:k + 1]), np.diff(poses.y_m[:k + 1])).sum())


def sortie_times(problem, vehicle: Vehicle, flight) -> dict:
    """The predicted sortie of a plan (s, m): climb, transit in (from a take-off outside the area,
    until the vehicle enters it: :func:`transit_in`), search (the rest of the mission), return (from
    the mission's end to the take-off point), descent; their total, and the transit and return
    distances."""
    traj, plan = flight.trajectory, flight.plan
    climb = takeoff_to_first_leg_s(vehicle, problem.altitude_m)
    duration = float(traj.duration_s)
    wxy = plan.waypoints_xy
    transit, transit_m = transit_in(problem, flight)
    end = wxy[-1]
    home_m = float(math.hypot(end[0] - problem.start_xy[0], end[1] - problem.start_xy[1]))
    back = home_m / return_speed_mps(vehicle)
    down = descent_s(problem.altitude_m)
    return {"climb_s": climb, "transit_s": transit, "search_s": duration - transit, "return_s": back,
            "descent_s": down, "total_s": climb + duration + back + down, "transit_m": transit_m,
            "return_m": home_m, "takeoff_outside_m": float(problem.start_outside_m)}
