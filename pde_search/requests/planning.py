"""From a validated request to the planner core's ``Problem`` and ``LocalFrame``.

pydantic (pde_search.requests.schemas) has already checked types and ranges; this module does the
checks that need more than one field (search area shape, positions inside the area,
algorithm name, compute budget) and turns the core's ``InvalidParameter`` into the
same 422 entries, naming the request field (e.g. ``uav.start``, ``camera.tilt_deg``).
"""
from __future__ import annotations

import dataclasses
import math
import re
import secrets
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import lru_cache
from typing import TypeVar

import numpy as np

from pde_search import jobs, optimizers
from pde_search.errors import InvalidParameter
from pde_search.flight.flown import takeoff_to_first_leg_s
from pde_search.flight.mission import DEFAULT_MAX_SPEED_MPS
from pde_search.flight.sortie import SortieBudget, sortie_budget
from pde_search.flight.vehicle import ArduCopter, Vehicle, vehicle_from_spec, vehicle_to_spec
from pde_search.flight.wind import with_wind
from pde_search.geo import LocalFrame, check_one_side_of_the_antimeridian
from pde_search.model.belief import check_belief
from pde_search.model.camera import Camera
from pde_search.model.mixture import (
    Hypothesis,
    diffused_sigma,
    expand_target,
    normalised_weights,
    reference_time_s,
    scenarios_of,
)
from pde_search.model.problem import (
    MAX_LOOKS,
    MAX_START_S,
    MAX_TAKEOFF_DISTANCE_M,
    Problem,
    distance_to_area,
    outside_by,
)
from pde_search.model.region import Region, check_regions
from pde_search.presets import get_preset

from .request_checks import Limits, check_budget, check_sensor
from .request_errors import RequestInvalid, error
from .schemas import CustomPlanRequest, PresetPlanRequest, Target

#: core field -> request path (custom requests)
CUSTOM_FIELDS = {
    "width_m": ("search_area", "width_m"),
    "height_m": ("search_area", "height_m"),
    "start_xy": ("uav", "start"),
    "mu0_xy": ("last_known",),
    "sigma_m": ("target", "sigma_m"),
    "target_velocity_xy_mps": ("target", "speed_mps"),
    "looks": ("looks",),
    "altitude_m": ("uav", "altitude_m"),
    "rho_max_m": ("uav", "max_speed_mps"),
    "rho_min_m": ("uav", "min_speed_mps"),
    "dt_s": ("dt_s",),
    "cell_m": ("grid", "cell_m"),
    "max_turn_deg": ("uav", "max_turn_deg"),
    "t_start_s": ("last_seen",),
    "camera.target_area_m2": ("target", "area_m2"),
    "center.lat": ("search_area", "center", "lat"),
    "center.lon": ("search_area", "center", "lon"),
    "bbox": ("search_area", "bbox"),
    "bbox.lat": ("search_area", "bbox"),
    "bbox.lon": ("search_area", "bbox"),
    "area": ("search_area",),
}
#: core field -> request path (preset requests)
PRESET_FIELDS = {"sigma_fraction": ("sigma_fraction",), "cell_m": ("grid", "cell_m"), "scenario": ("scenario",),
                 "t_start_s": ("last_seen",)}

_INDEX = re.compile(r"\[\d+\]$")
_EDGE_TOLERANCE_M = 1e-6  # positions this close outside the area (projection round-off) count as on its edge


@dataclass(frozen=True)
class JobSpec:
    """Everything a worker needs, plus the normalised request that is stored with the plan.

    vehicle: the autopilot's parameters the flight model predicts the flight with."""

    name: str | None
    request: dict
    problem: Problem
    frame: LocalFrame
    algorithm: str
    population: int
    iterations: int
    seed: int
    vehicle: Vehicle = field(default_factory=ArduCopter)
    #: several vehicles (pde_search.requests.fleet_planning): {"spec": pde_search.fleet.spec_to_dict(...), "rounds": n}
    fleet: dict | None = None
    #: the optimiser's keyword options beyond the budget (:func:`optimizer_options`), e.g. coarse_cell_m
    options: dict = field(default_factory=dict)
    #: the battery the sortie is planned for: {"endurance_s": ..., "reserve_s": ...} (uav.endurance_s), or None
    battery: dict | None = None
    #: with a DEM (PDE_DEM_PATH, the CLI's --dem): the checked terrain (:func:`pde_search.terrain.check_clearance`)
    terrain: dict | None = None

    @property
    def kind(self) -> str:
        """The plan's job kind (:mod:`pde_search.jobs`, the plans table's ``kind`` column): a fleet with
        several vehicles, else a single plan."""
        return jobs.FLEET if self.fleet is not None else jobs.PLAN

    def context(self) -> dict:
        """The plan's ``spec`` column: what the worker needs besides the problem."""
        ctx = {"vehicle": vehicle_to_spec(self.vehicle)}
        if self.battery is not None:
            ctx["battery"] = self.battery
        if self.fleet is not None:
            ctx["fleet"] = self.fleet
        if self.options:
            ctx["optimizer_options"] = self.options
        if self.terrain is not None:
            ctx["terrain"] = self.terrain
        return ctx


