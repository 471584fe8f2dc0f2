"""The flight logs' files: a ``.mission.json`` as a :class:`FlightPlan`, and a flown track.

``NAME.mission.json`` (the format of ``../shared/flight-logs``; see its README): ``items``
(the uploaded MAVLink mission: seq, frame, command, params 1-4, x/y lat/lon, z),
``waypoints_xy_m`` (home and the waypoints in local metres, east/north), ``altitude_m``,
``speed_mps``, ``first_waypoint_seq`` / ``last_waypoint_seq`` and ``autopilot_params``
(without ``waypoints_xy_m`` they are computed from the items' lat/lon around ``home``).
:func:`plan_from_mission` reads the items the flight model needs, in mission order:

- NAV_WAYPOINT (16) from ``first_waypoint_seq`` to ``last_waypoint_seq``: one leg each, its
  position from ``waypoints_xy_m`` (the k-th of those waypoints is ``waypoints_xy_m[k]``,
  index 0 being home, where the vehicle hovers at t0), its hold from param1 (whole seconds,
  as ArduPilot stores it);
- DO_CHANGE_SPEED (178, param2 m/s; param1 2/3, climb/descent speeds, are skipped) and
  CONDITION_YAW (115: param1 angle, param2 rate, param3 direction, param4 relative) apply to
  the next waypoint's leg (ArduPilot runs the commands between two waypoints when the first
  of them completes);
- NAV_TAKEOFF (22) param4 is the heading at t0 (else the first leg's direction);
- other commands (home, gimbal, camera) do not move the vehicle and are skipped.

:func:`load_log` reads a whole flight (``NAME.mission.json``, ``NAME.csv`` and
``NAME.events.csv``) aligned as the README says: t0 = the ``current`` event of
``first_waypoint_seq``, the end = the ``reached`` event of ``last_waypoint_seq``.
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidParameter
from .trajectory import FlightPlan, Leg, YawCommand
from .vehicle import ArduCopter

CMD_NAV_WAYPOINT = 16
CMD_NAV_TAKEOFF = 22
CMD_CONDITION_YAW = 115
CMD_DO_CHANGE_SPEED = 178


def log_dir() -> Path:
    """``<repo>/../shared/flight-logs`` (where CI and the worktrees find the logs)."""
    return Path(__file__).resolve().parents[3] / "shared" / "flight-logs"


def _num(value, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidParameter(field, f"must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InvalidParameter(field, f"must be finite, got {value!r}")
    return float(value)


def _int(value, field: str) -> int:
    v = _num(value, field)
    if not v.is_integer():
        raise InvalidParameter(field, f"must be an integer, got {value!r}")
    return int(v)


def plan_from_mission(doc: dict) -> tuple[FlightPlan, ArduCopter]:
    """(flight plan, ArduCopter parameters) of a ``.mission.json`` document.

    Raises InvalidParameter naming the offending field (``items[5].params``, ...).
    """
    if not isinstance(doc, dict):
        raise InvalidParameter("mission", "must be a JSON object")
    for key in ("items", "first_waypoint_seq", "last_waypoint_seq"):
        if key not in doc:
            raise InvalidParameter(key, "missing")
    items = doc["items"]
    if not isinstance(items, list) or not items:
        raise InvalidParameter("items", "must be a non-empty list of mission items")
    wps = doc["waypoints_xy_m"] if "waypoints_xy_m" in doc else _local_waypoints(doc)
    if not isinstance(wps, list) or len(wps) < 2:
        raise InvalidParameter("waypoints_xy_m", "must list home and at least one waypoint")
    xy = []
    for k, p in enumerate(wps):
        if not isinstance(p, (list, tuple)) or len(p) != 2:
            raise InvalidParameter(f"waypoints_xy_m[{k}]", "must be [x_east_m, y_north_m]")
        xy.append((_num(p[0], f"waypoints_xy_m[{k}][0]"), _num(p[1], f"waypoints_xy_m[{k}][1]")))
    first = _int(doc["first_waypoint_seq"], "first_waypoint_seq")
    last = _int(doc["last_waypoint_seq"], "last_waypoint_seq")
    if last < first:
        raise InvalidParameter("last_waypoint_seq", f"must be >= first_waypoint_seq ({first}), got {last}")
    altitude = doc.get("altitude_m", 10.0)
    altitude = _num(altitude, "altitude_m")

    parsed = []
    for i, it in enumerate(items):
        if not isinstance(it, dict):
            raise InvalidParameter(f"items[{i}]", "must be an object")
        for key in ("seq", "command", "params"):
            if key not in it:
                raise InvalidParameter(f"items[{i}].{key}", "missing")
        params = it["params"]
        if not isinstance(params, list) or len(params) < 4:
            raise InvalidParameter(f"items[{i}].params", "must list params 1-4")
        seq = _int(it["seq"], f"items[{i}].seq")
        cmd = _int(it["command"], f"items[{i}].command")
        p = [float("nan") if v is None else _num_or_nan(v, f"items[{i}].params[{j}]")
             for j, v in enumerate(params[:4])]
        parsed.append((seq, cmd, p, i))
    parsed.sort(key=lambda r: r[0])
    seqs = [r[0] for r in parsed]
    if first not in seqs or last not in seqs:
        raise InvalidParameter("first_waypoint_seq", "first/last waypoint seq not among the items")

    start_heading = None
    pending_speed: float | None = None
    pending_yaw: YawCommand | None = None
    legs: list[Leg] = []
    k = 0
    for seq, cmd, p, i in parsed:
        if seq > last:
            break
        if cmd == CMD_NAV_TAKEOFF and math.isfinite(p[3]):
            start_heading = p[3] % 360.0
        elif cmd == CMD_DO_CHANGE_SPEED and p[0] not in (2.0, 3.0):   # 2/3: climb/descent
            if not (math.isfinite(p[1]) and p[1] > 0):
                raise InvalidParameter(f"items[{i}].params", f"DO_CHANGE_SPEED speed must be positive, got {p[1]}")
            pending_speed = p[1]
        elif cmd == CMD_CONDITION_YAW:
            if not math.isfinite(p[0]):
                raise InvalidParameter(f"items[{i}].params", "CONDITION_YAW angle must be finite")
            rate = p[1] if math.isfinite(p[1]) and p[1] > 0 else 0.0
            direction = int(p[2]) if math.isfinite(p[2]) else 0
            direction = max(-1, min(1, direction))
            if math.isfinite(p[3]) and p[3] != 0:
                sweep = abs(p[0]) * (1.0 if direction >= 0 else -1.0)
                pending_yaw = YawCommand(sweep_deg=sweep, rate_dps=rate)
            else:
                pending_yaw = YawCommand(heading_deg=p[0] % 360.0, rate_dps=rate, direction=direction)
        elif cmd == CMD_NAV_WAYPOINT and seq >= first:
            k += 1
            if k >= len(xy):
                raise InvalidParameter("waypoints_xy_m", f"has {len(xy) - 1} waypoints, the items more")
            hold = p[0] if math.isfinite(p[0]) and p[0] > 0 else 0.0
            legs.append(Leg(xy[k][0], xy[k][1], pending_speed, float(math.floor(hold)), pending_yaw))
            pending_speed = None
            pending_yaw = None
    if not legs:
        raise InvalidParameter("items", "no NAV_WAYPOINT between first_waypoint_seq and last_waypoint_seq")
    if legs[0].speed_mps is None and doc.get("speed_mps") is not None:
        legs[0] = Leg(legs[0].x_m, legs[0].y_m, _num(doc["speed_mps"], "speed_mps"), legs[0].hold_s, legs[0].yaw)
    plan = FlightPlan(xy[0][0], xy[0][1], altitude, tuple(legs), start_heading)
    params = doc.get("autopilot_params") or {}
    if not isinstance(params, dict):
        raise InvalidParameter("autopilot_params", "must be an object of parameter values")
    vehicle = ArduCopter.from_params(params)
    return plan, vehicle


def _local_waypoints(doc: dict) -> list:
    """Home and the mission's waypoints in local metres from the items' lat/lon (for a
    ``.mission.json`` without ``waypoints_xy_m``): home is ``doc["home"]`` or item seq 0;
    the frame is the planner's (:class:`pde_search.geo.LocalFrame` on home)."""
    from ..geo import LocalFrame, check_latlon

    def latlon(it, field):
        lat, lon = _num(it.get("x"), f"{field}.x"), _num(it.get("y"), f"{field}.y")
        if abs(lat) > 90.0 or abs(lon) > 180.0:       # degE7 integers
            lat, lon = lat / 1e7, lon / 1e7
        check_latlon(lat, lon, field)
        return lat, lon

    home = doc.get("home")
    if isinstance(home, dict):
        h_lat, h_lon = _num(home.get("lat"), "home.lat"), _num(home.get("lon"), "home.lon")
        check_latlon(h_lat, h_lon, "home")
    else:
        seq0 = [i for i, it in enumerate(doc["items"]) if isinstance(it, dict) and it.get("seq") == 0]
        if not seq0:
            raise InvalidParameter("waypoints_xy_m", "missing, and no home to compute it from")
        h_lat, h_lon = latlon(doc["items"][seq0[0]], f"items[{seq0[0]}]")
    frame = LocalFrame(h_lat, h_lon)
    first = _int(doc["first_waypoint_seq"], "first_waypoint_seq")
    last = _int(doc["last_waypoint_seq"], "last_waypoint_seq")
    out = [[0.0, 0.0]]
    for i, it in sorted(enumerate(doc["items"]), key=lambda r: r[1].get("seq", 0) if isinstance(r[1], dict) else 0):
        if isinstance(it, dict) and it.get("command") == CMD_NAV_WAYPOINT and first <= it.get("seq", -1) <= last:
            lat, lon = latlon(it, f"items[{i}]")
            x, y = frame.to_xy(lon, lat)
            out.append([float(x), float(y)])
    return out


