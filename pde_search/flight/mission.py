"""The MAVLink mission of a plan: the one builder that upload and mission files share.

:func:`build_mission` turns a plan GeoJSON dict (see :mod:`pde_search.geojson`) into
the list of MISSION_ITEM_INT items a vehicle flies. Layout (``seq`` in order)::

    px4                                   ardupilot
    -----------------------------------   -------------------------------------------
                                          NAV_WAYPOINT  home = the UAV start (seq 0)
    NAV_TAKEOFF   at the start, alt h     NAV_TAKEOFF   at the start, alt h
    DO_CHANGE_SPEED  ground speed         DO_CHANGE_SPEED  ground speed
    DO_GIMBAL_MANAGER_PITCHYAW  tilt      DO_MOUNT_CONTROL  tilt
    NAV_WAYPOINT look 1 (yaw = psi_1)     CONDITION_YAW psi_1, NAV_WAYPOINT look 1
    ...                                   ...
    NAV_WAYPOINT look N (yaw = psi_N)     CONDITION_YAW psi_N, NAV_WAYPOINT look N
    NAV_RETURN_TO_LAUNCH                  NAV_RETURN_TO_LAUNCH

Conventions (SPEC section 8):

- Positions: lat/lon as degE7 integers, rounded to nearest (``round(deg * 1e7)``);
  altitude ``z`` in metres above the launch point (``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``),
  the plan altitude for every positional item.
- Items without a position (DO_*, CONDITION_*, RTL) use ``MAV_FRAME_MISSION``: PX4
  rejects these commands in a global frame (``MAV_MISSION_UNSUPPORTED``), and in
  MAV_FRAME_MISSION params 5/6 are plain integers (the gimbal flags), not degE7.
- Headings are compass degrees in [0, 360), clockwise from north (the plan's
  ``heading_deg``). Look k is taken facing psi_k, the heading of step k.
- PX4: NAV_WAYPOINT param4 = heading of the look (PX4 yaws there).
- ArduPilot ignores waypoint yaw, so each look gets a MAV_CMD_CONDITION_YAW (param1
  heading, param2 0 = default rate, param3 0 = shortest direction, param4 0 = absolute).
  ArduPilot runs the DO/CONDITION commands that follow nav item k-1 once k-1 is
  complete, i.e. while it flies to item k (AP_Mission::advance_current_nav_cmd), and
  copter's verify_yaw re-asserts the fixed yaw after the new waypoint started. So the
  CONDITION_YAW for look k sits after waypoint k-1 and right before waypoint k: the
  vehicle turns to psi_k on the way and still faces it while it holds at waypoint k.
  (Placed after waypoint k it would only turn once the look and its hold were over.)
  The waypoint's param4 still carries the heading, for ground stations to show.
- ArduPilot reserves seq 0 for the home position, so its list starts with a home item
  (NAV_WAYPOINT at the start, MAV_FRAME_GLOBAL_INT, z 0: the ground elevation is
  unknown here; ArduPilot replaces home with the real launch point when it arms).
- Gimbal: the plan's camera tilt phi is measured from nadir (0 = straight down) and
  the camera looks forward along the heading (the footprint lies ahead of the UAV).
  MAVLink gimbal pitch is measured from the horizon, positive up, so straight down is
  -90 and the tilt becomes ``pitch = phi - 90`` (= -(90 - phi); 30 -> -60 degrees).
  Gimbal yaw 0 relative to the vehicle (the vehicle faces the heading).
  PX4, MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW: param1 pitch, param2 yaw 0, param3/param4
  rates NaN (unused), x = flags ROLL_LOCK|PITCH_LOCK (roll and pitch relative to the
  horizon, yaw follows the vehicle), y = 0, z = 0 (all gimbal devices).
  ArduPilot, MAV_CMD_DO_MOUNT_CONTROL: param1 pitch, param2 roll 0, param3 yaw 0
  (body frame), z = MAV_MOUNT_MODE_MAVLINK_TARGETING.
- Speed: MAV_CMD_DO_CHANGE_SPEED param1 1 (ground speed), param2 the speed, param3 -1
  (throttle unchanged). Derived from the plan as the longest step length divided by
  dt (``max_k |w_k - w_{k-1}| / dt_s``, from the waypoints' local x_m/y_m): the lowest
  constant speed at which no step takes longer than the planned dt. If the path never
  moves, the problem's ``rho_max_m / dt_s`` is used. ``speed_mps`` overrides both.
- Takeoff: param4 yaw = the start heading (waypoint 0's heading), position = the start.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from ..errors import InvalidParameter

# MAVLink constants (common.xml); tests check them against pymavlink's dialect.
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_MISSION = 2
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_CONDITION_YAW = 115
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_MOUNT_CONTROL = 205
MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW = 1000
MAV_MISSION_TYPE_MISSION = 0
SPEED_TYPE_GROUNDSPEED = 1
GIMBAL_MANAGER_FLAGS_ROLL_LOCK = 4
GIMBAL_MANAGER_FLAGS_PITCH_LOCK = 8
MAV_MOUNT_MODE_MAVLINK_TARGETING = 2

AUTOPILOTS = ("px4", "ardupilot")
#: MAV_AUTOPILOT of each flavour (QGroundControl's firmwareType).
FIRMWARE_TYPE = {"px4": 12, "ardupilot": 3}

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
    index: int
    lat: float
    lon: float
    x_m: float
    y_m: float
    heading_deg: float
    altitude_m: float
    t_s: float


def degE7(deg: float) -> int:
    """Degrees -> degE7 integer, rounded to nearest."""
    return int(round(deg * 1e7))


def _num(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameter(field, f"must be a finite number, got {value!r}")
    return float(value)


def plan_waypoints(doc: dict) -> list[PlanWaypoint]:
    """The plan's waypoint features (index 0 = start, 1..N = looks), sorted, validated."""
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise InvalidParameter("plan", "must be a plan GeoJSON FeatureCollection")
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
        geom = f.get("geometry") or {}
        coords = geom.get("coordinates")
        if geom.get("type") != "Point" or not isinstance(coords, list) or len(coords) < 2:
            raise InvalidParameter(f"plan.features.waypoint[{i}].geometry", "must be a GeoJSON Point [lon, lat]")
        lon = _num(coords[0], f"plan.features.waypoint[{i}].lon")
        lat = _num(coords[1], f"plan.features.waypoint[{i}].lat")
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise InvalidParameter(f"plan.features.waypoint[{i}].geometry", f"lat/lon out of range: {lat}, {lon}")
        wps[i] = PlanWaypoint(
            index=i, lat=lat, lon=lon,
            x_m=_num(props.get("x_m"), f"plan.features.waypoint[{i}].x_m"),
            y_m=_num(props.get("y_m"), f"plan.features.waypoint[{i}].y_m"),
            heading_deg=_num(props.get("heading_deg"), f"plan.features.waypoint[{i}].heading_deg") % 360.0,
            altitude_m=_num(props.get("altitude_m"), f"plan.features.waypoint[{i}].altitude_m"),
            t_s=_num(props.get("t_s", 0.0), f"plan.features.waypoint[{i}].t_s"),
        )
    if len(wps) < 2 or sorted(wps) != list(range(len(wps))):
        raise InvalidParameter("plan.features", "needs waypoint features with index 0 (start) and 1..N (looks), "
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


def planned_speed_mps(doc: dict, waypoints: list[PlanWaypoint] | None = None) -> float:
    """Ground speed: longest planned step / dt; rho_max_m / dt_s if the path never moves."""
    problem = _problem(doc)
    dt = _num(problem.get("dt_s"), "plan.problem.dt_s")
    if dt <= 0:
        raise InvalidParameter("plan.problem.dt_s", f"must be > 0, got {dt}")
    wps = waypoints if waypoints is not None else plan_waypoints(doc)
    step = max(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in zip(wps, wps[1:]))
    if step > 1e-6:
        return step / dt
    rho_max = _num(problem.get("rho_max_m"), "plan.problem.rho_max_m")
    if rho_max <= 0:
        raise InvalidParameter("plan.problem.rho_max_m", "the path never moves and rho_max_m is not > 0")
    return rho_max / dt


def build_mission(doc: dict, *, autopilot: str = "px4", rtl: bool = True, hold_s: float = 0.0,
                  takeoff: bool = True, speed_mps: float | None = None) -> list[MissionItem]:
    """The mission items of a plan GeoJSON dict for ``autopilot`` ("px4" or "ardupilot").

    rtl: end with NAV_RETURN_TO_LAUNCH. hold_s: hold time at every look (NAV_WAYPOINT
    param1, seconds). takeoff: start with NAV_TAKEOFF (multirotors). speed_mps: the
    DO_CHANGE_SPEED ground speed; default longest step / dt (see the module docstring).
    Raises InvalidParameter naming the field on bad input.
    """
    if autopilot not in AUTOPILOTS:
        raise InvalidParameter("autopilot", f"must be one of {', '.join(AUTOPILOTS)}, got {autopilot!r}")
    hold = _num(hold_s, "hold_s")
    if hold < 0 or hold > 3600:
        raise InvalidParameter("hold_s", f"must be in [0, 3600] seconds, got {hold}")
    wps = plan_waypoints(doc)
    if speed_mps is None:
        speed = planned_speed_mps(doc, wps)
    else:
        speed = _num(speed_mps, "speed_mps")
        if not 0 < speed <= 100:
            raise InvalidParameter("speed_mps", f"must be in (0, 100] m/s, got {speed}")
    alt = wps[0].altitude_m
    for w in wps:
        if w.altitude_m != alt:
            raise InvalidParameter(f"plan.features.waypoint[{w.index}].altitude_m",
                                   f"all waypoints must share one altitude, got {w.altitude_m} and {alt}")
    if not 0 < alt <= 10000:
        raise InvalidParameter("plan.features.waypoint.altitude_m", f"must be in (0, 10000] m, got {alt}")
    pitch = gimbal_pitch_deg(camera_tilt_deg(doc))
    start = wps[0]

    rows: list[tuple] = []  # (frame, command, p1, p2, p3, p4, x, y, z)

    def positional(command, p1, p2, p3, p4, w: PlanWaypoint, z, frame=MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
        rows.append((frame, command, p1, p2, p3, p4, degE7(w.lat), degE7(w.lon), z))

    def command_only(command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0):
        rows.append((MAV_FRAME_MISSION, command, p1, p2, p3, p4, x, y, z))

    if autopilot == "ardupilot":
        positional(MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0, 0.0, start, 0.0, frame=MAV_FRAME_GLOBAL_INT)
    if takeoff:
        positional(MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 0.0, start.heading_deg, start, alt)
    command_only(MAV_CMD_DO_CHANGE_SPEED, float(SPEED_TYPE_GROUNDSPEED), speed, -1.0, 0.0)
    if autopilot == "px4":
        command_only(MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, pitch, 0.0, NAN, NAN,
                     x=GIMBAL_MANAGER_FLAGS_ROLL_LOCK | GIMBAL_MANAGER_FLAGS_PITCH_LOCK, y=0, z=0.0)
    else:
        command_only(MAV_CMD_DO_MOUNT_CONTROL, pitch, 0.0, 0.0, 0.0, z=float(MAV_MOUNT_MODE_MAVLINK_TARGETING))
    for w in wps[1:]:
        if autopilot == "ardupilot":
            command_only(MAV_CMD_CONDITION_YAW, w.heading_deg, 0.0, 0.0, 0.0)
        positional(MAV_CMD_NAV_WAYPOINT, hold, 0.0, 0.0, w.heading_deg, w, alt)
    if rtl:
        command_only(MAV_CMD_NAV_RETURN_TO_LAUNCH)

    return [
        MissionItem(seq=i, frame=fr, command=cmd, current=1 if i == 0 else 0, autocontinue=1,
                    param1=float(p1), param2=float(p2), param3=float(p3), param4=float(p4),
                    x=int(x), y=int(y), z=float(z))
        for i, (fr, cmd, p1, p2, p3, p4, x, y, z) in enumerate(rows)
    ]


def renumber(items: list[MissionItem], start: int = 0) -> list[MissionItem]:
    """The same items with seq start, start+1, ... (and current on the first)."""
    return [replace(it, seq=start + i, current=1 if i == 0 else 0) for i, it in enumerate(items)]


def home_position(doc: dict) -> tuple[float, float]:
    """(lat, lon) of the UAV start, waypoint 0 (the launch / home position)."""
    w = plan_waypoints(doc)[0]
    return w.lat, w.lon