def with_climb(problem: Problem, last_seen, vehicle: Vehicle) -> Problem:
    """With a last_seen time, the mission's t0 (the first leg) comes after take-off by the climb to
    the mission altitude: t_start_s = seconds from last seen to take-off + the climb."""
    if last_seen is None:
        return problem  # the paper's convention: last seen when the first leg starts
    t = problem.t_start_s + takeoff_to_first_leg_s(vehicle, problem.altitude_m)
    return problem.with_(t_start_s=min(t, MAX_START_S))


def build_vehicle(spec, uav_speed_mps: float, speed_field: tuple, algorithm: str) -> Vehicle:
    """The request's vehicle, checked: parameters by name, and, for the paper's algorithms
    (whose idealised paths fly at the UAV's speed), a UAV speed the autopilot flies (the
    flyable planner caps its legs at the vehicle's own limit)."""
    try:
        vehicle = vehicle_from_spec(spec.autopilot, spec.params)
    except InvalidParameter as exc:
        raise RequestInvalid([error(("body",) + tuple(exc.field.split(".")), exc.reason, "invalid_parameter")]) \
            from None
    limit = DEFAULT_MAX_SPEED_MPS[vehicle.autopilot]
    name = "WPNAV_SPEED's upper limit"
    if vehicle.autopilot == "px4":
        limit, name = float(vehicle.MPC_XY_VEL_MAX), "MPC_XY_VEL_MAX"
    if uav_speed_mps > limit + 1e-9 and not getattr(optimizers.ALGORITHMS[algorithm], "uses_vehicle", False):
        raise RequestInvalid([error(("body",) + speed_field,
                                    f"{uav_speed_mps:g} m/s is more than {vehicle.autopilot} flies in a mission "
                                    f"({name} = {limit:g} m/s)", "invalid_parameter", uav_speed_mps)])
    return vehicle


#: vehicle fields that are the flight's conditions: a request sets them with its ``wind``
WIND_FIELDS = ("wind_speed_mps", "wind_from_deg", "gust_mps")


def apply_wind(vehicle: Vehicle, req, problem: Problem) -> Vehicle:
    """The vehicle flying in the request's ``wind`` (pde_search.flight.wind): a 422 naming wind.speed_mps
    (or wind.gust_mps) for a wind it cannot make headway against at the UAV's minimum speed (at least
    1 m/s), naming wind for a PX4 vehicle in wind (its model is calm-air only)."""
    wind = req.wind
    for name in WIND_FIELDS:
        if name in req.vehicle.params:
            raise RequestInvalid([error(("body", "vehicle", "params", name), "the wind is the request's wind "
                                        "(speed_mps, from_deg, gust_mps), not a vehicle parameter",
                                        "invalid_parameter")])
    try:
        return with_wind(vehicle, wind.speed_mps, wind.from_deg, wind.gust_mps,
                         min_ground_speed_mps=problem.rho_min_m / problem.dt_s)
    except InvalidParameter as exc:
        raise RequestInvalid([error(("body",) + tuple(exc.field.split(".")), exc.reason, "invalid_parameter")]) \
            from None


def request_path(field: str, table: dict[str, tuple], bbox: bool = False) -> tuple:
    field = _INDEX.sub("", field)
    if bbox and field in ("width_m", "height_m"):
        return ("body", "search_area", "bbox")
    if field in table:
        return ("body",) + table[field]
    if field.startswith("camera."):
        return ("body", "camera", field.split(".", 1)[1])
    return ("body",) + tuple(field.split("."))


def core_error(exc: InvalidParameter, table: dict[str, tuple], bbox: bool = False) -> RequestInvalid:
    return RequestInvalid([error(request_path(exc.field, table, bbox), exc.reason, "invalid_parameter")])


#: candidate paths a deterministic pattern (``iterative = False``) scores, an upper bound for the budget
PATTERN_CANDIDATES = 1000


def check_algorithm(name: str):
    """The optimiser class of ``name`` (422 naming optimizer.algorithm if unknown)."""
    known = optimizers.ALGORITHMS  # read at request time: algorithms are registered by other modules
    if name not in known:
        raise RequestInvalid([error(("body", "optimizer", "algorithm"),
                                    f"unknown algorithm {name!r}; choose one of {sorted(known)}",
                                    "unknown_algorithm", name)])
    return known[name]


def optimizer_options(opt, problem: Problem) -> dict:
    """The optimiser's keyword options of a request's ``optimizer`` (422 naming the field): the
    core's rules for a coarse grid (``Optimizer.check_coarse``), and the service's rule for any grid
    (as :func:`check_sensor` for grid.cell_m): a cell no larger than the camera footprint."""
    if opt.coarse_cell_m is None:
        return {}
    try:
        coarse, fine = optimizers.ALGORITHMS[opt.algorithm].check_coarse(problem, opt.coarse_cell_m,
                                                                         opt.fine_iterations)
    except InvalidParameter as exc:
        raise RequestInvalid([error(("body", "optimizer", exc.field), exc.reason, "invalid_parameter",
                                    getattr(opt, exc.field))]) from None
    if problem.footprint.area_m2 < coarse**2:
        raise RequestInvalid([error(("body", "optimizer", "coarse_cell_m"),
                                    f"a coarse cell ({coarse:g} m x {coarse:g} m) is larger than the camera footprint "
                                    f"({problem.footprint.area_m2:.4g} m^2): no look could cover a cell; use a smaller "
                                    "coarse_cell_m", "invalid_parameter", opt.coarse_cell_m)])
    return {"coarse_cell_m": coarse, "fine_iterations": fine}


