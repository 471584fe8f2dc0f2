#!/usr/bin/env python
"""A search of three sorties: replanning from what was flown vs planning each sortie from the prior.

On scenarios 1, 3, 6 and the field experiment (preset sigma), three strategies with the same
vehicle (ArduCopter flight model, the default flyable planner) and the same optimiser budget per
sortie:

- **sequential**: sortie k is planned with the looks sortie 1..k-1 are predicted to fly as its
  fixed prefix (maximising J(A + B), i.e. the conditional J on the posterior);
- **from prior**: sortie k is planned alone (no prefix), at its own start time (the belief
  drifted to it), as every plan was before searches existed;
- **one long sortie**: one sortie of 3 N looks from the first start.

Sortie k takes off from the preset's start, its first leg at t_1 + (k - 1) (N dt + gap); the
cumulative probability of success after sortie k is J of all looks flown by then, on the prior
(after the first N, 2N, 3N look times for the long sortie). The long sortie is the bound of
no landings: it saves the flights back to the start. Seeds: sortie k of seed s uses seed
1000 s + k in both the sequential and the from-prior runs (sortie 1 is the same plan in both).

    nice -n 10 .venv/bin/python bench/campaign.py                # bench/results/campaign.md
    .venv/bin/python bench/campaign.py --quick                   # smoke test, prints only
"""
from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from pde_search.model.fitness import FastEvaluator  # noqa: E402
from pde_search.model.looks import Looks  # noqa: E402
from pde_search.model.posterior import sortie_outlook  # noqa: E402
from pde_search.planner import make_plan  # noqa: E402
from pde_search.presets import get_preset  # noqa: E402

SCENARIOS = ["1", "3", "6", "experiment"]
SORTIES = 3
STRATEGIES = ("sequential", "from prior", "one long sortie")


def base_problem(preset, cell_m: float, speed_factor: float = 1.0):
    """The preset's problem; the target's drift scaled by ``speed_factor``."""
    p = preset.problem(cell_m=cell_m)
    vx, vy = p.target_velocity_xy_mps
    return p.with_(target_velocity_xy_mps=(vx * speed_factor, vy * speed_factor))


def sortie_problem(preset, cell_m: float, k: int, gap_s: float, looks: int | None = None, speed_factor: float = 1.0):
    base = base_problem(preset, cell_m, speed_factor)
    t0 = (k - 1) * (base.looks * base.dt_s + gap_s)
    return base.with_(t_start_s=t0, looks=looks or base.looks)


def campaign(name: str, seed: int, *, population: int, iterations: int, cell_m: float, gap_s: float,
             speed_factor: float = 1.0) -> dict:
    """Cumulative P(success) after each sortie for the three strategies, and the sortie's conditional J."""
    preset = get_preset(name)
    frame = preset.frame
    budget = dict(population=population, iterations=iterations)
    out = {}
    for strategy in ("sequential", "from prior"):
        flown: list[Looks] = []
        cumulative, conditional = [], []
        for k in range(1, SORTIES + 1):
            problem = sortie_problem(preset, cell_m, k, gap_s, speed_factor=speed_factor)
            fixed = Looks.concat(flown) if strategy == "sequential" and flown else None
            plan = make_plan(problem, frame, seed=1000 * seed + k, fixed=fixed, **budget)
            before = Looks.concat(flown)
            flown.append(plan.flight.looks)
            o = sortie_outlook(problem, before, plan.flight.looks)
            cumulative.append(o.j_after)
            conditional.append(o.conditional)
        # what the sorties searched twice: the sum of their own J on the prior minus J of all of them
        ev = FastEvaluator(base_problem(preset, cell_m, speed_factor))
        overlap = sum(ev.looks_fitness(b) for b in flown) - cumulative[-1]
        out[strategy] = {"cumulative": cumulative, "conditional": conditional, "overlap": overlap}
    base = base_problem(preset, cell_m, speed_factor)
    long_problem = sortie_problem(preset, cell_m, 1, gap_s, looks=SORTIES * base.looks, speed_factor=speed_factor)
    plan = make_plan(long_problem, frame, seed=1000 * seed + 1, **budget)
    looks = plan.flight.looks.by_time()
    ev = FastEvaluator(base)
    cut = [base.t_start_s + k * base.looks * base.dt_s for k in range(1, SORTIES + 1)]
    cumulative = [ev.looks_fitness(looks.take(looks.t_s <= t + 1e-9)) for t in cut]
    out["one long sortie"] = {"cumulative": cumulative, "conditional": [None] * SORTIES, "overlap": None}
    return out


