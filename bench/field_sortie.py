"""Issue 21: sorties that take off outside the search area and fly a 10-minute battery.

Requests as a team sends them (the service's own checks, pde_search.requests.planning.build_job): a 1 km x 1 km
area, the person last seen at its centre (sigma 200 m, drifting 0.5 m/s north-east), a UAV at 30 m
and 8 m/s, ``uav.endurance_s`` 600 (reserve 20 %), take-off 0, 20, 200 and 800 m south of the
area's southern edge. For each: the derived looks, J in flight, the predicted sortie (climb,
transit, search, return, descent, total) against endurance - reserve, and the whole plan's wall time
(one worker thread and all threads).

With the take-off 800 m away the plan is compared with two sorties a team could fly instead, both
flown through the same flight model with the same budget and scored by the same evaluator:
(a) straight to the belief's centre at top speed, then flyable_pde's plan from there for the time
left; (b) a parallel track (lawnmower, spacing a footprint width, tracks east-west) from the area's
nearest corner.

Not measured here: the flight model's total against a mission flown by the real autopilot from the
ground (the logs in ../shared/flight-logs start in a hover at altitude).

Reproduce: ``.venv/bin/python bench/field_sortie.py`` (~5 min on 2 cores); writes
bench/results/field_sortie.md.
"""
from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numba
import numpy as np

from pde_search.flight.flown import predict_flight
from pde_search.flight.sortie import sortie_times
from pde_search.flight.trajectory import FlightPlan, Leg
from pde_search.geo import LocalFrame
from pde_search.geojson import plan_geojson
from pde_search.model.mixture import make_evaluator
from pde_search.optimizers.legs import vehicle_max_speed
from pde_search.planner import make_plan
from pde_search.requests.planning import build_job
from pde_search.requests.request_checks import Budgets
from pde_search.requests.schemas import CustomPlanRequest

from machine import cpu_model  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
CENTRE = (46.5935, 7.9087)
SIDE = 1000.0
OFFSETS_M = (0.0, 20.0, 200.0, 800.0)
ENDURANCE_S = 600.0


def request(offset_m: float, population: int, iterations: int, seed: int) -> dict:
    frame = LocalFrame.centred(CENTRE[0], CENTRE[1], SIDE, SIDE)
    lon, lat = frame.to_lonlat(SIDE / 2, -offset_m)
    return {"name": f"take-off {offset_m:g} m south",
            "last_known": {"lat": CENTRE[0], "lon": CENTRE[1]},
            "search_area": {"center": {"lat": CENTRE[0], "lon": CENTRE[1]}, "width_m": SIDE, "height_m": SIDE},
            "target": {"speed_mps": 0.5, "course_deg": 45, "sigma_m": 200},
            "uav": {"start": {"lat": float(lat), "lon": float(lon)}, "altitude_m": 30, "max_speed_mps": 8,
                    "endurance_s": ENDURANCE_S},
            "optimizer": {"population": population, "iterations": iterations, "seed": seed}}


def plan(job, threads: int | None):
    t = time.perf_counter()
    p = make_plan(job.problem, job.frame, algorithm=job.algorithm, population=job.population,
                  iterations=job.iterations, seed=job.seed, vehicle=job.vehicle, threads=threads, **job.options)
    doc = plan_geojson(p, battery=job.battery)
    return p, doc, time.perf_counter() - t


def flown_j(problem, vehicle, legs) -> tuple[float, float]:
    """J in flight of a route from the take-off (and its mission total, s)."""
    fp = FlightPlan(float(problem.start_xy[0]), float(problem.start_xy[1]), float(problem.altitude_m), tuple(legs))
    flight = predict_flight(problem, fp, vehicle)
    return make_evaluator(problem).looks_fitness(flight.looks), sortie_times(problem, vehicle, flight)["total_s"]


def baseline_centre(job, population: int, iterations: int, seed: int) -> tuple[float, float]:
    """(a): straight to the belief's centre, then flyable_pde's plan from there for the budget left."""
    p, v = job.problem, job.vehicle
    speed = min(p.rho_max_m / p.dt_s, vehicle_max_speed(v))
    centre = p.mu0_xy
    first = predict_flight(p, FlightPlan(p.start_xy[0], p.start_xy[1], p.altitude_m,
                                         (Leg(centre[0], centre[1], speed, 0.0, None),)), v)
    t_in = float(first.trajectory.duration_s)
    left = p.looks - int(math.ceil(t_in / p.dt_s))
    inner = p.with_(start_xy=centre, looks=max(left, 1), t_start_s=p.t_start_s + t_in)
    sub = make_plan(inner, job.frame, population=population, iterations=iterations, seed=seed, vehicle=v)
    legs = [Leg(centre[0], centre[1], speed, 0.0, None)] + list(sub.flight.plan.legs)
    return flown_j(p, v, legs)


