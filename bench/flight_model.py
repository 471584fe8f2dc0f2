"""Flight model against every flown log; writes bench/results/flight_model.md.

For each ArduCopter 4.7 SITL flight in ``../shared/flight-logs/arducopter-4.7-sitl`` the
model (:func:`pde_search.flight.predict` with the log's ``autopilot_params``) predicts the
mission from its ``.mission.json``; compared at the log's own instants (20 Hz), aligned at
t0 = the first waypoint's ``current`` event:

- flight time: predicted vs flown t0 -> last waypoint reached (error in %);
- position error: RMS and max of |predicted - flown| over the flight;
- yaw error: median and 90th percentile of the heading difference at the samples;
- reached events: mean |predicted - flown| time of each waypoint's reached event.

Beside it, the old assumption (the paper's: the vehicle moves along the polyline at the
mission speed without slowing, facing each leg's direction, so the flight time is path
length / speed). Then the compiled core's speed on a 10-leg, 100 s mission, and the yaw
integration step's effect.

Then the issue's wind flights (:data:`pde_search.flight.wind_flights.SITL_WIND_FLIGHTS`, flown times only):
the model's time at each checked direction against the flown time (target: within 10 %).

Usage: python bench/flight_model.py [--out bench/results/flight_model.md] [--logs DIR]
Timings are noisy on a shared machine: the script reports the load average.
"""
from __future__ import annotations

import argparse
import math
import os
import time
from datetime import datetime, timezone
from pathlib import Path

import numba
import numpy as np
from numba import njit

from pde_search.flight import arducopter
from pde_search.flight.flightlog import load_log, log_names
from pde_search.flight.trajectory import FlightPlan, core_inputs, predict
from pde_search.flight.vehicle import ArduCopter
from pde_search.flight.wind_flights import EVERY_45, SITL_WIND_FLIGHTS, WindFlight, predicted_times

from machine import cpu_model  # noqa: E402  (bench/machine.py, beside this script)

ROOT = Path(__file__).resolve().parent.parent
TIME_TARGET_PCT = 5.0
POS_RMS_TARGET_M = 1.5
YAW_MEDIAN_TARGET_DEG = 10.0


def angle_diff_deg(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0)


def old_assumption(plan: FlightPlan, t: np.ndarray):
    """Positions and compass headings of the idealised flight: constant speed along the
    polyline from t0, facing the current leg; duration = path length / speed."""
    w = plan.waypoints_xy
    seg = np.diff(w, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    speed = plan.legs[0].speed_mps or ArduCopter().speed_mps
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.clip(t * speed, 0.0, cum[-1])
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(lengths) - 1)
    frac = np.where(lengths[k] > 0, (s - cum[k]) / np.where(lengths[k] > 0, lengths[k], 1.0), 0.0)
    x = w[k, 0] + frac * seg[k, 0]
    y = w[k, 1] + frac * seg[k, 1]
    heading = np.mod(np.degrees(np.arctan2(seg[k, 0], seg[k, 1])), 360.0)
    return x, y, heading, cum[-1] / speed


def evaluate(prefix: Path) -> dict:
    log = load_log(prefix)
    traj = predict(log.plan, log.vehicle)
    poses = traj.sample(log.t_s)
    err = np.hypot(poses.x_m - log.x_m, poses.y_m - log.y_m)
    yaw_err = angle_diff_deg(poses.heading_deg, log.heading_deg)
    ox, oy, oh, old_T = old_assumption(log.plan, log.t_s)
    old_err = np.hypot(ox - log.x_m, oy - log.y_m)
    old_yaw = angle_diff_deg(oh, log.heading_deg)
    reached_err = np.abs(traj.reached_s - log.reached_s)
    return {
        "name": log.name,
        "legs": len(log.plan.legs),
        "path_m": log.plan.path_length_m(),
        "speed": log.plan.legs[0].speed_mps,
        "flown_s": log.duration_s,
        "model_s": traj.duration_s,
        "time_err_pct": 100.0 * (traj.duration_s - log.duration_s) / log.duration_s,
        "rms_m": float(np.sqrt(np.mean(err ** 2))),
        "max_m": float(err.max()),
        "yaw_med": float(np.median(yaw_err)),
        "yaw_p90": float(np.percentile(yaw_err, 90)),
        "reached_mae_s": float(np.nanmean(reached_err)),
        "old_s": old_T,
        "old_time_err_pct": 100.0 * (old_T - log.duration_s) / log.duration_s,
        "old_rms_m": float(np.sqrt(np.mean(old_err ** 2))),
        "old_yaw_med": float(np.median(old_yaw)),
        "old_yaw_p90": float(np.percentile(old_yaw, 90)),
    }