def _num_or_nan(v, field: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InvalidParameter(field, f"must be a number or null, got {v!r}")
    return float(v)


def read_mission(path) -> tuple[FlightPlan, ArduCopter]:
    """:func:`plan_from_mission` of a ``.mission.json`` file."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise InvalidParameter("mission", f"no such file: {path}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InvalidParameter("mission", f"not valid JSON: {exc}") from None
    return plan_from_mission(doc)


@dataclass(frozen=True)
class FlightLog:
    """One flown mission, times in seconds from t0."""

    name: str
    plan: FlightPlan
    vehicle: ArduCopter
    t_s: np.ndarray            # samples from t0 to the end (inclusive)
    x_m: np.ndarray
    y_m: np.ndarray
    heading_deg: np.ndarray    # compass
    reached_s: np.ndarray      # per leg: the autopilot's reached event (s from t0)
    duration_s: float          # t0 to the last waypoint's reached event


def load_log(path) -> FlightLog:
    """Read ``NAME.mission.json``, ``NAME.csv`` and ``NAME.events.csv`` (``path`` = any of
    them or the common prefix) and align them at t0."""
    path = Path(path)
    name = path.name.split(".")[0]
    base = path.parent / name
    doc = json.loads(Path(f"{base}.mission.json").read_text())
    plan, vehicle = plan_from_mission(doc)
    first, last = int(doc["first_waypoint_seq"]), int(doc["last_waypoint_seq"])
    events = list(csv.DictReader(open(f"{base}.events.csv", newline="")))
    t0 = next(float(e["t_s"]) for e in events if e["event"] == "current" and int(e["seq_or_index"]) == first)
    t_end = next(float(e["t_s"]) for e in events if e["event"] == "reached" and int(e["seq_or_index"]) == last)
    reached = {int(e["seq_or_index"]): float(e["t_s"]) - t0 for e in events if e["event"] == "reached"}
    wp_seqs = sorted(int(it["seq"]) for it in doc["items"]
                     if int(it["command"]) == CMD_NAV_WAYPOINT and first <= int(it["seq"]) <= last)
    rows = list(csv.DictReader(open(f"{base}.csv", newline="")))
    t = np.array([float(r["t_s"]) for r in rows])
    keep = (t >= t0) & (t <= t_end)
    x = np.array([float(r["x_east_m"]) for r in rows])[keep]
    y = np.array([float(r["y_north_m"]) for r in rows])[keep]
    yaw = np.array([float(r["yaw_deg"]) for r in rows])[keep]
    return FlightLog(name, plan, vehicle, t[keep] - t0, x, y, yaw,
                     np.array([reached.get(s, np.nan) for s in wp_seqs]), t_end - t0)


def log_names(directory=None) -> list[Path]:
    """Prefixes of every flight in ``directory`` (default: the ArduCopter 4.7 SITL logs)."""
    d = Path(directory) if directory is not None else log_dir() / "arducopter-4.7-sitl"
    return sorted(p.with_name(p.name[: -len(".mission.json")]) for p in d.glob("*.mission.json"))
