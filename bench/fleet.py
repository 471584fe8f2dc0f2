#!/usr/bin/env python
"""Several drones in one search (issue 12): the fleet planner against the field teams'
sector baseline, K = 1, 2, 3, 4 on the paper's scenarios 3, 5, 6 and its field experiment.

For every scenario and K the vehicles take off from the preset's start and points beside
it (``SPACING_M`` apart along x, alternately east and west, inside the area), all with the
preset's camera, altitude, speed and the default ArduCopter, under horizontal separation
(``SEPARATION_M``). Two plans are made:

- the fleet planner (:func:`pde_search.fleet.plan_fleet`: greedy, then ``ROUNDS`` round of
  coordinate ascent, every candidate under the separation constraint), for each seed;
- the sector baseline (:func:`pde_search.fleet.sectors.sector_baseline`: the area split into
  K strips, the best parallel track or expanding square per sector, flown by the flight
  model; deterministic; its separation is reported, not enforced).

Both are scored the same way: J in flight, of the union of every vehicle's predicted looks.
Reported: fleet J, J(K) / J(1) (each method against its own K = 1), the planner's gain over
the baseline, the smallest separation, wall time.

    nice -n 10 .venv/bin/python bench/fleet.py            # bench/results/fleet.md (+ fleet_runs.csv)
    .venv/bin/python bench/fleet.py --quick               # smoke test into a temp dir
    nice -n 10 .venv/bin/python bench/fleet.py --bands    # altitude bands vs one altitude: fleet_bands.md
"""
from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from pde_search.fleet import Deconfliction, FleetSpec, FleetVehicle, plan_fleet, vehicle_problem  # noqa: E402
from pde_search.fleet.sectors import sector_baseline  # noqa: E402
from pde_search.presets import get_preset  # noqa: E402

SCENARIOS = ["3", "5", "6", "experiment"]
KS = (1, 2, 3, 4)
SPACING_M = {"experiment": 12.0}
DEFAULT_SPACING_M = 30.0
SEPARATION_M = {"experiment": 6.0}
DEFAULT_SEPARATION_M = 20.0
ROUNDS = 1
JOINT = True


def starts(problem, name: str, k: int) -> list[tuple[float, float]]:
    """The preset's start and k - 1 points beside it: offsets 0, +d, -d, +2d, ... (m, along x), those inside
    the area."""
    d = SPACING_M.get(name, DEFAULT_SPACING_M)
    x0, y0 = problem.start_xy
    out = []
    for j in (0, 1, -1, 2, -2, 3, -3, 4):
        x = x0 + j * d
        if 0 <= x <= problem.width_m and len(out) < k:
            out.append((float(x), float(y0)))
    return out


def fleet_spec(problem, name: str, k: int) -> FleetSpec:
    return FleetSpec(tuple(FleetVehicle(s, name=f"uav{i + 1}") for i, s in enumerate(starts(problem, name, k))),
                     Deconfliction(min_separation_m=SEPARATION_M.get(name, DEFAULT_SEPARATION_M)))


FIELDS = ["scenario", "K", "method", "seed", "J", "min_separation_m", "elapsed_s", "history", "detail"]


