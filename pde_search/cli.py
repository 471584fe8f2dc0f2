"""``pde-search`` command line: plan a preset, list presets, serve the API, export files."""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import NoReturn

from .errors import InvalidParameter
from .requests.validate import RequestErrors, job_from_request

#: the optimisers' names, as registered in ``pde_search.optimizers.ALGORITHMS``; listed here so that
#: ``--help`` and ``scenarios`` start without importing numba (tests/test_cli.py checks they agree)
ALGORITHM_NAMES = ("de", "expanding_square", "flyable_pde", "ga", "gsk", "gwo", "parallel_track", "pde", "pde_seeded",
                   "pso")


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


class Interrupted(Exception):
    """Ctrl-C during planning: the optimiser stopped at the end of an iteration."""


def _check_out(path: str) -> None:
    """Fail before any work when ``--out`` cannot be written (missing or read-only folder, a folder)."""
    if path == "-":
        return
    p = Path(path)
    if p.is_dir():
        raise InvalidParameter("--out", f"{path} is a folder; give a file name, e.g. {p / 'plan.geojson'}")
    folder = p.parent
    if not folder.exists():
        raise InvalidParameter("--out", f"folder {folder} does not exist (create it first: mkdir -p {folder})")
    if not folder.is_dir():
        raise InvalidParameter("--out", f"{folder} is not a folder")
    try:  # the real test: create (and remove) a file next to the output
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".pde-search-", suffix=".tmp"):
            pass
        if p.exists() and not os.access(p, os.W_OK):
            raise PermissionError(path)
    except OSError as exc:
        raise InvalidParameter("--out", f"cannot write to {path}: {exc.strerror or 'permission denied'}") from None


def _write_out(path: str, text: str) -> None:
    """Write the whole file or nothing (a temporary file renamed over the target)."""
    if path == "-":
        sys.stdout.write(text)
        return
    p = Path(path)
    with tempfile.NamedTemporaryFile("w", dir=p.parent, prefix=f".{p.name}.", suffix=".tmp", delete=False) as f:
        f.write(text)
    os.replace(f.name, p)


#: command-line flags for the common case -> the request field each fills
COORDINATE_FLAGS = {
    "lat": "last_known.lat", "lon": "last_known.lon", "start_lat": "uav.start.lat", "start_lon": "uav.start.lon",
    "area_m": "search_area.width_m", "target_speed": "target.speed_mps", "target_course": "target.course_deg",
    "sigma_m": "target.sigma_m", "last_seen": "last_seen", "altitude": "uav.altitude_m",
    "uav_speed": "uav.max_speed_mps", "looks": "looks", "course_spread": "target.course_spread_deg",
    "course_count": "target.course_count", "speed_count": "target.speed_count",
    "stationary_fraction": "target.stationary_fraction", "diffusion": "target.diffusion_m2ps",
    "endurance": "uav.endurance_s", "reserve": "uav.reserve_s",
}
#: the target's shorthand flags (docs/model.md section 9) -> request field
TARGET_SHORTHAND_FLAGS = {"course_spread": "course_spread_deg", "course_count": "course_count",
                          "speed_count": "speed_count", "stationary_fraction": "stationary_fraction",
                          "diffusion": "diffusion_m2ps"}


def parse_target_speed(text: str) -> float | list[float]:
    """``--target-speed``: a speed (``1.2``) or a range ``LO-HI`` (``0.5-1.5``), m/s."""
    lo, sep, hi = text.strip().partition("-")
    try:
        return [float(lo), float(hi)] if sep and lo else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a speed (m/s) or a range LO-HI: {text!r}") from None


def target_from_flags(args) -> dict:
    """The request's ``target`` of the flags: --target-speed, --target-course (omitted: unknown course when
    moving), --sigma-m and the shorthands (--course-spread, --course-count, --speed-count,
    --stationary-fraction, --diffusion)."""
    target: dict = {"speed_mps": args.target_speed}
    if args.target_course is not None:
        target["course_deg"] = args.target_course
    if args.sigma_m is not None:
        target["sigma_m"] = args.sigma_m
    for flag, key in TARGET_SHORTHAND_FLAGS.items():
        if getattr(args, flag, None) is not None:
            target[key] = getattr(args, flag)
    return target