def fmt(values, scale=1.0) -> str:
    v = np.asarray(values, float) * scale
    v = np.where(np.abs(v) < 1e-12, 0.0, v)  # rounding of a difference that is 0
    return f"{v.mean():.4f}" if len(v) == 1 else f"{v.mean():.4f} ± {v.std():.4f}"


def report(all_results: dict, args, elapsed_s: float) -> str:
    lines = [
        "# Campaign: three sorties, replanned from what was flown vs each from the prior",
        "",
        f"Generated by `bench/campaign.py` on {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC in "
        f"{elapsed_s / 60:.1f} min (`nice -n 10`, {os.cpu_count()} cores shared with other sessions). "
        f"Per sortie: flyable_pde (the default), population {args.population}, {args.iterations} iterations "
        f"(small budgets: the paper's is 500 x 100), ArduCopter flight model; cell {args.cell_m:g} m; "
        f"sorties back to back (gap {args.gap_s:g} s), each from the preset's start; seeds {args.seeds} "
        "(mean ± std over seeds). Every probability is J of the predicted flown looks on the prior "
        "(`pde_search.model.posterior.sortie_outlook`), so the strategies are judged by one measure.",
        "",
    ]
    for factor, results in all_results.items():
        lines += section(results, factor)
    lines += READING
    lines += ["Reproduce: `nice -n 10 .venv/bin/python bench/campaign.py` "
              f"(`--seeds {args.seeds} --population {args.population} --iterations {args.iterations} "
              f"--cell-m {args.cell_m:g} --speed-factors {' '.join(f'{f:g}' for f in args.speed_factors)}`).", ""]
    return "\n".join(lines)


READING = [
    "## Reading", "",
    "- The update can only help where a sortie planned from the prior would search again what an earlier "
    "sortie covered (in the target's initial position: a cell seen at time t is where the person would be "
    "then). *Searched twice* measures it. In scenarios 1, 3 and 6 as the paper gives them the target moves "
    "at 5 m/s (150 m in scenario 1's 30-s sortie): three short sorties from the start never cover an initial "
    "position twice, so planning against the flown looks and planning from the prior are the same problem "
    "(the same cumulative probabilities, to the bit). The experiment's area is small: there sortie 2 from the prior re-searches "
    "and the update pays.",
    "- With the drift slowed to a tenth (a person walking, 0.5 m/s, where the paper's vehicle-speed target "
    "made 5 m/s), the sorties overlap and sequential replanning beats planning from the prior on every "
    "scenario and every seed; it also keeps the conditional J of sorties 2 and 3 near sortie 1's, while "
    "from-prior sorties find less and less.",
    "- The one long sortie never lands: it does not fly back to the start twice, which is worth more than "
    "replanning on the fast-target presets. In scenarios 3 and 6 (preset drift) the third short sortie "
    "finds nothing with either strategy (conditional J 0): by then the belief has drifted where no path from "
    "the start reaches it within the optimiser's budget (a flat J of 0 gives the optimiser nothing to follow), "
    "while the long sortie is already there.", ""]


