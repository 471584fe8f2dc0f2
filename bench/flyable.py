#!/usr/bin/env python
"""The flyable planner against the paper's, scored on what the drone really flies (issue 9).

On scenarios 1-6 and the field experiment, at sigma0 = 10 %, 25 % and 50 % of the map side,
every method plans on 1 m cells and every plan is scored on the looks the flight model
predicts (ArduCopter, the logs' parameters): the *flown J*. The paper's idealised J is given
beside it for the methods that optimise it. Every plan's looks (flown and idealised) are
re-scored on 0.5 m cells, so that a gain that is a lattice artefact shows.

Methods: ``flyable_pde`` (the default), ``pde``, ``pde_seeded`` (seeds 1..S;
the paper's budget per run by default, 3 seeds), the patterns ``parallel_track`` and
``expanding_square`` (deterministic: the paper's pattern path flown through its turning
points) and ``pattern_legs``: the best candidate of both pattern grids laid out for the
speed the vehicle flies, flown as legs within the time budget (the candidates
``flyable_pde`` starts from). "Best pattern flown" is the best of the three.

Every finished run is appended to a CSV at once (resumable: a restart skips what it holds);
``--report`` only rewrites the markdown and the plots.

    nohup nice -n 19 .venv/bin/python bench/flyable.py > /tmp/flyable.log 2>&1 &   # ~14 min on 2 shared cores
    .venv/bin/python bench/flyable.py --report
    .venv/bin/python bench/flyable.py --out-dir bench/results/flyable_small --population 150 --iterations 50
    .venv/bin/python bench/flyable.py --cli-times    # whole `pde-search plan`, paper budget, scenarios 1 and 6

Outputs (in --out-dir, default bench/results): flyable_runs.csv, flyable.md,
flyable_s<name>.png (the default's flown trajectory and look footprints over the belief).
"""
from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from pde_search.model.fitness import FastEvaluator  # noqa: E402
from pde_search.optimizers.flyable import FlyablePDE  # noqa: E402
from pde_search.planner import make_plan  # noqa: E402
from pde_search.presets import get_preset  # noqa: E402

SCENARIOS = ["1", "2", "3", "4", "5", "6", "experiment"]
SIGMAS = (0.10, 0.25, 0.50)
RANDOM_METHODS = ["flyable_pde", "pde", "pde_seeded"]
PATTERNS = ["parallel_track", "expanding_square", "pattern_legs"]
FIELDS = ["scenario", "sigma_fraction", "method", "seed", "population", "iterations", "ideal_J", "flown_J",
          "ideal_J_05", "flown_J_05", "mission_s", "looks_flown", "planned_s", "elapsed_s", "evaluations",
          "finished_utc"]
CELL_FINE_M = 0.5