_DURATION = re.compile(r"^\s*(?:(\d+(?:\.\d*)?)\s*h)?\s*(?:(\d+(?:\.\d*)?)\s*(?:m|min))?\s*"
                       r"(?:(\d+(?:\.\d*)?)\s*s?)?\s*$")


def parse_last_seen(text: str) -> float | str:
    """``--last-seen``: seconds (``2400``), a duration (``40min``, ``1h30m``, ``90s``) or an ISO 8601 time."""
    m = _DURATION.match(text)
    if m and any(m.groups()):
        h, mins, secs = (float(g) if g else 0.0 for g in m.groups())
        return h * 3600 + mins * 60 + secs
    return text  # an ISO time: checked with the request


def _request_from_flags(args) -> dict:
    missing = [f"--{k.replace('_', '-')}" for k in ("lat", "lon", "start_lat", "start_lon") if getattr(args, k) is None]
    if missing:
        raise InvalidParameter(missing[0], "required with --lat/--lon (the last known position): give "
                                           + ", ".join(missing))
    height = args.area_height_m if args.area_height_m is not None else args.area_m
    req: dict = {
        "last_known": {"lat": args.lat, "lon": args.lon},
        "search_area": {"center": {"lat": args.lat, "lon": args.lon}, "width_m": args.area_m, "height_m": height},
        "target": target_from_flags(args),
        "uav": {"start": {"lat": args.start_lat, "lon": args.start_lon}},
    }
    if args.name is not None:
        req["name"] = args.name
    if args.altitude is not None:
        req["uav"]["altitude_m"] = args.altitude
    if args.uav_speed is not None:
        req["uav"]["max_speed_mps"] = args.uav_speed
    if args.looks is not None:
        req["looks"] = args.looks
    if args.last_seen is not None:
        req["last_seen"] = parse_last_seen(args.last_seen)
    return req


def _apply_overrides(req: dict, args) -> dict:
    """--algorithm/--population/--iterations/--seed/--coarse-cell-m/--fine-iterations/--cell-m, when given,
    override the request's."""
    opt = dict(req.get("optimizer") or {})
    for flag, key in (("algorithm", "algorithm"), ("population", "population"), ("iterations", "iterations"),
                      ("seed", "seed"), ("coarse_cell_m", "coarse_cell_m"), ("fine_iterations", "fine_iterations")):
        if getattr(args, flag) is not None:
            opt[key] = getattr(args, flag)
    req = dict(req)
    if opt:
        req["optimizer"] = opt
    if args.cell_m is not None:
        req["grid"] = {**(req.get("grid") or {}), "cell_m": args.cell_m}
    if args.sigma_fraction is not None:
        req["sigma_fraction"] = args.sigma_fraction
    wind = {k: getattr(args, a) for k, a in (("speed_mps", "wind_speed"), ("from_deg", "wind_from"),
                                              ("gust_mps", "gust")) if getattr(args, a, None) is not None}
    if wind:  # --wind-speed/--wind-from/--gust over the request's wind
        req["wind"] = {**(req.get("wind") or {}), **wind}
    battery = {k: getattr(args, a) for k, a in (("endurance_s", "endurance"), ("reserve_s", "reserve"))
               if getattr(args, a, None) is not None}
    if battery:  # --endurance/--reserve over the request's uav
        if "uav" not in req:
            raise InvalidParameter("--endurance" if "endurance_s" in battery else "--reserve",
                                   "only for a search by coordinates (--lat/--lon, --request, --caltopo), not a "
                                   "preset scenario")
        req["uav"] = {**req["uav"], **battery}
    if getattr(args, "min_clearance", None) is not None:
        if not isinstance(req.get("uav"), dict):
            raise InvalidParameter("--min-clearance", "needs a request with a uav (a preset's is fixed: 20 m)")
        req["uav"] = {**req["uav"], "min_clearance_m": args.min_clearance}
    return req


