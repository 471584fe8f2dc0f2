#!/usr/bin/env python
"""What each algorithm's plan is worth in flight (issue 10, item 4).

Per scenario (1-6, the field experiment, each at its preset's sigma0) and algorithm
(``flyable_pde``, ``pde``, ``pde_seeded``, ``parallel_track``, ``expanding_square``): the
idealised J the paper's algorithms optimise (the vehicle at waypoint k facing psi_k at k dt),
the flown J (J of the looks the flight model predicts the camera takes, one every dt from
the first leg, at most N), the mission's predicted duration against the N dt the looks
assume, the waypoints of the mission and the photos taken. ArduCopter with the logs'
parameters; one seed, a small budget (see the command in the report).

    nice -n 19 .venv/bin/python bench/flight.py            # -> bench/results/flight.md
"""
from __future__ import annotations

import argparse
import datetime as dt
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from pde_search.planner import make_plan  # noqa: E402
from pde_search.presets import get_preset  # noqa: E402

SCENARIOS = ["1", "2", "3", "4", "5", "6", "experiment"]
ALGORITHMS = ["flyable_pde", "pde", "pde_seeded", "parallel_track", "expanding_square"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "flight.md")
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--scenarios", nargs="+", default=SCENARIOS, choices=SCENARIOS)
    args = ap.parse_args(argv)
    rows = []
    t_all = time.perf_counter()
    for sc in args.scenarios:
        preset = get_preset(sc)
        problem = preset.problem()
        for alg in ALGORITHMS:
            t0 = time.perf_counter()
            plan = make_plan(problem, preset.frame, algorithm=alg, population=args.population,
                             iterations=args.iterations, seed=args.seed)
            el = time.perf_counter() - t0
            ideal = float(plan.result.fitness) if plan.idealised else None
            flown = plan.detection_probability
            budget = problem.looks * problem.dt_s
            rows.append(dict(sc=sc, sigma=problem.sigma_m / problem.width_m, alg=alg, ideal=ideal, flown=flown,
                             mission=plan.flight.duration_s, budget=budget, waypoints=len(plan.flight.plan.legs),
                             photos=len(plan.flight.looks), looks=problem.looks, wall=el))
            print(f"{sc} {alg}: ideal {ideal} flown {flown:.4f} mission {plan.flight.duration_s:.1f} s", flush=True)
    total = time.perf_counter() - t_all
    lines = ["# Idealised vs flown J, mission duration vs N dt (bench/flight.py)", "",
             f"Generated {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, {total:.0f} s in all, on a 2-core "
             "machine shared with other sessions.", "",
             f"Budget: population {args.population}, {args.iterations} iterations, seed {args.seed} (the patterns are "
             "deterministic); each preset at its default sigma0 (scenarios 50 %, experiment 25 % of the side); "
             "ArduCopter with the logs' parameters. Command:", "", "```sh",
             f"nice -n 19 .venv/bin/python bench/flight.py --population {args.population} --iterations "
             f"{args.iterations} --seed {args.seed}", "```", "",
             "- *ideal J*: the paper's idealised J, what `pde`, `pde_seeded` and the patterns optimise "
             "(`flyable_pde` optimises the flown J and has none). *flown J*: J of the looks the flight model "
             "predicts (photo k at t0 + k dt while the mission flies, at most N). The idealised paths are flown "
             "through their turning points (`pde_search.flight.paths.path_flight_plan`: PDE's paths turn at "
             "almost every look, so they keep nearly a waypoint per look).",
             "- *mission*: predicted duration t0 to the last waypoint; *N dt*: the time the looks assume. "
             "A mission longer than N dt takes its N photos before reaching the later waypoints: the rest of "
             "the path is flown without looks (or cut, for `flyable_pde`, which stops a braking time after N dt).",
             "", "| scenario | sigma0 | algorithm | ideal J | flown J | flown / ideal | mission (s) | N dt (s) | "
             "mission / N dt | waypoints | photos | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ideal = f"{r['ideal']:.4f}" if r["ideal"] is not None else "—"
        ratio = f"{r['flown'] / r['ideal']:.2f}" if r["ideal"] else "—"
        lines.append(f"| {r['sc']} | {r['sigma']:.2f} | {r['alg']} | {ideal} | {r['flown']:.4f} | {ratio} | "
                     f"{r['mission']:.1f} | {r['budget']:.0f} | {r['mission'] / r['budget']:.2f} | {r['waypoints']} | "
                     f"{r['photos']}/{r['looks']} | {r['wall']:.1f} |")
    # summary per algorithm
    lines += ["", "Mean over the seven presets:", "", "| algorithm | flown / ideal | mission / N dt | flown J / "
              "flyable_pde's |", "|---|---|---|---|"]
    fly = {r["sc"]: r["flown"] for r in rows if r["alg"] == "flyable_pde"}
    for alg in ALGORITHMS:
        rs = [r for r in rows if r["alg"] == alg]
        fi = [r["flown"] / r["ideal"] for r in rs if r["ideal"]]
        mi = [r["mission"] / r["budget"] for r in rs]
        rel = [r["flown"] / fly[r["sc"]] for r in rs if fly.get(r["sc"])]
        lines.append(f"| {alg} | {sum(fi) / len(fi):.2f} | {sum(mi) / len(mi):.2f} | {sum(rel) / len(rel):.2f} |"
                     if fi else f"| {alg} | — | {sum(mi) / len(mi):.2f} | {sum(rel) / len(rel):.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