def effective_budget(algorithm: str, population: int, iterations: int) -> tuple[int, int]:
    """(population, iterations) that the run really costs: patterns ignore both and score one batch."""
    if getattr(optimizers.ALGORITHMS[algorithm], "iterative", True):
        return population, iterations
    return PATTERN_CANDIDATES, 0


def check_geometry(problem: Problem, frame: LocalFrame) -> None:
    """Refuse areas whose plan files would cross the antimeridian (see docs/service.md)."""
    t_end = problem.t_start_s + problem.looks * problem.dt_s
    t = [t_end * i / 64 for i in range(65)]
    for _, one in problem.scenario_problems():  # a mixture: every scenario's track
        (vx, vy), (mx, my) = one.target_velocity_xy_mps, one.mu0_xy
        try:
            check_one_side_of_the_antimeridian(frame, problem.width_m, problem.height_m, problem.footprint.r2,
                                               ([mx + vx * ti for ti in t], [my + vy * ti for ti in t]))
        except InvalidParameter as exc:
            raise core_error(exc, CUSTOM_FIELDS) from None


def _seed(seed: int | None) -> int:
    return secrets.randbelow(2**31) if seed is None else seed  # below 2**31 like the core: exact in JavaScript


_ISO_EXAMPLE = "e.g. 2026-12-14T09:20:00+07:00 or 2026-12-14T02:20:00Z"


def _parse_time(value: str, field: str) -> datetime:
    try:
        t = datetime.fromisoformat(value)
    except ValueError:
        raise RequestInvalid([error(("body", field), f"must be an ISO 8601 time with a zone ({_ISO_EXAMPLE}), "
                                                     f"got {value!r}", "time_format", value)]) from None
    if t.tzinfo is None:
        raise RequestInvalid([error(("body", field), f"{value!r} has no time zone: add one ({_ISO_EXAMPLE})",
                                    "time_zone", value)])
    return t


def resolve_last_seen(last_seen: float | str | None, takeoff: str | None,
                      now: datetime | None = None) -> tuple[float, str | None]:
    """(t_start_s, takeoff): mission start in seconds after the person was last seen, and the take-off time
    to record (the given one, or ``now`` when last_seen is a time; None when last_seen is not a time)."""
    if last_seen is None or not isinstance(last_seen, str):
        if takeoff is not None:
            raise RequestInvalid([error(("body", "takeoff"), "only used with a last_seen time (ISO 8601); with "
                                        "last_seen in seconds before take-off, or without it, leave it out",
                                        "unused", takeoff)])
        t = 0.0 if last_seen is None else float(last_seen)
        if not 0.0 <= t <= MAX_START_S:
            raise RequestInvalid([error(("body", "last_seen"), f"seconds before take-off must be in [0, "
                                        f"{MAX_START_S:g}] (7 days), got {last_seen}", "out_of_range", last_seen)])
        return t, None
    seen = _parse_time(last_seen, "last_seen")
    start = _parse_time(takeoff, "takeoff") if takeoff is not None else (now or datetime.now(timezone.utc))
    t = (start - seen).total_seconds()
    if t < 0:
        raise RequestInvalid([error(("body", "last_seen"), f"{last_seen} is {-t:.0f} s after the take-off time "
                                    f"{start.isoformat()}", "after_takeoff", last_seen)])
    if t > MAX_START_S:
        raise RequestInvalid([error(("body", "last_seen"), f"{last_seen} is {t / 86400:.1f} days before the take-off "
                                    f"time {start.isoformat()}; at most 7 days", "out_of_range", last_seen)])
    return t, start.isoformat()


def _position_errors(frame: LocalFrame, w: float, h: float, points: dict, takeoff=None,
                     algorithm: str | None = None) -> list[dict]:
    """Positions outside the area, in the user's terms: lat/lon and metres (and direction) from the area;
    ``takeoff`` (uav.start) may lie outside it, up to MAX_TAKEOFF_DISTANCE_M away, when ``algorithm`` flies
    a transit in (so that one 422 names every position that is wrong)."""
    errs = []
    for loc, p in points.items():
        x, y = _local(frame, p, w, h)
        where = outside_by(x, y, w, h)
        if where:
            errs.append(error(("body",) + loc, f"({p.lat}, {p.lon}) lies {where} of the search area",
                              "outside_area"))
    if takeoff is not None:
        x, y = _local(frame, takeoff, w, h)
        d = distance_to_area(x, y, w, h)
        if d > MAX_TAKEOFF_DISTANCE_M:
            errs.append(error(("body", "uav", "start"), f"({takeoff.lat}, {takeoff.lon}) lies {outside_by(x, y, w, h)} "
                              f"of the search area, {d / 1000:.1f} km from it: a take-off must be at most "
                              f"{MAX_TAKEOFF_DISTANCE_M / 1000:g} km from the area", "too_far"))
        elif d > 0 and algorithm in optimizers.ALGORITHMS:
            refusal = optimizers.ALGORITHMS[algorithm].takeoff_refusal()
            if refusal:
                errs.append(error(("body", "uav", "start"), f"({takeoff.lat}, {takeoff.lon}) lies "
                                  f"{outside_by(x, y, w, h)} of the search area: {refusal}", "outside_area"))
    return errs


