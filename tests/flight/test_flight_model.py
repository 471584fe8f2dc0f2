"""The flight model against real ArduCopter 4.7 flights, its invariants, and its interfaces.

The logs (``../shared/flight-logs``) are measured data: computing the model's error on them
is the test, with the issue's targets as the assertions.
"""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from pde_search.errors import InvalidParameter
from pde_search.flight import arducopter, scurve
from pde_search.flight.flightlog import load_log, log_dir, plan_from_mission
from pde_search.flight.trajectory import FlightPlan, Leg, YawCommand, core_inputs, predict, sweep_duration_s
from pde_search.flight.vehicle import PX4, ArduCopter

LOGS = log_dir() / "arducopter-4.7-sitl"


def angle_diff_deg(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


# ---------------------------------------------------------------- against the flown logs

@pytest.mark.parametrize("name", [
    "straight_150m_5mps",            # one long leg: S-curve, cruise, braking
    "straight_150m_2mps",
    "zigzag_10m_turn90_5mps",        # short legs: slows at every waypoint
    "zigzag_5m_turn90_5mps",
    "per_look_5m_turn45_5mps_yaw",   # a waypoint per look with CONDITION_YAW each
    "per_look_5m_turn45_5mps_noyaw",  # the same with the autopilot's own yaw
    "zigzag_40m_turn45_10mps",
])
def test_model_meets_the_targets_on_a_flown_log(name):
    log = load_log(LOGS / name)
    traj = predict(log.plan, log.vehicle)
    poses = traj.sample(log.t_s)
    time_err = abs(traj.duration_s - log.duration_s) / log.duration_s
    rms = math.sqrt(np.mean((poses.x_m - log.x_m) ** 2 + (poses.y_m - log.y_m) ** 2))
    yaw_median = np.median(angle_diff_deg(poses.heading_deg, log.heading_deg))
    assert time_err <= 0.05, f"flight time {traj.duration_s:.1f} s vs flown {log.duration_s:.1f} s"
    assert rms <= 1.5, f"position RMS {rms:.2f} m"
    assert yaw_median <= 10.0, f"median yaw error {yaw_median:.1f} deg"
    # the waypoints are reported reached when the autopilot reported them (+-0.5 s)
    assert np.nanmax(np.abs(traj.reached_s - log.reached_s)) < 0.5


def test_model_flight_time_on_every_log_and_far_better_than_length_over_speed():
    """Every log within 5 %; the old assumption (path length / speed) is off by 4-70 %."""
    names = sorted(p.name[: -len(".mission.json")] for p in LOGS.glob("*.mission.json"))
    assert len(names) == 15
    for name in names:
        log = load_log(LOGS / name)
        traj = predict(log.plan, log.vehicle)
        err = abs(traj.duration_s - log.duration_s) / log.duration_s
        naive = log.plan.path_length_m() / log.plan.legs[0].speed_mps
        assert err <= 0.05, name
        assert abs(traj.duration_s - log.duration_s) < abs(naive - log.duration_s), name


# ---------------------------------------------------------------- invariants

legs_strategy = st.lists(st.tuples(st.floats(-60, 60), st.floats(-60, 60)), min_size=2, max_size=5)


def dense(traj, step=0.01):
    t = np.arange(-0.5, traj.duration_s + 1.0, step)
    return t, traj.sample(t)


@settings(max_examples=12, deadline=None)
@given(points=legs_strategy, speed=st.floats(2.0, 12.0))
def test_passes_within_the_waypoint_radius_and_respects_speed_accel_and_yaw_rate(points, speed):
    pts = [(0.0, 0.0)]
    for p in points:       # waypoints at least 1 m apart
        if math.dist(p, pts[-1]) > 1.0:
            pts.append(p)
    if len(pts) < 2:
        return
    vehicle = ArduCopter()
    plan = FlightPlan.through(pts, altitude_m=20.0, speed_mps=speed)
    traj = predict(plan, vehicle)
    t, p = dense(traj)
    # within WPNAV_RADIUS of every waypoint (up to the 10 ms sampling: speed x 5 ms)
    for (x, y) in pts[1:]:
        assert np.min(np.hypot(p.x_m - x, p.y_m - y)) <= vehicle.radius_m + 0.005 * speed
    # never faster than the leg speed (or the airframe's top speed)
    assert p.speed_mps.max() <= min(speed, vehicle.max_ground_speed_mps) * 1.01 + 1e-9
    # acceleration: at most WPNAV_ACCEL along a leg; in a corner two legs' S-curves overlap,
    # each within WPNAV_ACCEL, so the sum stays within the corner limit 2 x WPNAV_ACCEL
    ax = np.gradient(np.gradient(p.x_m, t), t)
    ay = np.gradient(np.gradient(p.y_m, t), t)
    accel = np.hypot(ax, ay)[5:-5]
    assert accel.max() <= 2 * vehicle.WPNAV_ACCEL / 100.0 * 1.02
    # yaw rate within ATC_SLEW_YAW
    rate = np.abs(np.diff(np.unwrap(p.psi_rad)) / np.diff(t))
    assert rate.max() <= math.radians(vehicle.ATC_SLEW_YAW / 100.0) * 1.001


def test_single_leg_acceleration_within_wpnav_accel_and_speed_reached():
    vehicle = ArduCopter()
    traj = predict(FlightPlan.through([(0, 0), (120, 50)], 20.0, 6.0), vehicle)
    t, p = dense(traj)
    ax = np.gradient(np.gradient(p.x_m, t), t)
    ay = np.gradient(np.gradient(p.y_m, t), t)
    assert np.hypot(ax, ay)[5:-5].max() <= vehicle.WPNAV_ACCEL / 100.0 * 1.01
    assert abs(p.speed_mps.max() - 6.0) < 1e-6          # long enough to cruise
    assert math.hypot(p.x_m[-1] - 120, p.y_m[-1] - 50) < 1e-9


@settings(max_examples=25, deadline=None)
@given(length=st.floats(0.5, 400.0), speed=st.floats(0.5, 20.0), accel=st.floats(0.5, 5.0),
       jerk=st.floats(0.5, 10.0))
def test_scurve_leg_is_consistent(length, speed, accel, jerk):
    snap = jerk * math.pi / 0.3 * 0.5
    prof = scurve.profile(length, speed, accel, jerk, snap)
    T = prof[scurve.P_T]
    t = np.linspace(0.0, T, 4001)
    s = np.array([scurve.state(prof, x) for x in t])
    assert abs(s[-1, 0] - length) < 1e-9 and s[-1, 1] == 0.0
    assert np.all(np.diff(s[:, 0]) >= -1e-12)                       # never backwards
    assert s[:, 1].max() <= speed * (1 + 1e-9)
    assert np.abs(s[:, 2]).max() <= accel * (1 + 1e-9)
    # speed is the derivative of distance, acceleration of speed, jerk within its limit
    # (central differences on a fine grid over each half, where all the shaping happens)
    ta = prof[scurve.P_TA]
    for lo in (0.0, T - ta):
        tt = np.linspace(lo, lo + ta, 6001)
        h = tt[1] - tt[0]
        q = np.array([scurve.state(prof, x) for x in tt])
        assert np.allclose(np.gradient(q[:, 0], h)[1:-1], q[1:-1, 1], atol=1e-3 * max(1.0, speed))
        assert np.allclose(np.gradient(q[:, 1], h)[1:-1], q[1:-1, 2], atol=1e-2 * max(1.0, accel))
        assert np.abs(np.diff(q[:, 2]) / h).max() <= prof[scurve.P_JM] * 1.01 + 1e-6
    assert prof[scurve.P_JM] <= jerk * (1 + 1e-12)


def test_hold_stops_at_the_waypoint_and_delays_the_next_leg():
    vehicle = ArduCopter()
    pts = [(0, 0), (40, 0), (40, 40)]
    fast = predict(FlightPlan.through(pts, 20.0, 5.0), vehicle)
    held = predict(FlightPlan(0, 0, 20.0, (Leg(40, 0, 5.0, hold_s=4.0), Leg(40, 40))), vehicle)
    # reached = arrival + hold; the vehicle (tracking_lag_s behind its target) is at rest at
    # the waypoint all along, and the next leg starts from rest after the hold
    lag = vehicle.tracking_lag_s
    p = held.sample(np.linspace(held.reached_s[0] - 4.0 + lag + 0.01, held.reached_s[0] + lag, 50))
    assert np.all(p.speed_mps < 1e-9)
    assert np.allclose(p.x_m, 40) and np.allclose(p.y_m, 0)
    assert held.duration_s > fast.duration_s + 4.0   # stopping costs more than the hold itself


def test_condition_yaw_slews_at_the_slew_rate_and_holds_the_heading():
    vehicle = ArduCopter()
    # east along x facing east (compass 90), then yaw to compass 180 while flying on
    plan = FlightPlan(0, 0, 20.0, (Leg(60, 0, 3.0, yaw=YawCommand(heading_deg=180.0)),),
                      start_heading_deg=90.0)
    traj = predict(plan, vehicle)
    p = traj.sample(np.arange(0, traj.duration_s, 0.05))
    # 90 degrees at 60 deg/s: done after ~1.5 s (plus the controller's lag), then held
    assert angle_diff_deg(p.heading_deg[p.t_s > 2.5], 180.0).max() < 0.5
    rate = np.abs(np.diff(np.unwrap(p.psi_rad))) / 0.05
    assert rate.max() <= math.radians(60.0) * 1.001
    assert angle_diff_deg(p.heading_deg[p.t_s < 1.0], 180.0).min() > 30.0


def test_hover_sweep_yaws_through_the_angle_while_holding():
    vehicle = ArduCopter()
    sweep = Leg.hover_sweep(30, 0, sweep_deg=270.0, rate_dps=30.0)
    assert sweep.hold_s == math.ceil(sweep_duration_s(270.0, 30.0))
    plan = FlightPlan(0, 0, 20.0, (Leg(30, 0, 5.0), sweep, Leg(30, 30)), start_heading_deg=90.0)
    traj = predict(plan, vehicle)
    t0, t1 = traj.reached_s[0], traj.reached_s[1]
    assert t1 - t0 == pytest.approx(sweep.hold_s)
    p = traj.sample(np.linspace(t0, t1, 400))
    assert np.allclose(p.x_m, 30) and np.allclose(p.y_m, 0)
    turned = np.unwrap(p.psi_rad)
    # clockwise by 270 degrees (psi decreasing), at <= 30 deg/s
    assert math.degrees(turned[0] - turned[-1]) == pytest.approx(270.0, abs=1.0)
    assert np.abs(np.diff(turned) / np.diff(p.t_s)).max() <= math.radians(30.0) * 1.001


def test_exactly_tracked_corners_match_a_fine_integration_of_the_yaw_follower():
    """Gentle corners skip the yaw integration (the heading is the target's); that must be
    what integrating ArduPilot's follower at 400 Hz gives."""
    pts = [(0, 0), (80, 0), (80, 20), (0, 20), (0, 40), (80, 40)]
    plan = FlightPlan.through(pts, 30.0, 8.0)
    fast = predict(plan, ArduCopter())
    t = np.arange(0.0, fast.duration_s, 0.1)
    exact = fast.sample(t).heading_deg
    integrated = predict(plan, ArduCopter(yaw_step_s=0.0025, yaw_track_fraction=0.0)).sample(t).heading_deg
    assert angle_diff_deg(exact, integrated).max() < 0.1
    # and the shortcut is really taken here: the coarse default step alone would differ more
    coarse = predict(plan, ArduCopter(yaw_track_fraction=0.0)).sample(t).heading_deg
    assert angle_diff_deg(coarse, integrated).max() > 0.1


def test_speed_above_the_airframe_limit_is_flown_at_the_limit():
    vehicle = ArduCopter()
    traj = predict(FlightPlan.through([(0, 0), (300, 0)], 20.0, 15.0), vehicle)
    assert traj.sample(np.linspace(0, traj.duration_s, 500)).speed_mps.max() == pytest.approx(10.0)


# ---------------------------------------------------------------- the compiled core

@njit
def _fly_from_compiled_code(wx, wy, sp, hold, mode, arg, rate, psi0, params, t):
    m = t.shape[0]
    x, y, psi, spd = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    reached = np.empty(wx.shape[0] - 1)
    dur = arducopter.fly(wx, wy, sp, hold, mode, arg, rate, psi0, params, t, x, y, psi, spd, reached)
    return dur, x, y, psi, spd, reached


def test_compiled_core_and_python_api_give_identical_samples():
    log = load_log(LOGS / "per_look_5m_turn45_5mps_yaw")
    traj = predict(log.plan, log.vehicle)
    t = np.linspace(-1.0, traj.duration_s + 1.0, 777)
    inp = core_inputs(log.plan, log.vehicle)
    dur, x, y, psi, spd, reached = _fly_from_compiled_code(
        inp.wx, inp.wy, inp.speed, inp.hold, inp.yaw_mode, inp.yaw_arg, inp.yaw_rate, inp.psi0, inp.params, t)
    p = traj.sample(t)
    assert dur == traj.duration_s
    assert np.array_equal(reached, traj.reached_s)
    assert np.array_equal(x, p.x_m) and np.array_equal(y, p.y_m)
    assert np.array_equal(psi, p.psi_rad) and np.array_equal(spd, p.speed_mps)
    # any sample order gives the same poses
    order = np.random.default_rng(3).permutation(t.shape[0])
    q = traj.sample(t[order])
    assert np.array_equal(q.x_m, p.x_m[order]) and np.array_equal(q.psi_rad, p.psi_rad[order])


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize("name,value", [
    ("WPNAV_ACCEL", 0.0), ("WPNAV_ACCEL", -50.0), ("WPNAV_SPEED", float("nan")),
    ("WPNAV_SPEED", 1e6), ("WPNAV_JERK", 0.0), ("WPNAV_RADIUS", -1.0), ("ATC_SLEW_YAW", 0.0),
    ("ATC_ACCEL_Y_MAX", float("inf")), ("start_latency_s", -0.1), ("max_ground_speed_mps", 0.0),
])
def test_bad_arducopter_parameter_names_the_field(name, value):
    with pytest.raises(InvalidParameter) as exc:
        ArduCopter(**{name: value})
    assert exc.value.field == f"vehicle.{name}"


@pytest.mark.parametrize("name,value", [
    ("MPC_XY_CRUISE", 0.0), ("MPC_ACC_HOR", -1.0), ("MPC_JERK_AUTO", float("nan")),
    ("NAV_ACC_RAD", 0.0), ("MPC_YAWRAUTO_MAX", 1e5), ("MIS_YAW_ERR", 0.0),
])
def test_bad_px4_parameter_names_the_field(name, value):
    with pytest.raises(InvalidParameter) as exc:
        PX4(**{name: value})
    assert exc.value.field == f"vehicle.{name}"


def test_disabled_means_zero_where_the_autopilot_allows_it():
    assert ArduCopter(ATC_ACCEL_Y_MAX=0.0, WPNAV_ACCEL_C=0.0).to_array()[arducopter.K_YAW_ACCEL] == 0.0
    with pytest.raises(InvalidParameter) as exc:
        ArduCopter(WP_YAW_BEHAVIOR=7)
    assert exc.value.field == "vehicle.WP_YAW_BEHAVIOR"


@pytest.mark.parametrize("leg,field", [
    (Leg(10, 0, speed_mps=-2.0), "legs[0].speed_mps"),
    (Leg(10, 0, speed_mps=float("nan")), "legs[0].speed_mps"),
    (Leg(10, 0, hold_s=-1.0), "legs[0].hold_s"),
    (Leg(float("inf"), 0), "legs[0].x_m"),
    (Leg(10, 0, yaw=YawCommand(heading_deg=90.0, rate_dps=-5.0)), "legs[0].yaw.rate_dps"),
    (Leg(10, 0, yaw=YawCommand()), "legs[0].yaw"),
])
def test_bad_leg_names_the_field(leg, field):
    with pytest.raises(InvalidParameter) as exc:
        FlightPlan(0, 0, 20.0, (leg,))
    assert exc.value.field == field


# ---------------------------------------------------------------- the command line

def test_cli_predicts_a_logs_mission_and_matches_the_flight(tmp_path):
    name = "zigzag_10m_turn90_5mps"
    out = tmp_path / "track.csv"
    res = subprocess.run([sys.executable, "-m", "pde_search.flight", "predict",
                          str(LOGS / f"{name}.mission.json"), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    rows = list(csv.reader(open(out)))
    assert rows[0] == ["t_s", "x_east_m", "y_north_m", "yaw_deg"]
    data = np.array(rows[1:], dtype=float)
    log = load_log(LOGS / name)
    assert data[0, 0] == 0.0 and np.allclose(np.diff(data[:-1, 0]), 0.1)       # 10 Hz from t0
    assert abs(data[-1, 0] - log.duration_s) / log.duration_s < 0.05            # to the last waypoint
    assert np.all((data[:, 3] >= 0) & (data[:, 3] < 360))                       # compass degrees
    # the written track is the flight: positions at the same instants within the target
    t = data[:, 0]
    fx = np.interp(t, log.t_s, log.x_m)
    fy = np.interp(t, log.t_s, log.y_m)
    assert math.sqrt(np.mean((data[:, 1] - fx) ** 2 + (data[:, 2] - fy) ** 2)) <= 1.5


def test_cli_bad_file_exits_2_naming_the_field(tmp_path):
    doc = json.loads((LOGS / "straight_150m_5mps.mission.json").read_text())
    doc["autopilot_params"]["WPNAV_ACCEL"] = 0.0
    bad = tmp_path / "bad.mission.json"
    bad.write_text(json.dumps(doc))
    out = tmp_path / "track.csv"
    res = subprocess.run([sys.executable, "-m", "pde_search.flight", "predict", str(bad), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "pde-search: invalid vehicle.WPNAV_ACCEL:" in res.stderr
    assert not out.exists()


def test_mission_file_errors_name_the_item():
    doc = json.loads((LOGS / "straight_150m_5mps.mission.json").read_text())
    doc["items"][2]["params"][1] = -5.0          # DO_CHANGE_SPEED to -5 m/s
    with pytest.raises(InvalidParameter) as exc:
        plan_from_mission(doc)
    assert exc.value.field == "items[2].params"
    with pytest.raises(InvalidParameter) as exc:
        plan_from_mission({**doc, "waypoints_xy_m": [[0, 0]]})
    assert exc.value.field == "waypoints_xy_m"


# ---------------------------------------------------------------- PX4 (unvalidated: no logs)

@settings(max_examples=8, deadline=None)
@given(points=legs_strategy, speed=st.floats(2.0, 15.0))
def test_px4_path_is_continuous_within_acceptance_radius_and_speed_cap(points, speed):
    pts = [(0.0, 0.0)]
    for p in points:
        if math.dist(p, pts[-1]) > 1.0:
            pts.append(p)
    if len(pts) < 2:
        return
    vehicle = PX4()
    traj = predict(FlightPlan.through(pts, 20.0, speed), vehicle)
    t = np.arange(-0.2, traj.duration_s + 0.5, 0.005)
    p = traj.sample(t)
    step = np.hypot(np.diff(p.x_m), np.diff(p.y_m)) / 0.005
    assert step.max() <= p.speed_mps.max() * 1.01 + 1e-6            # no jumps
    assert p.speed_mps.max() <= min(speed, vehicle.MPC_XY_VEL_MAX) * (1 + 1e-9)
    for (x, y) in pts[1:]:
        assert np.min(np.hypot(p.x_m - x, p.y_m - y)) <= vehicle.NAV_ACC_RAD + 1e-6
    assert math.hypot(p.x_m[-1] - pts[-1][0], p.y_m[-1] - pts[-1][1]) < 1e-9
    rate = np.abs(np.diff(np.unwrap(p.psi_rad)) / np.diff(t))
    assert rate.max() <= math.radians(vehicle.MPC_YAWRAUTO_MAX) * 1.001


def test_px4_waits_at_a_waypoint_until_its_heading_is_reached():
    vehicle = PX4()
    fly_on = FlightPlan(0, 0, 20.0, (Leg(4, 0, 5.0), Leg(8, 0)), start_heading_deg=90.0)
    turn = FlightPlan(0, 0, 20.0, (Leg(4, 0, 5.0, yaw=YawCommand(heading_deg=270.0)), Leg(8, 0)),
                      start_heading_deg=90.0)
    a, b = predict(fly_on, vehicle), predict(turn, vehicle)
    # 180 degrees at 60 deg/s with 20 deg/s^2 takes longer than the 4 m leg: it stops and waits
    assert b.reached_s[0] > a.reached_s[0] + 2.0
    p = b.sample([b.reached_s[0]])
    assert angle_diff_deg(p.heading_deg[0], 270.0) < vehicle.MIS_YAW_ERR + 0.5


def test_mission_without_local_waypoints_is_placed_from_the_items_latlon():
    doc = json.loads((LOGS / "lawnmower_60x10_5mps.mission.json").read_text())
    given, _ = plan_from_mission(doc)
    doc.pop("waypoints_xy_m")
    computed, _ = plan_from_mission(doc)
    # the logs' own local metres are flat-earth; the planner's frame is geodesic: within 0.5 %
    assert np.abs(computed.waypoints_xy - given.waypoints_xy).max() < 0.005 * 60
    assert len(computed.legs) == len(given.legs) == 9
