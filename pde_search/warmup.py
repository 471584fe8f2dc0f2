"""Compile the planner's numba kernels ahead of the first plan (``pde-search warm-up``).

Every ``@njit(cache=True)`` kernel is compiled once per source version and machine into
numba's on-disk cache (:mod:`pde_search`); a process afterwards loads it in milliseconds.
A fresh install has an empty cache: compiling everything a worker runs takes about two
minutes of CPU, most of it LLVM optimising the flight models once per kernel that links
them. This module runs tiny representative plans (:data:`TASKS`) that between them compile
every kernel the default planner, the paper's planners, the searches, the fleet planner and
both flight models use:

- in this process, one task after the other (:func:`warm_up` with ``jobs=1``: the worker,
  which needs the kernels loaded in its own process anyway);
- in ``jobs`` child processes sharing the cache (``pde-search warm-up``, the install step of
  the Makefile and the Docker build): tasks start as soon as the kernels they link are in
  the cache, so the two halves of the work run on two cores.

Which tasks run is the job kinds' say (:mod:`pde_search.jobs`: each kind registers the tasks
that compile its kernels; a warm-up runs those of every registered kind, in :data:`TASKS`
order, unless given ``kinds``).

Progress counts *kernels*: the non-inlined ``@njit`` functions of the package's modules
that a plan can call (:func:`kernel_names`), each done once compiled or loaded.
tests/test_warmup.py checks that the tasks leave none of them uncompiled.
"""
from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass, field
from typing import Callable

#: the modules whose kernels the tasks compile (imported first, so the total is known up front)
MODULES = ("pde_search.planner", "pde_search.optimizers", "pde_search.model.posterior", "pde_search.fleet",
           "pde_search.fleet.joint", "pde_search.fleet.encoding", "pde_search.flight.px4",
           "pde_search.flight.arducopter")
#: kernels of those modules that no plan calls (kept out of the count); "module.qualname"
NOT_PLANNED: frozenset[str] = frozenset({
    "pde_search.model.posterior._survival_grid",  # survival_grid: the tests' full-map posterior
})
#: PDE_WARMUP_TRACE=1: a line on stderr as each task starts and ends (to see the schedule)
TRACE = os.environ.get("PDE_WARMUP_TRACE") == "1"



@dataclass
class Progress:
    """Where a warm-up is: ``done`` of ``total`` kernels compiled or loaded, ``compiled`` of
    them compiled here (not found in the cache), the task running, seconds since the start."""

    done: int
    total: int
    compiled: int
    task: str
    elapsed_s: float
    finished: bool = False


@dataclass
class Report:
    total: int
    done: int
    compiled: int
    elapsed_s: float
    missing: list[str] = field(default_factory=list)  # counted kernels no task compiled


# ------------------------------------------------------------------------- the tasks
def _problem():
    from .presets import get_preset

    return get_preset("experiment").problem(cell_m=4.0)


def _tiny_path(problem):
    import numpy as np

    x0, y0 = problem.start_xy
    return (np.array([x0, x0 + 20.0, x0 + 20.0, x0 + 40.0]), np.array([y0, y0, y0 + 20.0, y0 + 20.0]))


def _flight_model(autopilot: str):
    def run(threads):
        from .flight.flown import predict_flight
        from .flight.paths import path_flight_plan
        from .flight.vehicle import vehicle_from_spec

        problem = _problem()
        predict_flight(problem, path_flight_plan(problem, *_tiny_path(problem)), vehicle_from_spec(autopilot))
    return run


def _routes(threads):
    """The flyable planner's route decoder (both autopilots' flight models linked in)."""
    import numpy as np

    from .optimizers.legs import LegEncoding

    enc = LegEncoding(_problem())
    enc.decode(enc.random(np.random.default_rng(0), 1)[0])


def _plan(algorithm: str):
    def run(threads):
        from .planner import make_plan
        from .presets import get_preset

        preset = get_preset("experiment")
        return make_plan(preset.problem(cell_m=4.0), preset.frame, algorithm=algorithm, population=4, iterations=1,
                         seed=0, threads=threads)
    return run


def _mixture(threads):
    """A mixture target (two drift scenarios) planned by the default planner: its per-scenario kernel."""
    from .model.problem import Scenario
    from .planner import make_plan
    from .presets import get_preset

    preset = get_preset("experiment")
    problem = preset.problem(cell_m=4.0)
    sigma = problem.sigma_m
    problem = problem.with_scenarios((Scenario(0.5, sigma, (0.0, 0.0)), Scenario(0.5, sigma, (0.3, 0.0))))
    make_plan(problem, preset.frame, algorithm="flyable_pde", population=4, iterations=1, seed=0, threads=threads)


