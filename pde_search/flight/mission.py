"""The MAVLink mission of a plan: the one builder that upload and mission files share.

:func:`mission_spec` reads what a plan GeoJSON (see :mod:`pde_search.geojson`) asks
the vehicle to fly: its ``waypoint`` features (index 0 = the start, 1..M the ends of
the legs, each with the leg's ground speed, hold time and optional yaw command),
the camera interval and tilt, and the search area. :func:`build_mission` turns that
into the MISSION_ITEM_INT items a vehicle flies, :func:`build_fence` into the
inclusion geofence (MAV_MISSION_TYPE_FENCE). Layout (``seq`` in order)::

    px4                                      ardupilot
    ---------------------------------------  ------------------------------------------
                                             NAV_WAYPOINT  home = the UAV start (seq 0)
    NAV_TAKEOFF   at the start, alt h        NAV_TAKEOFF   at the start, alt h
    DO_SET_CAM_TRIGG_INTERVAL dt (ms)        IMAGE_START_CAPTURE  interval dt, forever
    DO_TRIGGER_CONTROL  on                   DO_CHANGE_SPEED  leg 1 ground speed
    DO_CHANGE_SPEED  leg 1 ground speed      DO_MOUNT_CONTROL  tilt
    DO_GIMBAL_MANAGER_CONFIGURE -2 -2 -1 -1  [CONDITION_YAW  leg 1's yaw, if it has one]
    DO_GIMBAL_MANAGER_PITCHYAW  tilt         NAV_WAYPOINT  1 (hold)
    NAV_WAYPOINT  1 (hold, yaw or NaN)       [DO_CHANGE_SPEED if leg 2's speed differs]
    [DO_CHANGE_SPEED if leg 2's differs]     [CONDITION_YAW  leg 2's yaw]
    NAV_WAYPOINT  2                          NAV_WAYPOINT  2
    ...                                      ...
    DO_TRIGGER_CONTROL  off                  IMAGE_STOP_CAPTURE
    NAV_RETURN_TO_LAUNCH                     NAV_RETURN_TO_LAUNCH

Why this layout (from the autopilots' sources and documentation):

- Waypoints only where the path turns, never one per look: an autopilot slows down for
  every waypoint whatever the turn angle (ArduCopter's S-curves, PX4's acceptance
  radius), so a waypoint every 5 m triples the flight time (``../shared/flight-logs``).
  A plan's waypoints (format 2) are its flight plan, which never has a waypoint on a
  straight run (:func:`pde_search.flight.paths.path_flight_plan`): they are flown as they
  are, since they are what the flight model predicted. An older plan (format 1, one
  waypoint per look) is simplified here: waypoints that neither turn the path
  (``paths.TURN_TOL_DEG``) nor change the speed, hold or yaw are dropped.
- The camera is triggered on a timer of dt from the start of the first leg; a look is
  every photo after that, so the mission never needs a waypoint per look.
  ArduPilot (4.5 and later) runs MAV_CMD_IMAGE_START_CAPTURE in missions (param1 0 =
  every camera, param2 the interval in s, param3 0 = until stopped) and
  MAV_CMD_IMAGE_STOP_CAPTURE to stop (AP_Mission's camera commands; ArduPilot wiki,
  "Control a Camera"). PX4's camera_trigger driver takes MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL
  (param1 interval in ms) and MAV_CMD_DO_TRIGGER_CONTROL (param1 1 start, 0 stop) from
  missions, for cameras on the flight controller's outputs and (re-emitted) for MAVLink
  cameras of the camera protocol v1; TRIG_MODE must be 1 (time based, on command).
- ArduPilot starts the DO/CONDITION commands that follow nav item k-1 when k-1 is
  complete, i.e. while it flies to item k (AP_Mission::advance_current_nav_cmd), and
  runs them one after the other. So the items that belong to leg k sit right before
  waypoint k; the camera start comes first of leg 1's, so the timer starts with the
  leg; a CONDITION_YAW (which waits until the yaw is reached) comes last.
- Yaw: by default the vehicle faces the next waypoint (ArduPilot WP_YAW_BEHAVIOR 2;
  PX4 MPC_YAW_MODE 0 with waypoint yaw NaN), which is what the flight model predicts and
  what the camera heading of a look along a leg is. A leg with an explicit yaw (a
  hover-and-yaw leg) gets MAV_CMD_CONDITION_YAW on ArduPilot (param1 heading, param2
  rate deg/s or 0 for the default, param3 direction 0 shortest / 1 clockwise / -1
  counter-clockwise, param4 0 = absolute) and the waypoint's param4 on PX4, which turns
  the short way at MPC_YAWRAUTO_MAX (PX4 has no yaw rate or direction in missions, so
  a PX4 mission with either is refused rather than flown differently from its plan).
- PX4 only accepts DO_GIMBAL_MANAGER_PITCHYAW from a mission when the mission has taken
  gimbal control first: DO_GIMBAL_MANAGER_CONFIGURE with params -2, -2 (primary control
  to the mission's system/component) and -1, -1 (secondary unchanged).
- Positions: lat/lon as degE7 integers, rounded to nearest (``round(deg * 1e7)``);
  altitude ``z`` in metres above the launch point (``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``).
  Items without a position use ``MAV_FRAME_MISSION`` (PX4 rejects them in a global frame).
- ArduPilot reserves seq 0 for the home position, so its list starts with a home item
  (NAV_WAYPOINT at the start, MAV_FRAME_GLOBAL_INT, z 0).
- Gimbal: the plan's camera tilt phi is from nadir; MAVLink gimbal pitch is from the
  horizon, positive up: ``pitch = phi - 90`` (30 -> -60 degrees). PX4 PITCHYAW: x =
  ROLL_LOCK|PITCH_LOCK, yaw 0 relative to the vehicle. ArduPilot DO_MOUNT_CONTROL: z =
  MAV_MOUNT_MODE_MAVLINK_TARGETING.
- Speed: MAV_CMD_DO_CHANGE_SPEED (param1 1 ground speed, param2 m/s, param3 -1), before
  the first leg and before every leg whose speed differs from the previous one. A plan
  that needs more than the autopilot flies (PX4 MPC_XY_VEL_MAX, ArduPilot WPNAV_SPEED's
  upper limit 20 m/s, or the plan's vehicle parameters) is refused, naming the speed.
- Takeoff: param4 yaw = the heading of the first leg, position = the start.
- Geofence: the search area grown by ``fence_margin_m`` as one inclusion polygon
  (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, param1 the vertex count), for the
  ``.plan`` file's geoFence and the optional fence upload; from a take-off outside the area,
  the convex hull of it and the take-off point (grown alike), which holds the transit in and
  the return.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from ..errors import InvalidParameter
from .paths import turns
from .trajectory import FlightPlan, Leg, YawCommand

# MAVLink constants (common.xml); tests check them against pymavlink's dialect.
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_MISSION = 2
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_CONDITION_YAW = 115
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_MOUNT_CONTROL = 205
MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL = 214
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE = 1001
MAV_CMD_IMAGE_START_CAPTURE = 2000
MAV_CMD_IMAGE_STOP_CAPTURE = 2001
MAV_CMD_DO_TRIGGER_CONTROL = 2003
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
MAV_MISSION_TYPE_MISSION = 0
MAV_MISSION_TYPE_FENCE = 1
SPEED_TYPE_GROUNDSPEED = 1
GIMBAL_MANAGER_FLAGS_ROLL_LOCK = 4
GIMBAL_MANAGER_FLAGS_PITCH_LOCK = 8
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2

AUTOPILOTS = ("px4", "ardupilot")
#: MAV_AUTOPILOT of each flavour (QGroundControl's firmwareType).
FIRMWARE_TYPE = {"px4": 12, "ardupilot": 3}
#: largest ground speed each autopilot flies in a mission by default (m/s): PX4's
#: MPC_XY_VEL_MAX default, ArduPilot's WPNAV_SPEED upper limit (2000 cm/s)
DEFAULT_MAX_SPEED_MPS = {"px4": 12.0, "ardupilot": 20.0}
#: default margin of the geofence around the search area (m)
FENCE_MARGIN_M = 10.0

NAN = float("nan")


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT: x/y are lat/lon in degE7 (or plain integers in
    MAV_FRAME_MISSION), z the altitude in metres relative to launch."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int = MAV_MISSION_TYPE_MISSION

    @property
    def has_position(self) -> bool:
        return self.frame != MAV_FRAME_MISSION

    @property
    def lat(self) -> float | None:
        return self.x / 1e7 if self.has_position else None

    @property
    def lon(self) -> float | None:
        return self.y / 1e7 if self.has_position else None

    def params(self) -> list[float]:
        """The seven command parameters in float form (degrees for lat/lon)."""
        if self.has_position:
            return [self.param1, self.param2, self.param3, self.param4, self.x / 1e7, self.y / 1e7, self.z]
        return [self.param1, self.param2, self.param3, self.param4, float(self.x), float(self.y), self.z]

    def to_dict(self) -> dict:
        """JSON-ready dict (NaN as None)."""
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class PlanWaypoint:
    """A mission waypoint of a plan. index 0 = the start (take-off point), 1..M the ends of
    the legs. speed_mps: ground speed of the leg that ends here (None: the plan's speed);
    hold_s: hover time on arrival (s); yaw: an explicit camera heading (CONDITION_YAW, from
    the moment the leg starts, held through its hold; None: face the next waypoint), read
    from the feature's ``yaw_deg`` (compass), ``yaw_rate_dps`` (0 = the autopilot's
    default) and ``yaw_direction`` (0 shortest, 1 clockwise, -1 counter-clockwise);
    heading_deg: the direction of the leg (compass); t_s: planned arrival time after the
    start of the first leg (s)."""

    index: int
    lat: float
    lon: float
    x_m: float
    y_m: float
    heading_deg: float
    altitude_m: float
    t_s: float
    speed_mps: float | None = None
    hold_s: float = 0.0
    yaw: YawCommand | None = None


@dataclass(frozen=True)
class MissionSpec:
    """What a plan asks one vehicle to fly. waypoints[0] is the start. speeds: the ground
    speed of each leg (m/s, len = len(waypoints) - 1). camera_interval_s: the camera timer
    (the plan's dt). tilt_deg: camera tilt from nadir. fence: the search area's corners
    as (lat, lon), counter-clockwise, not closed; None when the plan has no area."""

    waypoints: list[PlanWaypoint]
    speeds: list[float]
    altitude_m: float
    camera_interval_s: float
    tilt_deg: float
    fence: list[tuple[float, float]] | None
    max_speed_mps: dict


def degE7(deg: float) -> int:
    """Degrees -> degE7 integer, rounded to nearest."""
    return int(round(deg * 1e7))


def _num(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameter(field, f"must be a finite number, got {value!r}")
    return float(value)


def _opt_num(value, field: str) -> float | None:
    return None if value is None else _num(value, field)


def plan_waypoints(doc: dict) -> list[PlanWaypoint]:
    """The plan's waypoint features (index 0 = start, 1..M = leg ends), sorted, validated."""
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InvalidParameter("plan", "must be a plan GeoJSON FeatureCollection")
    if isinstance(doc.get("plan"), dict) and "fleet" in doc["plan"]:  # pde_search.fleet.geojson
        raise InvalidParameter("plan", f"is a fleet plan of {len(doc['plan'].get('vehicles') or [])} vehicles, one "
                                       "mission each: take one vehicle's document (GET /plans/{id}/vehicles/{i}/...)")
    features = doc.get("features")
    if not isinstance(features, list):
        raise InvalidParameter("plan.features", "must be a list of GeoJSON features")
    wps: dict[int, PlanWaypoint] = {}
    for f in features:
        props = (f or {}).get("properties") or {}
        if props.get("kind") != "waypoint":
            continue
        i = props.get("index")
        if isinstance(i, bool) or not isinstance(i, int) or i < 0:
            raise InvalidParameter("plan.features.waypoint.index", f"must be a non-negative integer, got {i!r}")
        if i in wps:
            raise InvalidParameter("plan.features.waypoint.index", f"waypoint {i} appears twice")
        where = f"plan.features.waypoint[{i}]"
        geom = f.get("geometry") or {}
        coords = geom.get("coordinates")
        if geom.get("type") != "Point" or not isinstance(coords, list) or len(coords) < 2:
            raise InvalidParameter(f"{where}.geometry", "must be a GeoJSON Point [lon, lat]")
        lon = _num(coords[0], f"{where}.lon")
        lat = _num(coords[1], f"{where}.lat")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise InvalidParameter(f"{where}.geometry", f"lat/lon out of range: {lat}, {lon}")
        speed = _opt_num(props.get("speed_mps"), f"{where}.speed_mps")
        if speed is not None and not 0 < speed <= 100:
            raise InvalidParameter(f"{where}.speed_mps", f"must be in (0, 100] m/s, got {speed}")
        hold = _num(props.get("hold_s", 0.0), f"{where}.hold_s")
        if not 0 <= hold <= 3600:
            raise InvalidParameter(f"{where}.hold_s", f"must be in [0, 3600] s, got {hold}")
        yaw_deg = _opt_num(props.get("yaw_deg"), f"{where}.yaw_deg")
        yaw = None
        if yaw_deg is not None:
            rate = _num(props.get("yaw_rate_dps", 0.0), f"{where}.yaw_rate_dps")
            if not 0 <= rate <= 360:
                raise InvalidParameter(f"{where}.yaw_rate_dps", f"must be in [0, 360] deg/s (0 = default), got {rate}")
            direction = props.get("yaw_direction", 0)
            if direction not in (-1, 0, 1) or isinstance(direction, bool):
                raise InvalidParameter(f"{where}.yaw_direction", f"must be -1, 0 or 1, got {direction!r}")
            yaw = YawCommand(heading_deg=yaw_deg % 360.0, rate_dps=rate, direction=int(direction))
        wps[i] = PlanWaypoint(
            index=i, lat=lat, lon=lon,
            x_m=_num(props.get("x_m"), f"{where}.x_m"),
            y_m=_num(props.get("y_m"), f"{where}.y_m"),
            heading_deg=_num(props.get("heading_deg"), f"{where}.heading_deg") % 360.0,
            altitude_m=_num(props.get("altitude_m"), f"{where}.altitude_m"),
            t_s=_num(props.get("t_s", 0.0), f"{where}.t_s"),
            speed_mps=speed, hold_s=hold, yaw=yaw,
        )
    if len(wps) < 2 or sorted(wps) != list(range(len(wps))):
        raise InvalidParameter("plan.features", "needs waypoint features with index 0 (start) and 1..M (legs), "
                                                f"got indices {sorted(wps)}")
    return [wps[i] for i in range(len(wps))]


def _problem(doc: dict) -> dict:
    problem = ((doc.get("plan") or {}).get("problem")) if isinstance(doc, dict) else None
    if not isinstance(problem, dict):
        raise InvalidParameter("plan.problem", "missing: the plan GeoJSON must carry plan.problem")
    return problem


def camera_tilt_deg(doc: dict) -> float:
    cam = _problem(doc).get("camera") or {}
    tilt = _num(cam.get("tilt_deg"), "plan.problem.camera.tilt_deg")
    if not 0.0 <= tilt < 90.0:
        raise InvalidParameter("plan.problem.camera.tilt_deg", f"must be in [0, 90) degrees, got {tilt}")
    return tilt


def gimbal_pitch_deg(tilt_from_nadir_deg: float) -> float:
    """Camera tilt from nadir -> MAVLink gimbal pitch (from the horizon, negative down)."""
    return tilt_from_nadir_deg - 90.0


def _dt(doc: dict) -> float:
    dt = _num(_problem(doc).get("dt_s"), "plan.problem.dt_s")
    if dt <= 0:
        raise InvalidParameter("plan.problem.dt_s", f"must be > 0, got {dt}")
    return dt


def planned_speed_mps(doc: dict, waypoints: list[PlanWaypoint] | None = None) -> float:
    """The plan's single ground speed, for plans whose waypoints carry none (one waypoint per
    look): the longest step / dt, the lowest constant speed at which no step takes longer
    than dt; rho_max_m / dt_s if the path never moves."""
    dt = _dt(doc)
    wps = waypoints if waypoints is not None else plan_waypoints(doc)
    step = max(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(wps, wps[1:]))
    if step > 1e-6:
        return step / dt
    rho_max = _num(_problem(doc).get("rho_max_m"), "plan.problem.rho_max_m")
    if rho_max <= 0:
        raise InvalidParameter("plan.problem.rho_max_m", "the path never moves and rho_max_m is not > 0")
    return rho_max / dt


def simplify(waypoints: list[PlanWaypoint], speeds: list[float]) -> tuple[list[PlanWaypoint], list[float]]:
    """Drop the waypoints that do not turn the path and change nothing (speed, hold, yaw),
    and zero-length legs that hold nothing; keeps the start and the last waypoint."""
    keep_w, keep_s = [waypoints[0]], []
    for k in range(1, len(waypoints)):
        w = waypoints[k]
        last = k == len(waypoints) - 1
        prev = keep_w[-1]
        moved = math.hypot(w.x_m - prev.x_m, w.y_m - prev.y_m) >= 1e-6
        does_something = w.hold_s > 0 or w.yaw is not None
        if not last:
            nxt = waypoints[k + 1]
            same_next = speeds[k] == speeds[k - 1] and nxt.yaw is None
            if not does_something and same_next and (
                    not moved or not turns(prev.x_m, prev.y_m, w.x_m, w.y_m, nxt.x_m, nxt.y_m)):
                continue
        elif not moved and not does_something and len(keep_w) > 1:
            continue
        keep_w.append(w)
        keep_s.append(speeds[k - 1])
    return keep_w, keep_s


def _hull(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Convex hull of ``points``, counter-clockwise from the lowest (then leftmost) point (Andrew's chain)."""
    pts = sorted(set(points), key=lambda p: (p[1], p[0]))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _fence(doc: dict, margin_m: float) -> list[tuple[float, float]] | None:
    """The search area grown by margin_m, as (lat, lon) corners, CCW (SW, SE, NE, NW); from a take-off
    outside the area, the convex hull of that and the take-off point's square of side 2 margin_m (it
    holds the whole transit in and the return: a straight line between two points of a convex polygon)."""
    problem = _problem(doc)
    frame = (doc.get("plan") or {}).get("frame")
    if not isinstance(frame, dict) or "anchor_lat" not in frame:
        return None
    from ..geo import LocalFrame  # pyproj: only when a fence is built

    w = _num(problem.get("width_m"), "plan.problem.width_m")
    h = _num(problem.get("height_m"), "plan.problem.height_m")
    lf = LocalFrame.from_dict(frame)
    xs = [-margin_m, w + margin_m, w + margin_m, -margin_m]
    ys = [-margin_m, -margin_m, h + margin_m, h + margin_m]
    start = problem.get("start_xy")
    if isinstance(start, (list, tuple)) and len(start) == 2:
        x0, y0 = _num(start[0], "plan.problem.start_xy"), _num(start[1], "plan.problem.start_xy")
        if not (0 <= x0 <= w and 0 <= y0 <= h):  # a take-off outside the area
            corners = list(zip(xs, ys)) + [(x0 + sx * margin_m, y0 + sy * margin_m) for sx in (-1, 1)
                                           for sy in (-1, 1)]
            hull = _hull(corners)
            xs, ys = [p[0] for p in hull], [p[1] for p in hull]
    lon, lat = lf.to_lonlat(xs, ys)
    return [(float(a), float(b)) for a, b in zip(lat, lon)]


def mission_spec(doc: dict, *, fence_margin_m: float = FENCE_MARGIN_M) -> MissionSpec:
    """What the plan ``doc`` asks the vehicle to fly (validated; waypoints simplified)."""
    wps = plan_waypoints(doc)
    alt = wps[0].altitude_m
    for w in wps:
        if w.altitude_m != alt:
            raise InvalidParameter(f"plan.features.waypoint[{w.index}].altitude_m",
                                   f"all waypoints must share one altitude, got {w.altitude_m} and {alt}")
    if not 0 < alt <= 10000:
        raise InvalidParameter("plan.features.waypoint.altitude_m", f"must be in (0, 10000] m, got {alt}")
    default = None
    speeds = []
    for w in wps[1:]:
        if w.speed_mps is None:
            default = default if default is not None else planned_speed_mps(doc, wps)
            speeds.append(default)
        else:
            speeds.append(w.speed_mps)
    margin = _num(fence_margin_m, "fence_margin_m")
    if not 0 <= margin <= 10_000:
        raise InvalidParameter("fence_margin_m", f"must be in [0, 10000] m, got {margin}")
    if ((doc.get("plan") or {}).get("format") or 1) < 2:
        wps, speeds = simplify(wps, speeds)  # a format-1 plan: one waypoint per look
    # (a format-2 plan's waypoints are its flight plan, exactly what the flight model predicted)
    vehicle = (doc.get("plan") or {}).get("vehicle") or {}
    limits = dict(DEFAULT_MAX_SPEED_MPS)
    params = vehicle.get("params") or {}
    if vehicle.get("autopilot") == "px4" and isinstance(params.get("MPC_XY_VEL_MAX"), (int, float)):
        limits["px4"] = float(params["MPC_XY_VEL_MAX"])
    return MissionSpec(waypoints=wps, speeds=speeds, altitude_m=alt, camera_interval_s=_dt(doc),
                       tilt_deg=camera_tilt_deg(doc), fence=_fence(doc, margin), max_speed_mps=limits)


def _bearing_deg(a: PlanWaypoint, b: PlanWaypoint) -> float:
    """Compass bearing from a to b (b's own heading when they coincide)."""
    dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
    if math.hypot(dx, dy) < 1e-9:
        return b.heading_deg
    return (90.0 - math.degrees(math.atan2(dy, dx))) % 360.0


def _items(rows: list[tuple], mission_type: int = MAV_MISSION_TYPE_MISSION) -> list[MissionItem]:
    return [
        MissionItem(seq=i, frame=fr, command=cmd, current=1 if i == 0 else 0, autocontinue=1,
                    param1=float(p1), param2=float(p2), param3=float(p3), param4=float(p4),
                    x=int(x), y=int(y), z=float(z), mission_type=mission_type)
        for i, (fr, cmd, p1, p2, p3, p4, x, y, z) in enumerate(rows)
    ]


def build_mission(doc: dict, *, autopilot: str = "px4", rtl: bool = True, takeoff: bool = True,
                  spec: MissionSpec | None = None) -> list[MissionItem]:
    """The mission items of a plan GeoJSON dict for ``autopilot`` ("px4" or "ardupilot").

    rtl: end with NAV_RETURN_TO_LAUNCH. takeoff: start with NAV_TAKEOFF (multirotors).
    spec: the plan's :func:`mission_spec`, if already read. Raises InvalidParameter naming
    the field on bad input, and when a leg needs more speed than the autopilot flies.
    """
    if autopilot not in AUTOPILOTS:
        raise InvalidParameter("autopilot", f"must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
    spec = spec if spec is not None else mission_spec(doc)
    wps, alt = spec.waypoints, spec.altitude_m
    limit = spec.max_speed_mps[autopilot]
    for w, v in zip(wps[1:], spec.speeds):
        if v > limit + 1e-9:
            name = "MPC_XY_VEL_MAX" if autopilot == "px4" else "WPNAV_SPEED's upper limit"
            raise InvalidParameter("speed_mps", f"leg {w.index} needs a ground speed of {v:.2f} m/s, more than "
                                                f"{autopilot} flies in a mission ({name} = {limit:g} m/s); plan "
                                                f"with a lower uav.max_speed_mps")
    pitch = gimbal_pitch_deg(spec.tilt_deg)
    start = wps[0]
    rows: list[tuple] = []  # (frame, command, p1, p2, p3, p4, x, y, z)

    def positional(command, p1, p2, p3, p4, w: PlanWaypoint, z, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        rows.append((frame, command, p1, p2, p3, p4, degE7(w.lat), degE7(w.lon), z))

    def command_only(command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
        rows.append((MAV_FRAME_MISSION, command, p1, p2, p3, p4, x, y, z))

    if autopilot == "ardupilot":
        positional(MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, start, 0.0, frame=MAV_FRAME_GLOBAL_INT)
    if takeoff:
        positional(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, _bearing_deg(start, wps[1]), start, alt)
    interval = spec.camera_interval_s
    if autopilot == "px4":
        command_only(MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL, interval * 1000.0, -1.0, 0.0, 0.0)
        command_only(MAV_CMD_DO_TRIGGER_CONTROL, 1.0, -1.0, -1.0, 0.0)
    else:
        command_only(MAV_CMD_IMAGE_START_CAPTURE, 0.0, interval, 0.0, 0.0)
    command_only(MAV_CMD_DO_CHANGE_SPEED, float(SPEED_TYPE_GROUNDSPEED), spec.speeds[0], -1.0, 0.0)
    if autopilot == "px4":
        command_only(MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, -2.0, -2.0, -1.0, -1.0, z=0.0)
        command_only(MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, pitch, 0.0, NAN, NAN,
                     x=GIMBAL_MANAGER_FLAGS_ROLL_LOCK | GIMBAL_MANAGER_FLAGS_PITCH_LOCK, y=0, z=0.0)
    else:
        command_only(MAV_CMD_DO_MOUNT_CONTROL, pitch, 0.0, 0.0, 0.0, z=float(MAV_MOUNT_MODE_MAVLINK_TARGETING))
    for k, w in enumerate(wps[1:]):
        if k > 0 and spec.speeds[k] != spec.speeds[k - 1]:
            command_only(MAV_CMD_DO_CHANGE_SPEED, float(SPEED_TYPE_GROUNDSPEED), spec.speeds[k], -1.0, 0.0)
        if autopilot == "ardupilot" and w.yaw is not None:
            command_only(MAV_CMD_CONDITION_YAW, w.yaw.heading_deg, w.yaw.rate_dps, float(w.yaw.direction), 0.0)
        yaw_param = NAN
        if autopilot == "px4" and w.yaw is not None:
            if w.yaw.rate_dps or w.yaw.direction:
                raise InvalidParameter(f"plan.features.waypoint[{w.index}].yaw_rate_dps",
                                       "PX4 missions cannot set a yaw rate or direction (it turns the short way at "
                                       "MPC_YAWRAUTO_MAX); plan this sortie for PX4 or fly it with ArduPilot")
            yaw_param = w.yaw.heading_deg
        positional(MAV_CMD_NAV_WAYPOINT, w.hold_s, 0.0, 0.0, yaw_param, w, alt)
    if autopilot == "px4":
        command_only(MAV_CMD_DO_TRIGGER_CONTROL, 0.0, -1.0, -1.0, 0.0)
    else:
        command_only(MAV_CMD_IMAGE_STOP_CAPTURE, 0.0)
    if rtl:
        command_only(MAV_CMD_NAV_RETURN_TO_LAUNCH)
    return _items(rows)


def flight_plan(spec: MissionSpec) -> FlightPlan:
    """The flight model's input for the mission ``spec`` describes (local metres)."""
    wps = spec.waypoints
    legs = [Leg(w.x_m, w.y_m, v, w.hold_s, w.yaw) for w, v in zip(wps[1:], spec.speeds)]
    return FlightPlan(wps[0].x_m, wps[0].y_m, spec.altitude_m, tuple(legs))


def build_fence(doc: dict, *, spec: MissionSpec | None = None) -> list[MissionItem]:
    """The inclusion geofence of the plan (MAV_MISSION_TYPE_FENCE items, seq 0..n-1: the area's 4 corners, or
    the hull of the area and a take-off outside it, :func:`_fence`)."""
    spec = spec if spec is not None else mission_spec(doc)
    if not spec.fence:
        raise InvalidParameter("plan.frame", "the plan has no geographic frame, so no geofence")
    n = len(spec.fence)
    rows = [(MAV_FRAME_GLOBAL, MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, float(n), 0.0, 0.0, 0.0,
             degE7(lat), degE7(lon), 0.0) for lat, lon in spec.fence]
    return _items(rows, MAV_MISSION_TYPE_FENCE)


def home_position(doc: dict) -> tuple[float, float]:
    """(lat, lon) of the UAV start, waypoint 0 (the launch / home position)."""
    w = plan_waypoints(doc)[0]
    return w.lat, w.lon
