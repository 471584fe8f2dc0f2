"""A route: what one vehicle is told to fly, in local metres.

The start (where the vehicle hovers at the mission altitude before the first leg), then
legs: each ends at a waypoint and carries its own ground speed, a hold time on arrival
and, optionally, an explicit camera yaw (a hover-and-yaw leg: a zero-length leg whose
hold turns the vehicle, and the camera with it, to ``yaw``). Without a yaw the vehicle
faces the next waypoint. The flight model turns a route into a trajectory; the mission
builder turns the same route (on the Earth) into MAVLink items.

:func:`path_route` is the route of the paper's idealised path (one waypoint per look):
waypoints only where the path turns (a waypoint on a straight run changes nothing but
slows the vehicle down), one speed for every leg (the longest step / dt, the lowest
constant speed at which no step takes longer than dt).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: a waypoint whose legs turn by less than this (degrees) is not a turn
TURN_TOL_DEG = 0.5


@dataclass(frozen=True, eq=False)
class Route:
    """start_xy (m); x_m, y_m (M,): leg ends; speed_mps (M,): ground speed of each leg;
    hold_s (M,): hover on arrival (s); yaw_rad (M,): explicit camera heading held on the leg
    and its hold (rad CCW from east, NaN = face the next waypoint); yaw_rate_dps (M,): turn
    rate for that yaw (deg/s, NaN = the autopilot's default); altitude_m: height (m)."""

    start_xy: tuple[float, float]
    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    hold_s: np.ndarray
    yaw_rad: np.ndarray
    yaw_rate_dps: np.ndarray
    altitude_m: float

    def __post_init__(self):
        n = len(np.atleast_1d(self.x_m))
        for name in ("x_m", "y_m", "speed_mps", "hold_s", "yaw_rad", "yaw_rate_dps"):
            a = np.ascontiguousarray(np.broadcast_to(np.asarray(getattr(self, name), float), (n,)))
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    @property
    def length_m(self) -> float:
        xs = np.concatenate([[self.start_xy[0]], self.x_m])
        ys = np.concatenate([[self.start_xy[1]], self.y_m])
        return float(np.sum(np.hypot(np.diff(xs), np.diff(ys))))

    def headings_rad(self) -> np.ndarray:
        """Direction of each leg (rad CCW from east); a zero-length leg keeps the previous one."""
        xs = np.concatenate([[self.start_xy[0]], self.x_m])
        ys = np.concatenate([[self.start_xy[1]], self.y_m])
        dx, dy = np.diff(xs), np.diff(ys)
        out = np.arctan2(dy, dx)
        for k in range(len(out)):
            if math.hypot(dx[k], dy[k]) < 1e-9:
                out[k] = out[k - 1] if k else 0.0
        return out


def turns(ax, ay, bx, by, cx, cy, tol_deg: float = TURN_TOL_DEG) -> bool:
    """Whether the path a -> b -> c turns at b by at least tol_deg (a zero-length leg never turns)."""
    ux, uy, vx, vy = bx - ax, by - ay, cx - bx, cy - by
    if math.hypot(ux, uy) < 1e-9 or math.hypot(vx, vy) < 1e-9:
        return False
    return abs(math.degrees(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))) >= tol_deg


def path_route(problem, xs, ys) -> Route:
    """The route of the paper's path (waypoints 0..N, one per look): turning points only."""
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    steps = np.hypot(np.diff(xs), np.diff(ys))
    speed = float(steps.max()) / problem.dt_s if steps.size and steps.max() > 1e-6 else problem.rho_max_m / problem.dt_s
    keep = []
    last = 0
    for k in range(1, len(xs)):
        if math.hypot(xs[k] - xs[last], ys[k] - ys[last]) < 1e-6:
            continue  # no move since the last kept point
        if k < len(xs) - 1 and not turns(xs[last], ys[last], xs[k], ys[k], xs[k + 1], ys[k + 1]):
            if math.hypot(xs[k + 1] - xs[k], ys[k + 1] - ys[k]) >= 1e-6:
                continue
        keep.append(k)
        last = k
    if not keep:  # the path never moves: one zero-length leg
        keep = [len(xs) - 1]
    idx = np.array(keep)
    m = idx.size
    nan = np.full(m, np.nan)
    return Route((float(xs[0]), float(ys[0])), xs[idx], ys[idx], np.full(m, speed), np.zeros(m), nan, nan.copy(),
                 float(problem.altitude_m))
