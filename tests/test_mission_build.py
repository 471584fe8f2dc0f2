"""build_mission: the item layout per autopilot, against the plan and pymavlink's constants."""
from __future__ import annotations

import copy
import math

import pytest
from pymavlink.dialects.v20 import common as mav

from pde_search.flight import mission as M
from pde_search.model.camera import Camera
from pde_search.errors import InvalidParameter
from pde_search.geojson import plan_geojson
from pde_search.planner import make_plan
from pde_search.presets import get_preset
from pde_search.model.problem import Problem


@pytest.fixture(scope="module")
def doc() -> dict:
    p = get_preset("experiment")
    return plan_geojson(make_plan(p.problem(), p.frame, population=16, iterations=2, seed=11))


def waypoints(doc):
    wps = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    return sorted(wps, key=lambda f: f["properties"]["index"])


def test_constants_match_pymavlink():
    for name in ("MAV_FRAME_GLOBAL_INT", "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT", "MAV_FRAME_MISSION",
                 "MAV_CMD_NAV_WAYPOINT", "MAV_CMD_NAV_RETURN_TO_LAUNCH", "MAV_CMD_NAV_TAKEOFF",
                 "MAV_CMD_CONDITION_YAW", "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_DO_MOUNT_CONTROL",
                 "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW", "MAV_MISSION_TYPE_MISSION",
                 "GIMBAL_MANAGER_FLAGS_ROLL_LOCK", "GIMBAL_MANAGER_FLAGS_PITCH_LOCK",
                 "MAV_MOUNT_MODE_MAVLINK_TARGETING"):
        assert getattr(M, name) == getattr(mav, name), name
    assert M.SPEED_TYPE_GROUNDSPEED == mav.SPEED_TYPE_GROUNDSPEED
    assert M.FIRMWARE_TYPE == {"px4": mav.MAV_AUTOPILOT_PX4, "ardupilot": mav.MAV_AUTOPILOT_ARDUPILOTMEGA}


def test_px4_layout(doc):
    items = M.build_mission(doc, autopilot="px4", hold_s=2.0)
    wps = waypoints(doc)
    n = len(wps) - 1
    assert [it.seq for it in items] == list(range(len(items)))
    assert [it.command for it in items] == ([mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_DO_CHANGE_SPEED,
                                             mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW]
                                            + [mav.MAV_CMD_NAV_WAYPOINT] * n + [mav.MAV_CMD_NAV_RETURN_TO_LAUNCH])
    alt = doc["plan"]["problem"]["altitude_m"]
    takeoff = items[0]
    lon0, lat0 = wps[0]["geometry"]["coordinates"]
    assert (takeoff.x, takeoff.y, takeoff.z) == (round(lat0 * 1e7), round(lon0 * 1e7), alt)
    assert takeoff.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and takeoff.current == 1
    assert takeoff.param4 == pytest.approx(wps[0]["properties"]["heading_deg"])
    for it, f in zip(items[3:3 + n], wps[1:]):
        lon, lat = f["geometry"]["coordinates"]
        assert it.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert it.x == round(lat * 1e7) and it.y == round(lon * 1e7)
        assert isinstance(it.x, int) and isinstance(it.y, int)
        assert abs(it.x / 1e7 - lat) <= 0.5e-7 and abs(it.y / 1e7 - lon) <= 0.5e-7
        assert it.z == alt and it.param1 == 2.0
        assert it.param4 == pytest.approx(f["properties"]["heading_deg"]) and 0 <= it.param4 < 360
        assert it.current == 0 and it.autocontinue == 1
    for it in items[1:3] + items[-1:]:
        assert it.frame == mav.MAV_FRAME_MISSION  # PX4 rejects DO_* and RTL in a global frame
    gimbal = items[2]
    assert gimbal.param1 == -60.0 and gimbal.param2 == 0.0  # tilt 30 from nadir = 60 below the horizon
    assert math.isnan(gimbal.param3) and math.isnan(gimbal.param4)
    assert gimbal.x == mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    assert gimbal.y == 0 and gimbal.z == 0
    speed = items[1]
    assert (speed.param1, speed.param3) == (mav.SPEED_TYPE_GROUNDSPEED, -1.0)


def test_ardupilot_layout(doc):
    items = M.build_mission(doc, autopilot="ardupilot")
    wps = waypoints(doc)
    n = len(wps) - 1
    cmds = [it.command for it in items]
    assert cmds[:4] == [mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_DO_CHANGE_SPEED,
                        mav.MAV_CMD_DO_MOUNT_CONTROL]
    assert cmds[4:-1] == [mav.MAV_CMD_CONDITION_YAW, mav.MAV_CMD_NAV_WAYPOINT] * n
    assert cmds[-1] == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
    home = items[0]
    lon0, lat0 = wps[0]["geometry"]["coordinates"]
    assert (home.frame, home.x, home.y, home.z, home.current) == (
        mav.MAV_FRAME_GLOBAL_INT, round(lat0 * 1e7), round(lon0 * 1e7), 0.0, 1)
    mount = items[3]
    assert (mount.param1, mount.param2, mount.param3, mount.z) == (-60.0, 0.0, 0.0, mav.MAV_MOUNT_MODE_MAVLINK_TARGETING)
    # the CONDITION_YAW of look k comes right before waypoint k and carries its heading
    for k in range(1, n + 1):
        yaw, wp = items[2 + 2 * k], items[3 + 2 * k]
        heading = wps[k]["properties"]["heading_deg"]
        assert yaw.frame == mav.MAV_FRAME_MISSION
        assert yaw.param1 == pytest.approx(heading) and (yaw.param2, yaw.param3, yaw.param4) == (0.0, 0.0, 0.0)
        lon, lat = wps[k]["geometry"]["coordinates"]
        assert (wp.x, wp.y) == (round(lat * 1e7), round(lon * 1e7))


