"""A target of unknown course: planning for the mixture of scenarios against planning for one guess.

The person was last seen at the last known position and walks at 1 m/s in an unknown direction
(``target: {"speed_mps": 1.0}``: 8 courses round the compass, equally likely; docs/model.md
section 9). On three areas this plans, with the default planner (``flyable_pde``, the paper's
budget Np 500 x 100 iterations unless told otherwise) and the same seed and budget:

- the **mixture plan**: planned against the 8-scenario mixture (what the service now does);
- the **best-guess plan**: planned for the mixture's single best-guess scenario (the highest weight;
  all are equal here, so the first: walking north), the one known course of the paper's model;
- the **no-drift plan**: planned for a person who stays at the last known position (the mixture's
  mean drift is zero: what one gets by ignoring the drift), a stronger baseline than one guess.

Every plan is scored on the true mixture (J of its predicted flown looks, sum_k w_k J_k). It also
measures the cost of one evaluation of a population against the mixture of 8 scenarios and against
one scenario (the polar genes of the paper's algorithms and the flight-plan genes of flyable_pde).

Reproduce: ``.venv/bin/python bench/mixture.py`` (about 25 min on 2 shared cores; ``--seeds 1
--population 100 --iterations 30`` for a quick look); writes bench/results/mixture.md.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from pde_search.model.mixture import expand_target, make_evaluator, scenarios_of
from pde_search.model.problem import Problem
from pde_search.optimizers.encoding import PolarEncoding
from pde_search.optimizers.legs import LegEncoding
from pde_search.planner import make_plan
from pde_search.presets import get_preset

from machine import cpu_model  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
SPEED_MPS = 1.0


@dataclass(frozen=True)
class Area:
    name: str
    description: str
    problem: Problem  # the single-target fields are placeholders: the target is set per plan


def _area(name, description, w, h, lkp, start, sigma, last_seen_s, looks, altitude, uav_speed, cell) -> Area:
    return Area(name, description, Problem(
        width_m=w, height_m=h, start_xy=start, mu0_xy=lkp, sigma_m=sigma, target_velocity_xy_mps=(0.0, 0.0),
        looks=looks, altitude_m=altitude, rho_max_m=uav_speed, dt_s=1.0, cell_m=cell, t_start_s=last_seen_s))


AREAS = [
    _area("open hillside", "1000 m x 1000 m, last known position in the middle, take-off 350 m south of it, "
          "last seen 2 min before, sigma 40 m, 300 looks (5 min) at 20 m, UAV 10 m/s, 2 m cells",
          1000, 1000, (500, 500), (500, 150), 40, 120, 300, 20, 10, 2.0),
    _area("valley", "1500 m x 700 m, last known position (600, 350), take-off (150, 100), last seen 3 min before, "
          "sigma 40 m, 300 looks (5 min) at 20 m, UAV 10 m/s, 2 m cells",
          1500, 700, (600, 350), (150, 100), 40, 180, 300, 20, 10, 2.0),
    _area("small park", "500 m x 500 m, last known position (250, 250), take-off (30, 30), last seen 1 min before, "
          "sigma 30 m, 240 looks (4 min) at 15 m, UAV 8 m/s, 1 m cells",
          500, 500, (250, 250), (30, 30), 30, 60, 240, 15, 8, 1.0),
]


def mixture_problem(area: Area) -> Problem:
    p = area.problem
    hyps = expand_target(SPEED_MPS, None, p.sigma_m)  # an unknown course: 8 courses, equally likely
    return p.with_scenarios(scenarios_of(hyps, 0.0, 0.0))


def best_guess_problem(mix: Problem) -> Problem:
    k = max(range(len(mix.scenarios)), key=lambda i: (mix.scenarios[i].weight, -i))  # ties: the first
    return mix.scenario_problems()[k][1]


def no_drift_problem(mix: Problem) -> Problem:
    return mix.scenario_problems()[0][1].with_(target_velocity_xy_mps=(0.0, 0.0))


def eval_cost(mix: Problem, repeats: int = 3, n: int = 500) -> dict:
    """Median seconds of one population evaluation (n candidates, the same genes): of each scenario alone (its
    own FastEvaluator), and of the mixture of them all."""
    out = {}
    rng = np.random.default_rng(0)
    mixed = make_evaluator(mix)
    for kind, enc_of in (("polar (pde)", lambda p, e: PolarEncoding(p, e)),
                         ("flight plan (flyable_pde)", lambda p, e: LegEncoding(p, evaluator=e))):
        genes = enc_of(mix, mixed).random(rng, n)

        def timed(p, ev):
            enc = enc_of(p, ev)
            enc.population_fitness(genes[:8])  # kernels loaded
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                enc.population_fitness(genes)
                ts.append(time.perf_counter() - t0)
            return statistics.median(ts)

        singles = [timed(p, make_evaluator(p)) for _, p in mix.scenario_problems()]
        out[kind] = {"singles": singles, "mix": timed(mix, mixed)}
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--population", type=int, default=500)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "mixture.md")
    args = ap.parse_args()
    lines = [
        "# A person of unknown course: the mixture plan against the one-guess plan", "",
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {cpu_model()}, "
        f"{numba.get_num_threads()} threads (shared with other work), Python {platform.python_version()}. "
        f"Reproduce: `.venv/bin/python bench/mixture.py --seeds {args.seeds} --population {args.population} "
        f"--iterations {args.iterations}`.", "",
        f"The person walks at {SPEED_MPS:g} m/s in an unknown direction: 8 scenarios (compass 0, 45, ..., 315), "
        "weight 1/8 each, each a Gaussian belief around the last known position drifting its own way "
        "(`target: {\"speed_mps\": 1.0}`). Every plan is the default planner's (`flyable_pde`) at "
        f"Np {args.population}, {args.iterations} iterations, the same seed for the three plans, and is scored on "
        "the true mixture: J of its predicted flown looks, sum_k w_k J_k. *Best guess*: planned for the "
        "mixture's single best-guess scenario (all weights are equal: the first, walking north), the paper's one "
        "known course. *No drift*: planned for a person who stays put (the mixture's mean drift is zero).", "",
        "| area | mixture plan J | best-guess plan J | mixture / best guess | no-drift plan J | mixture / no drift "
        "| best guess on its own scenario: best-guess plan / mixture plan | planning wall (s), mixture / best guess |",
        "|---|---|---|---|---|---|---|---|",
    ]
    ratios = []
    for area in AREAS:
        mix = mixture_problem(area)
        guess, still = best_guess_problem(mix), no_drift_problem(mix)
        ev_mix, ev_guess = make_evaluator(mix), make_evaluator(guess)
        rows = []
        for seed in range(1, args.seeds + 1):
            frame = get_preset("experiment").frame
            t0 = time.perf_counter()
            plan_m = make_plan(mix, frame, population=args.population, iterations=args.iterations, seed=seed)
            t_mix = time.perf_counter() - t0
            j_mix = float(ev_mix.looks_fitness(plan_m.flight.looks))
            t0 = time.perf_counter()
            plan_guess = make_plan(guess, frame, population=args.population, iterations=args.iterations, seed=seed)
            t_guess = time.perf_counter() - t0
            j_guess = float(ev_mix.looks_fitness(plan_guess.flight.looks))
            plan_still = make_plan(still, frame, population=args.population, iterations=args.iterations, seed=seed)
            j_still = float(ev_mix.looks_fitness(plan_still.flight.looks))
            # on the guessed scenario alone: what the mixture plan gives up if the guess was right
            own = (float(plan_guess.detection_probability), float(ev_guess.looks_fitness(plan_m.flight.looks)))
            rows.append((j_mix, j_guess, j_still, own, t_mix, t_guess))
            print(f"{area.name} seed {seed}: mixture {j_mix:.4f} ({t_mix:.1f} s), best guess {j_guess:.4f} "
                  f"({t_guess:.1f} s), no drift {j_still:.4f}; on the guessed scenario: guess plan {own[0]:.4f}, "
                  f"mixture plan {own[1]:.4f}", file=sys.stderr, flush=True)
        jm = statistics.mean(r[0] for r in rows)
        jg = statistics.mean(r[1] for r in rows)
        js = statistics.mean(r[2] for r in rows)
        own_g = statistics.mean(r[3][0] for r in rows)
        own_m = statistics.mean(r[3][1] for r in rows)
        ratios.append(jm / jg)
        lines.append(f"| {area.name} | {jm:.4f} | {jg:.4f} | **{jm / jg:.2f}x** | {js:.4f} | {jm / js:.2f}x | "
                     f"{own_g:.4f} / {own_m:.4f} | {statistics.median(r[4] for r in rows):.0f} / "
                     f"{statistics.median(r[5] for r in rows):.0f} |")
    lines += ["", "Means over seeds 1-%d. Areas:" % args.seeds, ""]
    lines += [f"- **{a.name}**: {a.description}." for a in AREAS]
    lines += ["", f"The mixture plan's J is {min(ratios):.2f}x to {max(ratios):.2f}x the best-guess plan's on the "
              "true mixture (target: at least 1.2x).", ""]
    # the cost of an evaluation
    lines += ["## Cost of one evaluation", "",
              "Median wall time of one population evaluation (500 candidates, the same genes, 3 repeats): each of "
              "the 8 scenarios alone (a single target), and the mixture of the 8. A look's cost depends on how much "
              "of its footprint falls on the belief's grid moved by the scenario's drift, so the single scenarios "
              "differ; the mixture is compared with their mean (at most 8x) and their sum (at most 1x: no overhead). "
              "The polar kernel runs once per scenario (decoding included); the flight-plan kernel flies each route "
              "once and scores its looks on every scenario, so the flight model is shared.", "",
              "| area | genes | one scenario (s), min / mean / max | mixture of 8 (s) | mixture / mean one "
              "(at most 8) | mixture / sum of the 8 |", "|---|---|---|---|---|---|"]
    for area in AREAS:
        cost = eval_cost(mixture_problem(area))
        for kind, t in cost.items():
            one = t["singles"]
            mean = statistics.mean(one)
            lines.append(f"| {area.name} | {kind} | {min(one):.3f} / {mean:.3f} / {max(one):.3f} | {t['mix']:.3f} | "
                         f"{t['mix'] / mean:.2f} | {t['mix'] / sum(one):.2f} |")
    lines.append("")
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