def check_takeoff(problem: Problem, algorithm: str, start) -> None:
    """422 naming uav.start when the take-off lies outside the area and ``algorithm`` flies no transit in."""
    try:
        optimizers.ALGORITHMS[algorithm].check_takeoff(problem)
    except InvalidParameter as exc:
        x, y = problem.start_xy
        where = outside_by(x, y, problem.width_m, problem.height_m)
        reason = exc.reason.split(": ", 1)[1]
        raise RequestInvalid([error(("body", "uav", "start"), f"({start.lat}, {start.lon}) lies {where} of the "
                                    f"search area: {reason}", "outside_area")]) from None


def with_endurance(problem: Problem, uav, looks_given: bool, vehicle: Vehicle) -> tuple[Problem, SortieBudget | None]:
    """``problem`` with the looks the battery allows (uav.endurance_s less uav.reserve_s,
    :func:`pde_search.flight.sortie.sortie_budget`) when no looks were given; given looks that do not
    fit are a 422 naming looks and uav.endurance_s with the time missing. No endurance: as it is."""
    if uav.endurance_s is None:
        if uav.reserve_s is not None:
            raise RequestInvalid([error(("body", "uav", "reserve_s"), "only with uav.endurance_s (the battery's "
                                        "usable flight time)", "unused", uav.reserve_s)])
        return problem, None
    try:
        budget = sortie_budget(problem, vehicle, uav.endurance_s, uav.reserve_s, max_looks=MAX_LOOKS)
    except InvalidParameter as exc:
        raise RequestInvalid([error(("body", "uav", exc.field), exc.reason, "invalid_parameter",
                                    getattr(uav, exc.field))]) from None
    if looks_given:
        need = problem.looks * problem.dt_s + budget.overhead_s + budget.reserve_s
        if problem.looks > budget.looks:
            what = (f"{problem.looks} looks at dt_s {problem.dt_s:g} s need {need:.1f} s of flight with the climb "
                    f"({budget.climb_s:.1f} s), the mission's end past its last photo ({budget.tail_s:.1f} s), the "
                    f"longest return ({budget.return_max_s:.1f} s), the descent ({budget.descent_s:.1f} s) and the "
                    f"reserve ({budget.reserve_s:.1f} s): {need - budget.endurance_s:.1f} s more than "
                    f"uav.endurance_s {budget.endurance_s:g} s; at most {budget.looks} looks fit")
            raise RequestInvalid([error(("body", "looks"), what, "endurance_exceeded", problem.looks),
                                  error(("body", "uav", "endurance_s"), what, "endurance_exceeded",
                                        uav.endurance_s)])
        return problem, budget
    try:
        return problem.with_(looks=budget.looks), budget
    except InvalidParameter as exc:  # e.g. a drift too far by the last of so many looks
        raise core_error(exc, CUSTOM_FIELDS) from None


def _area_errors(area) -> list[dict]:
    errs = []
    loc = ("body", "search_area")
    if area.bbox is not None:
        if area.center is not None or area.width_m is not None or area.height_m is not None:
            errs.append(error(loc, "give either bbox or center + width_m + height_m, not both", "area_shape"))
        min_lon, min_lat, max_lon, max_lat = area.bbox
        for i, (v, lo, hi, what) in enumerate(((min_lon, -180, 180, "min_lon"), (min_lat, -90, 90, "min_lat"),
                                               (max_lon, -180, 180, "max_lon"), (max_lat, -90, 90, "max_lat"))):
            if not lo <= v <= hi:
                errs.append(error(loc + ("bbox", i), f"{what} must be in [{lo}, {hi}] degrees, got {v}",
                                  "out_of_range", v))
        if not errs and not (min_lon < max_lon and min_lat < max_lat):
            across = " (a bbox across the antimeridian, min_lon > max_lon, is not supported)" \
                if min_lon > max_lon and min_lat < max_lat else ""
            errs.append(error(loc + ("bbox",), f"must be [min_lon, min_lat, max_lon, max_lat] with min < max{across}",
                              "area_shape", area.bbox))
    elif area.center is not None:
        for side in ("width_m", "height_m"):
            if getattr(area, side) is None:
                errs.append(error(loc + (side,), "required with search_area.center", "missing"))
    else:
        errs.append(error(loc, "give either center + width_m + height_m, or bbox [min_lon, min_lat, max_lon, "
                               "max_lat]", "missing"))
    return errs


def _local(frame: LocalFrame, p, w: float, h: float) -> tuple[float, float]:
    x, y = frame.to_xy(p.lon, p.lat)
    x, y = float(x), float(y)
    if -_EDGE_TOLERANCE_M < x < 0 or w < x < w + _EDGE_TOLERANCE_M:
        x = min(max(x, 0.0), w)
    if -_EDGE_TOLERANCE_M < y < 0 or h < y < h + _EDGE_TOLERANCE_M:
        y = min(max(y, 0.0), h)
    return x, y


# ------------------------------------------------------------------ the target: one drift or a mixture
#: the target's shorthand fields, which explicit scenarios replace
SHORTHANDS = ("speed_mps", "course_deg", "course_spread_deg", "course_count", "speed_count", "stationary_fraction")
#: shorthand fields written into a stored request only when they say something (a single drift is stored as before)
_QUIET = {"course_spread_deg": None, "course_count": None, "speed_count": None, "stationary_fraction": 0.0,
          "diffusion_m2ps": 0.0, "scenarios": None}


