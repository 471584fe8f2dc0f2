"""build_mission / build_fence: the item layout per autopilot, against the plan and pymavlink's constants."""
from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from pde_search.errors import InvalidParameter
from pde_search.flight import mission as M
from pde_search.geo import LocalFrame
from pde_search.geojson import plan_geojson
from pde_search.model.camera import Camera
from pde_search.model.problem import Problem
from pde_search.planner import make_plan
from pde_search.presets import get_preset


@pytest.fixture(scope="module")
def doc() -> dict:
    p = get_preset("experiment")
    return plan_geojson(make_plan(p.problem(), p.frame, population=16, iterations=2, seed=11))


@pytest.fixture(scope="module")
def pattern_doc() -> dict:
    p = get_preset("experiment")
    return plan_geojson(make_plan(p.problem(), p.frame, algorithm="parallel_track", seed=1))


def waypoints(doc):
    wps = [f for f in doc["features"] if f["properties"]["kind"] == "waypoint"]
    return sorted(wps, key=lambda f: f["properties"]["index"])


def commands(items):
    return [it.command for it in items]


def legs_doc(doc, legs):
    """A copy of ``doc`` whose waypoints are the start and ``legs``: (x, y, speed, hold, yaw, rate) in metres."""
    d = copy.deepcopy(doc)
    start = waypoints(d)[0]
    frame = LocalFrame.from_dict(d["plan"]["frame"])
    d["features"] = [f for f in d["features"] if f["properties"]["kind"] != "waypoint"] + [start]
    for i, (x, y, speed, hold, yaw, rate) in enumerate(legs, start=1):
        lon, lat = frame.to_lonlat(x, y)
        d["features"].append({"type": "Feature", "geometry": {"type": "Point", "coordinates": [float(lon), float(lat)]},
                              "properties": {"kind": "waypoint", "index": i, "x_m": x, "y_m": y, "heading_deg": 0.0,
                                             "altitude_m": start["properties"]["altitude_m"], "t_s": float(i),
                                             "speed_mps": speed, "hold_s": hold, "yaw_deg": yaw,
                                             "yaw_rate_dps": rate or 0.0}})
    return d


def test_constants_match_pymavlink():
    for name in ("MAV_FRAME_GLOBAL", "MAV_FRAME_GLOBAL_INT", "MAV_FRAME_GLOBAL_RELATIVE_ALT_INT", "MAV_FRAME_MISSION",
                 "MAV_CMD_NAV_WAYPOINT", "MAV_CMD_NAV_RETURN_TO_LAUNCH", "MAV_CMD_NAV_TAKEOFF",
                 "MAV_CMD_CONDITION_YAW", "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_DO_MOUNT_CONTROL",
                 "MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL", "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW",
                 "MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE", "MAV_CMD_IMAGE_START_CAPTURE", "MAV_CMD_IMAGE_STOP_CAPTURE",
                 "MAV_CMD_DO_TRIGGER_CONTROL", "MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION",
                 "MAV_MISSION_TYPE_MISSION", "MAV_MISSION_TYPE_FENCE",
                 "GIMBAL_MANAGER_FLAGS_ROLL_LOCK", "GIMBAL_MANAGER_FLAGS_PITCH_LOCK",
                 "MAV_MOUNT_MODE_MAVLINK_TARGETING"):
        assert getattr(M, name) == getattr(mav, name), name
    assert M.SPEED_TYPE_GROUNDSPEED == mav.SPEED_TYPE_GROUNDSPEED
    assert M.FIRMWARE_TYPE == {"px4": mav.MAV_AUTOPILOT_PX4, "ardupilot": mav.MAV_AUTOPILOT_ARDUPILOTMEGA}


