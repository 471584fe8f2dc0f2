"""``pde-search`` command line: plan a preset, list presets, serve the API, export files."""
from __future__ import annotations

import argparse
import json
import sys
import time

from .errors import InvalidParameter

#: the optimisers' names, as registered in ``pde_search.optimizers.ALGORITHMS``; listed here so that
#: ``--help`` and ``scenarios`` start without importing numba (tests/test_cli.py checks they agree)
ALGORITHM_NAMES = ("de", "expanding_square", "ga", "gsk", "gwo", "parallel_track", "pde", "pde_seeded", "pso")


class ProgressBar:
    """A one-line progress bar on stderr: iteration, best detection probability."""

    def __init__(self, stream=sys.stderr, width: int = 30):
        self.stream, self.width, self.t0 = stream, width, time.perf_counter()
        self.last = -1.0

    def __call__(self, progress) -> None:
        now = time.perf_counter()
        final = progress.iteration >= progress.iterations
        if not final and now - self.last < 0.1:  # at most ~10 updates a second
            return
        self.last = now
        total = max(progress.iterations, 1)
        done = int(self.width * progress.iteration / total)
        bar = "#" * done + "-" * (self.width - done)
        self.stream.write(
            f"\r[{bar}] {progress.iteration}/{progress.iterations}  best J={progress.best_fitness:.6f}  "
            f"{time.perf_counter() - self.t0:6.1f} s"
        )
        if final:
            self.stream.write("\n")
        self.stream.flush()


def _cmd_plan(args) -> int:
    from .geojson import plan_geojson
    from .planner import make_plan
    from .presets import get_preset

    preset = get_preset(args.scenario)
    problem = preset.problem(sigma_fraction=args.sigma_fraction, cell_m=args.cell_m)
    if args.looks is not None:
        problem = problem.with_(looks=args.looks)
    bar = None if args.quiet else ProgressBar()
    plan = make_plan(problem, preset.frame, algorithm=args.algorithm, population=args.population,
                     iterations=args.iterations, seed=args.seed, callback=bar, threads=args.threads)
    doc = plan_geojson(plan)
    text = json.dumps(doc, indent=None if args.compact else 1)
    if args.out == "-":
        sys.stdout.write(text + "\n")
    else:
        with open(args.out, "w") as f:
            f.write(text + "\n")
    r = plan.result
    print(f"scenario {preset.name}: J={r.fitness:.6f} algorithm={r.algorithm} seed={r.seed} "
          f"evaluations={r.evaluations} time={r.elapsed_s:.2f} s -> {args.out}", file=sys.stderr)
    return 0


def _cmd_scenarios(args) -> int:
    from .presets import PRESETS

    if args.json:
        print(json.dumps([p.summary() for p in PRESETS.values()], indent=1))
        return 0
    for p in PRESETS.values():
        print(f"{p.name:>10}  {p.description}")
    return 0


def _cmd_serve(args) -> int:
    from app.serve import serve  # the service lives beside the core

    return serve(host=args.host, port=args.port, workers=args.workers)


def _cmd_export(args) -> int:
    from .flight.export import render

    with open(args.plan) as f:
        doc = json.load(f)
    content, _media_type = render(doc, args.format, autopilot=args.autopilot)
    if args.out == "-":
        sys.stdout.write(content)
    else:
        with open(args.out, "w") as f:
            f.write(content)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .presets import PRESETS

    ap = argparse.ArgumentParser(prog="pde-search", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="plan a search path for a preset and write its GeoJSON")
    p.add_argument("--scenario", required=True, choices=list(PRESETS), help="paper scenario 1..6 or 'experiment'")
    p.add_argument("--sigma-fraction", type=float, default=None,
                   help="initial belief sigma as a fraction of the map side (default 0.5; experiment 0.25)")
    p.add_argument("--algorithm", default="pde", choices=ALGORITHM_NAMES)
    p.add_argument("--population", type=int, default=500)
    p.add_argument("--iterations", type=int, default=100)
    p.add_argument("--seed", type=int, default=None, help="random seed (recorded in the plan; random if omitted)")
    p.add_argument("--cell-m", type=float, default=1.0, help="grid cell side in metres (default 1)")
    p.add_argument("--looks", type=int, default=None,
                   help="number of looks N, overriding the preset's (e.g. 1500 for a 25-minute sortie at 1 s)")
    p.add_argument("--threads", type=int, default=None, help="planner threads (default: all cores)")
    p.add_argument("--out", required=True, help="output GeoJSON file, or - for stdout")
    p.add_argument("--compact", action="store_true", help="write JSON without indentation")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_plan)

    s = sub.add_parser("scenarios", help="list the presets")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_scenarios)

    v = sub.add_parser("serve", help="run the API and a worker on the embedded defaults (SQLite, local worker)")
    v.add_argument("--host", default=None, help="bind address (default from settings: 127.0.0.1)")
    v.add_argument("--port", type=int, default=None, help="port (default from settings: 8000)")
    v.add_argument("--workers", type=int, default=None, help="worker processes (default from settings)")
    v.set_defaults(func=_cmd_serve)

    e = sub.add_parser("export", help="convert a plan GeoJSON into a ground-station or mapping file")
    e.add_argument("plan", help="plan GeoJSON file")
    e.add_argument("--format", required=True, choices=["plan", "waypoints", "gpx", "kml"],
                   help="plan: QGroundControl .plan JSON; waypoints: Mission Planner text (QGC WPL 110); "
                        "gpx: GPX 1.1 waypoints, route and track; kml: KML 2.2 path, looks and footprints")
    e.add_argument("--autopilot", default="px4", choices=["px4", "ardupilot"],
                   help="mission flavour for plan/waypoints: px4 (waypoint yaw, gimbal manager) or "
                        "ardupilot (home item, CONDITION_YAW per look, DO_MOUNT_CONTROL); default px4")
    e.add_argument("--out", default="-", help="output file (default stdout)")
    e.set_defaults(func=_cmd_export)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args) or 0
    except InvalidParameter as exc:
        print(f"pde-search: invalid {exc.field}: {exc.reason}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\npde-search: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