def _plan_until_done_or_interrupted(args, plan):
    """``plan(ctx)`` (a job kind's plan, :mod:`pde_search.jobs`) with Ctrl-C as a cancel: the planner stops at
    the end of the iteration in progress (a KeyboardInterrupt raised inside numba's compiled code would surface
    as a SystemError); progress on a bar unless --quiet, --threads as the planner's threads."""
    from .jobs import Context
    from .optimizers import Cancelled
    from .warmup import CompileNotice

    stop = threading.Event()

    def on_sigint(_signum, _frame):
        if stop.is_set():
            raise KeyboardInterrupt  # a second Ctrl-C: quit now
        stop.set()

    previous = signal.signal(signal.SIGINT, on_sigint) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        with CompileNotice() as notice:  # a first run compiles the planner: say so, then plan
            bar = None if args.quiet else ProgressBar()
            callback = None if bar is None else (lambda p: (notice.planning(), bar(p)))
            return plan(Context(callback=callback, cancel=stop.is_set, threads=args.threads))
    except Cancelled:
        raise Interrupted() from None
    except SystemError as exc:  # numba's dispatcher wraps an exception raised while it ran
        if stop.is_set() or isinstance(exc.__context__, KeyboardInterrupt) or isinstance(exc.__cause__,
                                                                                        KeyboardInterrupt):
            raise Interrupted() from None
        raise
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _cmd_plan(args) -> int:
    _check_out(args.out)  # before any work
    sources = [n for n, v in (("--scenario", args.scenario), ("--request", args.request), ("--lat", args.lat),
                              ("--caltopo", args.caltopo)) if v is not None]
    if len(sources) != 1:
        raise InvalidParameter("plan", "give exactly one of --scenario NAME, --request FILE.json, --caltopo "
                                       "MAP.json, or --lat/--lon with the search's coordinates (got "
                                       f"{', '.join(sources) or 'none'})")
    if args.request is not None:
        req = _read_request(args.request)
    elif args.caltopo is not None:
        req = _request_from_caltopo(args)
    elif args.lat is not None:
        req = _request_from_flags(args)
    else:
        req = {"scenario": args.scenario}
        if args.last_seen is not None:
            req["last_seen"] = parse_last_seen(args.last_seen)
        if args.looks is not None:
            req["looks"] = args.looks
    if args.dem is not None:  # the DEM itself first: its errors name --dem
        from .terrain import Dem

        Dem(args.dem, field="--dem")
    job = job_from_request(_apply_overrides(req, args), dem=args.dem)
    label = (f"plan {job.name!r}" if job.name else f"scenario {req['scenario']}" if "scenario" in req else "plan")

    from . import jobs

    if job.kind == jobs.FLEET and args.after:
        raise InvalidParameter("--after", "a fleet request cannot be a later sortie of a search yet: plan the "
                                          "fleet without --after")
    if len(job.problem.scenarios) > 1 and args.after:
        raise InvalidParameter("--after", "a mixture of scenarios cannot be a later sortie of a search yet: give "
                                          "target.speed_mps with course_deg (docs/model.md section 9)")
    if job.problem.regions and args.after:
        raise InvalidParameter("--after", "a prior of regions cannot be a later sortie of a search yet: plan it as "
                                          "a first sortie, without --after (docs/model.md section 11)")
    kind = jobs.get(jobs.SORTIE if args.after else job.kind)  # the request's kind; --after: a later sortie
    spec = job.context()  # what the service stores in the plan's spec column
    if args.after:  # a sortie of a search: the earlier sorties' flown looks are its fixed prefix
        from .search.after import earlier_sorties, load_after

        fixed, earlier = earlier_sorties(load_after(args.after), job.frame)
        spec.update(fixed=fixed.to_dict(), search={"sortie": len(earlier) + 1, "earlier": earlier})
    core = jobs.Job(kind.name, job.problem, job.frame, job.algorithm, job.population, job.iterations, job.seed,
                    spec)
    doc = _plan_until_done_or_interrupted(args, lambda ctx: kind.plan(core, ctx))
    _write_out(args.out, json.dumps(doc, indent=None if args.compact else 1) + "\n")
    print(summary_line(label, doc) + kind.describe(doc) + f" -> {args.out}", file=sys.stderr)
    return 0


