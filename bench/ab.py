"""A/B timing of whole ``pde-search plan`` commands: this checkout against an earlier commit.

This machine's speed drifts by tens of percent within minutes (other virtual machines on the
same host; bench/results/speed.md shows it), so a regression or a speed-up is only measured
when both versions run in the same minutes. This script checks the base commit out into a
temporary git worktree, warms numba's cache of both, then runs each command alternately,
base and head, ``--rounds`` times, and reports every wall time, the median of each and their
ratio. Both run with this checkout's virtualenv (the base from its worktree on PYTHONPATH).

Usage: python bench/ab.py [--base 914d3c6] [--rounds 3] [--algorithm pde] [--out bench/results/speed_ab.md]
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

from machine import cpu_model  # bench/machine.py, beside this script

ROOT = Path(__file__).resolve().parent.parent
#: (label, plan arguments, issue 8's target in s)
RUNS = [
    ("scenario 1", ["--scenario", "1"], 1.0),
    ("scenario 6", ["--scenario", "6"], 3.0),
    ("1,500 looks, 1 m", ["--scenario", "6", "--looks", "1500"], 5.0),
    ("1,500 looks, 0.25 m", ["--scenario", "6", "--looks", "1500", "--cell-m", "0.25"], 10.0),
    ("start-up only (Np 4, 0 iterations)", ["--scenario", "1", "--population", "4", "--iterations", "0"], None),
]


def plan(tree: Path, args: list[str], out: str, seed: int, algorithm: str = "pde") -> float:
    """Wall seconds of one ``pde-search plan --algorithm ALGORITHM`` from the checkout at ``tree``."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-m", "pde_search.cli", "plan", "--algorithm", algorithm, "--quiet", "--out", out,
           "--seed", str(seed), *args]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=tree)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="914d3c6", help="the earlier commit (default: main before this round)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--algorithm", default="pde", help="the optimiser of every run (issue 8's targets: pde)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "speed_ab.md"))
    a = ap.parse_args()
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp:
        base_tree = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", str(base_tree), a.base], cwd=ROOT, check=True,
                       capture_output=True)
        try:
            out = os.path.join(tmp, "plan.geojson")
            trees = {"base": base_tree, "head": ROOT}
            for tree in trees.values():  # fill numba's cache (the first run compiles), untimed
                for _, args, _ in RUNS[:1]:
                    plan(tree, args, out, 0, a.algorithm)
            load0 = os.getloadavg()
            times: dict[tuple[str, str], list[float]] = {}
            for r in range(a.rounds):
                for label, args, _ in RUNS:
                    for name in (("base", "head") if r % 2 == 0 else ("head", "base")):
                        t = plan(trees[name], args, out, r, a.algorithm)
                        times.setdefault((label, name), []).append(t)
                        print(f"round {r + 1} {label:>36} {name}: {t:6.2f} s", flush=True)
            load1 = os.getloadavg()
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT, capture_output=True)
    lines = ["# Whole-command A/B: this checkout against an earlier commit", "",
             f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} on {cpu_model()}, {os.cpu_count()} cores, "
             f"Python {platform.python_version()}. Base `{a.base}`, head `{head}`"
             f"{' (with uncommitted changes)' if dirty else ''}. "
             f"Load average at the start {load0[0]:.2f}, at the end {load1[0]:.2f}. Reproduce: "
             f"`.venv/bin/python bench/ab.py --base {a.base} --rounds {a.rounds} --algorithm {a.algorithm}`.", "",
             f"`pde-search plan --algorithm {a.algorithm}` at the paper's budget (Np 500, 100 iterations) unless the "
             "row says "
             "otherwise, 2 planner threads, numba's cache warm, seed = round. Base and head alternate within each "
             "round (the order flips every round), so both see the same machine speed.", "",
             "| run | base (s), each round | head (s), each round | base median | head median | head / base | target |",
             "|---|---|---|---|---|---|---|"]
    for label, _, target in RUNS:
        b, h = times[(label, "base")], times[(label, "head")]
        mb, mh = statistics.median(b), statistics.median(h)
        verdict = ("" if target is None or a.algorithm != "pde"  # issue 8's targets are for the paper's PDE
                   else f"<= {target:g} s: " + ("met" if mh <= target else "missed"))
        lines.append(f"| {label} | {' / '.join(f'{t:.2f}' for t in b)} | {' / '.join(f'{t:.2f}' for t in h)} | "
                     f"{mb:.2f} | {mh:.2f} | {mh / mb:.2f} | {verdict} |")
    Path(a.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
