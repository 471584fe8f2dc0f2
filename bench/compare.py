#!/usr/bin/env python
"""The paper's comparison (Tables 1, 3, 4 and figure 5), re-measured on our exact fitness.

Runs every method of ``pde_search.optimizers.ALGORITHMS`` on the six paper scenarios
(sigma0 = 50 % of the map side) for 10 seeds at the paper budget (population 500,
100 iterations), and PDE plus the two IAMSAR patterns at sigma0 = 10 % and 25 %.
Every finished run is appended at once to a CSV, so the benchmark is resumable: a
restarted run skips what the CSV already holds. Runs are ordered seed by seed (all
scenarios, all methods, both sigma levels for seed 0, then seed 1, ...), so complete
rows accumulate early. ``--report`` only regenerates the report and the figures.

    .venv/bin/python bench/compare.py                 # full run, bench/results/
    nohup nice -n 19 .venv/bin/python bench/compare.py > /tmp/compare.log 2>&1 &
    .venv/bin/python bench/compare.py --report        # compare.md + PNGs from the CSV
    .venv/bin/python bench/compare.py --quick         # smoke test, into a temp dir

Outputs (in --out-dir): compare_runs.csv, compare.md, convergence_s<k>.png (best J per
iteration, mean over seeds, every method) and best_path_s<k>.png (best PDE path over
the initial belief with its camera footprints). ``--quick`` uses a tiny budget, one
seed and scenarios 1-2, writes into a fresh temp dir unless --out-dir is given, and
always uses file names ending in ``_quick`` so it can never overwrite full results.
"""
from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from pde_search.optimizers import ALGORITHMS  # noqa: E402
from pde_search.presets import get_preset  # noqa: E402

METHODS = ["pde", "de", "pso", "ga", "gwo", "gsk", "parallel_track", "expanding_square", "pde_seeded"]
PATTERNS = ["parallel_track", "expanding_square"]
SIGMA_METHODS = ["pde", *PATTERNS, "pde_seeded"]
SCENARIOS = ["1", "2", "3", "4", "5", "6"]
MAIN_SIGMA = 0.5
SIGMA_LEVELS = (0.10, 0.25)
LABEL = {"pde": "PDE", "de": "DE", "pso": "PSO", "ga": "GA", "gwo": "GWO", "gsk": "GSK",
         "parallel_track": "Parallel track", "expanding_square": "Expanding square", "pde_seeded": "PDE seeded"}
FIELDS = ["table", "scenario", "sigma_fraction", "method", "seed", "population", "iterations",
          "J", "elapsed_s", "cpu_s", "evaluations", "threads", "finished_utc", "history", "genes"]


@dataclass(frozen=True)
class Job:
    table: str  # "main" (Tables 3/4) or "sigma" (Table 1)
    scenario: str
    sigma_fraction: float
    method: str
    seed: int
    population: int
    iterations: int

    @property
    def key(self) -> tuple:
        return (self.table, self.scenario, f"{self.sigma_fraction:.2f}", self.method, str(self.seed),
                str(self.population), str(self.iterations))


def plan_jobs(scenarios, methods, seeds, population, iterations, sigma_methods) -> list[Job]:
    """Seed-major order: everything for seed 0 first, so complete rows accumulate early."""
    jobs = []
    for seed in seeds:
        for sc in scenarios:
            for m in methods:
                jobs.append(Job("main", sc, MAIN_SIGMA, m, seed, population, iterations))
        for sc in scenarios:
            for sig in SIGMA_LEVELS:
                for m in sigma_methods:
                    jobs.append(Job("sigma", sc, sig, m, seed, population, iterations))
    return jobs


# ----------------------------------------------------------------------------- CSV
def load_runs(path: Path) -> list[dict]:
    """Rows of the CSV; a torn last line (killed mid-write) is ignored."""
    if not path.exists():
        return []
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            if None in row or any(row.get(k) in (None, "") for k in ("J", "genes", "history")):
                continue
            try:
                float(row["J"])
            except ValueError:
                continue
            rows.append(row)
    return rows


def row_key(row: dict) -> tuple:
    return (row["table"], row["scenario"], f"{float(row['sigma_fraction']):.2f}", row["method"], row["seed"],
            row["population"], row["iterations"])