def target_hypotheses(target: Target, sigma_m: float) -> list[Hypothesis]:
    """The target's hypotheses (weights summing to 1): its explicit ``scenarios`` or the expansion of the
    shorthands (:func:`pde_search.model.mixture.expand_target`); 422 naming the field."""
    loc = ("body", "target")
    if target.scenarios is None:
        try:
            return expand_target(target.speed_mps, target.course_deg, sigma_m,
                                 course_spread_deg=target.course_spread_deg, course_count=target.course_count,
                                 speed_count=target.speed_count, stationary_fraction=target.stationary_fraction)
        except InvalidParameter as exc:
            where = loc if exc.field == "scenarios" else loc + (exc.field,)
            raise RequestInvalid([error(where, exc.reason, "invalid_parameter", getattr(target, exc.field, None))]) \
                from None
    given = [f for f in SHORTHANDS if f in target.model_fields_set]
    errs = [error(loc + (f,), "give either target.scenarios or the shorthands (speed_mps, course_deg, "
                              "course_spread_deg, course_count, speed_count, stationary_fraction), not both",
                  "scenarios_and_shorthands") for f in given]
    for k, sc in enumerate(target.scenarios):
        if sc.speed_mps > 0 and sc.course_deg is None:
            errs.append(error(loc + ("scenarios", k, "course_deg"), "required when speed_mps > 0: a scenario is one "
                              "course (several courses are several scenarios, or the course_deg shorthands)",
                              "missing"))
    if errs:
        raise RequestInvalid(errs)
    weights = normalised_weights([sc.weight for sc in target.scenarios])
    return [Hypothesis(wk, sc.speed_mps, sc.course_deg if sc.course_deg is not None else 0.0,
                       sc.sigma_m if sc.sigma_m is not None else sigma_m)
            for wk, sc in zip(weights, target.scenarios)]


def _sigma_loc(target: Target, k: int) -> tuple:
    if target.scenarios is not None and target.scenarios[k].sigma_m is not None:
        return ("body", "target", "scenarios", k, "sigma_m")
    return ("body", "target", "sigma_m")


def with_target(problem: Problem, target: Target, hyps: list[Hypothesis]) -> Problem:
    """``problem`` (its mission start final) with the request's target: a single drift as it is (sigma grown by
    ``diffusion_m2ps`` to the mean look time), two or more hypotheses as its scenarios; 422 naming the field."""
    d = float(target.diffusion_m2ps)
    t_ref = reference_time_s(problem)
    for k, hy in enumerate(hyps):  # each sigma as given (the placeholder problem checked only one)
        try:
            check_belief(problem.width_m, problem.height_m, problem.mu0_xy, hy.sigma_m)
        except InvalidParameter as exc:
            raise RequestInvalid([error(_sigma_loc(target, k), exc.reason, "invalid_parameter", hy.sigma_m)]) from None
    try:
        if len(hyps) == 1:
            return problem if d == 0 else problem.with_(sigma_m=diffused_sigma(hyps[0].sigma_m, d, t_ref))
        return problem.with_scenarios(scenarios_of(hyps, d, t_ref))
    except InvalidParameter as exc:  # what diffusion grew too wide, or a scenario's drift too far
        if "sigma_m" in exc.field:
            where = ("body", "target", "diffusion_m2ps")
            reason = f"grows sigma to the mean look time {t_ref:g} s after last seen: {exc.reason}"
        else:
            k = int(exc.field.split("[")[1].split("]")[0]) if "[" in exc.field else 0
            explicit = target.scenarios is not None
            where = ("body", "target") + (("scenarios", k, "speed_mps") if explicit else ("speed_mps",))
            reason = exc.reason
        raise RequestInvalid([error(where, reason, "invalid_parameter")]) from None


def normalised_target(target: Target, sigma_m: float, hyps: list[Hypothesis]) -> dict:
    """The stored request's target: every default written out (sigma_m, the hypothesis counts, explicit
    scenarios' sigma and normalised weights); a single drift without diffusion is stored as it always was."""
    out = target.model_dump(mode="json")
    out["sigma_m"] = sigma_m
    if target.scenarios is not None:
        for key in SHORTHANDS:
            out.pop(key, None)
        out["scenarios"] = [{"weight": hy.weight, "speed_mps": hy.speed_mps, "course_deg": hy.course_deg,
                             "sigma_m": hy.sigma_m} for hy in hyps]
        return out
    moving = max(hy.speed_mps for hy in hyps) > 0
    if moving and (target.course_deg is None or target.course_spread_deg is not None):
        out["course_count"] = len({round(hy.course_deg, 9) for hy in hyps if hy.speed_mps > 0})
    if isinstance(target.speed_mps, list):
        out["speed_count"] = len({hy.speed_mps for hy in hyps if hy.speed_mps > 0})
    if out["course_deg"] is None and not moving:
        out["course_deg"] = 0.0  # a stationary target, stored as before
    for key, quiet in _QUIET.items():
        if out.get(key) == quiet and len(hyps) == 1:
            out.pop(key)
    return out


