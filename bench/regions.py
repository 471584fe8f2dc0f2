"""A prior of POA regions against the Gaussian at the same looks (issue 23, part 2): evaluation time per
candidate, the grid's build time and memory, agreement with the reference oracle.

    .venv/bin/python bench/regions.py [--side 1000] [--cell 1] [--looks 500] [--population 64]
    .venv/bin/python bench/regions.py --plan regions   # (or gauss) one make_plan, its time and peak RSS
    .venv/bin/python bench/regions.py --value          # the region plan's J against the Gaussian plan's, on the prior

A side x side m area at cell m with three POA segments (40 %, 25 %, 15 %, the rest 20 % outside them);
the same flyable_pde genes (random, seeded) scored against the regions and against the Gaussian of the
same problem; the oracle (model/reference.py) on a few of the flown looks' sets at a coarser cell.
"""
from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from pde_search.model.fitness import FastEvaluator
from pde_search.model.prior import Region, belief_of, prior_grid
from pde_search.model.problem import Problem
from pde_search.model.reference import looks_curve
from pde_search.optimizers.legs import LegEncoding


def problem(side: float, cell: float, looks: int) -> Problem:
    s = side / 1000.0
    return Problem(width_m=side, height_m=side, start_xy=(0.5 * side, 0.02 * side), mu0_xy=(0.5 * side, 0.5 * side),
                   sigma_m=0.25 * side, target_velocity_xy_mps=(0.0, 0.0), looks=looks, altitude_m=30.0,
                   rho_max_m=10.0, cell_m=cell,
                   regions=(Region(tuple((x * s, y * s) for x, y in ((50, 50), (450, 80), (400, 450), (80, 400))), 0.4),
                            Region(tuple((x * s, y * s) for x, y in ((550, 500), (1200, 600), (700, 950))), 0.25),
                            Region(tuple((x * s, y * s) for x, y in ((100, 550), (400, 550), (400, 950), (100, 950))),
                                   0.15)))


def per_candidate(enc: LegEncoding, genes: np.ndarray, repeats: int = 3) -> float:
    enc.population_fitness(genes[:2])  # load
    best = np.inf
    for _ in range(repeats):
        t = time.perf_counter()
        enc.population_fitness(genes)
        best = min(best, time.perf_counter() - t)
    return best / genes.shape[0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=float, default=1000.0)
    ap.add_argument("--cell", type=float, default=1.0)
    ap.add_argument("--looks", type=int, default=500)
    ap.add_argument("--population", type=int, default=64)
    ap.add_argument("--plan", choices=("regions", "gauss"), help="one whole plan (flyable_pde, population 100, "
                    "20 iterations, seed 1) of the problem with the regions or its Gaussian: its J, time, peak RSS")
    ap.add_argument("--value", action="store_true", help="J on the prior of the plan made for it and of the plan "
                    "made for the Gaussian around the last known position (today's workaround), same budget "
                    "(population 100, 20 iterations), seeds 1 and 2, on 1 km at 2 m (300 looks) and 400 m at 1 m "
                    "(200 looks)")
    args = ap.parse_args()
    if args.value:
        from pde_search.planner import make_plan
        from pde_search.presets import get_preset

        frame = get_preset("5").frame
        for side, cell, looks in ((1000.0, 2.0, 300), (400.0, 1.0, 200)):
            p = problem(side, cell, looks)
            ev = FastEvaluator(p)
            for seed in (1, 2):
                j_r = make_plan(p, frame, population=100, iterations=20, seed=seed).detection_probability
                j_g = ev.looks_fitness(make_plan(p.with_(regions=()), frame, population=100, iterations=20,
                                                 seed=seed).flight.looks)
                print(f"{side:g} m at {cell:g} m, seed {seed}: J of the region plan {j_r:.4f}, of the Gaussian plan "
                      f"{j_g:.4f} (both on the prior): x{j_r / j_g:.2f}")
        return
    p = problem(args.side, args.cell, args.looks)
    if args.plan:
        from pde_search.planner import make_plan
        from pde_search.presets import get_preset

        q = p if args.plan == "regions" else p.with_(regions=())
        t = time.perf_counter()
        plan = make_plan(q, get_preset("5").frame, population=100, iterations=20, seed=1)
        rows = plan.regions["regions"] if plan.regions else []
        print(f"{args.plan}: J = {plan.detection_probability:.4f} in {time.perf_counter() - t:.1f} s, peak RSS "
              f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB"
              + (f"; posterior POA {[round(r['posterior_poa'], 3) for r in rows]}" if rows else ""))
        return
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.perf_counter()
    grid = prior_grid(p)
    t_grid = time.perf_counter() - t
    ev_r = FastEvaluator(p)
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    gauss = p.with_(regions=())
    ev_g = FastEvaluator(gauss)
    enc_r, enc_g = LegEncoding(p, evaluator=ev_r), LegEncoding(gauss, evaluator=ev_g)
    genes = enc_r.random(np.random.default_rng(0), args.population)
    tr, tg = per_candidate(enc_r, genes), per_candidate(enc_g, genes)
    print(f"{args.side:g} m x {args.side:g} m at {args.cell:g} m ({grid.shape[1]} x {grid.shape[0]} cells), "
          f"{args.looks} looks, {args.population} candidates")
    print(f"  prior grid built in {t_grid:.2f} s; peak RSS {rss0 / 1024:.0f} MB -> {rss1 / 1024:.0f} MB with the "
          f"grid and one evaluator ({(ev_r.mass_x.nbytes + ev_r.cum_x.nbytes) / 1e6:.0f} MB of arrays)")
    print(f"  flown J per candidate: regions {tr * 1e3:.2f} ms, Gaussian {tg * 1e3:.2f} ms (x{tr / tg:.2f})")
    # the oracle on a coarser copy (the reference loops over every cell for every look)
    pc = problem(args.side, max(args.cell, args.side / 250.0), min(args.looks, 200))
    ev_c = FastEvaluator(pc)
    enc_c = LegEncoding(pc, evaluator=ev_c)
    worst = 0.0
    for g in enc_c.random(np.random.default_rng(1), 4):
        looks = enc_c.decode(g).looks
        ref = looks_curve(belief_of(pc), looks.by_time())
        worst = max(worst, abs(ev_c.looks_fitness(looks) - ref[-1]), float(np.max(np.abs(ev_c.looks_curve(looks) - ref))))
    print(f"  oracle agreement at {pc.cell_m:g} m, {pc.looks} looks, 4 flown routes: max |fast - oracle| = {worst:.2e}")


if __name__ == "__main__":
    main()