def test_px4_layout(doc):
    spec = M.mission_spec(doc)
    items = M.build_mission(doc, autopilot="px4")
    n = len(spec.waypoints) - 1
    assert [it.seq for it in items] == list(range(len(items)))
    assert commands(items) == ([mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
                                mav.MAV_CMD_DO_TRIGGER_CONTROL, mav.MAV_CMD_DO_CHANGE_SPEED,
                                mav.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW]
                               + [mav.MAV_CMD_NAV_WAYPOINT] * n
                               + [mav.MAV_CMD_DO_TRIGGER_CONTROL, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH])
    alt = doc["plan"]["problem"]["altitude_m"]
    takeoff = items[0]
    lon0, lat0 = waypoints(doc)[0]["geometry"]["coordinates"]
    assert (takeoff.x, takeoff.y, takeoff.z) == (round(lat0 * 1e7), round(lon0 * 1e7), alt)
    assert takeoff.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and takeoff.current == 1
    trig, on = items[1], items[2]
    assert trig.param1 == 1000.0 * doc["plan"]["problem"]["dt_s"]  # the camera timer, in ms
    assert (on.param1, on.param2, on.param3) == (1.0, -1.0, -1.0)
    assert (items[-2].param1, items[-2].param2, items[-2].param3) == (0.0, -1.0, -1.0)  # and off at the end
    configure = items[4]  # PX4 ignores PITCHYAW from a mission that has not taken gimbal control
    assert (configure.param1, configure.param2, configure.param3, configure.param4) == (-2.0, -2.0, -1.0, -1.0)
    gimbal = items[5]
    assert gimbal.param1 == -60.0 and gimbal.param2 == 0.0  # tilt 30 from nadir = 60 below the horizon
    assert math.isnan(gimbal.param3) and math.isnan(gimbal.param4)
    assert gimbal.x == mav.GIMBAL_MANAGER_FLAGS_ROLL_LOCK | mav.GIMBAL_MANAGER_FLAGS_PITCH_LOCK
    for it, w in zip(items[6:6 + n], spec.waypoints[1:]):
        assert it.frame == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        assert it.x == round(w.lat * 1e7) and it.y == round(w.lon * 1e7)
        assert isinstance(it.x, int) and isinstance(it.y, int)
        assert it.z == alt and it.param1 == 0.0
        assert math.isnan(it.param4)  # no yaw commanded: PX4 faces the next waypoint (as the model predicts)
        assert it.current == 0 and it.autocontinue == 1
    for it in items[1:6] + items[-2:]:
        assert it.frame == mav.MAV_FRAME_MISSION  # PX4 rejects DO_* and RTL in a global frame
    speed = items[3]
    assert (speed.param1, speed.param2, speed.param3) == (mav.SPEED_TYPE_GROUNDSPEED, spec.speeds[0], -1.0)


def test_ardupilot_layout(doc):
    spec = M.mission_spec(doc)
    items = M.build_mission(doc, autopilot="ardupilot")
    n = len(spec.waypoints) - 1
    assert commands(items) == ([mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_IMAGE_START_CAPTURE,
                                mav.MAV_CMD_DO_CHANGE_SPEED, mav.MAV_CMD_DO_MOUNT_CONTROL]
                               + [mav.MAV_CMD_NAV_WAYPOINT] * n
                               + [mav.MAV_CMD_IMAGE_STOP_CAPTURE, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH])
    home = items[0]
    lon0, lat0 = waypoints(doc)[0]["geometry"]["coordinates"]
    assert (home.frame, home.x, home.y, home.z, home.current) == (
        mav.MAV_FRAME_GLOBAL_INT, round(lat0 * 1e7), round(lon0 * 1e7), 0.0, 1)
    capture = items[2]  # every camera, every dt seconds, until stopped
    assert (capture.param1, capture.param2, capture.param3) == (0.0, doc["plan"]["problem"]["dt_s"], 0.0)
    mount = items[4]
    assert (mount.param1, mount.param2, mount.param3, mount.z) == (-60.0, 0.0, 0.0,
                                                                   mav.MAV_MOUNT_MODE_MAVLINK_TARGETING)
    assert mav.MAV_CMD_CONDITION_YAW not in commands(items)  # legs face their next waypoint