def speed_mission() -> FlightPlan:
    """10 legs, ~100 s: a lawnmower of five 80 m sweeps 20 m apart at 8 m/s, then a
    return leg to the first sweep's end (every turn 90 degrees but the last)."""
    pts = [(0.0, 0.0)]
    for k in range(5):
        x = 80.0 if k % 2 == 0 else 0.0
        pts.append((x, 20.0 * k))
        if k < 4:
            pts.append((x, 20.0 * (k + 1)))
    pts.append((80.0, 0.0))
    return FlightPlan.through(pts[:11], altitude_m=30.0, speed_mps=8.0)


@njit
def _fly_many(count, wx, wy, sp, hold, mode, arg, rate, psi0, params, t, a, b, c, d, reached):
    total = 0.0
    for _ in range(count):
        total += arducopter.fly(wx, wy, sp, hold, mode, arg, rate, psi0, params, t, a, b, c, d, reached)
    return total


def time_core(plan: FlightPlan, vehicle: ArduCopter, dt: float = 1.0, batches: int = 30, per_batch: int = 200):
    """(us per call from compiled code, us per Trajectory.sample call, duration, samples)."""
    inp = core_inputs(plan, vehicle)
    duration = predict(plan, vehicle).duration_s
    t = np.arange(0.0, duration + dt, dt)
    outs = [np.empty(t.shape[0]) for _ in range(4)]
    reached = np.empty(len(plan.legs))
    args = (inp.wx, inp.wy, inp.speed, inp.hold, inp.yaw_mode, inp.yaw_arg, inp.yaw_rate, inp.psi0,
            inp.params, t, *outs, reached)
    _fly_many(2, *args)
    best = math.inf
    for _ in range(batches):
        t1 = time.perf_counter()
        _fly_many(per_batch, *args)
        best = min(best, (time.perf_counter() - t1) / per_batch)
    traj = predict(plan, vehicle)
    traj.sample(t)
    best_py = math.inf
    for _ in range(batches):
        t1 = time.perf_counter()
        for _ in range(20):
            traj.sample(t)
        best_py = min(best_py, (time.perf_counter() - t1) / 20)
    return best * 1e6, best_py * 1e6, duration, t.shape[0]


def yaw_step_study(prefixes, steps=(0.05, 0.1, 0.2)):
    """Heading difference (deg) of each yaw step from a 400 Hz integration, all logs."""
    fine = {}
    logs = [load_log(p) for p in prefixes]
    for log in logs:
        fine[log.name] = predict(log.plan, log.vehicle.replace(yaw_step_s=0.0025)).sample(log.t_s).heading_deg
    rows = []
    for h in steps:
        diffs, meds = [], []
        for log in logs:
            p = predict(log.plan, log.vehicle.replace(yaw_step_s=h)).sample(log.t_s)
            diffs.append(angle_diff_deg(p.heading_deg, fine[log.name]))
            meds.append(np.median(angle_diff_deg(p.heading_deg, log.heading_deg)))
        d = np.concatenate(diffs)
        rows.append((h, float(np.percentile(d, 99)), float(d.max()), float(max(meds))))
    return rows


def speed_table(prefixes, steps=(0.2, 0.1, 0.05)):
    """us per call of the compiled core: the 10-leg mission and two flown missions whose
    corners are too sharp to track exactly (the yaw follower is integrated there)."""
    by_name = {p.name: p for p in prefixes}
    missions = [("10 legs, 80 m sweeps at 8 m/s (speed_mission)", speed_mission())]
    for name in ("lawnmower_60x10_5mps", "zigzag_10m_turn90_5mps"):
        if name in by_name:
            missions.append((f"{name} (log's mission)", load_log(by_name[name]).plan))
    rows = []
    for label, plan in missions:
        times = []
        for h in steps:
            us, us_py, dur, ns = time_core(plan, ArduCopter(yaw_step_s=h), batches=15)
            times.append(us)
            if h == steps[0]:
                first = (dur, ns, us_py)
        rows.append((label, len(plan.legs), first[0], first[1], times, first[2]))
    return rows


