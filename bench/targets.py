"""Issue 20's speed targets, each with the machine reference of the same run.

Worker figures are the worker's own work for one job: the request through the service's checks
(:func:`pde_search.requests.validate.job_from_request`, not timed), then the job kind the worker runs
(:func:`pde_search.jobs.run`: the optimiser, the flight model's prediction, the plan GeoJSON), on
all threads (as the worker plans) and on one. CLI figures are a whole ``pde-search plan`` command
in a fresh process (``python -m pde_search.cli``), warm numba cache, best and median of the repeats.

| target (issue 20) | figure here |
|---|---|
| scenario 1, paper budget, default algorithm: <= 0.8 s in the worker, <= 1.2 s whole CLI | rows "scenario 1" |
| scenario 6, paper budget, default algorithm: <= 3 s in the worker | row "scenario 6" |
| a 1,500-look sortie at 1 m: <= 5 s in the worker | row "scenario 6, 1500 looks" |
| the tiny plan (population 4, no iterations): <= 0.5 s whole CLI | row "tiny" |

Reproduce: ``.venv/bin/python bench/targets.py --repeats 3`` (~4 min on 2 cores); writes
bench/results/targets.md.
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

from pde_search import jobs
from pde_search.requests.validate import job_from_request

from machine import cpu_model, machine_state, state_sentence  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
WORKER = {
    "scenario 1": ({"scenario": "1"}, 0.8),
    "scenario 6": ({"scenario": "6"}, 3.0),
    "scenario 6, 1500 looks": ({"scenario": "6", "looks": 1500}, 5.0),
}
CLI = {
    "scenario 1": (["--scenario", "1"], 1.2),
    "tiny (scenario 1, population 4, no iterations)": (["--scenario", "1", "--population", "4", "--iterations", "0",
                                                         "--seed", "1"], 0.5),
}


def worker_s(req: dict, threads: int | None) -> tuple[float, str, int]:
    """(seconds, algorithm, looks) of the worker's job for ``req``."""
    job = job_from_request(req)
    core = jobs.Job(job.kind, job.problem, job.frame, job.algorithm, job.population, job.iterations, job.seed,
                    job.context())
    t = time.perf_counter()
    jobs.run(core, jobs.Context(threads=threads))
    return time.perf_counter() - t, job.algorithm, job.problem.looks


#: the command's environment: bytecode written, as an installed package has it (an environment that sets
#: PYTHONDONTWRITEBYTECODE would add ~0.1-0.3 s of source compiling to every command)
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def cli_s(flags: list[str]) -> float:
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        subprocess.run([sys.executable, "-m", "pde_search.cli", "plan", *flags, "--quiet", "--out",
                        str(Path(d) / "x.geojson")], check=True, cwd=ROOT, capture_output=True, env=ENV)
        return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "targets.md"))
    args = ap.parse_args()
    before = machine_state()
    rows = []
    for name, (req, target) in WORKER.items():
        worker_s(req, None)  # load every kernel first
        every = [worker_s(req, None) for _ in range(args.repeats)]
        one = [worker_s(req, 1)[0] for _ in range(args.repeats)]
        alg, looks = every[0][1], every[0][2]
        all_s = [e[0] for e in every]
        met = "yes" if min(all_s) <= target else "no"
        rows.append(f"| worker | {name} ({alg}, {looks} looks) | {target:g} | {min(all_s):.2f} | "
                    f"{statistics.median(all_s):.2f} | {min(one):.2f} | {met} |")
        print(rows[-1], flush=True)
    for name, (flags, target) in CLI.items():
        cli_s(flags)
        ts = [cli_s(flags) for _ in range(args.repeats)]
        met = "yes" if min(ts) <= target else "no"
        rows.append(f"| whole CLI | {name} | {target:g} | {min(ts):.2f} | {statistics.median(ts):.2f} | | {met} |")
        print(rows[-1], flush=True)
    after = machine_state()
    text = "\n".join([
        "# Issue 20's speed targets",
        "",
        f"`bench/targets.py --repeats {args.repeats}` on {cpu_model()}, {os.cpu_count()} cores "
        f"({platform.python_version()}, numba {numba.__version__}). Worker: `pde_search.jobs.run` of the job "
        "(optimiser, flight prediction, plan GeoJSON), all threads (best, median) and one thread (best); whole "
        "CLI: `python -m pde_search.cli plan ... --quiet` in a fresh process, warm numba cache, bytecode written. "
        "Met: the best "
        "time is within the target.",
        "",
        "| where | plan | target s | best s | median s | one thread, best s | met |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        state_sentence(before, after, " (bench/results/speed.md's table ran at 53.8 / 27.8 to 58.5 / 32.4)"),
        "",
    ])
    Path(args.out).write_text(text)
    print(f"-> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