def refuse_mixture(problem: Problem, what: str) -> None:
    """422 on ``target`` for a mixture target where only a single drift is planned yet."""
    if len(problem.scenarios) > 1:
        raise RequestInvalid([error(("body", "target"), f"{what} plans for one known drift for now: give "
                                    "speed_mps with course_deg (a mixture of scenarios is planned for a single "
                                    "vehicle's plan, POST /plans)", "mixture_unsupported")])


def refuse_regions(problem: Problem, what: str) -> None:
    """422 on ``prior`` for a prior of regions where only the Gaussian around the last known position is planned
    yet."""
    if problem.regions:
        raise RequestInvalid([error(("body", "prior"), f"{what} plans for the Gaussian around last_known for now "
                                    "(a prior of regions is planned for a single vehicle's plan, POST /plans)",
                                    "prior_unsupported")])


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def prior_regions(prior, frame: LocalFrame, w: float, h: float) -> tuple[Region, ...]:
    """The request's ``prior.regions`` (a GeoJSON FeatureCollection of Polygon features with properties.poa) as
    the core's regions in the local frame; every mistake found is one 422 entry naming the feature's field:
    not a FeatureCollection, no features, a geometry that is not a Polygon (or has holes, or rings that are not
    [lon, lat] positions), a POA missing or outside [0, 1], a self-intersecting polygon (shapely's is_valid), a
    polygon wholly outside the search area, POAs summing above 1 (+1e-9), regions covering the whole area with
    POAs summing below 1."""
    loc = ("body", "prior", "regions")
    fc = prior.regions
    if fc.get("type") != "FeatureCollection" or not isinstance(fc.get("features"), list):
        raise RequestInvalid([error(loc, "must be a GeoJSON FeatureCollection ({\"type\": \"FeatureCollection\", "
                                    "\"features\": [...]})", "geojson_type", fc.get("type"))])
    features = fc["features"]
    if not features:
        raise RequestInvalid([error(loc + ("features",), "no features: give at least one Polygon feature with "
                                    "properties.poa", "no_regions")])
    errs: list[dict] = []
    parsed: list[Region | None] = []
    for k, f in enumerate(features):
        floc = loc + ("features", k)
        if not isinstance(f, dict) or f.get("type") != "Feature":
            errs.append(error(floc, "must be a GeoJSON Feature", "geojson_type"))
            parsed.append(None)
            continue
        props = f.get("properties") or {}
        poa = props.get("poa") if isinstance(props, dict) else None
        bad = len(errs)
        if not _number(poa):
            errs.append(error(floc + ("properties", "poa"), "required: the region's probability of area, a number "
                              "in [0, 1]", "missing" if poa is None else "poa_type", poa))
        elif not 0.0 <= poa <= 1.0:
            errs.append(error(floc + ("properties", "poa"), f"must be a probability in [0, 1], got {poa}",
                              "poa_range", poa))
        geom = f.get("geometry")
        gtype = geom.get("type") if isinstance(geom, dict) else None
        ring = None
        if gtype != "Polygon":
            errs.append(error(floc + ("geometry",), f"must be a Polygon, got {gtype or type(geom).__name__}",
                              "not_a_polygon", gtype))
        else:
            coords = geom.get("coordinates")
            if not isinstance(coords, list) or not coords or not isinstance(coords[0], list):
                errs.append(error(floc + ("geometry", "coordinates"), "must be a list of linear rings",
                                  "geojson_coordinates"))
            elif len(coords) > 1:
                errs.append(error(floc + ("geometry", "coordinates"), "a polygon with holes is not supported: give "
                                  "its exterior ring only (or split it into regions)", "polygon_holes"))
            elif not all(isinstance(p, list) and len(p) >= 2 and _number(p[0]) and _number(p[1])
                         and -180 <= p[0] <= 180 and -90 <= p[1] <= 90 for p in coords[0]):
                errs.append(error(floc + ("geometry", "coordinates"), "the ring's positions must be [lon, lat] in "
                                  "degrees", "geojson_coordinates"))
            else:
                ring = [(float(p[0]), float(p[1])) for p in coords[0]]
                if len(ring) > 1 and ring[0] == ring[-1]:
                    ring = ring[:-1]
        if len(errs) > bad or ring is None:
            parsed.append(None)
            continue
        xs, ys = frame.to_xy([p[0] for p in ring], [p[1] for p in ring])
        name = props.get("name", props.get("title"))
        region = Region(tuple((float(x), float(y)) for x, y in zip(np.atleast_1d(xs), np.atleast_1d(ys))), float(poa),
                        str(name)[:200] if name is not None else None)
        try:
            check_regions(w, h, (region,))
        except InvalidParameter as exc:
            where = floc + (("properties", "poa") if exc.field.endswith(".poa") else ("geometry",))
            errs.append(error(where, exc.reason, "invalid_region"))
            parsed.append(None)
            continue
        parsed.append(region)
    if errs:
        raise RequestInvalid(errs)
    regions = tuple(r for r in parsed if r is not None)
    try:
        check_regions(w, h, regions)  # together: the POA sum, the area left outside
    except InvalidParameter as exc:
        raise RequestInvalid([error(loc, exc.reason, "invalid_prior")]) from None
    return regions


