"""From /searches requests to the core: the incident, the next sortie's job, what a sortie flew.

- An incident is checked by building the plan request it is part of (:mod:`pde_search.requests.planning`):
  the same checks and messages as POST /plans, naming the same fields.
- Sortie n is a plan request of the incident's fields and the sortie's (UAV, vehicle, looks,
  take-off time, optimiser), planned with the flown looks of sorties 1..n-1 as its fixed
  prefix (``spec.fixed`` of its plan; the worker passes them to ``make_plan(fixed=...)``).
- What a sortie flew: its plan's predicted looks ("flown as planned"), or the looks of a
  flight log (:func:`pde_search.flight.logs.read_log` + ``flown_looks``) against the sortie's
  planned look times. A log that is corrupt, truncated, has no position or does not overlap
  the sortie is a 422 naming ``log``.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from pde_search import jobs
from pde_search.errors import InvalidParameter
from pde_search.flight.logs.clock import MAX_UTC_S, MIN_UTC_S, iso_utc
from pde_search.geo import LocalFrame
from pde_search.model.looks import Looks
from pde_search.model.posterior import sortie_outlook
from pde_search.model.problem import Problem
from pde_search.search.geojson import predicted_looks, predicted_track

from . import planning
from .planning import JobSpec
from .request_checks import Limits
from .request_errors import RequestInvalid, error
from .schemas import CustomPlanRequest, PresetPlanRequest
from .search_schemas import CustomSearchRequest, PresetSearchRequest, SortieRequest

#: vertices kept of a flown track (for display: the looks carry the full detail)
MAX_TRACK_VERTICES = 2000
#: a flight log none of whose positions comes this close (m) to the search area is from somewhere else: 422
REACH_M = 1000.0
#: the longest sortie a log may hold photos of (s): no battery of a SAR multirotor lasts an hour
MAX_SORTIE_S = 3600.0
#: photos allowed per planned camera interval of MAX_SORTIE_S (a camera may shoot faster than planned)
PHOTO_MARGIN = 2.0
#: incident fields a sortie's plan request takes from the search (custom / preset)
CUSTOM_INCIDENT = ("last_known", "search_area", "target", "camera", "grid")
PRESET_INCIDENT = ("scenario", "sigma_fraction", "grid")


@dataclass(frozen=True)
class SearchSpec:
    name: str | None
    request: dict
    problem: Problem
    frame: LocalFrame
    last_seen_utc: float


@dataclass(frozen=True)
class SortieJobSpec(JobSpec):
    """A plan of the queue that is sortie ``search["sortie"]`` of a search: its fixed prefix travels in
    the plan's spec."""

    fixed: Looks = field(default_factory=Looks.empty)
    search: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return jobs.SORTIE

    def context(self) -> dict:
        return {**super().context(), "fixed": self.fixed.to_dict(), "search": self.search}


def _utc(value: str, field_: str) -> float:
    """An ISO 8601 time with a zone -> Unix seconds; 422 naming ``field_`` outside 2000..2100, the range flight
    logs' clocks are read in (:data:`pde_search.flight.logs.clock.MIN_UTC_S`), so that a search whose logs could
    never be placed in time is refused when it is created, not at its first log upload."""
    t = planning._parse_time(value, field_).timestamp()
    if not MIN_UTC_S <= t <= MAX_UTC_S:
        raise RequestInvalid([error(("body", field_), f"{value} is not a plausible time of a search: it must lie "
                                    f"between {iso_utc(MIN_UTC_S)} and {iso_utc(MAX_UTC_S)} (the range a flight "
                                    "log's clock is read in)", "out_of_range", value)])
    return t


def build_search(req: CustomSearchRequest | PresetSearchRequest, settings: Limits) -> SearchSpec:
    """Check the incident (422 naming the field) and build its problem and frame."""
    last_seen = _utc(req.last_seen, "last_seen")
    body = req.model_dump(mode="json")
    probe = {**body, "takeoff": req.last_seen, "optimizer": {"population": 4, "iterations": 0, "seed": 0}}
    if isinstance(req, PresetSearchRequest):
        spec = planning.build_preset(PresetPlanRequest.model_validate(probe), settings)
        body["sigma_fraction"] = spec.request["sigma_fraction"]
    else:
        # the sortie's UAV comes later: a high probe altitude, so that the footprint checks (target area,
        # grid cell) do not refuse an incident that a sortie flying higher could search
        probe["uav"] = {"start": body["last_known"], "altitude_m": 100.0}
        spec = planning.build_custom(CustomPlanRequest.model_validate(probe), settings)
        planning.refuse_mixture(spec.problem, "a search of several sorties (POST /searches)")
        planning.refuse_regions(spec.problem, "a search of several sorties (POST /searches)")
        body["target"] = spec.request["target"]  # sigma_m resolved, stored as a single drift always was
    return SearchSpec(req.name, body, spec.problem, spec.frame, last_seen)