def test_waypoints_only_where_the_path_turns(pattern_doc):
    """A parallel track has one waypoint per look in the paper's encoding; the mission keeps its corners."""
    looks = pattern_doc["plan"]["problem"]["looks"]
    spec = M.mission_spec(pattern_doc)
    (ideal,) = [f for f in pattern_doc["features"] if f["properties"]["kind"] == "ideal_path"]
    frame = LocalFrame.from_dict(pattern_doc["plan"]["frame"])
    lon, lat = np.array(ideal["geometry"]["coordinates"]).T
    per_look = np.column_stack(frame.to_xy(lon, lat))
    assert len(per_look) == looks + 1
    assert len(spec.waypoints) - 1 < looks / 2
    # every point of the idealised path lies on the mission's route: the route is the same polyline
    kept = [(w.x_m, w.y_m) for w in spec.waypoints]
    for p in per_look:
        d = min(_segment_distance(p, np.array(a), np.array(b)) for a, b in zip(kept, kept[1:]))
        assert d < 1e-3  # (the round trip through lon/lat)
    # and every kept inner waypoint turns
    for a, b, c in zip(spec.waypoints, spec.waypoints[1:], spec.waypoints[2:]):
        u = np.array([b.x_m - a.x_m, b.y_m - a.y_m])
        v = np.array([c.x_m - b.x_m, c.y_m - b.y_m])
        turn = math.degrees(abs(math.atan2(u[0] * v[1] - u[1] * v[0], u @ v)))
        assert turn >= 0.5


