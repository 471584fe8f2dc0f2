"""From a validated request to the planner core's ``Problem`` and ``LocalFrame``.

pydantic (app.schemas) has already checked types and ranges; this module does the
checks that need more than one field (search area shape, positions inside the area,
algorithm name, compute budget) and turns the core's ``InvalidParameter`` into the
same 422 entries, naming the request field (e.g. ``uav.start``, ``camera.tilt_deg``).
"""
from __future__ import annotations

import math
import re
import secrets
from dataclasses import dataclass

from pde_search import optimizers
from pde_search.model.camera import Camera
from pde_search.model.fitness import runs_per_look
from pde_search.errors import InvalidParameter
from pde_search.geo import LocalFrame
from pde_search.presets import get_preset
from pde_search.model.problem import Problem

from .errors import RequestInvalid, error
from .schemas import CustomPlanRequest, PresetPlanRequest
from .settings import Settings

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
    "camera.target_area_m2": ("target", "area_m2"),
    "center.lat": ("search_area", "center", "lat"),
    "center.lon": ("search_area", "center", "lon"),
    "bbox": ("search_area", "bbox"),
    "bbox.lat": ("search_area", "bbox"),
    "bbox.lon": ("search_area", "bbox"),
}
#: core field -> request path (preset requests)
PRESET_FIELDS = {"sigma_fraction": ("sigma_fraction",), "cell_m": ("grid", "cell_m"), "scenario": ("scenario",)}

_INDEX = re.compile(r"\[\d+\]$")
_EDGE_TOLERANCE_M = 1e-6  # positions this close outside the area (projection round-off) count as on its edge


@dataclass(frozen=True)
class JobSpec:
    """Everything a worker needs, plus the normalised request that is stored with the plan."""

    name: str | None
    request: dict
    problem: Problem
    frame: LocalFrame
    algorithm: str
    population: int
    iterations: int
    seed: int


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


def effective_budget(algorithm: str, population: int, iterations: int) -> tuple[int, int]:
    """(population, iterations) that the run really costs: patterns ignore both and score one batch."""
    if getattr(optimizers.ALGORITHMS[algorithm], "iterative", True):
        return population, iterations
    return PATTERN_CANDIDATES, 0


def check_budget(problem: Problem, population: int, iterations: int, settings: Settings) -> None:
    """Refuse work that would run for hours: looks x population x (iterations+1) x runs per look.

    The evaluator's work is proportional to runs (a look's covered cells on one grid row), about
    the footprint's extent across the rows / cell per look (``runs_per_look``), not to its cells.
    """
    rows = runs_per_look(problem)
    per_iteration = problem.looks * population * rows
    total = per_iteration * (iterations + 1)
    what = (f"looks {problem.looks} x population {population} x (iterations {iterations} + 1) x runs per look "
            f"{rows:.1f} = {total:.3g}")
    if total > settings.compute_budget:
        raise RequestInvalid([error(
            ("body", "optimizer"),
            f"compute budget exceeded: {what} > budget {settings.compute_budget:.3g} (PDE_COMPUTE_BUDGET); "
            "use fewer iterations, a smaller population, fewer looks or a coarser grid.cell_m",
            "budget_exceeded")])
    if per_iteration > settings.iteration_budget:
        raise RequestInvalid([error(
            ("body", "optimizer", "population"),
            f"compute budget of one iteration exceeded: looks {problem.looks} x population {population} x runs "
            f"per look {rows:.1f} = {per_iteration:.3g} > {settings.iteration_budget:.3g} "
            "(PDE_ITERATION_BUDGET); use a smaller population, fewer looks or a coarser grid.cell_m",
            "budget_exceeded")])


def _seed(seed: int | None) -> int:
    return secrets.randbelow(2**31) if seed is None else seed  # below 2**31 like the core: exact in JavaScript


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
            errs.append(error(loc + ("bbox",), "must be [min_lon, min_lat, max_lon, max_lat] with min < max",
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


def build_custom(req: CustomPlanRequest, settings: Settings) -> JobSpec:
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
        sigma = req.target.sigma_m if req.target.sigma_m is not None else 0.25 * min(w, h)
        course = math.radians(req.target.course_deg)
        speed = req.target.speed_mps
        cam = req.camera
        problem = Problem(
            width_m=w, height_m=h,
            start_xy=_local(frame, req.uav.start, w, h),
            mu0_xy=_local(frame, req.last_known, w, h),
            sigma_m=sigma,
            target_velocity_xy_mps=(speed * math.sin(course), speed * math.cos(course)),  # compass -> (east, north)
            looks=req.looks,
            altitude_m=req.uav.altitude_m,
            rho_max_m=req.uav.max_speed_mps * req.dt_s,
            rho_min_m=req.uav.min_speed_mps * req.dt_s,
            dt_s=req.dt_s,
            cell_m=req.grid.cell_m,
            max_turn_deg=req.uav.max_turn_deg,
            camera=Camera(hfov_deg=cam.hfov_deg, vfov_deg=cam.vfov_deg, tilt_deg=cam.tilt_deg, ttp=cam.ttp,
                          v50=cam.v50, target_area_m2=req.target.area_m2),
        )
    except InvalidParameter as exc:
        raise core_error(exc, CUSTOM_FIELDS, bbox) from None
    opt = req.optimizer
    population, iterations = effective_budget(opt.algorithm, opt.population, opt.iterations)
    check_budget(problem, population, iterations, settings)
    seed = _seed(opt.seed)
    normalised = req.model_dump(mode="json")
    normalised["target"]["sigma_m"] = sigma
    normalised["optimizer"]["seed"] = seed
    return JobSpec(req.name, normalised, problem, frame, opt.algorithm, opt.population,
                   iterations, seed)


def build_preset(req: PresetPlanRequest, settings: Settings) -> JobSpec:
    check_algorithm(req.optimizer.algorithm)
    try:
        preset = get_preset(req.scenario)
        problem = preset.problem(sigma_fraction=req.sigma_fraction, cell_m=req.grid.cell_m)
    except InvalidParameter as exc:
        raise core_error(exc, PRESET_FIELDS) from None
    opt = req.optimizer
    population, iterations = effective_budget(opt.algorithm, opt.population, opt.iterations)
    check_budget(problem, population, iterations, settings)
    seed = _seed(opt.seed)
    normalised = req.model_dump(mode="json")
    normalised["sigma_fraction"] = (req.sigma_fraction if req.sigma_fraction is not None
                                    else preset.default_sigma_fraction)
    normalised["optimizer"]["seed"] = seed
    return JobSpec(req.name, normalised, problem, preset.frame, opt.algorithm, opt.population, iterations, seed)


def build_job(req: CustomPlanRequest | PresetPlanRequest, settings: Settings) -> JobSpec:
    if isinstance(req, PresetPlanRequest):
        return build_preset(req, settings)
    return build_custom(req, settings)
