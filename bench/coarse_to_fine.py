"""Coarse-to-fine PDE (``coarse_cell_m``): how much time it saves and what it costs in J.

The paper's PDE (Np 500, 100 iterations) scores every candidate on the requested grid. With
``coarse_cell_m`` the same seeded PDE scores its first K iterations on a coarser grid, then
re-scores the population on the requested grid and runs the remaining 100 - K iterations there.
This compares the optimiser's wall time and the returned path's J on the requested grid (the
number a plan reports) with the plain run, seed by seed.

Reproduce: ``.venv/bin/python bench/coarse_to_fine.py`` (~10 min on 2 cores); writes
bench/results/coarse_to_fine.md.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

from pde_search.model.fitness import FastEvaluator
from pde_search.optimizers import get_optimizer
from pde_search.presets import get_preset

from machine import cpu_model  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent


#: (algorithm, preset, looks or None, the requested cell (m), the coarse cell (m), seeds or None for
#: --seeds): the long sortie of issue 8's 0.25 m target with the paper's PDE and with the default
#: flyable_pde (J of its predicted flown looks; ~30 s a plain run, hence fewer seeds), and the paper's
#: field experiment, whose small footprint (h = 6.5 m) a coarse grid resolves poorly
CASES = [("pde", "6", 1500, 0.25, 1.0, None), ("pde", "experiment", None, 0.1, 0.5, None),
         ("flyable_pde", "6", 1500, 0.25, 1.0, 4)]


def run(algorithm, problem, coarse_cell_m, fine_iterations: int, seed: int) -> tuple[float, float]:
    """(optimiser wall seconds, J of the returned plan on the requested grid) of one seeded run
    (Np 500, 100 iterations), the first 100 - fine_iterations scored on ``coarse_cell_m``."""
    t0 = time.perf_counter()
    result = get_optimizer(algorithm)(problem, seed=seed, coarse_cell_m=coarse_cell_m,
                                      fine_iterations=fine_iterations).solve()
    return time.perf_counter() - t0, float(result.fitness)


def case_table(lines, algorithm, preset, looks, cell, coarse, case_seeds, schedules, seeds) -> None:
    seeds = case_seeds or seeds
    problem = get_preset(preset).problem(cell_m=cell)
    if looks is not None:
        problem = problem.with_(looks=looks)
    FastEvaluator(problem).population_fitness(np.zeros((2, 2 * problem.looks)))  # load the kernels
    rows = {k: [] for k in schedules}
    for seed in range(1, seeds + 1):
        for k in schedules:  # interleaved, so that the machine's drift hits every schedule alike
            rows[k].append(run(algorithm, problem, coarse if k else None, 100 - k, seed))
            print(f"{algorithm} {preset} seed {seed} K={k}: {rows[k][-1][0]:.2f} s, J {rows[k][-1][1]:.6f}", file=sys.stderr,
                  flush=True)
    base_t = statistics.median(t for t, _ in rows[0])
    base_j = [j for _, j in rows[0]]
    lines += [f"### `{algorithm}`, {get_preset(preset).description}; here "
              f"{problem.looks} looks, {cell:g} m cells, coarse grid {coarse:g} m; seeds 1-{seeds}", "",
              f"| K (iterations on {coarse:g} m) | optimiser wall (s), median | vs K = 0 | J on {cell:g} m, mean | "
              "J vs K = 0, paired mean +- standard error | seeds better than K = 0 |",
              "|---|---|---|---|---|---|"]
    for k in schedules:
        t = statistics.median(x for x, _ in rows[k])
        js = [j for _, j in rows[k]]
        rel = [j / b - 1.0 for j, b in zip(js, base_j)]
        se = statistics.stdev(rel) / len(rel) ** 0.5 if len(rel) > 1 else float("nan")
        vs_j = f"{statistics.mean(rel):+.1%} +- {se:.1%}" if k else ""
        better = f"{sum(r > 0 for r in rel)} of {len(rel)}" if k else ""
        lines.append(f"| {k} | {t:.2f} | {t / base_t:.2f} | {statistics.mean(js):.5f} | {vs_j} | {better} |")
    lines.append("")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--schedules", default="0,90,100", help="iterations K on the coarse grid, comma-separated")
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "coarse_to_fine.md")
    args = ap.parse_args()
    schedules = sorted({0, *(int(k) for k in args.schedules.split(","))})
    lines = [
        "# Coarse-to-fine PDE (`coarse_cell_m`): time and J against the paper's PDE", "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {cpu_model()}, "
        f"{numba.get_num_threads()} threads, Python {platform.python_version()}. "
        "Reproduce: `.venv/bin/python bench/coarse_to_fine.py` (~10 min).", "",
        "Np 500, 100 iterations. K = 0 is the plain run (every iteration "
        "on the requested grid); K > 0: the initial population and the first K iterations scored on the coarse "
        "grid, then the population re-scored on the requested grid and 100 - K iterations there "
        "(`coarse_cell_m=c, fine_iterations=100 - K`; K = 100 picks the final population's best "
        "on the requested grid). J is the returned plan's on the requested grid (for `flyable_pde` that of its "
        "predicted flown looks), the number a plan reports. "
        "Wall time is the optimiser's (no start-up); the schedules ran interleaved.", "",
    ]
    for case in CASES:
        case_table(lines, *case, schedules, args.seeds)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
