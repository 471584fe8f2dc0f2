"""Plan GeoJSON (RFC 7946): the one writer the CLI and the service share.

A FeatureCollection with a top-level foreign member ``plan`` and features whose
``properties.kind`` is one of:

- ``search_area``, ``last_known_position``, ``target_track`` (the belief's mean from the
  mission start to its end), ``belief_region`` (the 50 % and 90 % highest-density regions
  of the belief at mission start, property ``probability``);
- ``path``: the mission's route, a LineString through its waypoints;
- ``waypoint`` (index 0 = the start, 1..M the ends of the legs): what the vehicle is told
  to fly, read back by the mission builder (:mod:`pde_search.flight.mission`): ``x_m``,
  ``y_m``, ``altitude_m``, ``heading_deg`` (the leg's direction), ``speed_mps`` (the leg's
  ground speed), ``hold_s``, optional ``yaw_deg`` / ``yaw_rate_dps`` / ``yaw_direction``
  (a hover that turns the camera), ``t_s`` (predicted time the autopilot reports it
  reached, seconds after the first leg starts);
- ``flown_track``: the trajectory the flight model predicts (LineString at 2 Hz, with
  ``t_s`` and ``heading_deg`` per vertex);
- ``transit`` (a take-off outside the area only): the flown track until the vehicle enters the
  area; ``return``: the return to launch from the mission's end (:func:`sortie_features`);
- ``look`` (index 1..n): where each photo is taken, facing where (``heading_deg``), when
  (``t_s`` after the first leg starts), with its ``p_d`` and the ``cumulative_detection``
  after it; ``footprint``: each look's camera footprint (property ``look``);
- ``ideal_path`` (the paper's algorithms only): the idealised path they optimised, one
  vertex per look;
- ``scenario_track`` (a mixture target only, docs/model.md section 9): each scenario's belief
  mean from the mission start to its end, with its ``weight``, ``speed_mps``, ``course_deg``,
  ``sigma_m``, ``pod`` and ``posterior_weight``. For a mixture ``target_track`` is the mixture's
  mean and there is no ``belief_region`` (the mixture's regions are not discs).
- ``prior_region`` (a prior of regions only, docs/model.md section 11): each polygon of the prior (clipped to
  nothing: as given), with its ``index``, ``name``, ``poa`` (before the sortie), ``area_m2`` (its part inside
  the search area), ``pod`` (this sortie's probability of detection if the person is there) and
  ``posterior_poa`` (the probability the person is there after the sortie found nothing). There is no
  ``belief_region`` either (the Gaussian's discs).

``plan`` carries ``detection_probability`` (J in flight: of the predicted looks, the
number every plan is judged by; = ``detection_probability_flown``),
``detection_probability_ideal`` (J of the paper's idealised looks, for the algorithms that
optimise it; null for flight plans), both cumulative curves, ``mission`` (duration, looks,
legs, time budget; the whole sortie: climb, transit in, search, return, descent and total seconds,
the endurance and what is left of it, :func:`mission_report`), ``vehicle`` (autopilot and
parameters of the prediction), ``belief``
(the belief at mission start on a coarse grid, :func:`pde_search.model.regions.coarse_grid`),
``frame``, ``problem``, ``terrain`` (``{"model": "flat", ...}`` without a DEM; with one the DEM, the take-off
ground elevation and the smallest clearance along the flown track: :mod:`pde_search.terrain`), the algorithm's
run and ``format`` (2; format 1 plans had one
waypoint per look and no flown prediction). A mixture target adds ``plan.scenarios`` (the table of
:func:`scenario_rows`: per scenario its weight, speed, course, sigma, the sortie's probability of
detection and the scenario's posterior weight) and its ``belief`` holds the mixture's ``mass`` grid
(:func:`pde_search.model.mixture.mixture_coarse_grid`). A prior of regions adds ``plan.prior`` (the table of
:func:`prior_table`: per region and for the rest of the area outside them, the POA, POD and posterior POA)
and its ``belief`` holds the prior's ``mass`` grid (:func:`pde_search.model.prior.region_coarse_grid`). A
sortie of a search (planned after earlier sorties' flown looks) adds ``plan.search`` and the
``earlier_track`` / ``earlier_footprint`` features: :mod:`pde_search.search.geojson` (docs/searches.md).
Coordinates are [lon, lat] in WGS84 degrees; polygon rings are closed with counter-clockwise exteriors.
Headings are compass degrees.
"""
from __future__ import annotations

