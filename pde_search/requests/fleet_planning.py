"""From a request's optional ``fleet`` member to the core's FleetSpec (issue 12).

The request's own checks (pde_search.requests.planning) have built the search problem and frame; this
module validates ``fleet`` against :class:`pde_search.requests.fleet_schemas.FleetRequest`, places every
vehicle's start in the local frame, builds its camera and autopilot, and runs every check
the fleet planner makes before planning (:func:`pde_search.fleet.check_fleet`: altitude bands,
climbs that conflict whatever the plan), so that an infeasible fleet is a 422 naming the
field (``fleet.vehicles[1].altitude_m``), and nothing is stored. The spec is stored in the
plan's ``spec`` column (``{"vehicle": ..., "fleet": {"spec": ..., "rounds": ...}}``); the
worker plans it with :func:`pde_search.fleet.plan_fleet`.
"""
from __future__ import annotations

import dataclasses
import re

from pydantic import ValidationError

from pde_search.errors import InvalidParameter
from pde_search.fleet import Deconfliction, FleetSpec, FleetVehicle, check_fleet, spec_to_dict, vehicle_problem
from pde_search.flight.flown import takeoff_to_first_leg_s
from pde_search.flight.vehicle import vehicle_from_spec
from pde_search.model.camera import Camera
from pde_search.model.fitness import runs_per_look
from pde_search.model.problem import outside_by

from .fleet_schemas import FleetRequest
from .request_checks import check_budget, check_sensor
from .request_errors import RequestInvalid, error

#: the only algorithm that plans a fleet (its vehicles fly their own flight model's looks)
FLEET_ALGORITHM = "flyable_pde"
#: core names -> request names inside fleet.vehicles[i]
_NAMES = {"start_xy": "start", "speed_mps": "max_speed_mps"}
_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def fleet_location(field: str) -> tuple:
    """``fleet.vehicles[1].start_xy`` -> ("body", "fleet", "vehicles", 1, "start")."""
    parts = [int(i) if i else _NAMES.get(name, name) for name, i in _PART.findall(field)]
    return ("body",) + tuple(parts)


def with_fleet(job, req, settings):
    """``job`` (pde_search.requests.planning.JobSpec) with its fleet, checked; raises RequestInvalid (422)."""
    try:
        fr = FleetRequest.model_validate(req.fleet, strict=True)
    except ValidationError as exc:
        raise RequestInvalid([error(("body", "fleet") + tuple(e["loc"]), e["msg"], e["type"])
                              for e in exc.errors()]) from None
    if job.algorithm != FLEET_ALGORITHM:
        raise RequestInvalid([error(("body", "optimizer", "algorithm"),
                                    f"a fleet is planned with {FLEET_ALGORITHM} (each vehicle's flown looks); "
                                    f"got {job.algorithm!r}", "invalid_parameter", job.algorithm)])
    if job.options.get("coarse_cell_m") is not None:
        raise RequestInvalid([error(("body", "optimizer", "coarse_cell_m"), "not supported for a fleet yet: "
                                    "leave it out", "invalid_parameter", job.options["coarse_cell_m"])])
    problem, frame = job.problem, job.frame
    vehicles, errs = [], []
    for i, v in enumerate(fr.vehicles):
        loc = ("body", "fleet", "vehicles", i)
        x, y = (float(c) for c in frame.to_xy(v.start.lon, v.start.lat))
        where = outside_by(x, y, problem.width_m, problem.height_m)
        if where and max(-x, x - problem.width_m, -y, y - problem.height_m) > 1e-6:
            errs.append(error(loc + ("start",), f"({v.start.lat}, {v.start.lon}) lies {where} of the search area",
                              "outside_area"))
            continue
        x, y = min(max(x, 0.0), problem.width_m), min(max(y, 0.0), problem.height_m)
        cam = None
        if v.camera is not None:
            c = v.camera
            cam = Camera(hfov_deg=c.hfov_deg, vfov_deg=c.vfov_deg, tilt_deg=c.tilt_deg, ttp=c.ttp, v50=c.v50,
                         target_area_m2=problem.camera.target_area_m2)
        vehicle = job.vehicle
        if v.vehicle is not None:
            try:
                vehicle = vehicle_from_spec(v.vehicle.autopilot, v.vehicle.params)
            except InvalidParameter as exc:
                errs.append(error(loc + tuple(exc.field.split(".")), exc.reason, "invalid_parameter"))
                continue
        vehicles.append(FleetVehicle((x, y), v.altitude_m, v.max_speed_mps, cam, vehicle, v.takeoff_delay_s, v.name))
    if errs:
        raise RequestInvalid(errs)
    climb = takeoff_to_first_leg_s(job.vehicle, problem.altitude_m) if req.last_seen is not None else 0.0
    spec = FleetSpec(tuple(vehicles), Deconfliction(**fr.deconfliction.model_dump()),
                     max(problem.t_start_s - climb, 0.0))
    problems = []
    try:
        check_fleet(problem, spec)
        for i in range(len(vehicles)):
            vp = vehicle_problem(problem, spec, i)
            problems.append(vp)
            try:
                check_sensor(vp)
            except RequestInvalid as exc:  # the vehicle's own camera or altitude
                raise RequestInvalid([error(("body", "fleet", "vehicles", i, "altitude_m"), e["msg"], e["type"])
                                      for e in exc.errors]) from None
    except InvalidParameter as exc:
        raise RequestInvalid([error(fleet_location(exc.field), exc.reason, "invalid_parameter")]) from None
    k = len(vehicles)
    passes = k * (1 + (fr.rounds if k > 1 else 0)) + (1 if fr.joint and k > 1 else 0)
    widest = max(problems, key=runs_per_look)  # the largest footprint costs the most per look
    check_budget(widest, job.population, (job.iterations + 1) * passes - 1, settings)
    request = dict(job.request)
    request["fleet"] = fr.model_dump(mode="json")
    return dataclasses.replace(job, request=request, fleet={"spec": spec_to_dict(spec), "rounds": fr.rounds,
                                                                       "joint": fr.joint})
