"""Job kinds: the one registry that says how each kind of job is planned, warmed up and summarised.

A *job* is what a row of the service's plans table holds, or what ``pde-search plan`` builds from
a request: a problem (``Problem.to_dict``: metres, seconds, radians), its local frame (WGS84 <->
local metres), the optimiser's budget (algorithm, population, iterations, seed) and a JSON ``spec``
with the rest: the vehicle (``{"autopilot", "params"}`` in the autopilot's own units), the
optimiser's options, the battery a plan is reported against (``{"endurance_s", "reserve_s"}``, issue
21), and the kind's own part (a sortie's fixed looks and search context, a fleet's
vehicles). Its *kind* is decided once, where the job is made (the service's builders set
``JobSpec.kind``; the CLI from its request and ``--after``), and travels with it: the ``kind``
column of the plans table (migration 0004). The worker, the CLI and the warm-up look the kind up
here and never look inside the spec to tell kinds apart, as procrastinate's workers look a job's
task name up in their app's task registry.

Each kind is registered by name (:func:`register`) with:

- ``plan(job, ctx) -> dict``: the plan GeoJSON document (RFC 7946, the one every consumer reads:
  the API, the page, the mission builders). It reports progress to ``ctx.callback`` counted in
  the job's ``iterations`` (what the queue stores as progress) and polls ``ctx.cancel``, raising
  :class:`pde_search.optimizers.Cancelled` at the end of the iteration in progress;
- ``warm_up``: the names of the :data:`pde_search.warmup.TASKS` that compile its kernels (a kind
  whose kernels no task reaches adds a task there; tests/test_warmup.py finds the gap);
- ``summarise(doc) -> dict``: the short form stored beside the document (``result_summary``: J
  in flight, the mission, and the kind's own part);
- ``describe(doc) -> str``: what the CLI's one-line summary adds for the kind ("" for nothing).

Adding a kind is one :func:`register` call (and its builder in the service setting ``kind``).
This module imports neither numba nor the web stack: each kind imports its planner when it runs.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:  # pragma: no cover
    from .flight.vehicle import Vehicle
    from .geo import LocalFrame
    from .model.problem import Problem
    from .optimizers import Progress

#: the kinds registered below (the values of the plans table's ``kind`` column)
PLAN, SORTIE, FLEET = "plan", "sortie", "fleet"


@dataclass(frozen=True)
class Job:
    """One job as its kind plans it. ``spec``: the JSON context (module doc); the problem and the
    frame are the core's objects (rebuilt from the stored dicts by :meth:`from_stored`)."""

    kind: str
    problem: Problem
    frame: LocalFrame
    algorithm: str
    population: int
    iterations: int
    seed: int
    spec: dict = field(default_factory=dict)

    @classmethod
    def from_stored(cls, kind: str, problem: dict, frame: dict, spec: dict | None, *, algorithm: str,
                    population: int, iterations: int, seed: int) -> Job:
        """The job of a stored row (``Problem.to_dict`` / ``LocalFrame.to_dict`` and the spec as stored)."""
        from .geo import LocalFrame
        from .model.problem import Problem

        return cls(kind, Problem.from_dict(problem), LocalFrame.from_dict(frame), algorithm, int(population),
                   int(iterations), int(seed), dict(spec or {}))

    def vehicle(self) -> Vehicle:
        """The spec's vehicle (the default ArduCopter when the spec has none: plans before migration 0002)."""
        from .flight.vehicle import vehicle_from_spec

        return vehicle_from_spec(**(self.spec.get("vehicle") or {}))


@dataclass(frozen=True)
class Context:
    """What the runner gives a job: ``callback(Progress)`` (None: no progress), ``cancel() -> bool``
    (None: never cancelled), the planner's numba threads (None: numba's setting)."""

    callback: Callable[[Progress], None] | None = None
    cancel: Callable[[], bool] | None = None
    threads: int | None = None


@dataclass(frozen=True)
class JobKind:
    """A registered kind (module doc)."""

    name: str
    plan: Callable[[Job, Context], dict]
    warm_up: tuple[str, ...]
    summarise: Callable[[dict], dict]
    describe: Callable[[dict], str]
    doc: str = ""


class UnknownKind(KeyError):
    """A job whose kind no registration names (a row written by a newer service, or a typo)."""

    def __init__(self, name: str):
        super().__init__(f"no job kind {name!r}; registered: {', '.join(sorted(KINDS))}")
        self.name = name

    def __str__(self) -> str:  # KeyError would print the message quoted
        return str(self.args[0])


#: name -> kind, in registration order (the warm-up follows its own task order, not this one)
KINDS: dict[str, JobKind] = {}


def _no_description(doc: dict) -> str:
    return ""


def register(name: str, *, warm_up: tuple[str, ...], summarise: Callable[[dict], dict] | None = None,
             describe: Callable[[dict], str] | None = None) -> Callable[[Callable[[Job, Context], dict]],
                                                                       Callable[[Job, Context], dict]]:
    """Decorator: register the decorated ``plan(job, ctx) -> dict`` as kind ``name`` (module doc);
    ``summarise`` defaults to :func:`pde_search.geojson.plan_summary`. A name is registered once."""
    def deco(plan: Callable[[Job, Context], dict]) -> Callable[[Job, Context], dict]:
        if name in KINDS:
            raise ValueError(f"job kind {name!r} is already registered")
        KINDS[name] = JobKind(name, plan, tuple(warm_up), summarise or _plan_summary, describe or _no_description,
                              (plan.__doc__ or "").strip())
        return plan
    return deco