def test_headings_are_compass_degrees_of_the_path(doc):
    """psi from the local x/y of the waypoints: compass = 90 - deg(atan2(dy, dx))."""
    items = [it for it in M.build_mission(doc) if it.command == mav.MAV_CMD_NAV_WAYPOINT]
    wps = waypoints(doc)
    checked = 0
    for k in range(1, len(wps)):
        a, b = wps[k - 1]["properties"], wps[k]["properties"]
        dx, dy = b["x_m"] - a["x_m"], b["y_m"] - a["y_m"]
        if math.hypot(dx, dy) < 1.0 or not (0.5 < b["x_m"] < 79.5 and 0.5 < b["y_m"] < 79.5):
            continue  # zero steps and steps clamped at the border do not show the heading
        expect = (90.0 - math.degrees(math.atan2(dy, dx))) % 360.0
        assert abs((items[k - 1].param4 - expect + 180) % 360 - 180) < 1e-6
        checked += 1
    assert checked >= 5


def test_speed_is_longest_step_over_dt(doc):
    wps = waypoints(doc)
    steps = [math.hypot(b["properties"]["x_m"] - a["properties"]["x_m"],
                        b["properties"]["y_m"] - a["properties"]["y_m"]) for a, b in zip(wps, wps[1:])]
    dt = doc["plan"]["problem"]["dt_s"]
    speed = [it for it in M.build_mission(doc) if it.command == mav.MAV_CMD_DO_CHANGE_SPEED][0]
    assert speed.param2 == pytest.approx(max(steps) / dt)
    assert speed.param2 <= doc["plan"]["problem"]["rho_max_m"] / dt + 1e-9
    fixed = [it for it in M.build_mission(doc, speed_mps=3.5) if it.command == mav.MAV_CMD_DO_CHANGE_SPEED][0]
    assert fixed.param2 == 3.5


def test_speed_falls_back_to_rho_max_when_the_path_never_moves(doc):
    still = copy.deepcopy(doc)
    x0, y0 = waypoints(doc)[0]["properties"]["x_m"], waypoints(doc)[0]["properties"]["y_m"]
    for f in still["features"]:
        if f["properties"]["kind"] == "waypoint":
            f["properties"]["x_m"], f["properties"]["y_m"] = x0, y0
    assert M.planned_speed_mps(still) == doc["plan"]["problem"]["rho_max_m"] / doc["plan"]["problem"]["dt_s"]


def test_options(doc):
    base = M.build_mission(doc)
    no_rtl = M.build_mission(doc, rtl=False)
    assert len(no_rtl) == len(base) - 1 and no_rtl[-1].command == mav.MAV_CMD_NAV_WAYPOINT
    no_to = M.build_mission(doc, takeoff=False)
    assert no_to[0].command == mav.MAV_CMD_DO_CHANGE_SPEED and no_to[0].seq == 0 and no_to[0].current == 1
    ap = M.build_mission(doc, autopilot="ardupilot", takeoff=False)
    assert [it.command for it in ap[:2]] == [mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_DO_CHANGE_SPEED]


def test_gimbal_pitch_follows_the_camera_tilt():
    p = get_preset("experiment")
    prob = p.problem()
    for tilt, pitch in ((0.0, -90.0), (30.0, -60.0), (45.0, -45.0)):
        cam = Camera(tilt_deg=tilt, vfov_deg=30.0)
        pr = Problem(**{**{k: getattr(prob, k) for k in ("width_m", "height_m", "start_xy", "mu0_xy", "sigma_m",
                                                           "target_velocity_xy_mps", "looks", "altitude_m",
                                                           "rho_max_m", "dt_s")}, "camera": cam})
        d = plan_geojson(make_plan(pr, p.frame, population=8, iterations=1, seed=1))
        g = [it for it in M.build_mission(d) if it.command == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW][0]
        m = [it for it in M.build_mission(d, autopilot="ardupilot") if it.command == mav.MAV_CMD_DO_MOUNT_CONTROL][0]
        assert g.param1 == pitch and m.param1 == pitch


def test_degE7_rounds_to_nearest():
    assert M.degE7(21.052832149) == 210528321 and M.degE7(21.052832151) == 210528322
    assert M.degE7(-105.77645915001) == -1057764592 and M.degE7(-105.77645914999) == -1057764591


@pytest.mark.parametrize("kwargs, field", [
    ({"autopilot": "inav"}, "autopilot"),
    ({"hold_s": -1}, "hold_s"),
    ({"hold_s": float("nan")}, "hold_s"),
    ({"speed_mps": 0}, "speed_mps"),
    ({"speed_mps": "fast"}, "speed_mps"),
])
def test_bad_options_name_the_field(doc, kwargs, field):
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(doc, **kwargs)
    assert e.value.field == field


def test_bad_documents_name_the_field(doc):
    with pytest.raises(InvalidParameter) as e:
        M.build_mission({"type": "Feature"})
    assert e.value.field == "plan"
    broken = copy.deepcopy(doc)
    broken["features"] = [f for f in broken["features"]
                          if not (f["properties"]["kind"] == "waypoint" and f["properties"]["index"] == 3)]
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(broken)
    assert e.value.field == "plan.features" and "index" in e.value.reason
    broken = copy.deepcopy(doc)
    del broken["plan"]["problem"]
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(broken)
    assert e.value.field == "plan.problem"
    broken = copy.deepcopy(doc)
    waypoints(broken)[2]["geometry"]["coordinates"] = [200.0, 21.0]
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(broken)
    assert e.value.field == "plan.features.waypoint[2].geometry"