def append_run(path: Path, row: dict) -> None:
    new = not path.exists() or path.stat().st_size == 0
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            w.writeheader()
        w.writerow(row)
        f.flush()
        os.fsync(f.fileno())


# ------------------------------------------------------------------------------ run
def run_job(job: Job, threads: int | None) -> dict:
    import numba

    if threads is not None:
        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    problem = get_preset(job.scenario).problem(sigma_fraction=job.sigma_fraction)
    cls = ALGORITHMS[job.method]
    wall0, cpu0 = time.perf_counter(), time.process_time()
    res = cls(problem, population=job.population, iterations=job.iterations, seed=job.seed).solve()
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    return {
        "table": job.table, "scenario": job.scenario, "sigma_fraction": f"{job.sigma_fraction:.2f}",
        "method": job.method, "seed": job.seed, "population": job.population, "iterations": job.iterations,
        "J": repr(float(res.fitness)), "elapsed_s": f"{wall:.4f}", "cpu_s": f"{cpu:.4f}",
        "evaluations": res.evaluations, "threads": numba.get_num_threads(),
        "finished_utc": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "history": " ".join(f"{v:.10g}" for v in res.history),
        "genes": " ".join(repr(float(v)) for v in res.genes),
    }


class Bar:
    """Progress on stderr: a bar with runs done / total and an ETA (one line per run when not a tty)."""

    def __init__(self, total: int, done: int, stream=sys.stderr, width: int = 30):
        self.total, self.done0, self.done = total, done, done
        self.stream, self.width, self.t0 = stream, width, time.perf_counter()
        self.tty = stream.isatty()

    def update(self, job: Job, row: dict) -> None:
        self.done += 1
        k = int(self.width * self.done / max(self.total, 1))
        rate = (time.perf_counter() - self.t0) / max(self.done - self.done0, 1)
        eta = rate * (self.total - self.done)
        line = (f"[{'#' * k}{'-' * (self.width - k)}] {self.done}/{self.total}  {job.table} s{job.scenario} "
                f"sigma={job.sigma_fraction:.2f} {job.method} seed={job.seed}: J={float(row['J']):.6f} "
                f"{float(row['elapsed_s']):.1f} s  ETA {eta / 60:.0f} min")
        self.stream.write(("\r" + line + "   ") if self.tty else line + "\n")
        if self.tty and self.done == self.total:
            self.stream.write("\n")
        self.stream.flush()


# --------------------------------------------------------------------------- report
def _stats(rows):
    j = np.array([float(r["J"]) for r in rows])
    t = np.array([float(r["elapsed_s"]) for r in rows])
    c = np.array([float(r["cpu_s"]) for r in rows])
    return j, t, c


def _fmt_pm(values: np.ndarray, digits: int, bold: bool = False, n_full: int | None = None) -> str:
    if values.size == 0:
        return "—"
    sd = values.std(ddof=1) if values.size > 1 else 0.0
    s = f"{values.mean():.{digits}f} ± {sd:.{digits}f}"
    if bold:
        s = f"**{s}**"
    if n_full is not None and values.size < n_full:
        s += f" (n={values.size})"
    return s


def _group(rows, table):
    g: dict[tuple, list] = {}
    for r in rows:
        if r["table"] == table:
            g.setdefault((r["scenario"], f"{float(r['sigma_fraction']):.2f}", r["method"]), []).append(r)
    return g