def _regions(threads):
    """A prior of regions (POA polygons) planned by the default planner: the kernels' grid specialisation
    (pde_search.model.masses: the same kernels compiled for a (ny, nx) mass grid)."""
    from .model.prior import Region
    from .planner import make_plan
    from .presets import get_preset

    preset = get_preset("experiment")
    problem = preset.problem(cell_m=4.0)
    problem = problem.with_(regions=(Region(((4.0, 4.0), (40.0, 4.0), (40.0, 40.0)), 0.6),))
    plan = make_plan(problem, preset.frame, algorithm="flyable_pde", population=4, iterations=1, seed=0,
                     threads=threads)
    make_plan(problem, preset.frame, algorithm="pde", population=4, iterations=1, seed=0, threads=threads,
              fixed=plan.flight.looks)  # the polar genes' kernel, a fixed set and the curve


def _searches(threads):
    """A search's kernels: the outlook of a next sortie, the posterior heat map."""
    from .model.posterior import posterior_heat_map, sortie_outlook

    plan = _plan("pde")(threads)
    sortie_outlook(plan.problem, plan.flight.looks, plan.flight.looks)
    posterior_heat_map(plan.problem, plan.flight.looks)


def _fleet(threads):
    """A tiny two-vehicle fleet with the joint check: the fleet planner's kernels."""
    from .fleet import Deconfliction, FleetSpec, FleetVehicle, plan_fleet

    spec = FleetSpec((FleetVehicle((10.0, 10.0)), FleetVehicle((70.0, 10.0))), Deconfliction(min_separation_m=5.0))
    plan_fleet(_problem(), spec, population=4, iterations=1, seed=0, rounds=0, joint=True, threads=threads)


def _fleet_kernel(keep: str):
    """One of the fleet's population kernels (``keep``: "sep", the separation check of a vehicle
    planned after another; "joint", the joint check), in a process of its own while others compile
    the rest: the population kernels it does not compile are stood in for by stubs here (their
    scores do not matter, only the types the kept kernel is compiled for)."""
    def run(threads):
        import numpy as np

        from .fleet import encoding, joint
        from .optimizers import legs

        rng = np.random.default_rng(0)

        def stub(*args):
            out = args[-1]
            out[:] = rng.uniform(0.0, 0.1, out.shape[0])
            return out

        stubs = [(legs, "_population_flown_j"), (encoding, "_population_flown_j_sep"), (joint, "_population_joint")]
        stubs = [(m, n) for m, n in stubs if not (keep == "sep" and m is encoding or keep == "joint" and m is joint)]
        real = [getattr(m, n) for m, n in stubs]
        for m, n in stubs:
            setattr(m, n, stub)
        try:
            _fleet(threads)
        except Exception:  # a stubbed plan may well be refused: the kept kernel is compiled by then
            pass
        finally:
            for (m, n), f in zip(stubs, real):
                setattr(m, n, f)
    return run


@dataclass(frozen=True)
class Task:
    name: str
    label: str
    run: Callable[[int], object]
    after: tuple[str, ...] = ()  # tasks whose kernels this one links (start once they are cached)
    parallel_only: bool = False  # only a way to split the work between processes


#: in priority order; ``after`` only matters with several processes
TASKS = (
    Task("ardupilot", "ArduCopter flight model", _flight_model("ardupilot")),
    Task("px4", "PX4 flight model", _flight_model("px4")),
    Task("routes", "flyable route decoder", _routes, after=("ardupilot", "px4")),
    Task("flyable", "default planner (flyable_pde)", _plan("flyable_pde"), after=("routes",)),
    Task("fleet_sep", "fleet separation check", _fleet_kernel("sep"), after=("routes",), parallel_only=True),
    Task("fleet_joint", "fleet joint check", _fleet_kernel("joint"), after=("routes",), parallel_only=True),
    Task("mixture", "mixture target (scenarios)", _mixture, after=("flyable",)),
    Task("paper", "paper's planner (pde)", _plan("pde")),
    Task("regions", "prior of regions (POA polygons)", _regions, after=("flyable", "paper")),
    Task("searches", "search outlook and heat map", _searches, after=("paper",)),
    Task("fleet", "fleet planner", _fleet, after=("flyable", "fleet_sep", "fleet_joint")),
)