def with_prior(problem: Problem, req: CustomPlanRequest, frame: LocalFrame, hyps: list[Hypothesis]) -> Problem:
    """``problem`` with the request's prior of regions (none: as it is); a 422 naming ``target`` for a mixture
    target with it, ``grid.cell_m`` for a grid too large to hold a mass per cell."""
    if req.prior is None:
        return problem
    if len(hyps) > 1:
        raise RequestInvalid([error(("body", "target"), "a prior of regions with a mixture of scenarios "
                                    "(target.scenarios, an unknown course, a fan, a speed range or a stationary "
                                    "share) is not supported yet: give prior.regions with a single drift "
                                    "(speed_mps + course_deg, default stationary) or the scenarios without it",
                                    "prior_with_mixture")])
    regions = prior_regions(req.prior, frame, problem.width_m, problem.height_m)
    try:
        return problem.with_(regions=regions)
    except InvalidParameter as exc:
        raise core_error(exc, CUSTOM_FIELDS) from None


def build_custom(req: CustomPlanRequest, settings: Limits) -> JobSpec:
    errs = _area_errors(req.search_area)
    try:
        check_algorithm(req.optimizer.algorithm)
    except RequestInvalid as exc:
        errs += exc.errors
    if errs:
        raise RequestInvalid(errs)
    area, bbox = req.search_area, req.search_area.bbox is not None
    try:
        if bbox:
            frame, w, h = LocalFrame.from_bbox(*area.bbox)
            if not (0 < w <= 100_000 and 0 < h <= 100_000):
                raise InvalidParameter("bbox", f"spans {w:.0f} m x {h:.0f} m; each side must be in (0, 100 km]")
        else:
            w, h = area.width_m, area.height_m
            frame = LocalFrame.centred(area.center.lat, area.center.lon, w, h)
        errs = _position_errors(frame, w, h, {("last_known",): req.last_known}, takeoff=req.uav.start,
                                algorithm=req.optimizer.algorithm)
        try:
            t_start, takeoff = resolve_last_seen(req.last_seen, req.takeoff)
        except RequestInvalid as exc:
            errs += exc.errors
        if errs:
            raise RequestInvalid(errs)
        sigma = req.target.sigma_m if req.target.sigma_m is not None else 0.25 * min(w, h)
        hyps = target_hypotheses(req.target, sigma)  # one, or a mixture's (docs/model.md section 9)
        cam = req.camera
        problem = Problem(
            width_m=w, height_m=h,
            start_xy=_local(frame, req.uav.start, w, h),
            mu0_xy=_local(frame, req.last_known, w, h),
            sigma_m=hyps[0].sigma_m if len(hyps) == 1 else min(hy.sigma_m for hy in hyps),  # a mixture: see below
            target_velocity_xy_mps=hyps[0].velocity_xy_mps() if len(hyps) == 1 else (0.0, 0.0),  # compass -> (x, y)
            looks=req.looks,
            altitude_m=req.uav.altitude_m,
            rho_max_m=req.uav.max_speed_mps * req.dt_s,
            rho_min_m=req.uav.min_speed_mps * req.dt_s,
            dt_s=req.dt_s,
            cell_m=req.grid.cell_m,
            max_turn_deg=req.uav.max_turn_deg,
            camera=Camera(hfov_deg=cam.hfov_deg, vfov_deg=cam.vfov_deg, tilt_deg=cam.tilt_deg, ttp=cam.ttp,
                          v50=cam.v50, target_area_m2=req.target.area_m2),
            t_start_s=t_start,
        )
    except InvalidParameter as exc:
        raise core_error(exc, CUSTOM_FIELDS, bbox) from None
    opt = req.optimizer
    vehicle = build_vehicle(req.vehicle, req.uav.max_speed_mps, ("uav", "max_speed_mps"), opt.algorithm)
    vehicle = apply_wind(vehicle, req, problem)  # (a take-off outside: refused with the positions above)
    problem, battery = with_endurance(problem, req.uav, "looks" in req.model_fields_set, vehicle)
    problem = with_climb(problem, req.last_seen, vehicle)
    problem = with_target(problem, req.target, hyps)  # the scenarios, sigma grown by diffusion
    problem = with_prior(problem, req, frame, hyps)  # a prior of POA regions (docs/model.md section 11)
    population, iterations = effective_budget(opt.algorithm, opt.population, opt.iterations)
    check_sensor(problem)
    check_budget(problem, population, iterations, settings)
    check_geometry(problem, frame)
    options = optimizer_options(opt, problem)
    seed = _seed(opt.seed)
    normalised = req.model_dump(mode="json")
    normalised["target"] = normalised_target(req.target, sigma, hyps)
    if req.prior is None:  # a request without a prior is stored as before
        normalised.pop("prior", None)
    normalised["takeoff"] = takeoff
    normalised["optimizer"]["seed"] = seed
    planned_for = None
    if battery is None:  # a request without a battery is stored as before
        for key in ("endurance_s", "reserve_s"):
            normalised["uav"].pop(key, None)
    else:
        normalised["uav"]["reserve_s"] = battery.reserve_s
        normalised["looks"] = problem.looks
        planned_for = {"endurance_s": battery.endurance_s, "reserve_s": battery.reserve_s}
    return JobSpec(req.name, normalised, problem, frame, opt.algorithm, opt.population, iterations, seed, vehicle,
                   options=options, battery=planned_for)


