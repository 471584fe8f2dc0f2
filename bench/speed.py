"""Speed benchmark of the planner core; writes bench/results/speed.md.

Measures, in one run on this machine:
1. the evaluators per evaluation: J by the run sweep (what the optimisers call), the per-cell
   curve (once per plan) and the reference (the oracle), in ns per evaluation, per run and per
   cell-look, on scenarios 1 and 6 with random paths and with paths PDE has evolved;
2. scaling with the number of looks (30 to 2,000) on scenario 6's map, with the preset's
   5 m/s drift and with a static target;
3. scaling with the cell size (1, 0.5, 0.25 m) on scenario 6's map, 200 and 1,500 looks;
4. the sweep as the map side doubles (same looks, same paths);
5. the whole ``pde-search plan`` command at the paper's budget (Np 500, 100 iterations) on the
   six scenarios and on a 1,500-look sortie on scenario 6's map at 1 m and 0.25 m cells,
   start-up included, numba's cache warm, against the targets of issue 8;
6. start-up: ``--help``, ``scenarios`` and a tiny plan, with a warm and an empty numba cache;
7. memory: a plan on a 20 km x 20 km map at 1 m cells (peak RSS, no full-map array).

Single-thread figures use the thread's CPU time (``time.thread_time``), the minimum over
interleaved repeats: on a shared machine they are far less noisy than wall times, which
the CLI table (wall time, all threads) cannot avoid.

Usage: python bench/speed.py [--seeds 3] [--out bench/results/speed.md] [--skip-cli] [--quick]
"""
from __future__ import annotations

import argparse
import json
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

from pde_search.model.belief import Belief
from pde_search.model.fitness import FastEvaluator, runs_per_look
from pde_search.model.looks import path_looks
from pde_search.model.path import Path as FlightPath
from pde_search.model.path import uniform_genes
from pde_search.model.reference import looks_curve as reference_looks_curve
from pde_search.model.runs import look_runs
from pde_search.optimizers.pde import PolarDE
from pde_search.presets import get_preset

from machine import cpu_model  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
PAPER_MATLAB_S = {"1": 246, "2": 234, "3": 516, "4": 523, "5": 907, "6": 1668}
#: issue 8's targets: whole `pde-search plan` at the paper budget, warm cache, this 2-core machine (s)
TARGETS = {("1", None, 1.0): 1.0, ("6", None, 1.0): 3.0, ("6", 1500, 1.0): 5.0, ("6", 1500, 0.25): 10.0}
#: (scenario, looks or None, cell (m), coarse cell (m) or None: `--coarse-cell-m`, the first 90 iterations on it)
CLI_RUNS = [("1", None, 1.0, None), ("2", None, 1.0, None), ("3", None, 1.0, None), ("4", None, 1.0, None),
            ("5", None, 1.0, None), ("6", None, 1.0, None), ("6", 1500, 1.0, None), ("6", 1500, 0.25, None),
            ("6", 1500, 0.25, 1.0)]


def problem_of(scenario: str, looks: int | None = None, cell: float = 1.0, static: bool = False):
    p = get_preset(scenario).problem(cell_m=cell)
    if looks is not None:
        p = p.with_(looks=looks)
    if static:
        p = p.with_(target_velocity_xy_mps=(0.0, 0.0))
    return p


def evolved_genes(problem, n: int, seed: int = 1, iterations: int = 100) -> np.ndarray:
    """n individuals of the population of a paper-budget PDE run (Np 500) after ``iterations``:
    by the 100th the paths overlap far more than after 30 (on scenario 6's map at 0.25 m, 57,000
    runs per J against 31,000), so a whole run costs about what these cost, not less."""
    s = PolarDE(problem, population=max(n, 500), iterations=iterations, seed=seed)
    s.solve()
    return s.genes[:n].copy()