def write_report(rows: list[dict], out: Path, suffix: str, seeds_planned: int, budget: tuple[int, int],
                 scenarios: list[str], methods: list[str], plots: bool) -> Path:
    pop, iters = budget
    rows = [r for r in rows if int(r["population"]) == pop and int(r["iterations"]) == iters]
    main = _group(rows, "main")
    sig = _group(rows, "sigma")
    ms = f"{MAIN_SIGMA:.2f}"
    lines = []
    add = lines.append
    now = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    add("# Comparison of the optimisers and the IAMSAR patterns (paper Tables 1, 3, 4)")
    add("")
    add(f"Generated by `bench/compare.py` from `compare_runs{suffix}.csv` on {now}. Budget: population {pop}, "
        f"{iters} iterations for every iterative method (the patterns are a deterministic grid search; population "
        "and iterations do not apply to them). Fitness J = P_N, the true cumulative detection probability "
        "(SPEC section 4): absolute values are **not** comparable with the paper's tables, whose MATLAB fitness "
        "multiplies by the footprint area.")
    add("")
    # completeness
    counts = {m: [len(main.get((s, ms, m), [])) for s in scenarios] for m in methods}
    allc = [c for v in counts.values() for c in v]
    sig_methods0 = [m for m in SIGMA_METHODS if m in methods]
    sigc = [len(sig.get((s, f"{lv:.2f}", m), [])) for s in scenarios for lv in SIGMA_LEVELS for m in sig_methods0]
    complete = min(allc + sigc) if allc else 0
    if complete >= seeds_planned:
        add(f"**Status: complete** — {seeds_planned} seeds in every cell of Tables 1, 3 and 4.")
    else:
        add(f"**Status: partial** — planned {seeds_planned} seeds per cell; completed per cell: Tables 3/4 min "
            f"{min(allc)}, max {max(allc)}; Table 1 (sigma0 10 % / 25 %) min {min(sigc, default=0)}, max "
            f"{max(sigc, default=0)}. Cells with fewer than {seeds_planned} seeds show their n. The run is "
            "resumable (`bench/compare.py` skips runs already in the CSV) and fills the rest seed by seed.")
    add("")
    add("Seeds completed per cell (Tables 3/4, sigma0 = 50 %):")
    add("")
    add("| Scen. | " + " | ".join(LABEL[m] for m in methods) + " |")
    add("|---|" + "---|" * len(methods))
    for i, s in enumerate(scenarios):
        add(f"| {s} | " + " | ".join(str(counts[m][i]) for m in methods) + " |")
    add("")

    # Table 3: J
    add("## Table 3 shape: fitness J (mean ± std over seeds, sigma0 = 50 % of the map side; best mean in bold)")
    add("")
    add("| Scen. | " + " | ".join(LABEL[m] for m in methods) + " |")
    add("|---|" + "---|" * len(methods))
    best_method = {}
    means = {}
    for s in scenarios:
        cell = {m: _stats(main.get((s, ms, m), []))[0] for m in methods}
        avail = {m: v.mean() for m, v in cell.items() if v.size}
        means[s] = avail
        best = max(avail, key=avail.get) if avail else None
        best_method[s] = best
        add(f"| {s} | " + " | ".join(_fmt_pm(cell[m] * 1e3, 3, m == best, seeds_planned) for m in methods) + " |")
    add("")
    add("Values are J x 10^3 (i.e. per mille detection probability).")
    add("")

    # Table 4: time
    add("## Table 4 shape: wall time per run in seconds (mean ± std; fastest iterative method in bold)")
    add("")
    add("| Scen. | " + " | ".join(LABEL[m] for m in methods) + " |")
    add("|---|" + "---|" * len(methods))
    for s in scenarios:
        cell = {m: _stats(main.get((s, ms, m), []))[1] for m in methods}
        it = {m: v.mean() for m, v in cell.items() if v.size and m not in PATTERNS}
        fast = min(it, key=it.get) if it else None
        add(f"| {s} | " + " | ".join(_fmt_pm(cell[m], 2, m == fast, seeds_planned) for m in methods) + " |")
    add("")
    threads = sorted({r["threads"] for r in rows}) or ["?"]
    add(f"Measured on a shared 2-core machine with numba using {', '.join(threads)} thread(s), the benchmark "
        "running under `nice -n 19` beside other jobs: wall times are inflated and noisy; compare methods "
        "within a row. CPU seconds (all threads) per run are in the CSV (`cpu_s`). Every iterative method "
        f"spends exactly {pop} x ({iters} + 1) fitness evaluations; the patterns spend one per grid point.")
    add("")

    # Table 1: sigma
    add("## Table 1 shape: J under different initial uncertainty (mean over seeds, x 10^3)")
    add("")
    sig_methods = [m for m in SIGMA_METHODS if m in methods]
    add("| sigma0 | Method | " + " | ".join(f"Scen. {s}" for s in scenarios) + " |")
    add("|---|---|" + "---|" * len(scenarios))
    for level in (*SIGMA_LEVELS, MAIN_SIGMA):
        lv = f"{level:.2f}"
        src = main if level == MAIN_SIGMA else sig
        for m in sig_methods:
            cells = []
            for s in scenarios:
                j = _stats(src.get((s, lv, m), []))[0]
                colmax = [_stats(src.get((s, lv, mm), []))[0] for mm in sig_methods]
                cm = [v.mean() for v in colmax if v.size]
                bold = bool(j.size) and bool(cm) and j.mean() == max(cm)
                cells.append(_fmt_pm(j * 1e3, 2, bold, seeds_planned))
            add(f"| {int(round(level * 100))} % | {LABEL[m]} | " + " | ".join(cells) + " |")
    add("")

    # outcome
    add("## Outcome")
    add("")
    done_s = [s for s in scenarios if "pde" in means[s]]
    if not done_s:
        add("No PDE run finished yet.")
    else:
        pde_best = [s for s in done_s if best_method[s] == "pde"]
        add(f"- PDE has the best mean J on **{len(pde_best)} of {len(done_s)}** scenarios with data"
            + (f" (scenarios {', '.join(pde_best)})." if pde_best else "."))
        ranks = []
        for s in done_s:
            it = {m: v for m, v in means[s].items() if m not in PATTERNS and m != "pde_seeded"}
            order = sorted(it, key=it.get, reverse=True)
            ranks.append(f"s{s} {LABEL[order[0]]} (PDE rank {order.index('pde') + 1} of {len(order)})")
        add("- Best optimiser without the patterns (and without PDE seeded, which starts from them), by mean J: " + ", ".join(ranks) + ".")
        for s in done_s:
            if best_method[s] != "pde":
                b = best_method[s]
                gap = (means[s][b] / means[s]["pde"] - 1) * 100
                add(f"- Scenario {s}: PDE loses to {LABEL[b]} ({means[s][b] * 1e3:.3f} vs "
                    f"{means[s]['pde'] * 1e3:.3f} x 10^-3, {LABEL[b]} {gap:+.1f} %).")
        for m in methods:
            if m == "pde":
                continue
            rel = [(s, (means[s]["pde"] / means[s][m] - 1) * 100) for s in done_s if m in means[s]]
            if not rel:
                continue
            wins = sum(1 for _, r in rel if r > 0)
            txt = ", ".join(f"s{s} {r:+.1f} %" for s, r in rel)
            add(f"- PDE vs {LABEL[m]}: PDE higher on {wins} of {len(rel)} scenarios (PDE mean J relative to "
                f"{LABEL[m]}: {txt}).")
        # pde_seeded (PDE started from the best pattern paths) against the best pattern
        seeded = [s for s in done_s if "pde_seeded" in means[s]]
        if seeded:
            rel = []
            for s in seeded:
                best_pattern = max(means[s].get(m, 0.0) for m in PATTERNS)
                rel.append((s, (means[s]["pde_seeded"] / best_pattern - 1) * 100))
            add("- PDE seeded (`pde_seeded`, PDE whose initial population holds the best pattern paths) vs the "
                "better pattern of each scenario: " + ", ".join(f"s{s} {r:+.1f} %" for s, r in rel)
                + "; it is never below the patterns, by construction (greedy selection keeps the seeded best).")
        # sigma levels vs patterns
        for level in SIGMA_LEVELS:
            lv = f"{level:.2f}"
            for m in PATTERNS:
                rel = []
                for s in scenarios:
                    a, b = _stats(sig.get((s, lv, "pde"), []))[0], _stats(sig.get((s, lv, m), []))[0]
                    if a.size and b.size:
                        rel.append((s, (a.mean() / b.mean() - 1) * 100))
                if rel:
                    add(f"- sigma0 = {int(level * 100)} %: PDE vs {LABEL[m]}: "
                        + ", ".join(f"s{s} {r:+.1f} %" for s, r in rel) + ".")
        # two measured hints at why, from the stored histories and genes
        from pde_search.model.path import Path as GenePath

        gains, speeds = [], []
        for s in done_s:
            rs = main.get((s, ms, "pde"), [])
            problem = get_preset(s).problem(sigma_fraction=MAIN_SIGMA)
            g = [np.array(r["history"].split(), dtype=float) for r in rs]
            g = [h for h in g if h.size > 11]
            if g:
                gains.append(f"s{s} {np.mean([(h[-1] / h[-11] - 1) * 100 for h in g]):+.1f} %")
            steps = []
            for r in rs:
                p = GenePath.from_genes(problem, np.array(r["genes"].split(), dtype=float))
                steps.append(np.hypot(np.diff(p.xs), np.diff(p.ys)).mean())
            speeds.append(f"s{s} {np.mean(steps):.1f} m")
        if gains:
            add("- Gain of PDE's best J over the last 10 of its "
                f"{iters} iterations (mean over seeds; > 0 means still improving when the budget ends): "
                f"{', '.join(gains)}.")
        rho = get_preset(scenarios[0]).problem().rho_max_m
        add(f"- Mean step length of PDE's returned paths (the limit is {rho:g} m per look, which the patterns "
            f"fly at): {', '.join(speeds)}. Uniform initial genes give random walks of mean step "
            f"{rho / 2:g} m around the start; the patterns fly straight at full speed to the drifted datum.")
        add("- The paper reports PDE best on 5 of 6 scenarios (GSK best on scenario 4) with its own fitness; the "
            "lines above are the same comparison on the exact probability, with our implementations of the rivals "
            "(update rules and parameter interpretations documented in `pde_search/optimizers/*.py`).")
    add("")
    if plots:
        add("## Figures")
        add("")
        for s in scenarios:
            add(f"- Scenario {s}: [convergence](convergence_s{s}{suffix}.png), "
                f"[best PDE path](best_path_s{s}{suffix}.png)")
        add("")
    path = out / f"compare{suffix}.md"
    path.write_text("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------------- plots
def write_plots(rows: list[dict], out: Path, suffix: str, budget: tuple[int, int], scenarios, methods) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from pde_search.model.belief import Belief
    from pde_search.model.camera import footprint_polygon
    from pde_search.model.path import Path as GenePath

    pop, iters = budget
    main = _group([r for r in rows if int(r["population"]) == pop and int(r["iterations"]) == iters], "main")
    ms = f"{MAIN_SIGMA:.2f}"
    written = []
    for s in scenarios:
        have = {m: main.get((s, ms, m), []) for m in methods}
        if not any(have.values()):
            continue
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for m in methods:
            if not have[m]:
                continue
            hist = [np.array(r["history"].split(), dtype=float) for r in have[m]]
            if m in PATTERNS:
                ax.axhline(np.mean([h[-1] for h in hist]) * 1e3, ls="--", lw=1.2,
                           label=f"{LABEL[m]} (n={len(hist)})", color="grey" if m == "parallel_track" else "k")
                continue
            n = min(len(h) for h in hist)
            curve = np.mean([h[:n] for h in hist], axis=0) * 1e3
            ax.plot(np.arange(n), curve, lw=1.5, label=f"{LABEL[m]} (n={len(hist)})")
        ax.set_xlabel("iteration")
        ax.set_ylabel("best J (x 10^-3), mean over seeds")
        ax.set_title(f"Scenario {s}: convergence (population {pop})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        p = out / f"convergence_s{s}{suffix}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

        # best PDE path over the belief (paper figure 5)
        if not have.get("pde"):
            continue
        best = max(have["pde"], key=lambda r: float(r["J"]))
        preset = get_preset(s)
        problem = preset.problem(sigma_fraction=MAIN_SIGMA)
        genes = np.array(best["genes"].split(), dtype=float)
        path = GenePath.from_genes(problem, genes)
        disp = problem.with_(cell_m=max(problem.width_m / 300.0, problem.cell_m))
        b = Belief(disp)
        fig, ax = plt.subplots(figsize=(6.4, 6))
        im = ax.imshow(b.grid() / disp.cell_m**2, origin="lower", extent=(0, problem.width_m, 0, problem.height_m),
                       cmap="viridis")
        fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04, label="initial belief density (1/m^2)")
        shape = problem.footprint
        polys = [footprint_polygon(shape, x, y, psi) for x, y, psi in zip(path.xs[1:], path.ys[1:], path.psis[1:])]
        ax.add_collection(PolyCollection(polys, facecolors="none", edgecolors="yellow", linewidths=0.6))
        ax.plot(path.xs, path.ys, "-", color="white", lw=1.2, label="best PDE path")
        pats = [r for m in PATTERNS for r in have.get(m, [])]
        if pats:  # the best field pattern, for comparison
            bp = max(pats, key=lambda r: float(r["J"]))
            pp = GenePath.from_genes(problem, np.array(bp["genes"].split(), dtype=float))
            ax.plot(pp.xs, pp.ys, "--", color="orange", lw=1.0,
                    label=f"best pattern: {LABEL[bp['method']]}, J = {float(bp['J']):.5f}")
        ax.plot(path.xs[0], path.ys[0], "s", color="lime", ms=8, label="UAV start")
        mu0 = np.array(problem.mu0_xy)
        drift = np.array(problem.target_velocity_xy_mps) * problem.dt_s * problem.looks
        ax.plot(*mu0, "o", color="red", ms=7, label="last known position")
        ax.annotate("", xy=mu0 + drift, xytext=mu0, arrowprops=dict(arrowstyle="->", color="white", lw=1.5))
        ax.set_xlim(0, problem.width_m)
        ax.set_ylim(0, problem.height_m)
        ax.set_xlabel("x east (m)")
        ax.set_ylabel("y north (m)")
        ax.set_title(f"Scenario {s}: best PDE path, J = {float(best['J']):.5f} (seed {best['seed']})")
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        p = out / f"best_path_s{s}{suffix}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)
    return written


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="smoke test: tiny budget, 1 seed, scenarios 1-2, temp dir")
    ap.add_argument("--out-dir", type=Path, default=None, help="results directory (default bench/results)")
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds 0..n-1 (default 10; quick 1)")
    ap.add_argument("--scenarios", nargs="+", default=None, choices=SCENARIOS)
    ap.add_argument("--methods", nargs="+", default=None, choices=METHODS)
    ap.add_argument("--population", type=int, default=None, help="default 500 (quick 12)")
    ap.add_argument("--iterations", type=int, default=None, help="default 100 (quick 3)")
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all cores)")
    ap.add_argument("--report", action="store_true", help="only regenerate the report and figures from the CSV")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--max-runs", type=int, default=None, help="stop after this many new runs")
    args = ap.parse_args(argv)

    quick = args.quick
    suffix = "_quick" if quick else ""
    out = args.out_dir or (Path(tempfile.mkdtemp(prefix="compare_quick_")) if quick else ROOT / "results")
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.seeds if args.seeds is not None else (1 if quick else 10)))
    scenarios = args.scenarios or (["1", "2"] if quick else SCENARIOS)
    methods = args.methods or METHODS
    pop = args.population or (12 if quick else 500)
    iters = args.iterations if args.iterations is not None else (3 if quick else 100)
    csv_path = out / f"compare_runs{suffix}.csv"

    if not args.report:
        done = {row_key(r) for r in load_runs(csv_path)}
        jobs = plan_jobs(scenarios, methods, seeds, pop, iters, [m for m in SIGMA_METHODS if m in methods])
        todo = [j for j in jobs if j.key not in done]
        print(f"compare: {len(jobs)} runs planned, {len(jobs) - len(todo)} already in {csv_path}, "
              f"{len(todo)} to go (population {pop}, {iters} iterations, seeds {seeds[0]}..{seeds[-1]})",
              file=sys.stderr, flush=True)
        bar = Bar(len(jobs), len(jobs) - len(todo))
        for n, job in enumerate(todo):
            if args.max_runs is not None and n >= args.max_runs:
                break
            row = run_job(job, args.threads)
            append_run(csv_path, row)
            bar.update(job, row)

    rows = load_runs(csv_path)
    plots = not args.no_plots
    if plots:
        write_plots(rows, out, suffix, (pop, iters), scenarios, methods)
    report = write_report(rows, out, suffix, len(seeds), (pop, iters), scenarios, methods, plots)
    print(f"compare: {len(rows)} runs in {csv_path}; report {report}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