# ------------------------------------------------------------------------- counting kernels
def _import_modules() -> None:
    import importlib

    for name in MODULES:
        importlib.import_module(name)


def _dispatchers():
    from numba.core.registry import CPUDispatcher

    for modname, mod in list(sys.modules.items()):
        if mod is None or not (modname == "pde_search" or modname.startswith("pde_search.")):
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == modname \
                    and obj.targetoptions.get("inline", "never") != "always":
                yield f"{modname}.{obj.py_func.__qualname__}", obj


def kernel_names() -> set[str]:
    """The kernels a warm-up compiles: every non-inlined @njit function of the package's modules
    that :data:`MODULES` import, but :data:`NOT_PLANNED`."""
    _import_modules()
    return {name for name, _ in _dispatchers() if name not in NOT_PLANNED}


def _in_cache(dispatcher) -> bool:
    """Whether numba's on-disk cache holds code of ``dispatcher`` for this source and this CPU (a
    kernel loaded from the cache is not loaded again for the kernels that link it: the cache, not
    the process, tells which are compiled)."""
    try:
        magic = dispatcher.targetctx.codegen().magic_tuple()
        return any(key[1] == magic for key in dispatcher._cache._cache_file._load_index())
    except Exception:  # another numba's internals: count what this process has
        return bool(dispatcher.overloads)


def cached_kernels() -> set[str]:
    """The package's kernels compiled into the cache (or into this process)."""
    return {name for name, d in _dispatchers() if d.overloads or _in_cache(d)}


class _CompileCounter:
    """Calls ``on_compiled(name)`` for each package kernel numba compiles (not loads) in this process."""

    def __init__(self, on_compiled: Callable[[str], None], on_start: Callable[[str], None] | None = None):
        from numba.core import event

        counter = self

        class Listener(event.Listener):
            def on_start(self, ev):
                if on_start is not None:
                    name = counter._name(ev)
                    if name:
                        on_start(name)

            def on_end(self, ev):
                name = counter._name(ev)
                if name:
                    on_compiled(name)

        self._event = event
        self._listener = Listener()
        event.register("numba:compile", self._listener)

    @staticmethod
    def _name(ev) -> str | None:
        f = ev.data["dispatcher"].py_func
        return f"{f.__module__}.{f.__qualname__}" if f.__module__.startswith("pde_search") else None

    def close(self) -> None:
        self._event.unregister("numba:compile", self._listener)


# ------------------------------------------------------------------------- running
def _order(parallel: bool, kinds: list[str] | tuple[str, ...] | None = None) -> list[Task]:
    """The tasks the job ``kinds`` need (:func:`pde_search.jobs.warm_up_tasks`; None: every registered
    kind), in :data:`TASKS` order, without the split-only ones unless ``parallel``."""
    from .jobs import warm_up_tasks

    wanted = warm_up_tasks(kinds)
    unknown = wanted - {t.name for t in TASKS}
    if unknown:
        raise ValueError(f"job kinds name warm-up tasks that do not exist: {', '.join(sorted(unknown))}")
    tasks = [t for t in TASKS if t.name in wanted and (parallel or not t.parallel_only)]
    names = {t.name for t in tasks}
    return [Task(t.name, t.label, t.run, tuple(a for a in t.after if a in names), t.parallel_only) for t in tasks]


def warm_up(*, jobs: int = 1, threads: int = 1, progress: Callable[[Progress], None] | None = None,
            kinds: list[str] | tuple[str, ...] | None = None) -> Report:
    """Compile (or load) every kernel; ``jobs`` > 1: in that many child processes (the kernels then
    are in the cache, not in this process). ``progress`` is called as kernels get done. ``kinds``:
    the job kinds (:mod:`pde_search.jobs`) whose tasks run (None: every registered kind; the total
    still counts every kernel, so a warm-up of some kinds reports the others' kernels missing)."""
    t0 = time.perf_counter()
    total_names = kernel_names()
    done: set[str] = set()
    compiled: set[str] = set()
    task_label = [""]

    def report(finished=False):
        if progress is not None:
            progress(Progress(len(done & total_names), len(total_names), len(compiled), task_label[0],
                              time.perf_counter() - t0, finished))

    done.update(cached_kernels())
    if jobs <= 1:
        def on_compiled(name):
            done.add(name)
            compiled.add(name)
            report()

        counter = _CompileCounter(on_compiled)
        try:
            for task in _order(parallel=False, kinds=kinds):
                task_label[0] = task.label
                _trace(f"start {task.name}")
                task.run(threads)
                _trace(f"end {task.name}")
                report()
        finally:
            counter.close()
        done.update(cached_kernels())
    else:
        _run_parallel(jobs, threads, done, compiled, task_label, report, kinds)
    task_label[0] = ""
    report(finished=True)
    return Report(len(total_names), len(done & total_names), len(compiled), time.perf_counter() - t0,
                  sorted(total_names - done))


