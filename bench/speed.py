"""Speed benchmark of the planner core; writes bench/results/speed.md.

Measures, in one run on this machine:
1. fast (numba) vs reference (numpy, whole grid) evaluator, evaluations per second,
   on scenarios 1 and 6 (random paths);
2. fast per-evaluation time as the map side doubles at the same number of looks;
3. full paper-budget PDE runs (Np 500 x 100 iterations + the initial population)
   on the six scenarios, timed as a user sees them: the whole ``pde-search plan``
   command, start-up included, with numba's on-disk cache warm.

Usage: python bench/speed.py [--seeds 3] [--out bench/results/speed.md] [--skip-cli]
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from pde_search.model.fitness import FastEvaluator
from pde_search.model.path import Path as FlightPath
from pde_search.model.path import uniform_genes
from pde_search.presets import get_preset
from pde_search.model.reference import reference_curve

ROOT = Path(__file__).resolve().parent.parent
PAPER_MATLAB_S = {"1": 246, "2": 234, "3": 516, "4": 523, "5": 907, "6": 1668}


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def time_fast(problem, paths, repeat_s=1.0) -> float:
    """Seconds per evaluation, one thread, averaged over the paths for about repeat_s."""
    ev = FastEvaluator(problem)
    ev.curve(paths[0].xs, paths[0].ys, paths[0].psis)  # compile / warm
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < repeat_s:
        for p in paths:
            ev.curve(p.xs, p.ys, p.psis)
            n += 1
    return (time.perf_counter() - t0) / n


def time_population(problem, genes) -> float:
    """Seconds per evaluation when a population is evaluated in parallel on all threads."""
    ev = FastEvaluator(problem)
    ev.population_fitness(genes[:4])
    t0 = time.perf_counter()
    ev.population_fitness(genes)
    return (time.perf_counter() - t0) / len(genes)


def time_reference(problem, paths) -> float:
    t0 = time.perf_counter()
    for p in paths:
        reference_curve(problem, p.xs, p.ys, p.psis)
    return (time.perf_counter() - t0) / len(paths)


def evaluator_table(lines: list[str]) -> None:
    rng = np.random.default_rng(0)
    lines += ["## 1. Fast vs reference evaluator (random paths)", "",
              "| scenario | looks | cells | reference (evals/s) | fast, 1 thread (evals/s) | "
              "fast, population on all threads (evals/s) | speed-up (1 thread) |",
              "|---|---|---|---|---|---|---|"]
    for name, n_ref in (("1", 5), ("6", 1)):
        prob = get_preset(name).problem()
        paths = [FlightPath.from_genes(prob, g) for g in uniform_genes(prob, rng, 20)]
        # the reference and the fast evaluator agree (the tests check this to 1e-9)
        ref = reference_curve(prob, paths[0].xs, paths[0].ys, paths[0].psis)[-1]
        fast = FastEvaluator(prob).curve(paths[0].xs, paths[0].ys, paths[0].psis)[-1]
        assert abs(ref - fast) < 1e-9, (ref, fast)
        t_ref = time_reference(prob, paths[:n_ref])
        t_fast = time_fast(prob, paths)
        t_pop = time_population(prob, uniform_genes(prob, rng, 500))
        nx, ny = prob.grid_shape
        lines.append(f"| {name} | {prob.looks} | {nx * ny:,} | {1 / t_ref:,.2f} | {1 / t_fast:,.0f} | "
                     f"{1 / t_pop:,.0f} | {t_ref / t_fast:,.0f}x |")
        print(lines[-1], flush=True)
    lines.append("")


def scaling_table(lines: list[str]) -> None:
    lines += ["## 2. Fast evaluator as the map side doubles (same looks, same paths)", "",
              "Scenario 6's problem (200 looks, h = 15 m) with the map enlarged around the same start and "
              "last known position; the same 20 random paths are evaluated on each map.", "",
              "| map side (m) | cells | 1D belief memory (kB) | time per evaluation (ms) | vs 2000 m |",
              "|---|---|---|---|---|"]
    base = get_preset("6").problem()
    rng = np.random.default_rng(1)
    genes = uniform_genes(base, rng, 20)
    sides = (2000, 4000, 8000, 16000)
    problems = {side: base.with_(width_m=float(side), height_m=float(side)) for side in sides}
    paths = {side: [FlightPath.from_genes(problems[side], g) for g in genes] for side in sides}
    best = {side: float("inf") for side in sides}
    for _ in range(5):  # interleaved repeats, best of 5: other load on the machine drifts
        for side in sides:
            best[side] = min(best[side], time_fast(problems[side], paths[side], 0.5))
    for side in sides:
        nx, ny = problems[side].grid_shape
        t = best[side]
        lines.append(f"| {side} | {nx * ny:,} | {(nx + ny) * 8 / 1024:,.0f} | {t * 1e3:.3f} | "
                     f"{(t / best[sides[0]] - 1) * 100:+.1f}% |")
        print(lines[-1], flush=True)
    lines.append("")


def cli_table(lines: list[str], seeds: int) -> None:
    lines += ["## 3. Full PDE runs at the paper budget, timed as a user sees them", "",
              "`pde-search plan --scenario N --seed S --out plan.geojson --quiet`: Np = 500, 100 iterations "
              "(50,500 evaluations), the whole command timed with start-up, numba's on-disk cache warm "
              f"(one untimed run first). {numba.config.NUMBA_NUM_THREADS} planner threads.", "",
              "| scenario | looks | wall time (s), mean of runs | min | max | J (mean) | paper, MATLAB (s) | "
              "target |", "|---|---|---|---|---|---|---|---|"]
    targets = {"1": 3.0, "6": 60.0}
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "plan.geojson")
        cmd = [sys.executable, "-m", "pde_search.cli", "plan", "--quiet", "--out", out]
        tiny = [*cmd, "--scenario", "1", "--population", "8", "--iterations", "1"]
        t0 = time.perf_counter()  # the very first run: numba compiles into an empty cache
        subprocess.run(tiny, check=True, capture_output=True,
                       env={**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, "numba-cache")})
        cold = time.perf_counter() - t0
        subprocess.run(tiny, check=True, capture_output=True)  # make sure the project's own cache is warm
        t0 = time.perf_counter()
        subprocess.run(tiny, check=True, capture_output=True)
        warm = time.perf_counter() - t0
        for name in ("1", "2", "3", "4", "5", "6"):
            walls, js = [], []
            for seed in range(seeds):
                t0 = time.perf_counter()
                subprocess.run([*cmd, "--scenario", name, "--seed", str(seed)], check=True, capture_output=True)
                walls.append(time.perf_counter() - t0)
                import json

                js.append(json.load(open(out))["plan"]["detection_probability"])
            target = targets.get(name)
            verdict = "" if target is None else (f"< {target:g} s: " + ("met" if max(walls) < target else "MISSED"))
            lines.append(f"| {name} | {get_preset(name).problem().looks} | {statistics.mean(walls):.2f} | "
                         f"{min(walls):.2f} | {max(walls):.2f} | {statistics.mean(js):.5f} | "
                         f"{PAPER_MATLAB_S[name]} | {verdict} |")
            print(lines[-1], flush=True)
    lines += ["", f"Start-up: a tiny plan (scenario 1, 8 x 1) takes {cold:.2f} s with an empty numba cache (the very "
              f"first run compiles) and {warm:.2f} s with the cache warm.", ""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3, help="runs per scenario in part 3")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "speed.md"))
    ap.add_argument("--skip-cli", action="store_true", help="skip part 3 (the full runs)")
    args = ap.parse_args()
    lines = [
        "# Planner speed",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {cpu_model()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"numba {numba.__version__}. Reproduce: `make bench` (or `.venv/bin/python bench/speed.py`).",
        f"Load average when the run started: {' / '.join(f'{v:.2f}' for v in os.getloadavg())} (1 / 5 / 15 min).",
        "",
    ]
    evaluator_table(lines)
    scaling_table(lines)
    if not args.skip_cli:
        cli_table(lines, args.seeds)
    lines += [
        "## For comparison",
        "",
        "- The paper (MATLAB, Intel i7-8565U) reports 246 s (scenario 1) to 1668 s (scenario 6) for the same "
        "budget.",
        "- The authors' public MATLAB code takes 0.76 s per evaluation of a 30-look path under GNU Octave on "
        "this kind of machine (figure given in the issue, not re-measured here).",
        "",
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
