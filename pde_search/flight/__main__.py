"""``python -m pde_search.flight predict MISSION.json --out TRACK.csv``

Reads a ``.mission.json`` of the flight logs' format (:mod:`pde_search.flight.flightlog`),
predicts the ArduCopter flight with the file's ``autopilot_params`` and writes
``t_s,x_east_m,y_north_m,yaw_deg`` (yaw in compass degrees) every 1/rate s from t0 (the first
waypoint becomes current) to the last waypoint's reached time. Prints the predicted
duration and reached times. A bad file exits with status 2 and
``pde-search: invalid <field>: <reason>``.
"""
from __future__ import annotations

import argparse
import csv
import sys

from ..errors import InvalidParameter
from .flightlog import read_mission
from .trajectory import predict


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m pde_search.flight",
                                 description="ArduCopter/PX4 flight model")
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("predict", help="predict the trajectory of a .mission.json")
    p.add_argument("mission", help="a .mission.json (flight-log format)")
    p.add_argument("--out", required=True, help="CSV to write (t_s,x_east_m,y_north_m,yaw_deg)")
    p.add_argument("--rate", type=float, default=10.0, help="samples per second (default 10)")
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        plan, vehicle = read_mission(args.mission)
        traj = predict(plan, vehicle)
        poses = traj.track(args.rate)
    except InvalidParameter as exc:
        print(f"pde-search: invalid {exc.field}: {exc.reason}", file=sys.stderr)
        return 2
    try:
        with open(args.out, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "x_east_m", "y_north_m", "yaw_deg"])
            for row in zip(poses.t_s, poses.x_m, poses.y_m, poses.heading_deg):
                # round first, then wrap: 359.996 is written 0.00, never 360.00
                w.writerow([f"{row[0]:.3f}", f"{row[1]:.3f}", f"{row[2]:.3f}", f"{round(row[3], 2) % 360.0:.2f}"])
    except OSError as exc:
        print(f"pde-search: invalid out: cannot write {args.out}: {exc.strerror}", file=sys.stderr)
        return 2
    reached = ", ".join(f"{r:.2f}" for r in traj.reached_s)
    print(f"predicted {len(poses.t_s)} samples, duration {traj.duration_s:.2f} s; "
          f"waypoints reached at [{reached}] s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