def build_preset(req: PresetPlanRequest, settings: Limits) -> JobSpec:
    check_algorithm(req.optimizer.algorithm)
    try:
        preset = get_preset(req.scenario)
        t_start, takeoff = resolve_last_seen(req.last_seen, req.takeoff)
        problem = preset.problem(sigma_fraction=req.sigma_fraction, cell_m=req.grid.cell_m).with_(t_start_s=t_start)
        if req.looks is not None:
            problem = problem.with_(looks=req.looks)
    except InvalidParameter as exc:
        raise core_error(exc, PRESET_FIELDS) from None
    opt = req.optimizer
    vehicle = build_vehicle(req.vehicle, preset.uav_speed_mps, ("scenario",), opt.algorithm)
    vehicle = apply_wind(vehicle, req, problem)
    problem = with_climb(problem, req.last_seen, vehicle)
    population, iterations = effective_budget(opt.algorithm, opt.population, opt.iterations)
    check_budget(problem, population, iterations, settings)
    options = optimizer_options(opt, problem)
    seed = _seed(opt.seed)
    normalised = req.model_dump(mode="json")
    normalised["sigma_fraction"] = (req.sigma_fraction if req.sigma_fraction is not None
                                    else preset.default_sigma_fraction)
    normalised["optimizer"]["seed"] = seed
    normalised["takeoff"] = takeoff
    normalised["looks"] = problem.looks
    return JobSpec(req.name, normalised, problem, preset.frame, opt.algorithm, opt.population, iterations, seed,
                   vehicle, options=options)


@lru_cache(maxsize=4)
def _open_dem(path: str):
    from pde_search.terrain import Dem

    return Dem(path, field="dem_path")


_J = TypeVar("_J", bound=JobSpec)


def with_terrain(job: _J, uav, settings: Limits) -> _J:
    """``job`` checked against the DEM of ``settings.dem_path`` (:func:`pde_search.terrain.check_clearance`),
    before anything is queued: 422 naming ``uav.altitude_m`` (a preset's: ``scenario``) when the ground comes
    closer than ``uav.min_clearance_m``, ``search_area`` when the DEM does not cover the area or has a nodata
    hole in it. Without a DEM the job is unchanged (a request that did not give min_clearance_m is stored
    without it). ``uav``: the request's UAV (None: a preset's, min_clearance_m the default)."""
    path = getattr(settings, "dem_path", "") or ""
    if not path:
        if uav is not None and "min_clearance_m" not in uav.model_fields_set and isinstance(job.request.get("uav"),
                                                                                              dict):
            job.request["uav"].pop("min_clearance_m", None)
        return job
    from pde_search.terrain import DEFAULT_MIN_CLEARANCE_M, check_clearance

    if job.fleet is not None:
        raise RequestInvalid([error(("body", "fleet"), "a fleet is not checked against the server's DEM "
                                    "(PDE_DEM_PATH) yet: plan each vehicle on its own", "terrain_unsupported")])
    altitude_loc = ("body", "uav", "altitude_m") if uav is not None else ("body", "scenario")
    area_loc = ("body", "search_area") if "search_area" in job.request else ("body", "scenario")
    min_clearance = float(uav.min_clearance_m) if uav is not None else DEFAULT_MIN_CLEARANCE_M
    p = job.problem
    try:
        terrain = check_clearance(_open_dem(path), job.frame, p.width_m, p.height_m, p.start_xy, p.altitude_m,
                                  min_clearance)
    except InvalidParameter as exc:
        if exc.field == "altitude_m":
            raise RequestInvalid([error(altitude_loc, exc.reason, "terrain_clearance", p.altitude_m)]) from None
        if exc.field == "area":
            raise RequestInvalid([error(area_loc, exc.reason, "terrain_coverage")]) from None
        raise RequestInvalid([error(("body",), f"the server's DEM (PDE_DEM_PATH) cannot be read: {exc.reason}",
                                    "terrain_unavailable")]) from None
    if isinstance(job.request.get("uav"), dict):
        job.request["uav"]["min_clearance_m"] = min_clearance
    return dataclasses.replace(job, terrain=terrain)


def build_job(req: CustomPlanRequest | PresetPlanRequest, settings: Limits) -> JobSpec:
    job = build_preset(req, settings) if isinstance(req, PresetPlanRequest) else build_custom(req, settings)
    if getattr(req, "fleet", None) is not None:  # several vehicles (issue 12)
        from .fleet_planning import with_fleet

        refuse_mixture(job.problem, "a fleet (fleet)")
        refuse_regions(job.problem, "a fleet (fleet)")
        if job.battery is not None:  # each vehicle's own battery: issue 21, part 5
            raise RequestInvalid([error(("body", "uav", "endurance_s"), "not for a fleet yet: give looks (each "
                                        "vehicle's sortie is looks x dt_s)", "unsupported", req.uav.endurance_s)])
        if req.wind.speed_mps > 0 or req.wind.gust_mps > 0:  # the fleet's vehicles are built from its own specs
            raise RequestInvalid([error(("body", "wind"), "a fleet is planned in calm air only (for now): plan "
                                        "without wind, or each vehicle on its own", "invalid_parameter")])
        job = with_fleet(job, req, settings)
    else:
        job.request.pop("fleet", None)  # a one-vehicle request is stored as before
    return with_terrain(job, getattr(req, "uav", None), settings)