def tracking_check() -> float:
    """Max heading difference (deg) between the exactly tracked corners of the 10-leg
    mission and a 400 Hz integration of the yaw follower."""
    plan = speed_mission()
    a = predict(plan, ArduCopter())
    t = np.arange(0.0, a.duration_s, 0.1)
    b = predict(plan, ArduCopter(yaw_step_s=0.0025, yaw_track_fraction=0.0))
    return float(angle_diff_deg(a.sample(t).heading_deg, b.sample(t).heading_deg).max())


WIND_TARGET_PCT = 10.0


def wind_rows():
    """Per wind flight (pde_search.flight.wind_flights.SITL_WIND_FLIGHTS): the model's times at the directions
    checked and at every 45 degrees (calm flights: one time)."""
    rows = []
    for f in SITL_WIND_FLIGHTS:
        checked = predicted_times(f)
        every = predicted_times(WindFlight(f.name, f.points, f.speed_mps, f.wind_mps, EVERY_45, f.flown_s)) \
            if f.wind_mps > 0 else None
        lo, hi = f.flown_s
        rows.append(dict(flight=f, checked=checked, every=every,
                         err_lo=100.0 * (checked.min() - lo) / lo, err_hi=100.0 * (checked.max() - hi) / hi,
                         ok=bool(np.all(checked >= lo * (1 - WIND_TARGET_PCT / 100))
                                 and np.all(checked <= hi * (1 + WIND_TARGET_PCT / 100))
                                 and abs(checked.min() - lo) <= WIND_TARGET_PCT / 100 * lo
                                 and abs(checked.max() - hi) <= WIND_TARGET_PCT / 100 * hi)))
    return rows