def work(problem, genes) -> tuple[float, float]:
    """Mean runs and covered cell-looks per evaluation of these genes."""
    b = Belief(problem)
    runs = cells = 0
    for g in genes:
        p = FlightPath.from_genes(problem, g)
        lk = path_looks(problem, p.xs, p.ys, p.psis)
        _, _, lo, hi, _ = look_runs(lk.x_m, lk.y_m, lk.psi_rad, lk.t_s, lk.geom, problem.cell_m, b.nx, b.ny,
                                    *b.velocity_xy)
        runs += len(lo)
        cells += int(np.sum(hi - lo + 1))
    return runs / len(genes), cells / len(genes)


def min_time(fns: dict, repeats: int) -> dict:
    """Thread CPU seconds per call of each zero-argument function, minimum over interleaved repeats."""
    best = {k: float("inf") for k in fns}
    for f in fns.values():
        f()
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.thread_time()
            f()
            best[k] = min(best[k], time.thread_time() - t0)
    return best


def single_thread(problem, genes, repeats: int, curve: bool = True) -> dict:
    """Seconds per evaluation on one thread: J by the sweep (decoding included) and the curve."""
    ev = FastEvaluator(problem)
    paths = [FlightPath.from_genes(problem, g) for g in genes]
    looks = [path_looks(problem, p.xs, p.ys, p.psis) for p in paths]
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        fns = {"sweep": lambda: ev.population_fitness(genes)}
        if curve:
            fns["curve"] = lambda: [ev.looks_curve(lk) for lk in looks]
        t = min_time(fns, repeats)
    finally:
        numba.set_num_threads(before)
    return {k: v / len(genes) for k, v in t.items()}


def all_threads(problem, genes, repeats: int = 3) -> float:
    """Wall seconds per evaluation when a population is evaluated on all threads."""
    ev = FastEvaluator(problem)
    ev.population_fitness(genes[:8])
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        ev.population_fitness(genes)
        best = min(best, time.perf_counter() - t0)
    return best / len(genes)