def _sortie_error(exc: RequestInvalid, takeoff: str, last_seen: str) -> RequestInvalid:
    """The plan checks' errors in the sortie's terms: a take-off before last seen (or a week after it) is the
    take-off's fault, said of the take-off, with the take-off as its input."""
    for e in exc.errors:
        if e["loc"] == ["body", "last_seen"]:
            e["loc"], e["input"] = ["body", "takeoff"], takeoff
            dt = (planning._parse_time(takeoff, "takeoff") - planning._parse_time(last_seen, "last_seen"))
            if e.get("type") == "after_takeoff":
                e["msg"] = (f"{takeoff} is {-dt.total_seconds():.0f} s before the person was last seen "
                            f"({last_seen}, the search's last_seen): the take-off cannot come first")
            elif e.get("type") == "out_of_range":
                e["msg"] = (f"{takeoff} is {dt.total_seconds() / 86400:.1f} days after the person was last seen "
                            f"({last_seen}, the search's last_seen); at most 7 days")
    return exc


def build_sortie(search: dict, req: SortieRequest, *, number: int, fixed: Looks, earlier: list[dict],
                 settings: Limits) -> SortieJobSpec:
    """The job of sortie ``number`` of ``search`` (its stored request, ``kind`` and ``id``)."""
    incident = search["request"]
    body = {"name": req.name, "last_seen": incident["last_seen"], "takeoff": req.takeoff,
            "vehicle": req.vehicle.model_dump(), "optimizer": req.optimizer.model_dump()}
    try:
        if "scenario" in incident:
            body.update({k: incident[k] for k in PRESET_INCIDENT}, looks=req.looks)
            spec = planning.build_preset(PresetPlanRequest.model_validate(body), settings)
            if req.uav is not None or req.dt_s is not None:
                spec = _preset_with_uav(spec, req, settings)
        else:
            if req.uav is None:
                raise RequestInvalid([error(("body", "uav"), "required for a search described by coordinates: "
                                                             "the sortie's start, altitude and speeds", "missing")])
            body.update({k: incident[k] for k in CUSTOM_INCIDENT}, uav=req.uav.model_dump(),
                        dt_s=req.dt_s if req.dt_s is not None else 1.0)
            if req.looks is not None or req.uav.endurance_s is None:  # with a battery: its looks by default
                body["looks"] = req.looks if req.looks is not None else 30
            spec = planning.build_custom(CustomPlanRequest.model_validate(body), settings)
    except RequestInvalid as exc:
        raise _sortie_error(exc, req.takeoff, incident["last_seen"]) from None
    context = {"search_id": search["id"], "sortie": number, "earlier": earlier}
    sortie = SortieJobSpec(spec.name, spec.request, spec.problem, spec.frame, spec.algorithm, spec.population,
                           spec.iterations, spec.seed, spec.vehicle, options=spec.options, battery=spec.battery,
                           fixed=fixed, search=context)
    try:
        return planning.with_terrain(sortie, req.uav, settings)  # the server's DEM: the sortie's clearance
    except RequestInvalid as exc:
        raise _sortie_error(exc, req.takeoff, incident["last_seen"]) from None


def _preset_with_uav(spec: JobSpec, req: SortieRequest, settings: Limits) -> JobSpec:
    """A preset sortie flown from another start, altitude, speed or camera interval."""
    problem, frame = spec.problem, spec.frame
    changes: dict = {}
    dt = req.dt_s if req.dt_s is not None else problem.dt_s
    speed = problem.rho_max_m / problem.dt_s
    if req.uav is not None:
        u = req.uav
        if u.endurance_s is not None or u.reserve_s is not None:
            raise RequestInvalid([error(("body", "uav", "endurance_s" if u.endurance_s is not None else "reserve_s"),
                                        "not for a sortie of a preset search yet: give looks (or describe the "
                                        "search by coordinates)", "unsupported")])
        x, y = (float(v) for v in frame.to_xy(u.start.lon, u.start.lat))
        changes.update(start_xy=(x, y), altitude_m=u.altitude_m, max_turn_deg=u.max_turn_deg,
                       rho_min_m=u.min_speed_mps * dt)
        speed = u.max_speed_mps
        climb_before = planning.takeoff_to_first_leg_s(spec.vehicle, problem.altitude_m)
        climb_after = planning.takeoff_to_first_leg_s(spec.vehicle, u.altitude_m)
        changes["t_start_s"] = min(problem.t_start_s - climb_before + climb_after, planning.MAX_START_S)
    changes.update(dt_s=dt, rho_max_m=speed * dt)
    try:
        problem = problem.with_(**changes)
    except InvalidParameter as exc:
        raise planning.core_error(exc, planning.CUSTOM_FIELDS) from None
    if req.uav is not None:
        planning.check_takeoff(problem, spec.algorithm, req.uav.start)
    planning.check_sensor(problem)
    population, iterations = planning.effective_budget(spec.algorithm, spec.population, spec.iterations)
    planning.check_budget(problem, population, iterations, settings)
    request = {**spec.request, "uav": None if req.uav is None else req.uav.model_dump(mode="json"), "dt_s": dt}
    return JobSpec(spec.name, request, problem, frame, spec.algorithm, spec.population, spec.iterations, spec.seed,
                   spec.vehicle, options=planning.optimizer_options(req.optimizer, problem))