def wind_section(rows) -> list[str]:
    L = ["## In wind: the issue's ArduCopter 4.7 SITL flights\n"]
    v = ArduCopter()
    L.append("Flown in the same autopilot (SITL, default copter parameters, a steady wind the same at every height; "
             "times from the first to the last waypoint, as the issue's table gives them; no logs of these flights "
             "are here, only their times). Model: `predict(plan, ArduCopter(wind_speed_mps=..., wind_from_deg=...))` "
             f"with the defaults (max_ground_speed_mps = {v.max_ground_speed_mps:g} m/s, the calm top air speed; "
             f"drag_linear_fraction = {v.drag_linear_fraction:g}, fitted to the leg across 8 m/s). Patterns as "
             "`pde_search.flight.wind` builds them: the leg and the first sweeps and legs go east, the lawnmower "
             "steps north, the zigzag turns left, the spiral turns left. Directions: where the wind blows from "
             "(compass). The issue does not give the directions of the lawnmower, zigzag and spiral flights: the "
             "model is checked at the ones listed (see the notes) and shown at every 45 degrees. "
             f"Target: within {WIND_TARGET_PCT:g} % of each flown time. Reproduce: "
             "`.venv/bin/python bench/flight_model.py` (this whole file), "
             "`.venv/bin/python -m pytest -q tests/flight/test_wind.py` (a test per row).\n")
    L.append("| flight | commanded (m/s) | wind (m/s) | directions checked (from, deg) | flown (s) | model (s) "
             "| error | met | model at N / NE / E / SE / S / SW / W / NW (s) |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        f = r["flight"]
        lo, hi = f.flown_s
        flown = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
        c = r["checked"]
        model = f"{c.min():.1f}" if len(c) == 1 else f"{c.min():.1f}-{c.max():.1f}"
        err = f"{r['err_lo']:+.1f} %" if lo == hi and len(c) == 1 else f"{r['err_lo']:+.1f} / {r['err_hi']:+.1f} %"
        every = " / ".join(f"{t:.1f}" for t in r["every"]) if r["every"] is not None else "(calm)"
        dirs = ", ".join(f"{d:g}" for d in f.from_deg) if f.wind_mps > 0 else "-"
        L.append(f"| {f.name} | {f.speed_mps:g} | {f.wind_mps:g} | {dirs} | {flown} | {model} | {err} | "
                 f"{'yes' if r['ok'] else '**no**'} | {every} |")
    L.append("")
    ok = sum(r["ok"] for r in rows)
    L.append(f"Within {WIND_TARGET_PCT:g} %: {ok}/{len(rows)} rows, {verdict(ok == len(rows))} (worst "
             f"{max(max(abs(r['err_lo']), abs(r['err_hi'])) for r in rows):.1f} %; for a range: the model's "
             "fastest and slowest direction against the flown range's ends).\n")
    L.append("- **The model**: every leg is flown at min(commanded, the fastest ground speed the airframe holds "
             "along it), the rest as in calm air (`pde_search/flight/wind.py`). With the nose on the ground track "
             "(WP_YAW_BEHAVIOR 2), the air velocity is (v - w_along, -w_across) in body axes; each axis' drag, as "
             "a share of what the lean limit balances, is g(a) = (1 - f)(a/V)|a/V| + f a/V, and the leg is "
             "flyable at v while g(v - w_along)^2 + g(w_across)^2 <= 1. Into a wind: V - w (6 and 2 m/s for "
             "4 and 8 m/s, as flown); with it: the commanded speed; across 8 m/s: 7.6 m/s.")
    L.append("- **The lawnmower's directions**: along its sweeps (from 90 or 270) its two upwind sweeps alone "
             "take 2 x 60 s at the 2 m/s the vehicle makes into 8 m/s (177 s in all), and from 180 (cross legs "
             "downwind, sweeps across the wind at 7.5 m/s) it takes 92 s: neither is in the flown 126-133 s, so "
             "the flights must have had the wind off those; the model is checked at the other five.")
    L.append("- **Not modelled** (no wind log to fit): the position controller's transient errors in wind "
             "(overshoot of a corner flown downwind), acceleration limited by the lean left after the drag (the "
             "flight with 8 m/s behind took the calm time, so WPNAV_ACCEL stands), wind varying with height. "
             "The heading is the calm model's: WP_YAW_BEHAVIOR 2 keeps the nose (and the camera) on the ground "
             "track in wind; the body leans into the wind and its air velocity is off the nose by the crab angle "
             "(reported per leg in a plan's `wind.legs`).")
    L.append("- **At 15 m/s in calm air** the vehicle flies its 10 m/s top air speed; the lawnmower and the "
             "zigzag take 115.2 / 49.0 s in the model against 118.7 / 50.6 s flown (-3 %): the S-curves and "
             "corner rules of the calm model, unchanged.")
    L.append("")
    return L


def verdict(ok: bool) -> str:
    return "met" if ok else "**missed**"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "flight_model.md"))
    ap.add_argument("--logs", default=None, help="directory of *.mission.json logs")
    args = ap.parse_args(argv)
    prefixes = log_names(args.logs)
    if not prefixes:
        raise SystemExit(f"no logs found in {args.logs or 'the default log directory'}")
    load = os.getloadavg()
    started = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    rows = [evaluate(p) for p in prefixes]
    vehicle = ArduCopter()
    speeds = speed_table(prefixes)
    track_diff = tracking_check()
    steps = yaw_step_study(prefixes)
    winds = wind_rows()

    L = []
    L.append("# Flight model vs the flown ArduCopter 4.7 SITL logs\n")
    L.append(f"Measured {started} on {cpu_model()}, {os.cpu_count()} cores, numba {numba.__version__}. "
             f"Load average when the run started: {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
             "(timings on a shared machine are noisy). Reproduce: `.venv/bin/python bench/flight_model.py`.\n")
    L.append("Model: `pde_search.flight.trajectory.predict(plan, ArduCopter.from_params(log autopilot_params))`, "
             "defaults " + ", ".join(f"{k}={v}" for k, v in vehicle.to_dict().items()
                                      if k in ("start_latency_s", "tracking_lag_s", "max_ground_speed_mps", "yaw_step_s"))
             + ". Compared at the log's 20 Hz samples from t0 (the first waypoint's `current` event) "
             "to the last waypoint's `reached` event. Old = the paper's assumption: constant mission speed "
             "along the polyline, facing each leg, flight time = path length / speed.\n")
    L.append(f"Targets on every log: flight time within {TIME_TARGET_PCT:g} %, position RMS <= "
             f"{POS_RMS_TARGET_M:g} m, median yaw error <= {YAW_MEDIAN_TARGET_DEG:g} degrees.\n")
    L.append("| flight | legs | path (m) | speed (m/s) | flown (s) | model (s) | time error | old (s) | old error "
             "| pos RMS (m) | pos max (m) | old pos RMS (m) | yaw median (deg) | yaw p90 (deg) "
             "| old yaw median / p90 (deg) | reached events, mean abs error (s) |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        L.append(f"| {r['name']} | {r['legs']} | {r['path_m']:.0f} | {r['speed']:g} | {r['flown_s']:.1f} | "
                 f"{r['model_s']:.1f} | {r['time_err_pct']:+.1f} % | {r['old_s']:.1f} | {r['old_time_err_pct']:+.0f} % | "
                 f"{r['rms_m']:.2f} | {r['max_m']:.2f} | {r['old_rms_m']:.1f} | {r['yaw_med']:.1f} | {r['yaw_p90']:.1f} | "
                 f"{r['old_yaw_med']:.1f} / {r['old_yaw_p90']:.0f} | {r['reached_mae_s']:.2f} |")
    t_ok = [abs(r["time_err_pct"]) <= TIME_TARGET_PCT for r in rows]
    p_ok = [r["rms_m"] <= POS_RMS_TARGET_M for r in rows]
    y_ok = [r["yaw_med"] <= YAW_MEDIAN_TARGET_DEG for r in rows]
    L.append("")
    L.append("## Targets\n")
    L.append(f"- Flight time within {TIME_TARGET_PCT:g} %: {sum(t_ok)}/{len(rows)} logs, {verdict(all(t_ok))} "
             f"(worst {max(abs(r['time_err_pct']) for r in rows):.1f} %; the old assumption is off by "
             f"{min(abs(r['old_time_err_pct']) for r in rows):.0f}-{max(abs(r['old_time_err_pct']) for r in rows):.0f} %).")
    L.append(f"- Position RMS <= {POS_RMS_TARGET_M:g} m: {sum(p_ok)}/{len(rows)} logs, {verdict(all(p_ok))}"
             + ("" if all(p_ok) else " (" + ", ".join(f"{r['name']} {r['rms_m']:.2f} m" for r, ok in zip(rows, p_ok) if not ok) + ")") + ".")
    L.append(f"- Median yaw error <= {YAW_MEDIAN_TARGET_DEG:g} degrees: {sum(y_ok)}/{len(rows)} logs, {verdict(all(y_ok))} "
             f"(worst {max(r['yaw_med'] for r in rows):.1f} degrees).")
    L.append("")
    L.append("## Where the model is worse, and why\n")
    L.append("- **Sharp corners at speed** (zigzag_40m_turn135_10mps; less so the 150 and 180 degree zigzags): "
             "the real vehicle overshoots the corner and leaves it slower than its position target, and "
             "AC_WPNav then slows the target down (`advance_wp_target_along_track`'s track time scaling, which "
             "holds the target when the vehicle lags). Each such corner costs the flight 0.2-0.4 s that the model, "
             "whose vehicle follows the target with a fixed 0.1 s lag, does not lose, so its position runs ahead "
             "and the error accumulates from corner to corner. Modelling it needs a model of the vehicle's "
             "response (drag, lean-angle and attitude lag), which the logs do not pin down; a simulation of "
             "the vehicle and the time scaling tried here made the other logs worse.")
    L.append("- **Long legs after a corner** (lawnmower_60x10_5mps): accelerating from the corner to 5 m/s the "
             "vehicle falls behind the S-curve (it reaches 4.8 m/s when the target is at 5.0 and creeps up over "
             "seconds: the velocity integrator working against the airframe's drag), and again the target is held "
             "back: 0.2 s per 60 m leg, about 1 m of along-track error per leg. The flight time is still within "
             "1 %; the position error grows along the flight.")
    L.append("- **t0 jitter**: the logs' `current`/`reached` events arrive with telemetry at about 5 Hz, so t0 "
             "itself is uncertain by about 0.1-0.2 s (the start of motion after t0 varies by that much between "
             "flights with the same first leg). This floors the position error of every log at a few tenths of "
             "a metre at 5 m/s and is part of `start_latency_s` (0.45 s) being a fit.")
    L.append("- **Above 10 m/s**: asked for 15 m/s the SITL vehicle flew 10 m/s (`max_ground_speed_mps`: its top "
             "air speed at the lean limit, as the wind flights below confirm); the "
             "model caps the leg speed there and is 3 % short on that flight because the vehicle approaches its "
             "top speed slowly.")
    L.append("- **Yaw** tracks within a few degrees except in the turn itself: a 180-degree reversal yaws the long "
             "way round at ATC_SLEW_YAW (60 deg/s, 3 s), and which way round depends on the last tenth of a degree of "
             "the heading target, so the p90 there is large when the model picks the other side or flips a few "
             "tenths of a second apart from the vehicle.")
    L.append("- Not covered by any log, so unvalidated: holds, DO_CHANGE_SPEED between legs (the model plans a leg "
             "at its own speed from its start; ArduPilot re-plans the already started S-curve), CONDITION_YAW "
             "sweeps with a rate, WP_YAW_BEHAVIOR other than 2, and the whole PX4 model (a PX4 plan's flown J is an "
             "unchecked prediction: its GeoJSON says `plan.vehicle.validated: false`).")
    L.append("")
    L.extend(wind_section(winds))
    L.append("## Speed of the compiled core\n")
    label, legs, dur, nsamp, times, us_py = speeds[0]
    L.append(f"`arducopter.fly` called from compiled code (best of 15 batches of 200 calls), poses at one "
             f"sample per second. The 10-leg, {dur:.0f} s mission (five 80 m sweeps 20 m apart at 8 m/s): "
             f"**{times[0]:.1f} us per call** with the default yaw step; {us_py:.1f} us per "
             "`Trajectory.sample` call from Python (array set-up and dispatch included). Budget: about 20 us.\n")
    L.append("| mission | legs | duration (s) | samples | yaw_step_s 0.2 (default) | 0.1 | 0.05 |")
    L.append("|---|---|---|---|---|---|---|")
    for label, legs, dur, nsamp, times, _ in speeds:
        L.append(f"| {label} | {legs} | {dur:.0f} | {nsamp} | " + " | ".join(f"{u:.1f} us" for u in times) + " |")
    L.append("")
    L.append("The cost is the S-curve planning (about 0.5 us per corner: the overlap search), the positions "
             "(closed form, about 15 ns per sample) and the yaw: a corner whose turn rate stays within "
             "ATC_SLEW_YAW (x 0.95) and whose yaw acceleration stays well within ATC_ACCEL_Y_MAX is tracked "
             "exactly by ArduPilot's feed-forward yaw control, so the model evaluates the target heading only at "
             "the samples (on the 10-leg mission the headings differ from a 400 Hz integration of the follower "
             f"by at most {track_diff:.3f} degree); "
             "sharper corners (the 5 m/s zigzags and the lawnmower's 10 m cross legs) integrate the yaw follower "
             "with step `yaw_step_s`.\n")
    L.append("Yaw integration step against a 400 Hz integration (ArduPilot's loop rate) over all 15 logs' samples:\n")
    L.append("| yaw_step_s | p99 difference (deg) | max difference (deg) | worst median yaw error vs the logs (deg) |")
    L.append("|---|---|---|---|")
    for h, p99, mx, worst in steps:
        L.append(f"| {h:g} | {p99:.1f} | {mx:.1f} | {worst:.1f} |")
    L.append("")
    L.append("## Fitted constants\n")
    L.append("- `start_latency_s` = 0.45: the S-curve of the first leg starts this long after t0; fitted to the "
             "reached events (the model's target-based reached times vs the autopilot's). Per log the best value "
             "is 0.26-0.5 s, growing with speed (the vehicle lags while accelerating from rest and the target is "
             "held back) and jittered by t0's telemetry.")
    L.append("- `tracking_lag_s` = 0.1: the vehicle is where the target was 0.1 s earlier; with the latency fixed, "
             "it minimises the mean position RMS over the 15 logs (grid 0-0.15 s).")
    L.append("- `max_ground_speed_mps` = 10: the 15 m/s flight never exceeded 10 m/s; into a 4 / 8 m/s wind the "
             "SITL vehicle made good 6 / 2 m/s (the issue's wind flights): the top air speed.")
    L.append("- `drag_linear_fraction` = 0.6 (wind only): the 150 m leg across an 8 m/s wind, 26.2 s flown "
             "(0 gives 23.9 s, 1 gives 30.7 s).")
    L.append("- Everything else is an ArduPilot parameter (the logs' values) or ArduPilot's own rule: the S-curve "
             "jerk/snap from WPNAV_JERK and ATC_INPUT_TC (0.15 s, ArduCopter's default, not in the logs), the "
             "corner tests (WPNAV_RADIUS, speed, 2 x WPNAV_ACCEL), the 5 % speed threshold of the yaw target, "
             "the yaw shaping (1/ATC_INPUT_TC, ATC_ACCEL_Y_MAX, ATC_SLEW_YAW).")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(L) + "\n")
    print("\n".join(L))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