import numpy as np

from . import __version__
from .flight.wind import vehicle_report, wind_report
from .geo import compass_deg
from .model.mixture import mixture_coarse_grid
from .model.posterior import region_report
from .model.prior import region_coarse_grid
from .model.regions import coarse_grid, region_polygon
from .planner import Plan
from .terrain.clearance import FLAT

FORMAT = 2
FEATURE_KINDS = ("search_area", "last_known_position", "target_track", "belief_region", "path", "waypoint",
                 "flown_track", "return", "look", "footprint", "ideal_path")
#: the kinds a take-off outside the search area adds (:func:`sortie_features`)
TAKEOFF_OUTSIDE_KINDS = ("transit",)
#: the kinds a mixture target's plan adds (and it has no belief_region)
MIXTURE_KINDS = ("scenario_track",)
#: the kinds a prior of regions adds (and it has no belief_region)
PRIOR_KINDS = ("prior_region",)
#: probabilities of the belief regions written into every plan
REGION_PROBABILITIES = (0.5, 0.9)
#: vertices per second of the flown_track feature (fewer for a mission so long that it would pass
#: MAX_TRACK_VERTICES)
TRACK_RATE_HZ = 2.0
MAX_TRACK_VERTICES = 5000


def _lonlat(frame, xs, ys) -> list[list[float]]:
    lon, lat = frame.to_lonlat(np.asarray(xs, float), np.asarray(ys, float))
    return [[float(a), float(b)] for a, b in zip(np.atleast_1d(lon), np.atleast_1d(lat))]


def _feature(geometry: dict, **properties) -> dict:
    return {"type": "Feature", "geometry": geometry, "properties": properties}


def _ring(frame, poly) -> list[list[float]]:
    return _lonlat(frame, list(poly[:, 0]) + [poly[0, 0]], list(poly[:, 1]) + [poly[0, 1]])


def _floats(a) -> list[float]:
    return [float(v) for v in a]


def scenario_rows(plan: Plan) -> list[dict] | None:
    """The mixture's table (None for a single target): per scenario, in the problem's order, ``index``,
    ``weight`` (before the sortie), ``speed_mps``, ``course_deg`` (compass; null when stationary),
    ``sigma_m`` (held during the sortie), ``velocity_xy_mps``, ``pod`` (this sortie's probability of
    detection given the scenario), ``posterior_weight`` (the scenario's probability after the sortie
    found nothing) and, after earlier looks, ``weight_before``."""
    if len(plan.problem.scenarios) < 2 or plan.scenarios is None:
        return None
    rows = []
    for k, (sc, rep) in enumerate(zip(plan.problem.scenarios, plan.scenarios)):
        vx, vy = (float(v) for v in sc.velocity_xy_mps)
        speed = float(np.hypot(vx, vy))
        rows.append({"index": k, "weight": float(sc.weight), "speed_mps": speed,
                     "course_deg": round(compass_deg(float(np.arctan2(vy, vx))), 9) if speed > 0 else None,
                     "sigma_m": float(sc.sigma_m), "velocity_xy_mps": [vx, vy],
                     **{key: rep[key] for key in ("pod", "posterior_weight", "weight_before") if key in rep}})
    return rows


def prior_table(plan: Plan) -> dict | None:
    """What the sortie found out about a prior of regions (None without one): ``regions`` (per region, in the
    problem's order: ``index``, ``name``, ``poa``, ``area_m2`` inside the search area, ``pod``,
    ``posterior_poa`` = POA (1 - POD) / (1 - J)), ``outside`` (the rest of the area: the same, ``pod`` null
    when it holds no mass), ``detection_probability`` (J of the flown looks), ``cell_mass`` (how cells hold the
    prior: by the area fraction of each polygon in the cell) and ``drift_xy_mps`` (the prior's drift; 0, 0:
    stationary)."""
    problem = plan.problem
    if not problem.regions:
        return None
    rep = plan.regions if plan.regions is not None else region_report(problem, plan.flight.looks, plan.fixed)
    assert rep is not None
    return {**rep, "cell_mass": "area fraction",
            "drift_xy_mps": [float(v) for v in problem.target_velocity_xy_mps]}