def evaluator_table(lines: list[str], quick: bool) -> None:
    lines += ["## 1. Evaluators per evaluation", "",
              "J by the run sweep (`population_fitness` on one thread, decoding included), the per-cell curve "
              "(`looks_curve`, one thread) and the reference (numpy over the whole grid). *Random*: uniform "
              "genes; *evolved*: the population of a paper-budget PDE run (Np 500) after its 100 iterations, "
              "the paths the optimiser evaluates late in a run (costlier than early ones: they overlap more, "
              "more runs per row). Runs and cell-looks are counted per "
              "evaluation. Old per-cell J evaluator (before issue 8), same machine, quiet: 2,733 evals/s on "
              "scenario 6 random paths, i.e. 366 us per evaluation, ~3.5 ns per cell-look.", "",
              "| scenario | paths | looks | runs / eval | cell-looks / eval | sweep J (us/eval) | sweep (ns/run) | "
              "curve (us/eval) | curve (ns/cell-look) | reference (ms/eval) | population, all threads (us/eval) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    rng = np.random.default_rng(0)
    n = 40 if quick else 100
    for name in ("1", "6"):
        prob = problem_of(name)
        for kind in ("random", "evolved"):
            population = uniform_genes(prob, rng, 500) if kind == "random" else evolved_genes(prob, 500)
            genes = population[:n]
            # the evaluators agree (the tests check this to 1e-9 on random problems)
            p0 = FlightPath.from_genes(prob, genes[0])
            lk0 = path_looks(prob, p0.xs, p0.ys, p0.psis)
            t0 = time.perf_counter()
            ref = reference_looks_curve(Belief(prob), lk0)
            t_ref = time.perf_counter() - t0
            fast = FastEvaluator(prob)
            assert abs(fast.looks_fitness(lk0) - ref[-1]) < 1e-9 and abs(fast.looks_curve(lk0)[-1] - ref[-1]) < 1e-9
            runs, cells = work(prob, genes[:20])
            t = single_thread(prob, genes, 3 if quick else 7)
            t_all = all_threads(prob, population)
            lines.append(f"| {name} | {kind} | {prob.looks} | {runs:,.0f} | {cells:,.0f} | {t['sweep'] * 1e6:.1f} | "
                         f"{t['sweep'] / runs * 1e9:.1f} | {t['curve'] * 1e6:.1f} | {t['curve'] / cells * 1e9:.2f} | "
                         f"{t_ref * 1e3:,.0f} | {t_all * 1e6:.1f} |")
            print(lines[-1], flush=True)
    lines.append("")


def looks_table(lines: list[str], quick: bool) -> None:
    lines += ["## 2. Scaling with the number of looks (scenario 6's map, 1 m cells, random paths)", "",
              "One thread. With the preset's drift (5 m/s) the belief leaves the map after a few hundred "
              "seconds, so later looks reach no cell: they cost only their setup (~50 ns with the trigonometry "
              "skipped). With a static target every look stays on the map.", "",
              "| looks | drift: runs / eval | drift: sweep (us/eval) | drift: ns/run | static: runs / eval | "
              "static: sweep (us/eval) | static: ns/run | static: curve (us/eval) |",
              "|---|---|---|---|---|---|---|---|"]
    rng = np.random.default_rng(2)
    for n_looks in (30, 100, 200, 500, 1000, 1500, 2000):
        row = [f"{n_looks}"]
        for static in (False, True):
            prob = problem_of("6", n_looks, static=static)
            genes = uniform_genes(prob, rng, 10 if quick else 24)
            runs, _ = work(prob, genes[:6])
            t = single_thread(prob, genes, 2 if quick else 4, curve=static)
            row += [f"{runs:,.0f}", f"{t['sweep'] * 1e6:,.1f}", f"{t['sweep'] / runs * 1e9:.1f}"]
            if static:
                row.append(f"{t['curve'] * 1e6:,.0f}")
        lines.append("| " + " | ".join(row) + " |")
        print(lines[-1], flush=True)
    lines.append("")


def cell_table(lines: list[str], quick: bool) -> None:
    lines += ["## 3. Scaling with the cell size (scenario 6's map, evolved paths)", "",
              "One thread. The sweep's work grows with runs (1 / cell), the curve's with cells (1 / cell^2).", "",
              "| looks | cell (m) | runs / eval | cell-looks / eval | sweep J (us/eval) | sweep (ns/run) | "
              "curve (us/eval) | curve (ns/cell-look) |", "|---|---|---|---|---|---|---|---|"]
    for n_looks in (200, 1500):
        genes = evolved_genes(problem_of("6", n_looks), 16 if quick else 40, iterations=10 if quick else 100)
        for cell in (1.0, 0.5, 0.25):
            prob = problem_of("6", n_looks, cell)
            runs, cells = work(prob, genes[:10])
            t = single_thread(prob, genes, 2 if quick else 4)
            lines.append(f"| {n_looks} | {cell:g} | {runs:,.0f} | {cells:,.0f} | {t['sweep'] * 1e6:,.1f} | "
                         f"{t['sweep'] / runs * 1e9:.1f} | {t['curve'] * 1e6:,.0f} | {t['curve'] / cells * 1e9:.2f} |")
            print(lines[-1], flush=True)
    lines.append("")


def map_table(lines: list[str], quick: bool) -> None:
    lines += ["## 4. The sweep as the map side doubles (same looks, same paths)", "",
              "Scenario 6's problem (200 looks, h = 15 m) with the map enlarged around the same start and "
              "last known position; the same random paths on each map, one thread.", "",
              "| map side (m) | cells | 1-D belief memory (kB) | sweep J (us/eval) | vs 2000 m |", "|---|---|---|---|---|"]
    base = get_preset("6").problem()
    genes = uniform_genes(base, np.random.default_rng(1), 20)
    sides = (2000, 4000, 8000, 16000)
    problems = {s: base.with_(width_m=float(s), height_m=float(s)) for s in sides}
    evs = {s: FastEvaluator(problems[s]) for s in sides}
    numba.set_num_threads(1)
    try:
        t = min_time({s: (lambda s=s: evs[s].population_fitness(genes)) for s in sides}, 3 if quick else 7)
    finally:
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for s in sides:
        nx, ny = problems[s].grid_shape
        lines.append(f"| {s} | {nx * ny:,} | {(nx + ny + nx + 1) * 8 / 1024:,.0f} | {t[s] / len(genes) * 1e6:.1f} | "
                     f"{(t[s] / t[sides[0]] - 1) * 100:+.1f}% |")
        print(lines[-1], flush=True)
    lines.append("")


def cli(args: list[str], env=None) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pde_search.cli", *args], check=True, capture_output=True, env=env)
    return time.perf_counter() - t0


def compile_bytecode() -> None:
    """Write the .pyc files of the planner's and the service's modules (``compileall``; an installed
    package has them), so that timed commands read bytecode instead of compiling the sources."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "pde_search"), str(ROOT / "app")],
                   check=True, capture_output=True)


def machine_speed_us() -> tuple[float, float]:
    """This machine's speed now, on the same work every run: us per J of 500 fixed random paths of
    scenario 6, on one thread (its CPU time, min of 5) and on all threads (wall, min of 3). A wall
    time measured beside it can be read against it: on this machine the one-thread figure has taken
    up to ~1.7x longer within an hour, and two threads have run from 1.93x down to ~1.4x of one
    (the second virtual core shared with other tenants)."""
    prob = problem_of("6")
    genes = uniform_genes(prob, np.random.default_rng(7), 500)
    one = single_thread(prob, genes[:100], 5, curve=False)["sweep"] * 1e6
    return one, all_threads(prob, genes) * 1e6


def cli_table(lines: list[str], seeds: int) -> None:
    speed0 = machine_speed_us()
    lines += ["## 5. Whole `pde-search plan` runs at the paper budget", "",
              "`pde-search plan --algorithm pde --scenario N [--looks L] [--cell-m C] --seed S --out plan.geojson "
              "--quiet`: the paper's PDE (issue 8's targets are the evaluator's; the default `flyable_pde` also flies "
              "every candidate through the flight model, bench/results/flyable.md), Np = 500, 100 iterations (50,500 evaluations), the whole command timed (wall) with start-up, "
              f"numba's on-disk cache warm, the modules' bytecode written (as installed). "
              f"{numba.config.NUMBA_NUM_THREADS} planner threads; the 1,500-look rows "
              "are a 25-minute sortie at 1 s per look on scenario 6's map (its 5 m/s drift included). "
              "CPU = user + system time of the command. *1 thread*: the same command with `--threads 1` (one "
              "seed), the CPU work, which a loaded machine disturbs much less than the wall time of two threads. "
              "The last row scores the first 90 iterations on 1 m cells (`--coarse-cell-m 1`, opt-in; its J on "
              "0.25 m against the plain run's: bench/results/coarse_to_fine.md).",
              "",
              "| scenario | looks | cell (m) | wall (s), mean | min | max | CPU (s), mean | 1 thread (s) | idealised J (mean) | "
              "paper, MATLAB (s) | target |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "plan.geojson")
        # untimed: a kernel whose module changed since the last run recompiles here, not in a timed row;
        # and the bytecode of our modules is written, as an installed package has it (a session that sets
        # PYTHONDONTWRITEBYTECODE would otherwise compile them from source in every timed command, ~0.08 s)
        compile_bytecode()
        subprocess.run([sys.executable, "-m", "pde_search.cli", "plan", "--quiet", "--algorithm", "pde", "--out", out,
                        "--scenario", "1", "--population", "4", "--iterations", "1", "--coarse-cell-m", "2",
                        "--seed", "0"], check=True, capture_output=True)
        for name, looks, cell, coarse in CLI_RUNS:
            extra = ([] if looks is None else ["--looks", str(looks)]) + ([] if cell == 1.0 else ["--cell-m", f"{cell:g}"])
            extra += [] if coarse is None else ["--coarse-cell-m", f"{coarse:g}"]
            cmd = [sys.executable, "-m", "pde_search.cli", "plan", "--quiet", "--algorithm", "pde", "--out", out,
                   "--scenario", name, *extra]
            walls, cpus, js = [], [], []
            for seed in range(seeds):
                r0 = os.times()
                t0 = time.perf_counter()
                subprocess.run([*cmd, "--seed", str(seed)], check=True, capture_output=True)
                walls.append(time.perf_counter() - t0)
                r1 = os.times()
                cpus.append((r1.children_user - r0.children_user) + (r1.children_system - r0.children_system))
                js.append(json.load(open(out))["plan"]["detection_probability_ideal"])
            t0 = time.perf_counter()
            subprocess.run([*cmd, "--seed", "0", "--threads", "1"], check=True, capture_output=True)
            one = time.perf_counter() - t0
            target = TARGETS.get((name, looks, cell))
            verdict = "" if target is None else (f"<= {target:g} s: " + ("met" if statistics.mean(walls) <= target
                                                                          else "MISSED"))
            n_looks = looks or get_preset(name).looks
            paper = PAPER_MATLAB_S[name] if looks is None and cell == 1.0 else ""
            cell_text = f"{cell:g}" if coarse is None else f"{cell:g}, `--coarse-cell-m {coarse:g}`"
            lines.append(f"| {name} | {n_looks} | {cell_text} | {statistics.mean(walls):.2f} | {min(walls):.2f} | "
                         f"{max(walls):.2f} | {statistics.mean(cpus):.2f} | {one:.2f} | {statistics.mean(js):.5f} | {paper} | "
                         f"{verdict} |")
            print(lines[-1], flush=True)
    speed1 = machine_speed_us()
    lines += ["", "Machine speed (`machine_speed_us`: us per J of fixed random scenario-6 paths, one thread / all "
              f"threads; lower is faster) before this table: {speed0[0]:.1f} / {speed0[1]:.1f}, after: "
              f"{speed1[0]:.1f} / {speed1[1]:.1f}. This machine's speed drifts: the one-thread figure has taken up "
              "to ~1.7x longer within an hour, and two threads have run from 1.93x down to ~1.4x of one. The "
              "verdicts are on the mean wall time of whatever spell the table ran in; bench/ab.py compares two "
              "versions within one spell.", ""]


def startup_table(lines: list[str]) -> None:
    lines += ["## 6. Start-up (the CLI's fixed cost)", "",
              "Wall time of the whole command, best of 5 (first: an untimed run). `plan` imports numpy, numba and "
              "pyproj and loads its kernels from numba's cache (the first kernel costs ~0.15 s of numba set-up "
              "whatever it is); `--help` and `scenarios` import none of them.", "",
              "| command | warm cache (s) |", "|---|---|"]
    compile_bytecode()
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "x.geojson")
        tiny = ["plan", "--scenario", "1", "--population", "4", "--iterations", "0", "--out", out, "--quiet"]
        for args in (["--help"], ["scenarios"], tiny):
            cli(args)
            best = min(cli(args) for _ in range(5))
            lines.append(f"| `pde-search {' '.join(a if a != out else 'x.geojson' for a in args)}` | {best:.2f} |")
            print(lines[-1], flush=True)
        cold = cli(tiny, env={**os.environ, "NUMBA_CACHE_DIR": os.path.join(tmp, "numba-cache")})
        imports = subprocess.run([sys.executable, "-X", "importtime", "-c", "import pde_search.planner, "
                                  "pde_search.geojson"], capture_output=True, text=True).stderr.splitlines()
        top = {}
        for line in imports:
            parts = line.split("|")
            if len(parts) == 3 and parts[2].strip() in ("numpy", "numba", "pyproj", "pde_search.planner"):
                top[parts[2].strip()] = int(parts[1]) / 1e6
    lines += ["", f"With an empty numba cache (the very first run compiles every kernel) the tiny plan takes "
              f"{cold:.1f} s. Imports (cumulative, s): " + ", ".join(f"{k} {v:.2f}" for k, v in top.items()) + ".",
              ""]


def memory_table(lines: list[str]) -> None:
    lines += ["## 7. Memory: a 20 km x 20 km map at 1 m cells", "",
              "A PDE plan (200 looks, population 64, 5 iterations) on a 4e8-cell map (3.2 GB as one float64 "
              "array) and on scenario 6's 2 km map; peak resident memory of the process (VmHWM).", "",
              "| map | cells | peak RSS (MB) | wall (s) |", "|---|---|---|---|"]
    code = r"""
import sys, time
from pde_search.model.problem import Problem
from pde_search.planner import make_plan
from pde_search.presets import get_preset
side = float(sys.argv[1])
p = Problem(width_m=side, height_m=side, start_xy=(side / 2, side / 2), mu0_xy=(side / 2 + 300, side / 2 - 200),
            sigma_m=side / 10, target_velocity_xy_mps=(1, 1), looks=200, altitude_m=15, rho_max_m=15)
t0 = time.perf_counter()
plan = make_plan(p, get_preset("6").frame, population=64, iterations=5, seed=0)
assert plan.result.fitness > 0
hwm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM:")][0]  # this process's peak
print(hwm, time.perf_counter() - t0)
"""
    for side in (2000, 20000):
        out = subprocess.run([sys.executable, "-c", code, str(side)], capture_output=True, text=True, check=True)
        rss_kb, wall = out.stdout.split()
        lines.append(f"| {side / 1000:g} km | {int(side) ** 2:,} | {int(rss_kb) / 1024:.0f} | {float(wall):.2f} |")
        print(lines[-1], flush=True)
    lines.append("")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3, help="runs per row in part 5")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "speed.md"))
    ap.add_argument("--skip-cli", action="store_true", help="skip part 5 (the full runs)")
    ap.add_argument("--quick", action="store_true", help="fewer paths and repeats (a smoke run, noisier figures)")
    args = ap.parse_args()
    load0 = os.getloadavg()
    lines = [
        "# Planner speed",
        "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {cpu_model()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"numba {numba.__version__}. Reproduce: `make bench` (or `.venv/bin/python bench/speed.py`).",
        "",
        "J is evaluated by the run sweep (`pde_search/model/sweep.py`): its work is proportional to *runs*, "
        "one look's covered cells on one grid row, about (footprint extent across rows) / cell per look, never "
        "to the cells; the curve P_1..P_N (once per plan) is per cell. The budget check estimates runs per "
        f"look as max(depth, far edge) / cell + 1: {runs_per_look(problem_of('6')):.1f} on scenario 6 at 1 m.",
        "",
    ]
    evaluator_table(lines, args.quick)
    looks_table(lines, args.quick)
    cell_table(lines, args.quick)
    map_table(lines, args.quick)
    if not args.skip_cli:
        cli_table(lines, 1 if args.quick else args.seeds)
    startup_table(lines)
    memory_table(lines)
    load1 = os.getloadavg()
    lines[3:3] = [f"Load average (1 / 5 / 15 min) at the start: {' / '.join(f'{v:.2f}' for v in load0)}; at the end: "
                  f"{' / '.join(f'{v:.2f}' for v in load1)}. Wall times are only as good as the machine was quiet; "
                  "single-thread figures are thread CPU time.", ""]
    lines += [
        "## For comparison",
        "",
        "- Before issue 8 (per-cell J, quiet machine): scenario 1 took 2.25 s and scenario 6 15.3 s for the whole "
        "command; the tiny plan 0.55 s warm.",
        "- The paper (MATLAB, Intel i7-8565U) reports 246 s (scenario 1) to 1668 s (scenario 6) for the same budget.",
        "",
    ]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