def section(results: dict, factor: float) -> list[str]:
    title = ("the presets as the paper gives them" if factor == 1 else
             f"the presets with the target's drift x {factor:g}")
    lines = [f"## Target drift: {title}", "",
             "Cumulative probability of success after sortie 1, 2, 3 (one long sortie: after its first N, 2N, 3N "
             "look times); best after sortie 3 in bold. *Searched twice*: the sum of the three sorties' own J on the "
             "prior minus the J of all three, the probability spent on cells an earlier sortie had already covered "
             "(0: the sorties never overlap, and the update has nothing to change):", "",
             "| scenario | strategy | after 1 | after 2 | after 3 | conditional J of sorties 2, 3 | searched twice |",
             "|---|---|---|---|---|---|---|"]
    verdicts = []
    for name, runs in results.items():
        finals = {s: np.mean([r[s]["cumulative"][-1] for r in runs]) for s in STRATEGIES}
        best = max(finals, key=finals.get)
        for s in STRATEGIES:
            cells = [fmt([r[s]["cumulative"][k] for r in runs]) for k in range(SORTIES)]
            if s == best:
                cells[-1] = f"**{cells[-1]}**"
            cond = ("—" if s == "one long sortie" else
                    ", ".join(fmt([r[s]["conditional"][k] for r in runs]) for k in (1, 2)))
            twice = "—" if s == "one long sortie" else fmt([r[s]["overlap"] for r in runs])
            lines.append(f"| {name} | {s} | " + " | ".join(cells) + f" | {cond} | {twice} |")
        seq, prior = finals["sequential"], finals["from prior"]
        wins = sum(r["sequential"]["cumulative"][-1] > r["from prior"]["cumulative"][-1] for r in runs)
        verdicts.append(f"- scenario {name}: sequential {seq:.4f} vs from prior {prior:.4f} after 3 sorties "
                        f"({(seq / prior - 1) * 100:+.1f} %; sequential higher in {wins} of {len(runs)} seeds); "
                        f"one long sortie {finals['one long sortie']:.4f}")
    ok = all(np.mean([r["sequential"]["cumulative"][-1] for r in runs])
             > np.mean([r["from prior"]["cumulative"][-1] for r in runs]) for runs in results.values())
    lines += ["", ("**Sequential replanning beats planning each sortie from the prior on every scenario.**"
                   if ok else "**Sequential replanning does not beat planning from the prior on every scenario.**"),
              "", *verdicts, ""]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=SCENARIOS, choices=SCENARIOS)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--population", type=int, default=300)
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--cell-m", type=float, default=1.0)
    ap.add_argument("--gap-s", type=float, default=0.0, help="time between sorties (s): landing, battery swap")
    ap.add_argument("--speed-factors", type=float, nargs="+", default=[1.0, 0.1],
                    help="scale the presets' target drift: one section per factor")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "campaign.md")
    ap.add_argument("--quick", action="store_true", help="tiny budget, one seed, print only")
    args = ap.parse_args(argv)
    if args.quick:
        args.seeds, args.population, args.iterations = 1, 12, 2
    t0 = time.perf_counter()
    all_results = {}
    for factor in args.speed_factors:
        results = all_results[factor] = {}
        for name in args.scenarios:
            results[name] = []
            for seed in range(args.seeds):
                t = time.perf_counter()
                results[name].append(campaign(name, seed, population=args.population, iterations=args.iterations,
                                              cell_m=args.cell_m, gap_s=args.gap_s, speed_factor=factor))
                r = results[name][-1]
                print(f"drift x {factor:g} scenario {name} seed {seed}: " + "; ".join(
                    f"{s} " + " ".join(f"{v:.4f}" for v in r[s]["cumulative"]) for s in STRATEGIES)
                    + f" ({time.perf_counter() - t:.1f} s)", flush=True)
    text = report(all_results, args, time.perf_counter() - t0)
    if not args.quick:  # the raw numbers beside the report
        with open(args.out.with_suffix(".json"), "w") as f:
            json.dump({f"{k:g}": v for k, v in all_results.items()}, f, indent=1)
    if args.quick:
        print(text)
    else:
        args.out.write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
