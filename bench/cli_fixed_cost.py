"""The CLI's fixed cost per plan: a whole tiny ``pde-search plan`` (population 4, no iterations), warm.

Times the whole command (wall, start-up included, numba's on-disk cache warm, the modules' bytecode
written as an installed package has it) for a preset (``--scenario 1``) and for a request file
(``--request``, a small custom request as tests/service/conftest.py's EXPERIMENT_SMALL), best of
``--repeats``. With ``--before DIR`` (another source tree of this repository, e.g. ``git archive
<commit> | tar -x -C DIR``) it runs that tree's CLI and this one's alternately (A B A B ...) so that a
change of the machine's speed falls on both, and checks that both write the same plan (the GeoJSON
with the timing field ``elapsed_s`` removed). Prints a Markdown table with the load average and
``bench/speed.py``'s machine reference (``machine_speed_us``) before and after the timings.

Usage: python bench/cli_fixed_cost.py [--before DIR] [--repeats 9] [--out bench/results/cli_fixed_cost.md]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: a small custom request (tests/service/conftest.py's EXPERIMENT_SMALL, at the tiny budget)
REQUEST = {"scenario": "experiment", "optimizer": {"population": 4, "iterations": 0, "seed": 1}}


def commands(out: str, request: str) -> dict[str, list[str]]:
    return {"--scenario 1": ["plan", "--scenario", "1", "--population", "4", "--iterations", "0", "--seed", "1",
                             "--quiet", "--out", out],
            "--request R.json": ["plan", "--request", request, "--quiet", "--out", out]}


def env_of(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONDONTWRITEBYTECODE", "NUMBA_CACHE_DIR")}
    return {**env, "PYTHONPATH": str(tree)}


def run(tree: Path, args: list[str]) -> tuple[float, float]:
    """(wall, CPU) seconds of the whole command; CPU = user + system time of the process (a loaded machine
    stretches it much less than the wall time)."""
    r0, t0 = os.times(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "pde_search.cli", *args], check=True, capture_output=True, cwd=tree,
                   env=env_of(tree))
    t1, r1 = time.perf_counter(), os.times()
    return t1 - t0, (r1.children_user - r0.children_user) + (r1.children_system - r0.children_system)


def plan_without_timing(path: str) -> str:
    doc = json.loads(Path(path).read_text())
    doc["plan"].pop("elapsed_s", None)
    return json.dumps(doc, sort_keys=True)


def machine_speed() -> tuple[float, float]:
    """bench/speed.py's machine_speed_us (us per J, one thread / all threads), in a subprocess of this tree."""
    code = "import sys; sys.path.insert(0, 'bench'); from speed import machine_speed_us; print(*machine_speed_us())"
    r = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT,
                       env=env_of(ROOT))
    one, all_ = r.stdout.split()
    return float(one), float(all_)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", type=Path, default=None, help="another source tree, timed alternately with this one")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--out", default=None, help="write the table to this Markdown file")
    args = ap.parse_args()
    trees = {"after": ROOT} if args.before is None else {"before": args.before.resolve(), "after": ROOT}
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        request = os.path.join(tmp, "R.json")
        Path(request).write_text(json.dumps(REQUEST))
        for tree in trees.values():  # bytecode written, kernels in the cache: untimed
            subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "pde_search"), str(tree / "app")],
                           check=True, capture_output=True)
            for name, cmd in commands(os.path.join(tmp, "warm.geojson"), request).items():
                run(tree, cmd)
        speed0, load0 = machine_speed(), os.getloadavg()
        times: dict[tuple[str, str], list[tuple[float, float]]] = {}
        for name in commands("", request):
            for _ in range(args.repeats):
                for label, tree in trees.items():
                    out = os.path.join(tmp, f"{label}.geojson")
                    times.setdefault((name, label), []).append(run(tree, commands(out, request)[name]))
            if len(trees) == 2:
                same = plan_without_timing(os.path.join(tmp, "before.geojson")) == \
                    plan_without_timing(os.path.join(tmp, "after.geojson"))
                times[(name, "same plan")] = [(float(same), 0.0)]
        load1, speed1 = os.getloadavg(), machine_speed()
    lines += [f"Whole `pde-search plan ... --quiet` (warm numba cache, bytecode written), wall and CPU time in s over "
              f"{args.repeats} runs each" + (", before and after alternately" if len(trees) == 2 else "") + ".", "",
              "| command | " + " | ".join(f"{label}: wall best | median | CPU best" for label in trees) +
              (" | same plan |" if len(trees) == 2 else ""),
              "|---|" + "---|---|---|" * len(trees) + ("---|" if len(trees) == 2 else "")]
    for name in commands("", ""):
        row = f"| `{name}` | " + " | ".join(
            f"{min(w for w, _ in times[(name, label)]):.3f} | {statistics.median(w for w, _ in times[(name, label)]):.3f} | "
            f"{min(c for _, c in times[(name, label)]):.3f}" for label in trees)
        if len(trees) == 2:
            row += " | " + ("yes" if times[(name, "same plan")][0][0] else "NO") + " |"
        lines.append(row)
    lines += ["", f"Load average (1/5/15 min) before the timings: {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f}, "
              f"after: {load1[0]:.2f} / {load1[1]:.2f} / {load1[2]:.2f}. Machine speed (`machine_speed_us`, us per J, "
              f"one thread / all threads; lower is faster) before: {speed0[0]:.1f} / {speed0[1]:.1f}, after: "
              f"{speed1[0]:.1f} / {speed1[1]:.1f}."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