# the child processes: each runs the tasks it is handed, telling the parent what it compiled
_queue = None


def _child_init(queue) -> None:
    global _queue
    _queue = queue
    _CompileCounter(lambda name: queue.put(("compiled", name)))


def _child_run(name: str, threads: int) -> None:
    next(t for t in TASKS if t.name == name).run(threads)


_T0 = time.perf_counter()


def _trace(text: str) -> None:
    if TRACE:
        print(f"warm-up {time.perf_counter() - _T0:7.1f} s: {text}", file=sys.stderr, flush=True)


def _run_parallel(jobs, threads, done, compiled, task_label, report, kinds=None) -> None:
    import multiprocessing as mp
    import queue as queue_mod
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = mp.get_context("spawn")  # no fork of a process that imported numba
    events = ctx.Queue()
    tasks = _order(parallel=True, kinds=kinds)
    finished: set[str] = set()
    running: dict = {}

    def drain():
        while True:
            try:
                _kind, name = events.get_nowait()
            except queue_mod.Empty:
                return
            done.add(name)
            compiled.add(name)
            report()

    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_child_init,
                             initargs=(events,)) as pool:
        pending = list(tasks)
        while pending or running:
            idle = jobs - len(running)
            for task in [t for t in pending if all(a in finished for a in t.after)][:max(idle, 0)]:
                pending.remove(task)
                running[pool.submit(_child_run, task.name, threads)] = task
                _trace(f"start {task.name}")
            task_label[0] = ", ".join(t.label for t in running.values())
            report()
            ready, _ = wait(list(running), timeout=0.5, return_when=FIRST_COMPLETED)
            drain()
            for fut in ready:
                task = running.pop(fut)
                fut.result()  # a failed task raises here
                finished.add(task.name)
                _trace(f"end {task.name}")
        drain()
    done.update(cached_kernels())


# ------------------------------------------------------------------------- the CLI's lines
class ProgressLine:
    """``compiling the planner, first install only: k/n kernels`` on ``stream``: rewritten in place
    on a terminal, else a line every ``every_s`` seconds. Nothing until a kernel is compiled."""

    def __init__(self, stream=None, every_s: float = 5.0, prefix: str = "compiling the planner, first install only"):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s, self.prefix = every_s, prefix
        self.last_line = -1e9
        self.shown = False

    def __call__(self, p: Progress) -> None:
        if not p.compiled and not self.shown:
            return
        text = f"{self.prefix}: {p.done}/{p.total} kernels ({p.elapsed_s:.0f} s)"
        if self.tty:
            self.stream.write("\r" + text + ("\n" if p.finished else ""))
        elif p.finished or time.monotonic() - self.last_line >= self.every_s:
            self.last_line = time.monotonic()
            self.stream.write(text + "\n")
        self.shown = True
        self.stream.flush()


class CompileNotice:
    """For a command about to plan: says on ``stream``, when numba starts compiling one of the
    package's kernels (a fresh install, or sources changed since the last run), that the first
    run compiles, then how long it took once the planner starts iterating (:meth:`planning`)."""

    def __init__(self, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.t0: float | None = None
        self.count = 0
        self.reported = False
        self._counter = None

    def __enter__(self) -> "CompileNotice":
        self._counter = _CompileCounter(self._compiled, on_start=self._started)
        return self

    def __exit__(self, *exc) -> None:
        self._counter.close()
        self.planning()

    def _started(self, _name: str) -> None:
        if self.t0 is None:
            self.t0 = time.perf_counter()
            self.stream.write("pde-search: compiling the planner for this machine (first run only: the compiled "
                              "kernels are cached; `pde-search warm-up` compiles them ahead), then planning\n")
            self.stream.flush()

    def _compiled(self, _name: str) -> None:
        self.count += 1

    def planning(self) -> None:
        """The planner runs: report the compile, once."""
        if self.t0 is not None and not self.reported:
            self.reported = True
            self.stream.write(f"pde-search: compiled {self.count} kernels in {time.perf_counter() - self.t0:.1f} s\n")
            self.stream.flush()


def default_jobs() -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, 3))