def baseline_parallel_track(job) -> float:
    """(b): a lawnmower from the area's nearest corner (tracks east-west, spacing a multiple of the
    footprint's mean width), the best of four spacings."""
    p, v = job.problem, job.vehicle
    speed = min(p.rho_max_m / p.dt_s, vehicle_max_speed(v))
    fp = p.footprint
    best = 0.0
    for factor in (0.75, 1.0, 1.5, 2.0):
        s = factor * 0.5 * (fp.w1 + fp.w2)
        west_first = p.start_xy[0] <= p.width_m / 2
        pts: list[tuple[float, float]] = []
        for y in np.arange(0.5 * s, p.height_m, s):
            a, b = (0.0, p.width_m) if west_first else (p.width_m, 0.0)
            pts += [(a, float(y)), (b, float(y))]
            west_first = not west_first
        best = max(best, flown_j(p, v, [Leg(x, y, speed, 0.0, None) for x, y in pts])[0])
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--population", type=int, default=500)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "field_sortie.md"))
    args = ap.parse_args()
    rows = []
    job800 = None
    for offset in OFFSETS_M:
        job = build_job(CustomPlanRequest.model_validate(request(offset, args.population, args.iterations,
                                                                 args.seed)), Budgets())
        _, doc, t1 = plan(job, 1)
        _, doc_all, t_all = plan(job, None)
        m = doc["plan"]["mission"]
        rows.append((offset, job.problem.looks, doc["plan"]["detection_probability"], m, t1, t_all))
        print(f"{offset:g} m: looks {job.problem.looks}, J {doc['plan']['detection_probability']:.4f}, total "
              f"{m['total_s']:.1f} s (limit {ENDURANCE_S - m['reserve_s']:g}), {t1:.1f} s / {t_all:.1f} s",
              file=sys.stderr)
        if offset == 800.0:
            job800 = (job, doc["plan"]["detection_probability"])
    assert job800 is not None
    job, j_plan = job800
    j_a, total_a = baseline_centre(job, args.population, args.iterations, args.seed)
    j_b = baseline_parallel_track(job)
    lines = [
        "# Take-off outside the area, a 10-minute battery (issue 21)",
        "",
        f"`bench/field_sortie.py` on {cpu_model()} ({platform.python_version()}, numba {numba.__version__}, "
        f"{numba.config.NUMBA_NUM_THREADS} threads available), population {args.population}, "
        f"{args.iterations} iterations, seed {args.seed}. A 1 km x 1 km area, sigma 200 m, the person drifting "
        "0.5 m/s north-east, 30 m altitude, 8 m/s, ArduCopter defaults, `uav.endurance_s` 600 (reserve 120 s), "
        "take-off south of the area's southern edge.",
        "",
        "| take-off outside | looks | J in flight | climb s | transit s | search s | return s | descent s | total s "
        "| limit s | plan s (1 thread) | plan s (all) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for offset, looks, j, m, t1, t_all in rows:
        lines.append(f"| {offset:g} m | {looks} | {j:.4f} | {m['climb_s']:.1f} | {m['transit_s']:.1f} | "
                     f"{m['search_s']:.1f} | {m['return_s']:.1f} | {m['descent_s']:.1f} | {m['total_s']:.1f} | "
                     f"{ENDURANCE_S - m['reserve_s']:g} | {t1:.1f} | {t_all:.1f} |")
    lines += [
        "",
        "The looks are what the battery leaves after the climb, the budget cut's tail, the longest return "
        "(the area's far corner back to the take-off at the RTL speed) and the descent, so the predicted "
        "total stays below the limit whatever the route; the real return is shorter than that bound.",
        "",
        "With the take-off 800 m away, the same budget, flown by the same model and scored alike:",
        "",
        "| sortie | J in flight |",
        "|---|---|",
        f"| flyable_pde (the plan above) | {j_plan:.4f} |",
        f"| (a) straight to the belief's centre, then flyable_pde from there (total {total_a:.1f} s) | {j_a:.4f} |",
        f"| (b) parallel track from the nearest corner (best of 4 spacings; photos stop at the budget) | {j_b:.4f} |",
        "",
        "Not measured: the flight model's total against a real autopilot's take-off-to-landing flight (no log "
        "here starts on the ground).",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