def run_one(scenario: str, sigma: float, method: str, seed: int, population: int, iterations: int) -> dict:
    """One plan on 1 m cells; its flown (and idealised) looks scored on 1 m and 0.5 m cells."""
    preset = get_preset(scenario)
    problem = preset.problem(sigma, cell_m=1.0)
    fine = FastEvaluator(preset.problem(sigma, cell_m=CELL_FINE_M))
    t0 = time.perf_counter()
    if method == "pattern_legs":
        solver = FlyablePDE(problem, population=population, iterations=0, seed=seed)
        genes = solver.seed_genes()
        fit = solver.encoding.population_fitness(genes)
        best = genes[int(np.argmax(fit))]
        decoded = solver.encoding.decode(best)
        elapsed = time.perf_counter() - t0
        flown_looks = decoded.looks
        flown_j = float(decoded.curve[-1]) if len(decoded.curve) else 0.0
        from pde_search.flight.flown import predict_flight

        flight = predict_flight(problem, decoded.flight_plan)
        ideal_j = ideal_j05 = float("nan")
        evaluations = len(genes)
    else:
        plan = make_plan(problem, preset.frame, algorithm=method, population=population, iterations=iterations,
                         seed=seed)
        elapsed = time.perf_counter() - t0
        flight = plan.flight
        flown_looks = flight.looks
        flown_j = plan.detection_probability
        evaluations = plan.result.evaluations
        if plan.idealised:
            ideal_j = float(plan.result.fitness)
            ideal_j05 = fine.looks_fitness(plan.result.looks)
        else:
            ideal_j = ideal_j05 = float("nan")
    return dict(scenario=scenario, sigma_fraction=sigma, method=method, seed=seed, population=population,
                iterations=iterations, ideal_J=ideal_j, flown_J=flown_j, ideal_J_05=ideal_j05,
                flown_J_05=fine.looks_fitness(flown_looks), mission_s=float(flight.duration_s),
                looks_flown=len(flown_looks), planned_s=problem.looks * problem.dt_s, elapsed_s=elapsed,
                evaluations=evaluations, finished_utc=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"))


def load(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path) as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("sigma_fraction", "ideal_J", "flown_J", "ideal_J_05", "flown_J_05", "mission_s", "planned_s",
                  "elapsed_s"):
            r[k] = float(r[k])
        for k in ("seed", "population", "iterations", "looks_flown", "evaluations"):
            r[k] = int(r[k])
    return rows


def key(r) -> tuple:
    return (str(r["scenario"]), round(float(r["sigma_fraction"]), 4), r["method"], int(r["seed"]))


def jobs(scenarios, seeds):
    """Seed by seed (cheap patterns first), so that whole rows accumulate early."""
    out = []
    for sc in scenarios:
        for sg in SIGMAS:
            for m in PATTERNS:
                out.append((sc, sg, m, 0))
    for seed in seeds:
        for sc in scenarios:
            for sg in SIGMAS:
                for m in RANDOM_METHODS:
                    out.append((sc, sg, m, seed))
    return out


# ----------------------------------------------------------------------- report
def _mean(rows, field):
    v = np.array([r[field] for r in rows], float)
    return float(np.mean(v)) if v.size else float("nan")


def _pm(rows, field, digits=4):
    v = np.array([r[field] for r in rows], float)
    if not v.size:
        return "—"
    if v.size == 1 or np.all(np.isnan(v)):
        return "—" if np.isnan(v[0]) else f"{v[0]:.{digits}f}"
    return f"{v.mean():.{digits}f} ± {v.std(ddof=1):.{digits}f}"


def _ratio(r: float) -> str:
    return "> 100x" if r > 100 else f"{r:.2f}x"


def write_report(rows, out: Path, args, cli_times: str | None) -> None:
    by = {}
    for r in rows:
        by.setdefault((r["scenario"], round(r["sigma_fraction"], 4), r["method"]), []).append(r)
    lines = ["# Flyable planner vs the paper's, scored in flight (bench/flyable.py)", ""]
    lines += [
        f"Generated {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC on a 2-core machine shared with other "
        "sessions (wall times are noisy).", "",
        ("**Budget**: the paper's per run (population 500, 100 iterations), but " if (args.population, args.iterations)
         == (500, 100) else f"**Reduced budget**: population {args.population}, {args.iterations} iterations, ")
        + f"seeds {args.seeds_list} (the issue asks for 10; 3 fit this shared 2-core machine) for `flyable_pde`, "
        "`pde` and `pde_seeded`; the patterns are deterministic (one run). Vehicle: ArduCopter with the logs' "
        "parameters (`pde_search.flight.vehicle.ArduCopter()`). Plans are optimised on 1 m cells; their looks "
        "are re-scored on 0.5 m cells (columns *@0.5 m*).", "",
        f"Sum of the plans' wall times: {sum(r['elapsed_s'] for r in rows) / 60:.1f} min ({len(rows)} plans; the "
        "whole command adds the 0.5 m re-scoring and the plots).", "",
        "Command:", "", "```sh", f"nice -n 19 .venv/bin/python bench/flyable.py --population {args.population} "
        f"--iterations {args.iterations} --seeds {len(args.seeds_list)}", "```", "",
        "- *flown J*: J of the looks the flight model predicts the camera takes (one every dt from the first "
        "leg, at most N) — what the drone delivers. *ideal J*: the paper's idealised J, which `pde`, "
        "`pde_seeded` and the patterns optimise (the vehicle at waypoint k facing psi_k at k dt); `flyable_pde` "
        "optimises the flown J directly and has none.",
        "- *best pattern flown*: the best of `parallel_track`, `expanding_square` (the paper's pattern paths, "
        "flown through their turning points, the mission as long as it takes) and `pattern_legs` (both "
        "pattern grids laid out for the speed really flown, flown as legs within the time budget).",
        "- mean ± sd over seeds. *gain* = flown J of the default / best pattern flown - 1.", "",
    ]
    if cli_times:
        lines += [cli_times, ""]
    # targets
    lines += ["## Flown J per scenario and sigma0 (1 m cells; 0.5 m re-scored beside)", "",
              "| scenario | sigma0 | flyable_pde | pde | pde_seeded | best pattern flown (which) | gain @1 m | "
              "gain @0.5 m | default / pde | >= best pattern @1 m | @0.5 m |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    met = {"pattern": [], "pattern05": [], "exp": [], "s1": []}
    for sc in SCENARIOS:
        for sg in SIGMAS:
            k = lambda m: by.get((sc, round(sg, 4), m), [])  # noqa: E731
            fly, pde, ps = k("flyable_pde"), k("pde"), k("pde_seeded")
            pats = [(m, k(m)[0]) for m in PATTERNS if k(m)]
            if not fly or not pats:
                continue
            bm, bp = max(pats, key=lambda t: t[1]["flown_J"])
            bp05 = max(r["flown_J_05"] for _, r in pats)
            f1, f05 = _mean(fly, "flown_J"), _mean(fly, "flown_J_05")
            g1, g05 = f1 / bp["flown_J"] - 1, f05 / bp05 - 1
            ratio = f1 / _mean(pde, "flown_J") if pde else float("nan")
            ok1 = min(r["flown_J"] for r in fly) >= bp["flown_J"] - 1e-12
            ok05 = min(r["flown_J_05"] for r in fly) >= bp05 - 1e-12
            met["pattern"].append(ok1)
            met["pattern05"].append(ok05)
            if sc == "experiment":
                met["exp"].append((sg, f1))
            if sc == "1":
                met["s1"].append((sg, ratio))
            lines.append(
                f"| {sc} | {sg:.2f} | {_pm(fly, 'flown_J')} | {_pm(pde, 'flown_J')} | {_pm(ps, 'flown_J')} | "
                f"{bp['flown_J']:.4f} ({bm}) | {100 * g1:+.1f} % | {100 * g05:+.1f} % | {_ratio(ratio)} | "
                f"{'met' if ok1 else '**missed**'} | {'met' if ok05 else '**missed**'} |")
    lines += ["", "(*>= best pattern*: every seed's flown J against the best pattern's, on 1 m cells and, re-scored, "
              "on 0.5 m cells, where the best pattern may be another one. *default / pde*: mean flown J over "
              "mean flown J.)", ""]
    lines += ["## Targets of issue 9", ""]
    for name, cell in (("pattern", "1 m"), ("pattern05", "0.5 m")):
        n_ok = sum(met[name])
        lines.append(f"- Flown J of the default >= the best flown pattern on every preset and sigma, {cell} cells: "
                     f"{'**met**' if met[name] and all(met[name]) else '**missed**'} "
                     f"({n_ok} of {len(met[name])} cells, every seed).")
    for sg, f1 in met["exp"]:
        lines.append(f"- Field experiment, sigma0 {sg:.2f}: flown J {f1:.3f} (target >= 0.42): "
                     f"{'**met**' if f1 >= 0.42 else '**missed**'}.")
    for sg, ratio in met["s1"]:
        lines.append(f"- Scenario 1, sigma0 {sg:.2f}: default / pde flown J = {_ratio(ratio)} (target >= 1.5x): "
                     f"{'**met**' if ratio >= 1.5 else '**missed**'}.")
    lines.append("")
    lines += ["## Idealised J beside flown J, mission duration, wall time (1 m cells)", "",
              "| scenario | sigma0 | method | ideal J | flown J | ideal J @0.5 m | flown J @0.5 m | mission (s) / "
              "planned N dt | wall (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for sc in SCENARIOS:
        for sg in SIGMAS:
            for m in RANDOM_METHODS + PATTERNS:
                rs = by.get((sc, round(sg, 4), m), [])
                if not rs:
                    continue
                lines.append(f"| {sc} | {sg:.2f} | {m} | {_pm(rs, 'ideal_J')} | {_pm(rs, 'flown_J')} | "
                             f"{_pm(rs, 'ideal_J_05')} | {_pm(rs, 'flown_J_05')} | {_mean(rs, 'mission_s'):.1f} / "
                             f"{rs[0]['planned_s']:.0f} | {_mean(rs, 'elapsed_s'):.2f} |")
    lines += ["", "Plots (seed 1, the preset's default sigma0): the default's flown trajectory and the footprints of "
              "its looks over the belief: " + ", ".join(f"[{sc}](flyable_s{sc}.png)" for sc in SCENARIOS), ""]
    (out / "flyable.md").write_text("\n".join(lines))


def write_plots(out: Path, population: int, iterations: int, scenarios) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    from pde_search.model.belief import Belief

    for sc in scenarios:
        preset = get_preset(sc)
        problem = preset.problem(None, cell_m=1.0)
        plan = make_plan(problem, preset.frame, population=population, iterations=iterations, seed=1)
        looks = plan.flight.looks
        belief = Belief(problem)
        vx, vy = belief.velocity_xy
        fig, axes = plt.subplots(1, 2, figsize=(12.5, 5.6), layout="constrained")
        t_mid = float(np.median(looks.t_s)) if len(looks) else problem.t_start_s
        for ax, frame in zip(axes, ("world", "drift")):
            grid = belief.grid()
            ext = [0, problem.width_m, 0, problem.height_m]
            if frame == "world":  # the belief at mid-mission, moved by the drift
                ext = [ext[0] + vx * t_mid, ext[1] + vx * t_mid, ext[2] + vy * t_mid, ext[3] + vy * t_mid]
            ax.imshow(grid, origin="lower", extent=ext, cmap="Greys", interpolation="nearest")
            polys = []
            for i in range(len(looks)):
                pg = looks.polygon(i)
                if frame == "drift":  # where the covered targets were at last seen
                    pg = pg - np.array([vx, vy]) * looks.t_s[i]
                polys.append(pg)
            pc = PolyCollection(polys, array=np.asarray(looks.t_s), cmap="viridis", alpha=0.45, edgecolors="k",
                                linewidths=0.3, clim=(problem.t_start_s, problem.t_start_s + problem.looks * problem.dt_s))
            ax.add_collection(pc)
            if frame == "world":
                tr = plan.flight.trajectory.track(10.0)
                ax.plot(tr.x_m, tr.y_m, "r-", lw=1.2, label="predicted flight")
                wp = plan.flight.plan.waypoints_xy
                ax.plot(wp[:, 0], wp[:, 1], "ro", ms=3, label="waypoints")
                ax.plot(looks.x_m, looks.y_m, "b.", ms=3, label="photos")
                ax.legend(loc="upper right", fontsize=7)
                ax.set_title(f"predicted flight and footprints (belief at t = {t_mid:.0f} s)", fontsize=9)
            else:
                ax.set_title("footprints moved back by the drift (belief at last seen)", fontsize=9)
            ax.set_xlim(min(0, ext[0]), max(problem.width_m, ext[1]))
            ax.set_ylim(min(0, ext[2]), max(problem.height_m, ext[3]))
            ax.set_aspect("equal")
            ax.set_xlabel("x east (m)")
            ax.set_ylabel("y north (m)")
        fig.colorbar(pc, ax=axes, label="look time after last seen (s)", shrink=0.8)
        fig.suptitle(f"scenario {sc}, sigma0 {problem.sigma_m / problem.width_m:.2f}: flyable_pde flown J "
                     f"{plan.detection_probability:.4f}, {len(plan.flight.plan.legs)} legs, mission "
                     f"{plan.flight.duration_s:.0f} s ({len(looks)} photos)")
        fig.savefig(out / f"flyable_s{sc}.png", dpi=90)
        plt.close(fig)


def cli_times() -> str:
    """Whole `pde-search plan` at the paper budget (Np 500, 100 iterations), scenarios 1 and 6, once each."""
    lines = ["## Whole CLI command at the paper budget (Np 500, 100 iterations, default algorithm)", "",
             "| command | wall time | target |", "|---|---|---|"]
    # `python -m pde_search.cli` from the checkout is `pde-search` of this checkout (the console script of
    # an installed environment may import another one); a small warm-up run fills numba's cache first
    base = [sys.executable, "-m", "pde_search.cli", "plan", "--seed", "1"]
    for sc in ("1", "6"):
        subprocess.run(base + ["--scenario", sc, "--population", "8", "--iterations", "1", "--out",
                               f"/tmp/flyable_cli_warm_s{sc}.geojson"], check=True, capture_output=True, cwd=ROOT.parent)
    for sc, target in (("1", 3.0), ("6", 60.0)):
        cmd = base + ["--scenario", sc, "--population", "500", "--iterations", "100", "--out",
                      f"/tmp/flyable_cli_s{sc}.geojson"]
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        done = subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT.parent, text=True)
        el = time.perf_counter() - t0
        summary = next((ln for ln in (done.stdout + "\n" + done.stderr).splitlines()[::-1] if "in flight" in ln), "")
        lines.append(f"| `pde-search plan --scenario {sc} --seed 1 --population 500 --iterations 100` | {el:.2f} s "
                     f"(load {load:.1f} before) | < {target:g} s: {'met' if el < target else '**missed**'} |")
        lines.append(f"| its summary: `{summary.split('s]')[-1].strip()}` | | |")
    lines += ["", "Warm numba cache (a small run first); one run each, on the shared 2-core machine."]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out-dir", type=Path, default=ROOT / "results")
    ap.add_argument("--population", type=int, default=500, help="default 500 (the paper's)")
    ap.add_argument("--iterations", type=int, default=100, help="default 100 (the paper's)")
    ap.add_argument("--seeds", type=int, default=3, help="seeds 1..n")
    ap.add_argument("--scenarios", nargs="+", default=SCENARIOS, choices=SCENARIOS)
    ap.add_argument("--report", action="store_true", help="only rewrite the markdown and the plots")
    ap.add_argument("--cli-times", action="store_true", help="time the CLI at the paper budget into the report")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    args.seeds_list = list(range(1, args.seeds + 1))
    out = args.out_dir
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "flyable_runs.csv"
    cli_path = out / "flyable_cli.md"
    if args.cli_times:
        cli_path.write_text(cli_times())
    if not args.report and not args.cli_times:
        rows = load(csv_path)
        done = {key(r) for r in rows}
        todo = [j for j in jobs(args.scenarios, args.seeds_list) if (j[0], round(j[1], 4), j[2], j[3]) not in done]
        t_start = time.perf_counter()
        for i, (sc, sg, m, seed) in enumerate(todo):
            row = run_one(sc, sg, m, seed, args.population, args.iterations)
            new = not csv_path.exists()
            with open(csv_path, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=FIELDS)
                if new:
                    w.writeheader()
                w.writerow(row)
            print(f"[{i + 1}/{len(todo)} {time.perf_counter() - t_start:.0f} s] {sc} {sg} {m} {seed}: flown "
                  f"{row['flown_J']:.4f} ideal {row['ideal_J']:.4f} ({row['elapsed_s']:.1f} s)", flush=True)
    rows = load(csv_path)
    write_report(rows, out, args, cli_path.read_text() if cli_path.exists() else None)
    if not args.no_plots and not args.cli_times:
        write_plots(out, args.population, args.iterations, args.scenarios)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