def _segment_distance(p, a, b) -> float:
    ab = b - a
    t = 0.0 if ab @ ab == 0 else min(max((p - a) @ ab / (ab @ ab), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


def test_per_leg_speed_hold_and_yaw(doc):
    d = legs_doc(doc, [(20.0, 10.0, 3.0, 0.0, None, 0), (20.0, 40.0, 3.0, 0.0, None, 0),
                       (60.0, 40.0, 5.0, 0.0, None, None), (60.0, 40.0, 5.0, 8.0, 270.0, 30.0)])
    slow = legs_doc(doc, [(60.0, 40.0, 5.0, 8.0, 270.0, 0.0)])
    ap = M.build_mission(d, autopilot="ardupilot")
    cmds = commands(ap)
    speeds = [it.param2 for it in ap if it.command == mav.MAV_CMD_DO_CHANGE_SPEED]
    assert speeds == [3.0, 5.0]  # once at the start, once where the speed changes
    wp_seq = [i for i, it in enumerate(ap) if it.command == mav.MAV_CMD_NAV_WAYPOINT][1:]
    assert ap[wp_seq[2] - 1].command == mav.MAV_CMD_DO_CHANGE_SPEED  # right before the leg it is for
    yaw = ap[wp_seq[3] - 1]
    assert yaw.command == mav.MAV_CMD_CONDITION_YAW and (yaw.param1, yaw.param2, yaw.param3, yaw.param4) == (
        270.0, 30.0, 0.0, 0.0)
    assert ap[wp_seq[3]].param1 == 8.0  # the hover's hold time
    assert cmds.count(mav.MAV_CMD_CONDITION_YAW) == 1
    with pytest.raises(InvalidParameter) as e:  # PX4 cannot yaw at a chosen rate in a mission
        M.build_mission(d, autopilot="px4")
    assert e.value.field.endswith("yaw_rate_dps")
    px4 = M.build_mission(slow, autopilot="px4")
    px4_wps = [it for it in px4 if it.command == mav.MAV_CMD_NAV_WAYPOINT]
    assert px4_wps[0].param4 == 270.0 and px4_wps[0].param1 == 8.0
    # the flight model gets the same legs
    plan = M.flight_plan(M.mission_spec(d))
    assert [(leg.speed_mps, leg.hold_s) for leg in plan.legs] == [(3.0, 0.0), (3.0, 0.0), (5.0, 0.0), (5.0, 8.0)]
    assert plan.legs[3].yaw.heading_deg == 270.0 and plan.legs[3].yaw.rate_dps == 30.0


def test_speed_the_autopilot_does_not_fly_is_refused(doc):
    fast = legs_doc(doc, [(20.0, 10.0, 15.0, 0.0, None, None)])
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(fast, autopilot="px4")
    assert e.value.field == "speed_mps" and "MPC_XY_VEL_MAX" in e.value.reason and "12" in e.value.reason
    assert M.build_mission(fast, autopilot="ardupilot")  # WPNAV_SPEED goes up to 20 m/s
    fast["plan"]["vehicle"] = {"autopilot": "px4", "params": {"MPC_XY_VEL_MAX": 16.0}}
    assert M.build_mission(fast, autopilot="px4")  # the vehicle's own limit
    faster = legs_doc(doc, [(20.0, 10.0, 25.0, 0.0, None, None)])
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(faster, autopilot="ardupilot")
    assert e.value.field == "speed_mps"


def test_geofence_is_the_search_area_with_a_margin(doc):
    fence = M.build_fence(doc)
    assert [it.seq for it in fence] == [0, 1, 2, 3]
    assert all(it.mission_type == mav.MAV_MISSION_TYPE_FENCE and it.param1 == 4.0 for it in fence)
    assert all(it.command == mav.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION for it in fence)
    frame = LocalFrame.from_dict(doc["plan"]["frame"])
    w, h = doc["plan"]["problem"]["width_m"], doc["plan"]["problem"]["height_m"]
    xs, ys = frame.to_xy([it.y / 1e7 for it in fence], [it.x / 1e7 for it in fence])
    m = M.FENCE_MARGIN_M
    np.testing.assert_allclose(xs, [-m, w + m, w + m, -m], atol=0.02)
    np.testing.assert_allclose(ys, [-m, -m, h + m, h + m], atol=0.02)
    tight = M.build_fence(doc, spec=M.mission_spec(doc, fence_margin_m=0.0))
    xs, _ = frame.to_xy([it.y / 1e7 for it in tight], [it.x / 1e7 for it in tight])
    np.testing.assert_allclose(xs, [0, w, w, 0], atol=0.02)


def test_options(doc):
    base = M.build_mission(doc)
    no_rtl = M.build_mission(doc, rtl=False)
    assert len(no_rtl) == len(base) - 1 and no_rtl[-1].command == mav.MAV_CMD_DO_TRIGGER_CONTROL
    no_to = M.build_mission(doc, takeoff=False)
    assert no_to[0].command == mav.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL and no_to[0].seq == 0 and no_to[0].current == 1
    ap = M.build_mission(doc, autopilot="ardupilot", takeoff=False)
    assert commands(ap[:2]) == [mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_IMAGE_START_CAPTURE]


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


def test_bad_documents_name_the_field(doc):
    with pytest.raises(InvalidParameter) as e:
        M.build_mission(doc, autopilot="inav")
    assert e.value.field == "autopilot"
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
    for prop, value in (("speed_mps", 0.0), ("speed_mps", float("nan")), ("hold_s", -1.0), ("yaw_rate_dps", -1.0),
                        ("yaw_direction", 2)):
        broken = copy.deepcopy(doc)
        waypoints(broken)[2]["properties"]["yaw_deg"] = 90.0
        waypoints(broken)[2]["properties"][prop] = value
        with pytest.raises(InvalidParameter) as e:
            M.build_mission(broken)
        assert e.value.field == f"plan.features.waypoint[2].{prop}"
    with pytest.raises(InvalidParameter) as e:
        M.mission_spec(doc, fence_margin_m=-1)
    assert e.value.field == "fence_margin_m"