def _read_caltopo(path: str):
    from .caltopo import read_caltopo

    try:
        with open(path, "rb") as f:
            return read_caltopo(f.read())
    except OSError as exc:
        raise InvalidParameter("--caltopo", f"cannot read {path}: {exc.strerror}") from None


def _request_from_caltopo(args) -> dict:
    """``plan --caltopo MAP.json``: the request of a CalTopo map (area, last known position, start), with the
    coordinate flags that were given (--start-lat/--start-lon, --altitude, --looks, ...) over its defaults."""
    from .caltopo import plan_request

    m = _read_caltopo(args.caltopo)
    if (args.start_lat is None) != (args.start_lon is None):
        raise InvalidParameter("--start-lat" if args.start_lat is None else "--start-lon",
                               "give both --start-lat and --start-lon (or neither: the map's launch marker)")
    start = (args.start_lat, args.start_lon) if args.start_lat is not None else None
    req = plan_request(m, start=start, name=args.name)
    if args.target_speed or args.target_course:
        req["target"] = {"speed_mps": args.target_speed, "course_deg": args.target_course}
    if args.sigma_m is not None:
        req.setdefault("target", {})["sigma_m"] = args.sigma_m
    for flag, key in (("altitude", "altitude_m"), ("uav_speed", "max_speed_mps")):
        if getattr(args, flag) is not None:
            req["uav"][key] = getattr(args, flag)
    if args.looks is not None:
        req["looks"] = args.looks
    if args.last_seen is not None:
        req["last_seen"] = parse_last_seen(args.last_seen)
    titles = ", ".join(s.title for s in m.segments)
    print(f"pde-search: CalTopo map: {len(m.segments)} segments ({titles}); last known position "
          f"{m.last_known.title or 'marker'} ({m.last_known.lat:.6f}, {m.last_known.lon:.6f}); UAV start "
          f"({req['uav']['start']['lat']:.6f}, {req['uav']['start']['lon']:.6f}); search area "
          f"{req['search_area']['width_m']} m x {req['search_area']['height_m']} m", file=sys.stderr)
    for note in m.notes:
        print(f"pde-search: note: {note}", file=sys.stderr)
    return req