def _prior_features(plan: Plan, table: dict) -> list[dict]:
    from shapely.geometry import Polygon
    from shapely.geometry.polygon import orient

    out = []
    for region, row in zip(plan.problem.regions, table["regions"]):
        ring = np.asarray(orient(Polygon(region.vertices), 1.0).exterior.coords)  # closed, counter-clockwise
        out.append(_feature({"type": "Polygon", "coordinates": [_lonlat(plan.frame, ring[:, 0], ring[:, 1])]},
                            kind="prior_region", **row))
    return out


def sortie_features(plan: Plan) -> list[dict]:
    """The way in and out (issue 21): ``transit`` (from a take-off outside the area, the predicted
    track until the vehicle enters it: ``duration_s``, ``length_m``; none from inside) and ``return``
    (the return to launch, a straight line from the mission's end to the take-off point at the
    return speed: ``duration_s``, ``length_m``, ``speed_mps``)."""
    from .flight.sortie import return_speed_mps, transit_in

    problem, frame, flight = plan.problem, plan.frame, plan.flight
    vehicle_index = int(flight.looks.vehicle[0]) if len(flight.looks) else 0
    out = []
    transit_s, transit_m = transit_in(problem, flight)
    if transit_s > 0:
        t = np.linspace(0.0, transit_s, int(min(max(transit_s * TRACK_RATE_HZ, 1), MAX_TRACK_VERTICES)) + 1)
        poses = flight.trajectory.sample(t)
        out.append(_feature({"type": "LineString", "coordinates": _lonlat(frame, poses.x_m, poses.y_m)},
                            kind="transit", duration_s=float(transit_s), length_m=float(transit_m),
                            vehicle=vehicle_index))
    end = flight.plan.waypoints_xy[-1]
    (x0, y0), speed = problem.start_xy, return_speed_mps(plan.vehicle)
    length = float(np.hypot(end[0] - x0, end[1] - y0))
    out.append(_feature({"type": "LineString", "coordinates": _lonlat(frame, [end[0], x0], [end[1], y0])},
                        kind="return", duration_s=length / speed, length_m=length, speed_mps=float(speed),
                        vehicle=vehicle_index))
    return out


def mission_report(plan: Plan, battery: dict | None = None) -> dict:
    """``plan.mission``: the mission from t0 (duration, budget, looks, legs, the camera), and the whole
    sortie the flight model predicts (:func:`pde_search.flight.sortie.sortie_times`: climb, transit in,
    search, return, descent, total, in s; the transit and return in m); with the ``battery``
    (endurance_s, reserve_s) also what is left of it on landing (endurance_left_s = endurance - total,
    at least the reserve; null without a battery)."""
    from .flight.sortie import sortie_times

    problem, fplan, traj, looks = plan.problem, plan.flight.plan, plan.flight.trajectory, plan.flight.looks
    report = {
        "duration_s": float(traj.duration_s),
        "budget_s": float(problem.looks * problem.dt_s),
        "looks": len(looks),
        "legs": len(fplan.legs),
        "dt_s": float(problem.dt_s),
        "camera": "a photo every dt_s from the start of the first leg",
        "t0_after_last_seen_s": float(problem.t_start_s),
    }
    times = sortie_times(problem, plan.vehicle, plan.flight)
    report.update(times)
    e = r = left = None
    if battery is not None:
        e, r = float(battery["endurance_s"]), float(battery["reserve_s"])
        left = e - times["total_s"]
    report.update(endurance_s=e, reserve_s=r, endurance_left_s=left)
    return report


