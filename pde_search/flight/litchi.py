"""Litchi mission CSV of a plan (Litchi for DJI consumer drones; import it in Litchi Mission Hub).

``render_litchi(doc) -> str``: one row per waypoint of
:func:`pde_search.flight.drone_route.drone_route`, with Litchi Mission Hub's CSV columns
(:data:`COLUMNS`, the header row it writes and reads):

- ``latitude``, ``longitude`` (WGS84 degrees); ``altitude(m)`` the plan's altitude above the
  take-off point with ``altitudemode`` 0 (relative to take-off, not above ground);
- ``heading(deg)`` the compass bearing of the leg that leaves the waypoint (the last one:
  the bearing it arrived on), 0..360; ``curvesize(m)`` 0 (straight legs, stop at each
  waypoint); ``rotationdir`` 0 clockwise / 1 counter-clockwise, the short way from the
  previous waypoint's heading;
- ``gimbalmode`` 2 (interpolate between waypoints) with ``gimbalpitchangle`` the plan's
  pitch (tilt from nadir - 90) on every waypoint: a constant pitch;
- ``actiontype1..15`` / ``actionparam1..15``: -1 / 0 when unused; a hover leg is
  4 "rotate aircraft" (param: compass heading) then 0 "stay for" (param: milliseconds, at
  most 32000 each: a longer hold is several);
- ``speed(m/s)`` the ground speed of the leg that leaves the waypoint (never 0, which would
  mean Litchi's cruising speed);
- ``poi_*`` unused (0; ``poi_altitudemode`` 0);
- ``photo_timeinterval`` the plan's dt on every waypoint but the last (Litchi takes a photo
  every that many seconds from this waypoint to the next), -1 on the last;
  ``photo_distinterval`` -1 (unused).

What the CSV cannot carry are Litchi's mission settings, chosen in Mission Hub on import:
Heading Mode "Auto" (face the next waypoint: the plan's camera heading along every leg),
Finish Action "RTH", Path Mode "Straight Lines". A plan whose legs move while holding a yaw
cannot be expressed with Auto heading and is refused (the planner's yaws are all hovers).
"""
from __future__ import annotations

import csv
import io

from ..errors import InvalidParameter
from .drone_route import DroneRoute, Hover, Rotate, drone_route
from .mission import MissionSpec, mission_spec

MEDIA_TYPE = "text/csv; charset=utf-8"
#: Litchi's top waypoint speed (DJI SDK waypoint missions, m/s)
MAX_SPEED_MPS = 15.0
#: waypoints per mission (DJI SDK waypoint missions, which Litchi flies)
MAX_WAYPOINTS = 99
MAX_ACTIONS = 15
#: longest "stay for" action (ms, the DJI SDK's limit); a longer hover is several
MAX_STAY_MS = 32000
ACTION_STAY_MS = 0
ACTION_TAKE_PHOTO = 1
ACTION_ROTATE = 4
ACTION_TILT = 5
COLUMNS = (["latitude", "longitude", "altitude(m)", "heading(deg)", "curvesize(m)", "rotationdir", "gimbalmode",
            "gimbalpitchangle"]
           + [c for n in range(1, MAX_ACTIONS + 1) for c in (f"actiontype{n}", f"actionparam{n}")]
           + ["altitudemode", "speed(m/s)", "poi_latitude", "poi_longitude", "poi_altitude(m)", "poi_altitudemode",
              "photo_timeinterval", "photo_distinterval"])
GIMBAL_INTERPOLATE = 2
ALTITUDE_RELATIVE_TO_TAKEOFF = 0


def _num(v: float) -> str:
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)


def litchi_route(doc: dict, spec: MissionSpec | None = None) -> DroneRoute:
    spec = spec if spec is not None else mission_spec(doc)
    route = drone_route(doc, spec, max_speed_mps=MAX_SPEED_MPS, who="Litchi missions")
    fixed = [w for w in route.waypoints[:-1] if w.heading_mode == "fixed"]
    if fixed:
        leg = next(i for i in spec.waypoints if i.index > fixed[0].plan_index and i.yaw is not None)
        raise InvalidParameter(f"plan.features.waypoint[{leg.index}].yaw_deg",
                               "Litchi cannot hold a yaw while flying a leg (its Auto heading faces the next "
                               "waypoint); only hovers may turn the camera. Export this plan as DJI WPML or MAVLink")
    if len(route.waypoints) > MAX_WAYPOINTS:
        raise InvalidParameter("plan.features.waypoint", f"Litchi missions hold at most {MAX_WAYPOINTS} waypoints; "
                                                         f"this plan needs {len(route.waypoints)}")
    for i, w in enumerate(route.waypoints):
        for a in w.actions:
            if isinstance(a, Rotate) and not a.short_way:
                raise InvalidParameter(f"plan.features.waypoint[{a.plan_index}].yaw_direction",
                                       "Litchi's rotate action turns the short way; this hover turns the long way "
                                       "round. Export this plan as DJI WPML or MAVLink")
        n = len(_actions(w))
        if n > MAX_ACTIONS:
            raise InvalidParameter(f"plan.features.waypoint[{w.plan_index}]",
                                   f"Litchi waypoints hold at most {MAX_ACTIONS} actions; waypoint {i} needs {n} "
                                   "(its hovers)")
    return route


def _actions(w) -> list[tuple[int, float]]:
    """(action type, param) of a waypoint: rotate (compass heading), stay (ms, at most MAX_STAY_MS each)."""
    out: list[tuple[int, float]] = []
    for a in w.actions:
        if isinstance(a, Rotate):
            out.append((ACTION_ROTATE, a.heading_deg % 360.0))
        elif isinstance(a, Hover):
            ms = round(a.seconds * 1000.0)
            while ms > 0:
                out.append((ACTION_STAY_MS, min(ms, MAX_STAY_MS)))
                ms -= MAX_STAY_MS
    return out


def render_litchi(doc: dict, *, spec: MissionSpec | None = None, **_ignored) -> str:
    route = litchi_route(doc, spec)
    buf = io.StringIO()
    out = csv.writer(buf, lineterminator="\n")
    out.writerow(COLUMNS)
    previous = route.waypoints[0].heading_deg
    last = len(route.waypoints) - 1
    for i, w in enumerate(route.waypoints):
        actions = _actions(w)
        actions += [(-1, 0)] * (MAX_ACTIONS - len(actions))
        rotation = 0 if (w.heading_deg - previous) % 360.0 <= 180.0 else 1
        previous = w.heading_deg
        row = [_num(w.lat), _num(w.lon), _num(w.altitude_m), _num(w.heading_deg % 360.0), "0", str(rotation),
               str(GIMBAL_INTERPOLATE), _num(route.gimbal_pitch_deg)]
        for t, p in actions:
            row += [str(t), _num(p)]
        row += [str(ALTITUDE_RELATIVE_TO_TAKEOFF), _num(w.speed_mps), "0", "0", "0", "0",
                _num(route.camera_interval_s) if i < last else "-1", "-1"]
        out.writerow(row)
    return buf.getvalue()
