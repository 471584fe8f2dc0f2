"""The paper's idealised path as a flight plan: waypoints only where the path turns.

The paper's path has one waypoint per look (every dt, 5-15 m apart). A waypoint on a
straight run changes nothing but slows the vehicle down (an autopilot slows for every
waypoint), so :func:`path_flight_plan` keeps the points where the path turns by at least
``TURN_TOL_DEG`` (and the last one), and flies every leg at one speed: the longest step /
dt, the lowest constant speed at which no step takes longer than dt. The vehicle faces
the next waypoint, which is the paper's camera heading psi_k along step k.
"""
from __future__ import annotations

import math

import numpy as np

from .trajectory import FlightPlan, Leg

#: a waypoint whose legs turn by less than this (degrees) is not a turn
TURN_TOL_DEG = 0.5
#: points closer than this (m) are the same point
SAME_POINT_M = 1e-6


def turns(ax, ay, bx, by, cx, cy, tol_deg: float = TURN_TOL_DEG) -> bool:
    """Whether the path a -> b -> c turns at b by at least tol_deg (a zero-length leg never turns)."""
    ux, uy, vx, vy = bx - ax, by - ay, cx - bx, cy - by
    if math.hypot(ux, uy) < SAME_POINT_M or math.hypot(vx, vy) < SAME_POINT_M:
        return False
    return abs(math.degrees(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))) >= tol_deg


def turning_points(xs, ys) -> list[int]:
    """Indices (>= 1) of the points of the polyline xs, ys that a flight plan needs: where it
    turns, and the last point; repeated points are dropped."""
    keep: list[int] = []
    last = 0
    n = len(xs)
    for k in range(1, n):
        if math.hypot(xs[k] - xs[last], ys[k] - ys[last]) < SAME_POINT_M:
            continue
        nxt = next((j for j in range(k + 1, n) if math.hypot(xs[j] - xs[k], ys[j] - ys[k]) >= SAME_POINT_M), None)
        if nxt is not None and not turns(xs[last], ys[last], xs[k], ys[k], xs[nxt], ys[nxt]):
            continue
        keep.append(k)
        last = k
    return keep or [n - 1]


def path_speed_mps(problem, xs, ys) -> float:
    """Longest step / dt; rho_max / dt when the path never moves."""
    steps = np.hypot(np.diff(xs), np.diff(ys))
    if steps.size and steps.max() > SAME_POINT_M:
        return float(steps.max()) / problem.dt_s
    return problem.rho_max_m / problem.dt_s


def path_flight_plan(problem, xs, ys) -> FlightPlan:
    """The flight plan of the paper's path (waypoints 0..N, one per look)."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    speed = path_speed_mps(problem, xs, ys)
    legs = [Leg(float(xs[k]), float(ys[k]), speed if i == 0 else None)
            for i, k in enumerate(turning_points(xs, ys))]
    return FlightPlan(float(xs[0]), float(ys[0]), float(problem.altitude_m), tuple(legs))
