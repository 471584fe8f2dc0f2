"""Where one ``pde-search plan`` command's wall time goes: imports, request validation, evaluator
set-up (numba's first cached kernel included), the optimiser, the flight prediction, the GeoJSON,
the JSON text and the write.

Runs the command in this process with wall-clock marks at the stage boundaries (the stages'
functions are wrapped, nothing else changes) and prints one line per stage. Pass the plan's
arguments as to ``pde-search plan``:

    .venv/bin/python bench/plan_timeline.py --scenario 1 --algorithm pde --seed 1 --out /tmp/p.geojson --quiet

Times are one run's; this machine's speed drifts (bench/ab.py), so compare stages within a run.
"""
from __future__ import annotations

import sys
import time

T0 = time.perf_counter()
MARKS: list[tuple[str, float]] = []


def mark(name: str) -> None:
    MARKS.append((name, time.perf_counter() - T0))


def wrap(module, name: str, before: str | None, after: str) -> None:
    """Mark ``before`` (when given) as ``module.name`` is called, ``after`` as it returns."""
    inner = getattr(module, name)

    def wrapped(*a, **k):
        if before:
            mark(before)
        out = inner(*a, **k)
        mark(after)
        return out

    setattr(module, name, wrapped)


def main(argv: list[str]) -> int:
    import pde_search.cli as cli  # what the command imports before it reads its arguments
    import pde_search.geojson as geojson
    import pde_search.planner as planner

    mark("imports (numpy, numba, pyproj, the planner)")
    wrap(cli, "job_from_request", None, "request validation (the plan schema)")
    evaluator_cls = planner.FastEvaluator

    class MarkedEvaluator(evaluator_cls):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            mark("evaluator set-up (belief, numba's first kernel)")

    planner.FastEvaluator = MarkedEvaluator
    wrap(planner, "predict_flight", "optimiser", "flight prediction")
    wrap(geojson, "plan_geojson", None, "GeoJSON document")
    wrap(cli, "_write_out", "JSON text", "write")
    code = cli.main(["plan", *argv])
    previous = 0.0
    for name, t in MARKS:
        print(f"{t:7.3f} s  (+{t - previous:6.3f})  {name}")
        previous = t
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