def run(out_dir: Path, population: int, iterations: int, seeds: list[int], scenarios: list[str], quick: bool):
    suffix = "_quick" if quick else ""
    csv_path = out_dir / f"fleet_runs{suffix}.csv"
    rows = []
    t_all = time.perf_counter()
    with open(csv_path, "w", newline="") as fh:
        w = csv.DictWriter(fh, FIELDS)
        w.writeheader()
        for name in scenarios:
            preset = get_preset(name)
            problem = preset.problem()
            for k in KS:
                spec = fleet_spec(problem, name, k)
                t = time.perf_counter()
                base = sector_baseline(problem, spec)
                row = dict(scenario=name, K=k, method="sectors", seed="", J=base.detection_probability,
                           min_separation_m=base.min_separation_m, elapsed_s=time.perf_counter() - t, history="",
                           detail=f"{base.axis} strips: " + ", ".join(p["pattern"] for p in base.patterns))
                w.writerow(row)
                rows.append(row)
                for seed in seeds:
                    t = time.perf_counter()
                    plan = plan_fleet(problem, spec, population=population, iterations=iterations, seed=seed,
                                      rounds=ROUNDS, joint=JOINT)
                    row = dict(scenario=name, K=k, method="planner", seed=seed, J=plan.detection_probability,
                               min_separation_m=plan.separation.min_horizontal_m, elapsed_s=time.perf_counter() - t,
                               history=" ".join(f"{h:.6f}" for h in plan.history),
                               detail=" ".join(f"{v.marginal:.5f}" for v in plan.vehicles))
                    w.writerow(row)
                    rows.append(row)
                    fh.flush()
                    print(f"{name} K={k} seed={seed}: planner {plan.detection_probability:.5f} "
                          f"sectors {base.detection_probability:.5f} ({row['elapsed_s']:.1f} s)", flush=True)
    report(out_dir / f"fleet{suffix}.md", rows, population, iterations, seeds, time.perf_counter() - t_all)


def _stages(rows) -> str:
    """Mean fleet J after the greedy pass, the ascent round and the joint check."""
    hs = [[float(h) for h in r["history"].split()] for r in rows if r["history"]]
    if not hs or len({len(h) for h in hs}) != 1:
        return "-"
    return " / ".join(f"{v:.4f}" for v in np.mean(hs, axis=0))


def _fmt_sep(v) -> str:
    return "-" if v in (None, "") else f"{float(v):.1f}"