def unregister(name: str) -> None:
    """Forget kind ``name`` (tests that register a kind of their own)."""
    KINDS.pop(name, None)


def get(name: str) -> JobKind:
    """The kind called ``name``; raises :class:`UnknownKind` (a KeyError)."""
    try:
        return KINDS[name]
    except KeyError:
        raise UnknownKind(name) from None


def warm_up_tasks(kinds: list[str] | tuple[str, ...] | None = None) -> set[str]:
    """The warm-up task names the given kinds need (None: every registered kind)."""
    names = list(KINDS) if kinds is None else kinds
    return {task for name in names for task in get(name).warm_up}


def run(job: Job, ctx: Context | None = None) -> tuple[dict, dict]:
    """Plan ``job`` by its kind: (the GeoJSON document, its summary)."""
    kind = get(job.kind)
    doc = kind.plan(job, ctx or Context())
    return doc, kind.summarise(doc)


# ------------------------------------------------------------------------- the kinds
def _plan_summary(doc: dict) -> dict:
    from .geojson import plan_summary

    return plan_summary(doc)


def _make_plan(job: Job, ctx: Context, fixed=None):
    from .planner import make_plan

    return make_plan(job.problem, job.frame, algorithm=job.algorithm, population=job.population,
                     iterations=job.iterations, seed=job.seed, vehicle=job.vehicle(), fixed=fixed,
                     callback=ctx.callback, cancel=ctx.cancel, threads=ctx.threads,
                     **(job.spec.get("optimizer_options") or {}))


def _terrain(job: Job, plan) -> dict | None:
    """``plan.terrain`` when the job was checked against a DEM (``spec["terrain"]``): the clearance along the
    predicted flown track (raises InvalidParameter naming altitude_m if it breaks min_clearance_m); else None."""
    if not job.spec.get("terrain"):
        return None
    from .terrain import terrain_report

    return terrain_report(plan, job.spec["terrain"])


def _document(job: Job, plan) -> dict:
    """The plan GeoJSON of ``plan``, reported against the job's battery and terrain (its spec)."""
    from .geojson import plan_geojson

    return plan_geojson(plan, battery=job.spec.get("battery"), terrain=_terrain(job, plan))


#: the single plan's kernels: both flight models, the flyable route decoder, the default and the paper's planners
_PLAN_TASKS = ("ardupilot", "px4", "routes", "flyable", "mixture", "paper", "regions")


@register(PLAN, warm_up=_PLAN_TASKS)
def plan_job(job: Job, ctx: Context) -> dict:
    """One vehicle, one sortie: ``make_plan`` (the optimiser, then the flight model's prediction)."""
    return _document(job, _make_plan(job, ctx))


def _sortie_summary(doc: dict) -> dict:
    from .search.geojson import search_summary

    summary = _plan_summary(doc)
    search = search_summary(doc)
    if search is not None:
        summary["search"] = search
    return summary


def _sortie_description(doc: dict) -> str:
    s = doc["plan"]["search"]
    return (f"; sortie {s['sortie']}: conditional J={s['conditional_detection_probability']:.6f}, "
            f"P(success)={s['cumulative_detection_probability']:.6f}")


@register(SORTIE, warm_up=_PLAN_TASKS + ("searches",), summarise=_sortie_summary, describe=_sortie_description)
def sortie_job(job: Job, ctx: Context) -> dict:
    """A later sortie of a search (docs/searches.md): the earlier sorties' flown looks
    (``spec["fixed"]``, ``Looks.to_dict``) are the plan's fixed prefix, and its document gets the
    search section (``spec["search"]``: ``{"sortie": n, "earlier": [...]}``; :func:`add_search`)."""
    from .model.looks import Looks
    from .search.geojson import add_search

    search = job.spec["search"]
    plan = _make_plan(job, ctx, fixed=Looks.from_dict(job.spec["fixed"]))
    doc = _document(job, plan)
    add_search(doc, plan, sortie=search["sortie"], earlier=search["earlier"])
    return doc


@register(FLEET, warm_up=("ardupilot", "px4", "routes", "fleet_sep", "fleet_joint", "fleet"))
def fleet_job(job: Job, ctx: Context) -> dict:
    """Several vehicles in one search (docs/fleet.md): ``spec["fleet"]`` = ``{"spec":
    pde_search.fleet.spec_to_dict(...), "rounds": n, "joint": bool}`` planned by
    :func:`pde_search.fleet.plan_fleet`, written as the fleet GeoJSON. The fleet's progress counts
    its passes (vehicles x rounds, each ``iterations + 1``); it is scaled to the job's ``iterations``."""
    from .fleet import plan_fleet, spec_from_dict
    from .fleet.geojson import fleet_geojson
    from .optimizers import Progress

    fleet: dict[str, Any] = job.spec["fleet"]
    iterations, callback = job.iterations, ctx.callback

    def progress(p: Progress) -> None:
        if callback is not None:
            callback(Progress(int(p.iteration * iterations // max(p.iterations, 1)), iterations, p.best_fitness,
                              p.evaluations))

    plan = plan_fleet(job.problem, spec_from_dict(fleet["spec"]), frame=job.frame, population=job.population,
                      iterations=job.iterations, seed=job.seed, rounds=int(fleet.get("rounds", 1)),
                      joint=bool(fleet.get("joint", False)), callback=progress, cancel=ctx.cancel,
                      threads=ctx.threads)
    return fleet_geojson(plan)
