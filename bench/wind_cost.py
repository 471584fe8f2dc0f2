"""Issue 22's target "planning with wind costs at most 1.2x planning without it".

The same requests planned calm and in an 8 m/s wind (across and along the first leg's usual
direction: from the east and from the north), through the service's own request checks
(:func:`pde_search.requests.validate.job_from_request`) and the job kind the worker runs
(:func:`pde_search.jobs.run`): the time is the worker's, from the problem to the plan GeoJSON.
The calm and windy runs alternate (calm, east, north, calm, ...), so that each gets the same
spell of a shared machine; the table gives the median and best of each and the ratio of the
medians, with bench/speed.py's machine reference (``machine_speed_us``) and the load average.

Requests: the field-experiment preset (its budget) and a 400 m x 300 m search by coordinates at
8 m/s, 30 m (flyable_pde, population 60, 30 iterations). One thread, so that the figure does not
depend on how many cores the machine lends at the moment.

Reproduce: ``.venv/bin/python bench/wind_cost.py --repeats 5`` (~3 min on 2 cores); writes
bench/results/wind_cost.md.
"""
from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numba

from pde_search import jobs
from pde_search.requests.validate import job_from_request

from machine import cpu_model, machine_state, state_sentence  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
LKP = {"lat": 46.5935, "lon": 7.9087}
REQUESTS = {
    "field experiment (preset)": {"scenario": "experiment"},
    "400 m x 300 m at 8 m/s": {
        "last_known": LKP, "search_area": {"center": LKP, "width_m": 400.0, "height_m": 300.0},
        "target": {"speed_mps": 0.5, "course_deg": 45, "sigma_m": 80},
        "uav": {"start": LKP, "altitude_m": 30, "max_speed_mps": 8}, "looks": 60,
        "optimizer": {"population": 60, "iterations": 30, "seed": 1}},
}
WINDS = {"calm": None, "8 m/s from the east": {"speed_mps": 8.0, "from_deg": 90.0},
         "8 m/s from the north": {"speed_mps": 8.0, "from_deg": 0.0}}


def plan_s(req: dict) -> tuple[float, float]:
    """(worker seconds, J in flight) of one plan of ``req``."""
    job = job_from_request(req)
    core = jobs.Job(job.kind, job.problem, job.frame, job.algorithm, job.population, job.iterations, job.seed,
                    job.context())
    t = time.perf_counter()
    doc, _ = jobs.run(core, jobs.Context(threads=1))
    return time.perf_counter() - t, float(doc["plan"]["detection_probability"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "wind_cost.md"))
    args = ap.parse_args()
    before = machine_state()
    rows = []
    for name, base in REQUESTS.items():
        for wind in WINDS.values():  # compile and load every kernel first
            plan_s({**base, **({"wind": wind} if wind else {})})
        times: dict[str, list[float]] = {w: [] for w in WINDS}
        js: dict[str, float] = {}
        for _ in range(args.repeats):
            for w, wind in WINDS.items():
                s, j = plan_s({**base, **({"wind": wind} if wind else {})})
                times[w].append(s)
                js[w] = j
        calm = statistics.median(times["calm"])
        for w in WINDS:
            med = statistics.median(times[w])
            rows.append(f"| {name} | {w} | {med:.3f} | {min(times[w]):.3f} | {med / calm:.2f} | {js[w]:.4f} |")
            print(rows[-1], flush=True)
    after = machine_state()
    text = "\n".join([
        "# Planning in wind against planning in calm air (issue 22)",
        "",
        f"`bench/wind_cost.py --repeats {args.repeats}` on {cpu_model()} ({platform.python_version()}, numba "
        f"{numba.__version__}), one planner thread, the worker's time from the problem to the plan GeoJSON "
        "(`pde_search.jobs.run`), calm and windy runs alternating. Target: the windy plan costs at most 1.2x "
        "the calm one.",
        "",
        "| request | wind | median s | best s | median / calm | J in flight |",
        "|---|---|---|---|---|---|",
        *rows,
        "",
        state_sentence(before, after),
        "",
    ])
    Path(args.out).write_text(text)
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
