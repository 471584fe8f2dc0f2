"""The calm-air flight model's output, fingerprinted: ``digests()`` predicts every flight log's
mission, the wind flights' patterns (pde_search.flight.wind_flights.SITL_WIND_FLIGHTS, calm) and a mission
with holds and yaw commands, and hashes the durations, reached times and 2 Hz samples (x, y, psi,
speed: float64 bytes). ``tests/data/calm_flight_snapshot.json`` holds the digests of the model
before wind was added; ``python tests/calm_snapshot.py --write`` rewrites it (only when a change of
the calm model is intended)."""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from pde_search.flight.flightlog import load_log, log_dir
from pde_search.flight.trajectory import FlightPlan, Leg, YawCommand, predict
from pde_search.flight.vehicle import ArduCopter
from pde_search.flight.wind_flights import SITL_WIND_FLIGHTS, flight_plan_of

SNAPSHOT = Path(__file__).resolve().parent / "data" / "calm_flight_snapshot.json"


def missions():
    """(name, plan, vehicle) of every fingerprinted flight."""
    out = []
    for p in sorted((log_dir() / "arducopter-4.7-sitl").glob("*.mission.json")):
        log = load_log(p.parent / p.name[: -len(".mission.json")])
        out.append((f"log:{log.name}", log.plan, log.vehicle))
    for f in SITL_WIND_FLIGHTS:
        out.append((f"pattern:{f.name}", flight_plan_of(f.points, f.speed_mps), ArduCopter()))
    out.append(("readme example", FlightPlan(0, 0, altitude_m=20, legs=(
        Leg(80, 0, speed_mps=8), Leg(80, 20, yaw=YawCommand(heading_deg=270)),
        Leg.hover_sweep(80, 20, sweep_deg=360, rate_dps=30), Leg(0, 20, hold_s=2))), ArduCopter()))
    return out


def digest(plan, vehicle) -> tuple[float, str]:
    traj = predict(plan, vehicle)
    t = np.arange(-1.0, traj.duration_s + 2.0, 0.5)
    p = traj.sample(t)
    h = hashlib.sha256()
    for a in (np.array([traj.duration_s]), traj.reached_s, p.x_m, p.y_m, p.psi_rad, p.speed_mps):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return float(traj.duration_s), h.hexdigest()


def digests(vehicle_change=None) -> dict:
    """name -> [duration, sha256]; ``vehicle_change(vehicle)`` may modify each vehicle first."""
    out = {}
    for name, plan, vehicle in missions():
        v = vehicle_change(vehicle) if vehicle_change is not None else vehicle
        out[name] = list(digest(plan, v))
    return out


if __name__ == "__main__":
    if "--write" not in sys.argv:
        raise SystemExit("usage: python tests/calm_snapshot.py --write   (rewrites " + str(SNAPSHOT) + ")")
    SNAPSHOT.write_text(json.dumps(digests(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {SNAPSHOT}")