def plan_geojson(plan: Plan, *, battery: dict | None = None, terrain: dict | None = None) -> dict:
    """The plan as a GeoJSON FeatureCollection dictionary (JSON-serialisable); battery: the battery it was
    planned for ({"endurance_s", "reserve_s"}, :func:`mission_report`), or None; terrain: ``plan.terrain``
    (:func:`pde_search.terrain.terrain_report`), None: flat ground (:data:`pde_search.terrain.FLAT`)."""
    problem, frame, res, flight = plan.problem, plan.frame, plan.result, plan.flight
    mixture = len(problem.scenarios) > 1
    shown = problem.scenario_problems()[0][1] if not mixture else problem  # one scenario: that target
    dt = problem.dt_s
    w, h = problem.width_m, problem.height_m
    vx, vy = shown.target_velocity_xy_mps
    fplan, traj, looks = flight.plan, flight.trajectory, flight.looks
    curve = _floats(plan.flown_curve)
    vehicle_index = int(looks.vehicle[0]) if len(looks) else 0

    features = [
        _feature(
            {"type": "Polygon", "coordinates": [_lonlat(frame, [0, w, w, 0, 0], [0, 0, h, h, 0])]},
            kind="search_area", width_m=w, height_m=h,
        ),
        _feature(
            {"type": "Point", "coordinates": _lonlat(frame, [problem.mu0_xy[0]], [problem.mu0_xy[1]])[0]},
            kind="last_known_position", x_m=float(problem.mu0_xy[0]), y_m=float(problem.mu0_xy[1]),
            sigma_m=shown.sigma_m,
        ),
    ]
    end = max(traj.duration_s, problem.looks * dt)
    t_mission = np.linspace(0.0, end, min(problem.looks, MAX_TRACK_VERTICES) + 1)  # a straight line: few vertices
    t_belief = problem.t_start_s + t_mission  # seconds since last seen
    features.append(
        _feature(
            {"type": "LineString",
             "coordinates": _lonlat(frame, problem.mu0_xy[0] + t_belief * vx, problem.mu0_xy[1] + t_belief * vy)},
            kind="target_track", speed_mps=float(np.hypot(vx, vy)),
            course_deg=compass_deg(float(np.arctan2(vy, vx))) if (vx or vy) else None,
            t_s=_floats(t_mission),
        )
    )
    rows = scenario_rows(plan)
    prior = prior_table(plan)
    if prior is not None:  # a prior of regions: its polygons with what the sortie found out
        features += _prior_features(plan, prior)
    for row in rows or ():  # a mixture: each scenario's track, weighted
        sx, sy = row["velocity_xy_mps"]
        features.append(_feature(
            {"type": "LineString",
             "coordinates": _lonlat(frame, problem.mu0_xy[0] + t_belief * sx, problem.mu0_xy[1] + t_belief * sy)},
            kind="scenario_track", t_s=_floats(t_mission),
            **{k: v for k, v in row.items() if k != "velocity_xy_mps"}))
    for p in REGION_PROBABILITIES if not (mixture or prior is not None) else ():
        radius, ring = region_polygon(shown, p)
        xs, ys = zip(*ring)
        features.append(_feature({"type": "Polygon", "coordinates": [_lonlat(frame, xs, ys)]}, kind="belief_region",
                                 probability=p, radius_m=float(radius),
                                 t_since_last_seen_s=float(problem.t_start_s)))

    # the mission: its route and waypoints
    wxy = fplan.waypoints_xy
    wp = _lonlat(frame, wxy[:, 0], wxy[:, 1])
    features.append(_feature({"type": "LineString", "coordinates": wp}, kind="path", legs=len(fplan.legs),
                             length_m=fplan.path_length_m(), vehicle=vehicle_index))
    headings = [compass_deg(fplan.start_psi())]
    speed = None
    for i, leg in enumerate(fplan.legs):
        dx, dy = wxy[i + 1] - wxy[i]
        headings.append(compass_deg(float(np.arctan2(dy, dx))) if np.hypot(dx, dy) > 1e-9 else headings[-1])
    for i in range(len(wxy)):
        props = dict(kind="waypoint", index=i, x_m=float(wxy[i, 0]), y_m=float(wxy[i, 1]), heading_deg=headings[i],
                     altitude_m=float(fplan.altitude_m), t_s=0.0 if i == 0 else float(traj.reached_s[i - 1]),
                     vehicle=vehicle_index)
        if i > 0:
            leg = fplan.legs[i - 1]
            speed = leg.speed_mps if leg.speed_mps is not None else speed
            props.update(speed_mps=None if speed is None else float(speed), hold_s=float(leg.hold_s))
            if leg.yaw is not None:
                props.update(yaw_deg=float(leg.yaw.heading_deg), yaw_rate_dps=float(leg.yaw.rate_dps),
                             yaw_direction=int(leg.yaw.direction))
        features.append(_feature({"type": "Point", "coordinates": wp[i]}, **props))

    # what the flight model predicts: the trajectory, the looks and their footprints
    track = traj.track(min(TRACK_RATE_HZ, MAX_TRACK_VERTICES / max(traj.duration_s, 1e-9)))
    features.append(_feature({"type": "LineString", "coordinates": _lonlat(frame, track.x_m, track.y_m)},
                             kind="flown_track", t_s=[round(float(t), 3) for t in track.t_s],
                             heading_deg=[round(float(v), 2) for v in track.heading_deg],
                             duration_s=float(traj.duration_s), vehicle=vehicle_index))
    features += sortie_features(plan)
    look_xy = _lonlat(frame, looks.x_m, looks.y_m) if len(looks) else []
    for i in range(len(looks)):
        t = float(looks.t_s[i] - problem.t_start_s)
        features.append(_feature(
            {"type": "Point", "coordinates": look_xy[i]}, kind="look", index=i + 1, t_s=t,
            x_m=float(looks.x_m[i]), y_m=float(looks.y_m[i]), heading_deg=compass_deg(float(looks.psi_rad[i])),
            altitude_m=float(looks.altitude_m[i]), p_d=float(looks.p_d[i]), cumulative_detection=curve[i],
            vehicle=int(looks.vehicle[i])))
    for i in range(len(looks)):
        features.append(_feature({"type": "Polygon", "coordinates": [_ring(frame, looks.polygon(i))]},
                                 kind="footprint", look=i + 1, t_s=float(looks.t_s[i] - problem.t_start_s),
                                 vehicle=int(looks.vehicle[i])))
    if plan.idealised:
        path = res.path
        features.append(_feature({"type": "LineString", "coordinates": _lonlat(frame, path.xs, path.ys)},
                                 kind="ideal_path", looks=problem.looks, t_s=_floats(np.arange(len(path.xs)) * dt),
                                 heading_deg=[compass_deg(float(v)) for v in path.psis]))

    j_flown = plan.detection_probability
    return {
        "type": "FeatureCollection",
        "plan": {
            "format": FORMAT,
            "detection_probability": j_flown,
            "detection_probability_flown": j_flown,
            "detection_probability_ideal": float(res.fitness) if plan.idealised else None,
            "cumulative_detection": curve,
            "cumulative_detection_ideal": _floats(res.curve) if plan.idealised else None,
            "mission": mission_report(plan, battery),
            # the vehicle (with validated: false for PX4, whose model no flight has checked) and the wind
            # the plan was made for, with each leg's modelled ground speed (pde_search.flight.wind)
            "vehicle": vehicle_report(plan.vehicle), "wind": wind_report(plan.vehicle, fplan),
            "algorithm": res.algorithm,
            "seed": res.seed,
            "evaluations": int(res.evaluations),
            "iterations": int(res.iterations),
            "elapsed_s": float(res.elapsed_s),
            "convergence": _floats(res.history),
            "frame": frame.to_dict(),
            "problem": problem.to_dict(),
            "belief": (region_coarse_grid(problem) if prior is not None else coarse_grid(shown) if not mixture
                       else mixture_coarse_grid(problem)),
            "generator": f"pde-search {__version__}",
            # the ground the plan was checked against: flat at the take-off height, or a DEM with the clearance
            "terrain": terrain if terrain is not None else dict(FLAT),
            **({"scenarios": rows} if rows is not None else {}),
            **({"prior": prior} if prior is not None else {}),
        },
        "features": features,
    }


#: the members of ``plan`` that a plan's summary (the API's ``result``) repeats
SUMMARY_KEYS = ("detection_probability", "detection_probability_flown", "detection_probability_ideal",
                "cumulative_detection", "mission", "elapsed_s", "evaluations", "algorithm", "seed")


def plan_summary(doc: dict) -> dict:
    """The short form of a plan GeoJSON: J in flight (and idealised), the curve, the mission."""
    plan = doc["plan"]
    summary = {**{k: plan[k] for k in SUMMARY_KEYS}, "looks": int(plan["problem"]["looks"])}
    if plan.get("scenarios") is not None:  # a mixture target: what the sortie found out per scenario
        summary["scenarios"] = plan["scenarios"]
    if plan.get("prior") is not None:  # a prior of regions: what the sortie found out per region
        summary["prior"] = plan["prior"]
    return summary