# ----------------------------------------------------------------------- what was flown
@dataclass(frozen=True)
class Flown:
    """What a sortie flew: its looks, the track (``[[lon, lat], ...]``), the source and its SHA-256, the report."""

    source: str
    filename: str | None
    sha256: str
    looks: Looks
    track: list
    report: dict


def _decimated(lon, lat) -> list:
    step = max(1, math.ceil(len(lon) / MAX_TRACK_VERTICES))
    idx = list(range(0, len(lon), step))
    if idx and idx[-1] != len(lon) - 1:
        idx.append(len(lon) - 1)
    return [[float(lon[i]), float(lat[i])] for i in idx]


def flown_as_planned(plan_geojson_text: str) -> Flown:
    """The plan's predicted looks (its ``look`` features) and predicted track (``flown_track``)."""
    doc = json.loads(plan_geojson_text)
    looks = predicted_looks(doc)
    track = predicted_track(doc)
    lon = [c[0] for c in track]
    lat = [c[1] for c in track]
    report = {"source": "the plan's predicted flown looks", "looks": len(looks),
              "duration_s": doc["plan"]["mission"]["duration_s"]}
    return Flown("as_planned", None, hashlib.sha256(plan_geojson_text.encode()).hexdigest(), looks,
                 _decimated(lon, lat), report)


def planned_look_times_utc(problem: Problem, last_seen_utc: float) -> np.ndarray:
    """The sortie's planned look times (UTC s): t0 + k dt after last seen, k = 1..N."""
    return last_seen_utc + problem.t_start_s + problem.dt_s * np.arange(1, problem.looks + 1)


def max_photos(problem: Problem) -> int:
    """The most photos a sortie of ``problem`` could have taken: :data:`MAX_SORTIE_S` of flight at the planned
    camera interval, twice over (a camera may shoot faster than planned), and never fewer than twice its looks."""
    return max(2 * problem.looks, math.ceil(PHOTO_MARGIN * MAX_SORTIE_S / problem.dt_s))


def _reach_error(track, problem: Problem, frame: LocalFrame) -> str | None:
    """Why ``track`` cannot be this sortie's flight: none of its positions within :data:`REACH_M` of the area."""
    from pde_search.model.problem import outside_by

    x, y = (np.asarray(v, float) for v in frame.to_xy(track.lon_deg, track.lat_deg))
    w, h = problem.width_m, problem.height_m
    dx = np.maximum(np.maximum(-x, x - w), 0.0)
    dy = np.maximum(np.maximum(-y, y - h), 0.0)
    d = np.hypot(dx, dy)
    d = np.where(np.isfinite(d), d, np.inf)
    i = int(np.argmin(d))
    if d[i] <= REACH_M:
        return None
    where = outside_by(float(x[i]), float(y[i]), w, h) if np.isfinite(d[i]) else "far"
    return (f"is not a flight of this search: none of its {len(track)} positions lies within {REACH_M:g} m of the "
            f"search area (the nearest, ({track.lat_deg[i]:.6f}, {track.lon_deg[i]:.6f}), lies {where} of it); "
            "nothing was stored")


def flown_from_log(data: bytes, filename: str | None, problem: Problem, frame: LocalFrame,
                   last_seen_utc: float) -> Flown:
    """The looks of a flight log against the sortie's plan (422 naming ``log`` when it gives none, when none of
    its positions comes within :data:`REACH_M` of the search area, or when it has more photos than the sortie
    could have taken, :func:`max_photos`)."""
    from pde_search.flight.logs import flown_looks, read_log

    try:
        track = read_log(data, filename)
        far = _reach_error(track, problem, frame)
        if far:
            raise InvalidParameter("log", far)
        cap = max_photos(problem)
        if len(track.camera) > cap:
            raise InvalidParameter("log", f"has {len(track.camera)} camera events ({track.camera.source}): more than "
                                          f"the {cap} photos a sortie could take ({MAX_SORTIE_S / 3600:g} h of flight "
                                          f"at its {problem.dt_s:g} s camera interval, x{PHOTO_MARGIN:g}); nothing "
                                          "was stored")
        looks, report = flown_looks(track, frame=frame, camera=problem.camera, last_seen_utc=last_seen_utc,
                                    planned_look_times_utc=planned_look_times_utc(problem, last_seen_utc),
                                    altitude_m=problem.altitude_m)
    except InvalidParameter as exc:
        raise RequestInvalid([error(("body", exc.field), exc.reason, "invalid_log")]) from None
    return Flown(track.format, filename, track.sha256, looks, _decimated(track.lon_deg, track.lat_deg),
                 report.to_dict())


def standing(problem: Problem, flown: Looks) -> dict:
    """The search after ``flown``: P(success), P(undetected), and the part of it still in the area at the
    last look."""
    out = sortie_outlook(problem, flown, Looks.empty())
    return {"cumulative_detection_probability": out.j_after, "p_undetected": out.p_undetected,
            "p_undetected_in_area": out.p_undetected_in_area, "at_s": out.at_s, "flown_looks": len(flown)}
