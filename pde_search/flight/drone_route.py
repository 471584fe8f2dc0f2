"""A plan's mission as the waypoint list that DJI's waypoint missions (WPML) and Litchi fly.

DJI's and Litchi's missions are a list of waypoints, each with the speed and heading of the
segment that *leaves* it and actions that run when the aircraft *reaches* it (rotate,
hover, gimbal). A plan's mission (:func:`pde_search.flight.mission.mission_spec`) is a list of
legs, each with the speed it is flown at, a hold on arrival and an optional yaw that starts
with the leg. :func:`drone_route` maps one onto the other:

- the start (plan waypoint 0) is drone waypoint 0; every leg that moves (at least
  ``SAME_POINT_M``) adds the waypoint it ends at; the leg's speed is written on the waypoint
  it starts from (so the last waypoint repeats the last leg's speed);
- heading: the aircraft faces the direction of travel ("follow wayline"), which is what
  the plan's flight model predicts and the camera heading of its looks along a leg; the
  waypoint also carries the compass bearing of the segment leaving it (the last one the
  bearing it arrived on);
- a leg that does not move (a hover: the planner's hover-and-yaw legs) becomes actions at
  the waypoint where the aircraft already is: its yaw (rotate to the heading, in the
  plan's direction, the short way when the plan says so) then its hold (hover);
- a leg that moves with a yaw: the rotation is an action at the waypoint it starts from
  and the segment holds that heading (``heading_mode`` "fixed") instead of facing the
  wayline; its hold is a hover where it ends;
- the hold of a leg that moves is a hover action at the waypoint it ends at.

The photo timer (every ``camera_interval_s`` from the start of the first leg to the last
waypoint) and the gimbal pitch are the mission's, not a waypoint's: the writers place them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..errors import InvalidParameter
from .mission import MissionSpec, PlanWaypoint, gimbal_pitch_deg

#: legs shorter than this (m) do not move: a hover at the previous waypoint
SAME_POINT_M = 0.01


@dataclass(frozen=True)
class Rotate:
    """Rotate the aircraft to ``heading_deg`` (compass), ``clockwise`` or not."""

    heading_deg: float
    clockwise: bool
    plan_index: int  # the plan leg (waypoint index) the yaw belongs to
    short_way: bool = True  # whether that direction is the shorter turn from the heading before it


@dataclass(frozen=True)
class Hover:
    seconds: float
    plan_index: int


@dataclass
class DroneWaypoint:
    """One waypoint of a DJI / Litchi mission. ``speed_mps`` and ``heading_deg`` are those of
    the segment that leaves it (for the last waypoint, of the segment that reached it);
    ``heading_mode`` "followWayline" (face the direction of travel) or "fixed" (hold the
    heading the aircraft has after this waypoint's actions: a moving leg with a yaw);
    ``actions`` run in order on arrival; ``plan_index`` the plan waypoint it is, ``merged``
    the plan waypoints (hover legs) folded into it."""

    plan_index: int
    lat: float
    lon: float
    x_m: float
    y_m: float
    altitude_m: float
    t_s: float
    speed_mps: float = 0.0
    heading_deg: float = 0.0
    heading_mode: str = "followWayline"
    actions: list = field(default_factory=list)
    merged: list = field(default_factory=list)


@dataclass
class DroneRoute:
    waypoints: list[DroneWaypoint]
    altitude_m: float
    camera_interval_s: float
    gimbal_pitch_deg: float
    distance_m: float
    duration_s: float


def _bearing(a, b) -> float:
    return (90.0 - math.degrees(math.atan2(b.y_m - a.y_m, b.x_m - a.x_m))) % 360.0


def _clockwise(current: float, target: float, direction: int) -> bool:
    if direction:
        return direction > 0
    return (target - current) % 360.0 <= 180.0


def heading_pm180(compass_deg: float) -> float:
    """Compass degrees [0, 360) -> (-180, 180] (DJI's heading convention)."""
    h = compass_deg % 360.0
    return h - 360.0 if h > 180.0 else h


def _mission_duration(doc: dict, wps: list[PlanWaypoint]) -> float:
    for f in doc.get("features") or []:
        props = (f or {}).get("properties") or {}
        if props.get("kind") == "flown_track" and isinstance(props.get("duration_s"), (int, float)):
            return float(props["duration_s"])
    return float(wps[-1].t_s + wps[-1].hold_s)


def drone_route(doc: dict, spec: MissionSpec, *, max_speed_mps: float, who: str) -> DroneRoute:
    """The plan's mission as DJI / Litchi waypoints; ``who`` names the target in errors
    ("DJI waypoint missions", "Litchi"), ``max_speed_mps`` its top waypoint speed."""
    wps, speeds = spec.waypoints, spec.speeds
    for w, v in zip(wps[1:], speeds):
        if v > max_speed_mps + 1e-9:
            raise InvalidParameter("speed_mps", f"leg {w.index} needs a ground speed of {v:.2f} m/s, more than "
                                                f"{who} fly ({max_speed_mps:g} m/s); plan with a lower "
                                                "uav.max_speed_mps")
    speeds = [min(v, max_speed_mps) for v in speeds]  # (a rounding over the top speed: the top speed)
    start = wps[0]
    out = [DroneWaypoint(plan_index=0, lat=start.lat, lon=start.lon, x_m=start.x_m, y_m=start.y_m,
                         altitude_m=spec.altitude_m, t_s=0.0)]
    first_move = next((w for w in wps[1:] if math.hypot(w.x_m - start.x_m, w.y_m - start.y_m) >= SAME_POINT_M), None)
    if first_move is None:
        raise InvalidParameter("plan.features.waypoint", f"the plan never moves from its start: {who} need at least "
                                                         "two waypoints")
    heading = _bearing(start, first_move)  # the take-off faces the first leg
    last_speed = speeds[0]
    distance = 0.0
    for w, v in zip(wps[1:], speeds):
        prev = out[-1]
        moves = math.hypot(w.x_m - prev.x_m, w.y_m - prev.y_m) >= SAME_POINT_M
        yaw = None if w.yaw is None else float(w.yaw.heading_deg or 0.0)  # (a plan's yaw is a heading)
        if w.yaw is not None and yaw is not None:
            cw = _clockwise(heading, yaw, w.yaw.direction)
            prev.actions.append(Rotate(yaw, cw, w.index, short_way=cw == _clockwise(heading, yaw, 0)))
            heading = yaw
        if not moves:  # a hover where the aircraft is
            if w.hold_s > 0:
                prev.actions.append(Hover(w.hold_s, w.index))
            prev.merged.append(w.index)
            continue
        bearing = _bearing(prev, w)
        distance += math.hypot(w.x_m - prev.x_m, w.y_m - prev.y_m)
        prev.speed_mps = v
        if yaw is not None:
            prev.heading_mode, prev.heading_deg = "fixed", yaw
        else:
            prev.heading_mode, prev.heading_deg = "followWayline", bearing
            heading = bearing
        last_speed = v
        nxt = DroneWaypoint(plan_index=w.index, lat=w.lat, lon=w.lon, x_m=w.x_m, y_m=w.y_m,
                            altitude_m=spec.altitude_m, t_s=w.t_s)
        if w.hold_s > 0:
            nxt.actions.append(Hover(w.hold_s, w.index))
        out.append(nxt)
    last = out[-1]
    last.speed_mps = last_speed
    last.heading_deg = heading
    last.heading_mode = "followWayline"  # no segment leaves it
    return DroneRoute(waypoints=out, altitude_m=spec.altitude_m, camera_interval_s=spec.camera_interval_s,
                      gimbal_pitch_deg=gimbal_pitch_deg(spec.tilt_deg), distance_m=distance,
                      duration_s=_mission_duration(doc, wps))