def report(path: Path, rows, population, iterations, seeds, wall_s: float = float("nan"), when: str | None = None):
    """Write the Markdown report; ``when``: the run's date (a rewrite from the CSV keeps it)."""
    lines = ["# Several drones in one search: fleet planner vs sector baseline", "",
             f"Generated by `bench/fleet.py` on {when or f'{dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M}'} UTC "
             f"({os.cpu_count()} CPUs shared with other work, under nice; the whole benchmark took "
             f"{wall_s / 60:.1f} min).",
             "",
             f"Planner budget per vehicle and pass: population {population}, {iterations} iterations, "
             f"greedy + {ROUNDS} round of coordinate ascent + the joint check (one DE over all vehicles' genes, "
             f"same budget, warm-started from the ascent's fleet); seeds {seeds} (J is their mean, min-max in "
             "brackets). "
             "Sector baseline: K strips, the best parallel track or expanding square per sector, vehicles "
             "assigned to sectors by the best permutation (deterministic). Both in flight: J of the union of "
             "every vehicle's looks predicted by the flight model (ArduCopter defaults, so at most 10 m/s), "
             "sigma0 = the preset's. Starts: the preset's start and points "
             f"{DEFAULT_SPACING_M:g} m apart beside it ({SPACING_M['experiment']:g} m in the experiment); "
             f"planner under horizontal separation {DEFAULT_SEPARATION_M:g} m ({SEPARATION_M['experiment']:g} m "
             "in the experiment), at every instant of the predicted tracks (climb, mission, return, descent); "
             "the baseline's smallest separation is only reported.", "",
             "| scenario | K | planner J | planner J(K)/J(1) | sectors J | sectors J(K)/J(1) | planner / sectors "
             "| planner min sep (m) | sectors min sep (m) | planner s | greedy / ascent / joint J |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    beats = []
    for name in dict.fromkeys(r["scenario"] for r in rows):
        base1 = plan1 = None
        for k in KS:
            pl = [r for r in rows if r["scenario"] == name and r["K"] == k and r["method"] == "planner"]
            sb = [r for r in rows if r["scenario"] == name and r["K"] == k and r["method"] == "sectors"]
            if not pl or not sb:
                continue
            js = np.array([r["J"] for r in pl])
            jp, jb = float(js.mean()), float(sb[0]["J"])
            if k == 1:
                plan1, base1 = jp, jb
            seps = [r["min_separation_m"] for r in pl if r["min_separation_m"] is not None]
            ratio = jp / jb if jb > 0 else float("nan")
            if k >= 2:
                beats.append((name, k, ratio, float(js.min()) / jb if jb > 0 else float("nan")))
            lines.append(f"| {name} | {k} | {jp:.4f} [{js.min():.4f}-{js.max():.4f}] | {jp / plan1:.2f} | {jb:.4f} | "
                         f"{jb / base1:.2f} | {ratio:.3f} | {_fmt_sep(min(seps) if seps else None)} | "
                         f"{_fmt_sep(sb[0]['min_separation_m'])} | "
                         f"{np.mean([r['elapsed_s'] for r in pl]):.1f} | {_stages(pl)} |")
    n_win = sum(1 for b in beats if b[2] > 1)
    n_win_all = sum(1 for b in beats if b[3] > 1)
    lines += ["", f"K >= 2: the planner's mean J beats the sector baseline in {n_win} of {len(beats)} cases, its "
                  f"worst seed in {n_win_all} of {len(beats)}; gain (planner / sectors) from "
                  f"{min(b[2] for b in beats):.3f} to {max(b[2] for b in beats):.3f}." if beats else ""]
    k1 = {}
    for name in dict.fromkeys(r["scenario"] for r in rows):
        pl = [r["J"] for r in rows if r["scenario"] == name and r["K"] == 1 and r["method"] == "planner"]
        sb = [r["J"] for r in rows if r["scenario"] == name and r["K"] == 1 and r["method"] == "sectors"]
        if pl and sb and sb[0] > 0:
            k1[name] = float(np.mean(pl)) / sb[0]
    if k1 and beats:
        rel = [b[2] / k1[b[0]] for b in beats if b[0] in k1]
        lines.append(f"Part of that is the single vehicle's: at K = 1 the flyable planner beats the best single "
                     f"pattern by {min(k1.values()):.3f}-{max(k1.values()):.3f}x. What the fleet adds beyond it, "
                     f"(planner / sectors at K) / (planner / sectors at 1), is {min(rel):.3f}-{max(rel):.3f} "
                     f"(below 1: the sectors scale better from their own weaker K = 1).")
    lines.append("The sector baseline's separation is not enforced (its transits from neighbouring starts cross: "
                 "down to the smallest separation in its column); the planner's is, at every instant. Scenario J "
                 "values are small because the presets' belief (sigma = half the map side) spreads over far more "
                 "ground than 30-200 looks cover.")
    losses = [b for b in beats if b[3] <= 1]
    if losses:
        lines.append("Cases where a seed did not beat the baseline: "
                     + ", ".join(f"scenario {b[0]} K={b[1]} (worst seed {b[3]:.3f})" for b in losses) + ".")
    gains = [(r["scenario"], r["K"]) for r in rows if r["method"] == "planner" and r["history"]
             and len(r["history"].split()) == 3 and float(r["history"].split()[2]) > float(r["history"].split()[1])]
    lines += ["", f"The joint check found a better fleet than coordinate ascent in {len(gains)} of "
                  f"{sum(1 for r in rows if r['method'] == 'planner' and int(r['K']) > 1)} runs with K >= 2"
                  + (f" ({', '.join(f'{a} K={b}' for a, b in gains)})." if gains else ".")]
    lines += ["", "Per-run rows (J, each vehicle's marginal share, fleet J after greedy, the ascent round and the "
                  "joint check): `fleet_runs.csv` beside this file."]
    path.write_text("\n".join(lines) + "\n")
    print(path.read_text())


BAND_STEP_M = 5.0


def run_bands(out_dir: Path, population: int, iterations: int, seeds: list[int]):
    """The experiment's fleets flown in altitude bands (6.5, 11.5, 16.5, 21.5 m: each its own footprint and
    P_D, ``vertical_separation_m`` = BAND_STEP_M) against the same fleets at one altitude under horizontal
    separation: what the bands cost or buy. Written to fleet_bands.md."""
    preset = get_preset("experiment")
    problem = preset.problem()
    lines = ["# Altitude bands or horizontal separation (field experiment)", "",
             f"Generated by `bench/fleet.py --bands` on {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC. "
             f"Planner budget per vehicle and pass: population {population}, {iterations} iterations, greedy + "
             f"{ROUNDS} ascent round + the joint check; seeds {seeds} (mean J). Same starts as fleet.md. "
             f"Bands: vehicle i at {problem.altitude_m:g} + {BAND_STEP_M:g} i m, vertical_separation_m "
             f"{BAND_STEP_M:g} (horizontal separation {SEPARATION_M['experiment']:g} m only while one climbs or "
             f"descends through another's band); one altitude: every vehicle at {problem.altitude_m:g} m under "
             f"horizontal separation {SEPARATION_M['experiment']:g} m.", "",
             "| K | one altitude J | bands J | bands / one altitude | bands' altitudes (m) and P_D |",
             "|---|---|---|---|---|"]
    t_all = time.perf_counter()
    for k in KS[1:]:
        base = fleet_spec(problem, "experiment", k)
        bands = FleetSpec(tuple(FleetVehicle(v.start_xy, altitude_m=problem.altitude_m + BAND_STEP_M * i,
                                             name=v.name) for i, v in enumerate(base.vehicles)),
                          Deconfliction(mode="altitude", min_separation_m=SEPARATION_M["experiment"],
                                        vertical_separation_m=BAND_STEP_M))
        js = {}
        for label, spec in (("one", base), ("bands", bands)):
            js[label] = float(np.mean([plan_fleet(problem, spec, population=population, iterations=iterations,
                                                  seed=s, rounds=ROUNDS, joint=JOINT).detection_probability
                                       for s in seeds]))
        vps = [vehicle_problem(problem, bands, i) for i in range(k)]
        pds = ", ".join(f"{vp.altitude_m:g} m {vp.detection_probability:.2f}" for vp in vps)
        lines.append(f"| {k} | {js['one']:.4f} | {js['bands']:.4f} | {js['bands'] / js['one']:.3f} | {pds} |")
        print(lines[-1], flush=True)
    lines += ["", f"Wall time {(time.perf_counter() - t_all) / 60:.1f} min."]
    (out_dir / "fleet_bands.md").write_text("\n".join(lines) + "\n")
    print((out_dir / "fleet_bands.md").read_text())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    ap.add_argument("--out-dir", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="tiny budget, one seed, the experiment only, temp dir")
    ap.add_argument("--report", action="store_true", help="only rewrite fleet.md from fleet_runs.csv")
    ap.add_argument("--bands", action="store_true", help="only the altitude-band comparison (fleet_bands.md)")
    a = ap.parse_args(argv)
    if a.bands:
        out = a.out_dir or ROOT / "results"
        run_bands(out, a.population, a.iterations, a.seeds)
        return
    if a.report:
        out = a.out_dir or ROOT / "results"
        with open(out / "fleet_runs.csv") as fh:
            rows = [dict(r, K=int(r["K"]), J=float(r["J"]), elapsed_s=float(r["elapsed_s"]),
                         min_separation_m=float(r["min_separation_m"]) if r["min_separation_m"] else None)
                    for r in csv.DictReader(fh)]
        seeds = sorted({int(r["seed"]) for r in rows if r["seed"]})
        old = (out / "fleet.md").read_text() if (out / "fleet.md").exists() else ""
        wall = float(old.split("took ")[1].split(" min")[0]) * 60 if "took " in old else float("nan")
        when = old.split("` on ")[1].split(" UTC")[0] if "` on " in old else None
        report(out / "fleet.md", rows, a.population, a.iterations, seeds, wall, when)
        return
    if a.quick:
        out = a.out_dir or Path(tempfile.mkdtemp(prefix="fleet_bench_"))
        run(out, 12, 3, [1], ["experiment"], True)
    else:
        out = a.out_dir or ROOT / "results"
        out.mkdir(parents=True, exist_ok=True)
        run(out, a.population, a.iterations, a.seeds, a.scenarios, False)


if __name__ == "__main__":
    main()