def _read_request(path: str) -> dict:
    try:
        with (sys.stdin if path == "-" else open(path)) as f:
            return json.load(f)
    except OSError as exc:
        raise InvalidParameter("--request", f"cannot read {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InvalidParameter("--request", f"{path} is not valid JSON: {exc}") from None


def _sortie_words(m: dict) -> str:
    """", sortie 412 s take-off to landing (transit 48 s; endurance 600 s, 188 s left)" of plan.mission."""
    if m.get("total_s") is None:  # a fleet's or an older plan's mission
        return ""
    parts = [f"transit {m['transit_s']:.0f} s"] if m.get("transit_s") else []
    if m.get("endurance_s") is not None:
        parts.append(f"endurance {m['endurance_s']:g} s, {m['endurance_left_s']:.0f} s left")
    return f", sortie {m['total_s']:.0f} s take-off to landing" + (f" ({'; '.join(parts)})" if parts else "")


def summary_line(label: str, doc: dict) -> str:
    """The one-line summary of a plan: J in flight (and the paper's idealised J), the mission, the run."""
    p = doc["plan"]
    ideal = p.get("detection_probability_ideal")
    m = p["mission"]
    return (f"{label}: J={p['detection_probability']:.6f} in flight"
            + (f" (idealised {ideal:.6f})" if ideal is not None else "")
            + f", {m['looks']} looks, {m['legs']} legs, mission {m['duration_s']:.1f} s (budget {m['budget_s']:g} s)"
            + _sortie_words(m)
            + f"; algorithm={p['algorithm']} seed={p['seed']} evaluations={p['evaluations']} "
            f"time={p['elapsed_s']:.2f} s")


def _cmd_scenarios(args) -> int:
    from .presets import PRESETS

    if args.json:
        print(json.dumps([p.summary() for p in PRESETS.values()], indent=1))
        return 0
    for p in PRESETS.values():
        print(f"{p.name:>10}  {p.description}")
    return 0


def _cmd_warm_up(args) -> int:
    """Compile every kernel a plan uses into numba's cache (the install step; see pde_search.warmup)."""
    import numba

    from .warmup import ProgressLine, default_jobs, warm_up

    jobs = args.jobs if args.jobs is not None else default_jobs()
    report = warm_up(jobs=jobs, progress=ProgressLine())
    where = numba.config.CACHE_DIR
    if report.compiled:
        print(f"pde-search: planner compiled: {report.compiled} kernels compiled, {report.done - report.compiled} "
              f"were cached, in {report.elapsed_s:.1f} s ({jobs} process{'es' if jobs > 1 else ''}; cache {where})",
              file=sys.stderr)
    else:
        print(f"pde-search: planner compiled already: {report.done} kernels in the cache ({where}), checked in "
              f"{report.elapsed_s:.1f} s", file=sys.stderr)
    if report.missing:
        print(f"pde-search: warm-up: {len(report.missing)} kernels not compiled by any warm-up task (they compile "
              f"at their first use): {', '.join(report.missing)}", file=sys.stderr)
    return 0


def _cmd_serve(args) -> int:
    from app.serve import serve  # the service lives beside the core

    return serve(host=args.host, port=args.port, workers=args.workers)


def _cmd_export(args) -> int:
    from .flight.export import render

    with open(args.plan) as f:
        doc = json.load(f)
    options: dict = {}
    if args.format == "wpml":
        options["drone"] = args.drone
    elif args.drone is not None:
        raise InvalidParameter("--drone", "only for --format wpml (the DJI model)")
    if (args.caltopo is not None or args.looks is not None) and args.format != "caltopo":
        raise InvalidParameter("--caltopo" if args.caltopo is not None else "--looks", "only for --format caltopo")
    if args.caltopo is not None:
        options["segments"] = _read_caltopo(args.caltopo).segments
    if args.looks is not None:
        from .search.after import load_after

        options["looks"] = load_after([args.looks])[0][1]
    content, _media_type = render(doc, args.format, autopilot=args.autopilot, **options)
    if isinstance(content, bytes):
        if args.out == "-":
            sys.stdout.buffer.write(content)
        else:
            with open(args.out, "wb") as f:
                f.write(content)
    elif args.out == "-":
        sys.stdout.write(content)
    else:
        with open(args.out, "w") as f:
            f.write(content)
    return 0


def _cmd_flown(args) -> int:
    from .search.after import flown_command

    return flown_command(args)


def _cmd_looks(args) -> int:
    from .flight.logs.cli import looks_command

    return looks_command(args)

def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("pde-search")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree without an install
        return "unknown"


class _VersionAction(argparse.Action):
    """``--version``, as argparse's, but the installed version is looked up only when asked for:
    importlib.metadata's scan of site-packages cost ~20-30 ms of every command."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        parser._print_message(f"pde-search {_version()}\n", sys.stdout)
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from .presets import PRESETS

    ap = argparse.ArgumentParser(prog="pde-search", description=__doc__)
    ap.add_argument("--version", action=_VersionAction)
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("plan", help="plan a search path and write its GeoJSON",
                       description="Plan a search path: for a preset (--scenario), for the JSON of a POST /plans "
                                   "request (--request), or for coordinates given as flags (--lat/--lon ...).")
    p.add_argument("--scenario", default=None, choices=list(PRESETS), help="paper scenario 1..6 or 'experiment'")
    p.add_argument("--request", default=None, metavar="FILE.json",
                   help="a POST /plans request body (same fields, defaults and checks as the API; - for stdin)")
    p.add_argument("--caltopo", default=None, metavar="MAP.json",
                   help="a CalTopo/SARTopo map's GeoJSON export: the segments' bounding box is the search area, "
                        "the LKP marker the last known position, a 'launch' marker the UAV start (or "
                        "--start-lat/--start-lon), the segments with a POA the prior's regions; the coordinate "
                        "flags given override the rest")
    c = p.add_argument_group("a search by coordinates (the common case of --request)")
    c.add_argument("--lat", type=float, default=None, help="last known position, latitude (degrees)")
    c.add_argument("--lon", type=float, default=None, help="last known position, longitude (degrees)")
    c.add_argument("--start-lat", type=float, default=None, help="UAV start, latitude (degrees)")
    c.add_argument("--start-lon", type=float, default=None, help="UAV start, longitude (degrees)")
    c.add_argument("--area-m", type=float, default=200.0,
                   help="side of the square search area centred on the last known position (m, default 200)")
    c.add_argument("--area-height-m", type=float, default=None, help="north-south side if not square (m)")
    c.add_argument("--target-speed", type=parse_target_speed, default=0.0,
                   help="person's drift speed (m/s, default 0), or a range LO-HI (e.g. 0.5-1.5: --speed-count speeds)")
    c.add_argument("--target-course", type=float, default=None,
                   help="drift course, compass degrees; omitted with a moving target: unknown (--course-count "
                        "courses round the compass, default 8)")
    c.add_argument("--course-spread", type=float, default=None,
                   help="a fan of courses this wide (degrees) centred on --target-course; 360: unknown course")
    c.add_argument("--course-count", type=int, default=None, help="course hypotheses of an unknown course or a fan")
    c.add_argument("--speed-count", type=int, default=None, help="speed hypotheses of a speed range (default 3)")
    c.add_argument("--stationary-fraction", type=float, default=None,
                   help="probability that the person stays put (a speed-0 scenario), e.g. 0.2")
    c.add_argument("--diffusion", type=float, default=None,
                   help="random-walk growth of the belief, m^2/s: sigma^2 + 2 D t (t since last seen)")
    c.add_argument("--sigma-m", type=float, default=None, help="belief sigma (m; default 25%% of the area side)")
    c.add_argument("--last-seen", default=None,
                   help="time since last seen at take-off: seconds, 40min, 1h30m, or an ISO 8601 time with a zone")
    c.add_argument("--altitude", type=float, default=None, help="UAV altitude (m, default 6.5)")
    c.add_argument("--uav-speed", type=float, default=None, help="UAV max speed (m/s, default 5)")
    p.add_argument("--looks", type=int, default=None,
                   help="number of looks N (default: the preset's, or 30); e.g. 1500 for a 25-minute sortie at 1 s")
    p.add_argument("--endurance", type=float, default=None,
                   help="usable flight time on a full battery (s): the whole sortie (climb, transit, search, return, "
                        "landing) fits it less --reserve, and --looks defaults to what the time left takes")
    p.add_argument("--reserve", type=float, default=None,
                   help="flight time to land with (s; only with --endurance; default 20%% of it)")
    c.add_argument("--name", default=None, help="a label for the plan")
    p.add_argument("--sigma-fraction", type=float, default=None,
                   help="initial belief sigma as a fraction of the map side (default 0.5; experiment 0.25)")
    p.add_argument("--algorithm", default=None, choices=ALGORITHM_NAMES,
                   help="default flyable_pde (plans what the vehicle will really fly); pde and the others are the "
                        "paper's, scored on its idealised vehicle")
    p.add_argument("--population", type=int, default=None, help="default 500")
    p.add_argument("--iterations", type=int, default=None, help="default 100")
    p.add_argument("--seed", type=int, default=None, help="random seed (recorded in the plan; random if omitted)")
    p.add_argument("--cell-m", type=float, default=None, help="grid cell side in metres (default 1)")
    p.add_argument("--coarse-cell-m", type=float, default=None,
                   help="score all but the last --fine-iterations iterations on cells of this side (m, >= --cell-m); "
                        "the plan and its J stay --cell-m's. E.g. --cell-m 0.25 --coarse-cell-m 1: about half the "
                        "time; J within noise for pde, 0.6 %% lower for flyable_pde (bench/results/coarse_to_fine.md)")
    p.add_argument("--fine-iterations", type=int, default=None,
                   help="with --coarse-cell-m: the last iterations, on --cell-m (default 10)")
    p.add_argument("--wind-speed", type=float, default=None,
                   help="wind at the flight altitude (m/s, default 0: calm); the plan is flown and scored in it")
    p.add_argument("--wind-from", type=float, default=None,
                   help="compass direction the wind blows FROM (degrees in [0, 360), 90 = from the east)")
    p.add_argument("--gust", type=float, default=None,
                   help="gusts above --wind-speed (m/s): a margin in the headway check, not in the path")
    p.add_argument("--dem", default=None, metavar="PATH",
                   help="a DEM (GeoTIFF, or a folder of SRTM .hgt tiles; local files only): the plan is refused "
                        "unless the altitude keeps --min-clearance above the highest ground under the area, and "
                        "reports the clearance along its flown track (without: flat ground at take-off height)")
    p.add_argument("--min-clearance", type=float, default=None, metavar="M",
                   help="with --dem: uav.min_clearance_m, the least height above the ground (m, default 20)")
    p.add_argument("--threads", type=int, default=None, help="planner threads (default: all cores)")
    p.add_argument("--after", action="append", default=[], metavar="LOOKS.json",
                   help="a sortie of a search: the looks an earlier sortie flew (pde-search looks/flown --out), "
                        "repeated in sortie order; planned against them (same last-seen time)")
    p.add_argument("--out", required=True, help="output GeoJSON file, or - for stdout")
    p.add_argument("--compact", action="store_true", help="write JSON without indentation")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_plan)

    s = sub.add_parser("scenarios", help="list the presets")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=_cmd_scenarios)

    w = sub.add_parser("warm-up", help="compile the planner's kernels now (the install does; else the first plan)",
                       description="Compile every numba kernel the planners and flight models use into numba's "
                                   "on-disk cache, so that the first plan and a new worker start at once. Run once "
                                   "per install (make install does); a no-op, in seconds, when they are cached.")
    w.add_argument("--jobs", type=int, default=None,
                   help="compiling processes (default: the cores, at most 3)")
    w.set_defaults(func=_cmd_warm_up)

    v = sub.add_parser("serve", help="run the API and a worker on the embedded defaults (SQLite, local worker)")
    v.add_argument("--host", default=None, help="bind address (default from settings: 127.0.0.1)")
    v.add_argument("--port", type=int, default=None, help="port (default from settings: 8000)")
    v.add_argument("--workers", type=int, default=None, help="worker processes (default from settings)")
    v.set_defaults(func=_cmd_serve)

    e = sub.add_parser("export", help="convert a plan GeoJSON into a ground-station or mapping file")
    e.add_argument("plan", help="plan GeoJSON file")
    e.add_argument("--format", required=True, choices=["plan", "waypoints", "gpx", "kml", "wpml", "litchi", "caltopo"],
                   help="plan: QGroundControl .plan JSON; waypoints: Mission Planner text (QGC WPL 110); "
                        "gpx: GPX 1.1 waypoints, route and track; kml: KML 2.2 path, looks and footprints; "
                        "wpml: DJI Pilot 2 mission (.kmz, WPML); litchi: Litchi mission CSV; caltopo: the sortie "
                        "as GeoJSON for CalTopo/SARTopo (track, coverage, POD per segment)")
    e.add_argument("--drone", default=None, choices=["m30", "m30t", "m3e", "m3t", "m3m"],
                   help="wpml: the DJI model (Matrice 30 / 30T, Mavic 3 Enterprise / Thermal / Multispectral); "
                        "default m30t")
    e.add_argument("--caltopo", default=None, metavar="MAP.json",
                   help="caltopo: the CalTopo map (GeoJSON export) whose segments get the sortie's POD "
                        "(default: the plan's search area)")
    e.add_argument("--looks", default=None, metavar="LOOKS.json",
                   help="caltopo: the looks really flown (pde-search looks --out) instead of the plan's")
    e.add_argument("--autopilot", default="px4", choices=["px4", "ardupilot"],
                   help="mission flavour for plan/waypoints: px4 (waypoint yaw, gimbal manager) or "
                        "ardupilot (home item, CONDITION_YAW per look, DO_MOUNT_CONTROL); default px4")
    e.add_argument("--out", default="-", help="output file (default stdout)")
    e.set_defaults(func=_cmd_export)

    k = sub.add_parser("looks", help="read a flight log (.tlog, .bin, .ulg, .gpx) into the looks it flew")
    k.add_argument("log", help="flight log file")
    k.add_argument("--plan", required=True, help="the sortie's plan GeoJSON (its frame, camera, altitude, look times)")
    k.add_argument("--last-seen", required=True, help="when the person was last seen, ISO 8601 with a UTC offset")
    k.add_argument("--start", default=None, help="the sortie's mission start, ISO 8601 (default: last seen + the "
                                                 "plan's t_start_s); planned look k is at start + k dt")
    k.add_argument("--vehicle", type=int, default=0, help="vehicle index of the looks (default 0)")
    k.add_argument("--allow-truncated", action="store_true",
                   help="read a log cut inside a record (power loss) up to its last whole record")
    k.add_argument("--out", default=None, help="write the looks (Looks.to_dict + the report) to this JSON file")
    k.set_defaults(func=_cmd_looks)

    f = sub.add_parser("flown", help="a sortie flown as planned: its plan's predicted looks, for plan --after")
    f.add_argument("plan", help="the sortie's plan GeoJSON")
    f.add_argument("--out", required=True, help="looks JSON file (as pde-search looks --out), or - for stdout")
    f.set_defaults(func=_cmd_flown)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args) or 0
    except InvalidParameter as exc:
        print(f"pde-search: invalid {exc.field}: {exc.reason}", file=sys.stderr)
        return 2
    except RequestErrors as exc:
        for field, msg in exc.errors:
            print(f"pde-search: invalid {field}: {msg}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Interrupted):
        print("\npde-search: interrupted", file=sys.stderr)
        return 130


def exit_now(code: int) -> NoReturn:
    """End the process with ``code`` once the command is done, without the interpreter's teardown.

    A planning process holds ~120,000 objects (numba's typing and code libraries, numpy, pyproj):
    freeing them one by one and the final garbage collection took 0.15-0.5 s of every ``pde-search
    plan`` (bench/results/cli_fixed_cost.md), for memory the system takes back at once. The exit
    handlers still run (``atexit``: logging's flush, weakref finalizers, multiprocessing's joins),
    then the standard streams are flushed (a failed flush exits 120, as Python's own exit does). The
    normal exit when another thread still runs (it waits for it) or under a profiler or a tracer
    (``python -m cProfile``, coverage: they write their results after the program's end)."""
    import atexit

    if threading.active_count() > 1 or sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(code)
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (pde-search ... | head), a closed stream
            code = code or 120
    os._exit(code)


def run() -> NoReturn:
    """The ``pde-search`` program (the console script and ``python -m pde_search.cli``): :func:`main` on
    ``sys.argv``, then :func:`exit_now`. Call :func:`main` to run a command inside a process that goes on."""
    exit_now(main())


if __name__ == "__main__":  # pragma: no cover
    run()
